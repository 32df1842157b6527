"""Our codeless schemas: registered, and the source, generated schema and plugInfo agree."""

from __future__ import annotations

import json

import pytest
from pxr import Sdf, Usd

import skintouch
from skintouch import schemas

FOLDER = schemas.plugin_path()
API_SCHEMAS = ("SkinTouchElasticAPI", "SkinTouchColorAPI")


def _properties(layer: Sdf.Layer, name: str) -> dict[str, tuple[str, object, object]]:
    spec = layer.GetPrimAtPath(f"/{name}")
    assert spec is not None, f"{name} is missing from {layer.identifier}"
    return {
        p.name: (
            str(p.typeName),
            p.default,
            p.GetInfo("allowedTokens") if p.HasInfo("allowedTokens") else None,
        )
        for p in spec.properties
    }


@pytest.mark.parametrize("name", API_SCHEMAS)
def test_the_schema_is_registered_with_its_properties(name):
    definition = Usd.SchemaRegistry().FindAppliedAPIPrimDefinition(name)
    assert definition is not None, "TF_DEBUG=PLUG_* shows why the plugin did not load"
    source = _properties(Sdf.Layer.FindOrOpen(str(FOLDER / "schema.usda")), name)
    assert sorted(definition.GetPropertyNames()) == sorted(source)


@pytest.mark.parametrize("name", API_SCHEMAS)
def test_source_and_generated_schema_agree(name):
    source = _properties(Sdf.Layer.FindOrOpen(str(FOLDER / "schema.usda")), name)
    generated = _properties(Sdf.Layer.FindOrOpen(str(FOLDER / "generatedSchema.usda")), name)
    assert source == generated


def test_plug_info_declares_every_schema_as_a_single_apply_api():
    types = json.loads((FOLDER / "plugInfo.json").read_text())["Plugins"][0]["Info"]["Types"]
    assert set(types) == set(API_SCHEMAS)
    for name, info in types.items():
        assert info["schemaKind"] == "singleApplyAPI" and info["schemaIdentifier"] == name


def test_lengths_have_no_fallback_so_that_metres_per_unit_applies():
    layer = Sdf.Layer.FindOrOpen(str(FOLDER / "generatedSchema.usda"))
    for name in API_SCHEMAS:
        for prop, (_, default, _) in _properties(layer, name).items():
            if prop.endswith(("Radius", "Depth")):
                assert default is None, f"{name}.{prop} must not declare a fallback"


def test_plugin_path_is_what_the_cli_prints(capsys):
    from skintouch.cli import main

    assert main(["plugin-path"]) == 0
    assert capsys.readouterr().out.strip() == str(skintouch.plugin_path())
