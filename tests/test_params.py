"""skintouch.params, the one parameter table: the README's tables are rendered from it, it
matches both schema files, and the stage reader and the validators both follow it (fallbacks
and ranges, row by row)."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from pxr import Sdf, Usd, UsdGeom, Vt

from skintouch import schemas, validate
from skintouch.errors import SchemaError, TextureError
from skintouch.params import PARAMETERS, Parameter, by_api, markdown_table
from skintouch.stage import ElasticMesh, Shot

ROOT = Path(__file__).resolve().parents[1]
SCHEMA_FILES = ("schema.usda", "generatedSchema.usda")
APIS = (schemas.ELASTIC_API, schemas.COLOR_API)
PLATE = "/Plate"
METERS_PER_UNIT = 0.01  # so that a length's fallback is visibly converted


# --- the README ------------------------------------------------------------------------------


def _readme_tables() -> list[str]:
    """The markdown tables of the README's schema section, in order."""
    text = (ROOT / "README.md").read_text()
    start = text.index("## The schema")
    section = text[start : text.index("\n## ", start + 1)]
    tables: list[list[str]] = []
    previous = ""
    for line in section.splitlines():
        if line.startswith("|"):
            if not previous.startswith("|"):
                tables.append([])
            tables[-1].append(line)
        previous = line
    return ["\n".join(rows) for rows in tables]


def test_the_readme_tables_are_rendered_from_the_table():
    assert _readme_tables() == [markdown_table(api) for api in APIS], (
        "paste skintouch.params.readme_tables() into the README"
    )


def test_every_row_belongs_to_an_api_and_has_one_line_of_doc():
    assert {p.api for p in PARAMETERS.values()} == set(APIS)
    assert sum(len(by_api(api)) for api in APIS) == len(PARAMETERS)
    for p in PARAMETERS.values():
        assert p.doc and "\n" not in p.doc and "|" not in p.doc.replace("\\|", ""), p.name


# --- the schema files -----------------------------------------------------------------------


@pytest.mark.parametrize("file", SCHEMA_FILES)
@pytest.mark.parametrize("api", APIS)
def test_the_table_holds_exactly_what_the_schema_declares(file: str, api: str):
    layer = Sdf.Layer.FindOrOpen(str(schemas.plugin_path() / file))
    spec = layer.GetPrimAtPath(f"/{api}")
    assert spec is not None, f"{api} is missing from {file}"

    assert sorted(p.name for p in spec.properties) == sorted(p.name for p in by_api(api))


def _schema_properties() -> list[tuple[str, Parameter]]:
    return [(file, p) for file in SCHEMA_FILES for p in PARAMETERS.values()]


@pytest.mark.parametrize(
    ("file", "parameter"), _schema_properties(), ids=lambda v: getattr(v, "name", v)
)
def test_each_row_has_the_schemas_type_fallback_and_tokens(file: str, parameter: Parameter):
    layer = Sdf.Layer.FindOrOpen(str(schemas.plugin_path() / file))
    spec = layer.GetPropertyAtPath(f"/{parameter.api}.{parameter.name}")
    assert spec is not None

    assert str(spec.typeName) == parameter.usd_type
    assert (spec.variability == Sdf.VariabilityUniform) == parameter.uniform
    tokens = tuple(spec.GetInfo("allowedTokens")) if spec.HasInfo("allowedTokens") else ()
    assert tokens == parameter.tokens
    if parameter.is_length:
        # The schema declares no fallback for a length (metersPerUnit applies); its doc gives
        # the table's, in metres.
        assert spec.default is None
        if parameter.fallback is not None:
            assert f"Fallback: {parameter.fallback:g} m" in " ".join(spec.documentation.split())
    elif parameter.fallback is None:
        assert spec.default is None
    elif isinstance(parameter.fallback, float):
        assert np.float32(spec.default) == np.float32(parameter.fallback)
    else:
        assert spec.default == parameter.fallback
    if parameter.tokens:
        assert parameter.fallback == parameter.tokens[0]


# --- the reader and the validators, row by row -----------------------------------------------


def _write_rgb_png(path: Path, rgb: tuple[int, int, int]) -> Path:
    from PIL import Image

    Image.new("RGB", (4, 4), rgb).save(path)
    return path


def _shot(
    builder,
    *,
    values: dict[str, object] | None = None,
    leave_out: str | None = None,
) -> Path:
    """``/Plate``, an elastic grid with SkinTouchColorAPI and its three textures (except
    ``leave_out``), with ``values`` authored (by the table's types)."""
    stage = builder.new_stage(meters_per_unit=METERS_PER_UNIT)
    mesh = builder.grid_mesh(stage, PLATE)
    prim = mesh.GetPrim()
    assert prim.ApplyAPI(schemas.COLOR_API)
    for k, p in enumerate(by_api(schemas.COLOR_API)):
        if p.usd_type == "asset" and p.name != leave_out:
            png = _write_rgb_png(builder.folder / f"texture{k}.png", (40 * k, 90, 200))
            prim.CreateAttribute(p.name, Sdf.ValueTypeNames.Asset).Set(Sdf.AssetPath(str(png)))
    for name, value in (values or {}).items():
        p = PARAMETERS[name]
        type_name = Sdf.ValueTypeNames.Find(p.usd_type)
        if p.usd_type.endswith("[]"):
            primvar_name = name.removeprefix("primvars:")
            UsdGeom.PrimvarsAPI(mesh).CreatePrimvar(
                primvar_name, type_name, UsdGeom.Tokens.vertex
            ).Set(value)
        else:
            variability = Sdf.VariabilityUniform if p.uniform else Sdf.VariabilityVarying
            prim.CreateAttribute(name, type_name, False, variability).Set(value)
    return builder.save(stage)


def _k_read(mesh: ElasticMesh) -> object:
    """What a K texture or primvar contributed: None when K is 1 everywhere (nothing read)."""
    return None if np.all(mesh.elasticity == 1.0) else mesh.elasticity


_READS: dict[str, Callable[[ElasticMesh], object]] = {
    "skintouch:elasticity": lambda m: m.params.elasticity,
    "skintouch:elasticityTexture": _k_read,
    "primvars:skintouch:elasticity": _k_read,
    "skintouch:uvPrimvar": lambda m: m.params.uv_primvar,
    "skintouch:regionRadius": lambda m: m.params.region_radius_world,
    "skintouch:regionMode": lambda m: m.params.region_mode,
    "skintouch:recoveryTime": lambda m: m.params.recovery_time_seconds,
    "skintouch:contactMode": lambda m: m.params.contact_mode,
    "skintouch:intersectionScale": lambda m: m.params.intersection_scale,
    "skintouch:maxDepth": lambda m: m.params.max_depth_world,
    "skintouch:baseTexture": lambda m: m.color.base_texture,
    "skintouch:contactTexture": lambda m: m.color.contact_texture,
    "skintouch:surroundTexture": lambda m: m.color.surround_texture,
    "skintouch:contactRadius": lambda m: m.color.contact_radius_world,
    "skintouch:surroundRadius": lambda m: m.color.surround_radius_world,
    "skintouch:peakDepth": lambda m: m.color.peak_depth_world,
    "skintouch:holdTime": lambda m: m.color.hold_seconds,
    "skintouch:fadeTime": lambda m: m.color.fade_seconds,
    "skintouch:returnTime": lambda m: m.color.return_seconds,
}


def test_every_row_has_a_reading_here():
    assert set(_READS) == set(PARAMETERS)


def _ids(parameter: Parameter) -> str:
    return parameter.name


@pytest.mark.parametrize("parameter", [p for p in PARAMETERS.values() if not p.required], ids=_ids)
def test_an_unauthored_attribute_reads_as_its_fallback(builder, parameter: Parameter):
    mesh = Shot(_shot(builder)).elastic_meshes[0]

    read = _READS[parameter.name](mesh)

    if parameter.fallback is None:
        assert read is None  # nothing: no texture, no per-vertex K, no cap
    elif parameter.is_length:
        assert read == pytest.approx(parameter.fallback / METERS_PER_UNIT, rel=1e-12)
    else:
        assert read == parameter.fallback


@pytest.mark.parametrize("parameter", [p for p in PARAMETERS.values() if p.required], ids=_ids)
def test_an_unauthored_required_attribute_is_an_error_naming_it(builder, parameter: Parameter):
    path = _shot(builder, leave_out=parameter.name)

    with pytest.raises(TextureError, match=rf"^{PLATE}: .*{parameter.name} is not set; author"):
        Shot(path)


def _outside(parameter: Parameter) -> list[tuple[str, object, str]]:
    """(which, a value just outside the allowed ones, what the fix names) for a row."""
    if parameter.tokens:
        return [("unknown", parameter.tokens[0].upper(), parameter.choices())]
    low, high = np.float32(parameter.minimum), np.float32(parameter.maximum)
    if parameter.usd_type.endswith("[]"):
        # The reader lets per-vertex K stray 1e-6 outside its range (rounding in a file):
        # step past that, in the first of the values.
        fix = f"[{parameter.minimum:g}, {parameter.maximum:g}]"
        return [("below", float(low) - 1e-5, fix), ("above", float(high) + 1e-5, fix)]
    below = float(low - np.finfo(np.float32).tiny if low == 0 else np.nextafter(low, -np.inf))
    above = float(np.nextafter(high, np.float32(np.inf)))  # the next float32
    return [("below", below, parameter.rule(below)), ("above", above, parameter.rule(above))]


def _author(parameter: Parameter, value: object, num_points: int = 27) -> object:
    if parameter.usd_type.endswith("[]"):
        values = np.full(num_points, 0.5, np.float32)
        values[0] = value
        return Vt.FloatArray.FromNumpy(values)
    return value


_RANGED = [p for p in PARAMETERS.values() if p.tokens or p.maximum is not None]


@pytest.mark.parametrize(
    ("parameter", "value", "fix"),
    [
        pytest.param(p, value, fix, id=f"{p.name}-{which}")
        for p in _RANGED
        for which, value, fix in _outside(p)
    ],
)
def test_a_value_just_outside_the_range_is_rejected_by_reader_and_validator(
    builder, parameter: Parameter, value: object, fix: str
):
    path = _shot(builder, values={parameter.name: _author(parameter, value)})

    with pytest.raises(SchemaError) as error:
        Shot(path)
    message = str(error.value)
    assert message.startswith(f"{PLATE}: {parameter.name}"), message
    assert fix in message, message

    problems = validate.validate_stage(Usd.Stage.Open(str(path)), standard=False)
    assert [(p.prim, p.attribute, p.severity) for p in problems] == [
        (PLATE, parameter.name, "error")
    ], [str(p) for p in problems]
    assert fix in problems[0].message


@pytest.mark.parametrize(
    ("parameter", "value"),
    [
        pytest.param(p, v, id=f"{p.name}-{which}")
        for p in _RANGED
        if not p.tokens
        for which, v in (("minimum", p.minimum), ("maximum", p.maximum))
    ],
)
def test_the_ends_of_a_range_are_allowed(builder, parameter: Parameter, value: float):
    path = _shot(builder, values={parameter.name: _author(parameter, value)})

    Shot(path)  # no SchemaError
    problems = validate.validate_stage(Usd.Stage.Open(str(path)), standard=False)
    assert problems == []
