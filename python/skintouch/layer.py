"""Writing the override layer: the engine's result as a sublayer over the input shot.

This module owns everything skintouch writes. It reads through ``Usd`` (the :class:`Shot`)
and writes through ``Sdf``. For each touched elastic mesh the layer holds (DESIGN.md,
"The override layer"):

- ``over`` prim specs along the mesh's path, and nothing for untouched meshes;
- an explicitly empty ``skel:skeleton`` when the input skins the mesh, which un-skins it
  (blend shapes and joints; other meshes under the same SkelRoot stay skinned);
- ``instanceable = false`` on each instance the mesh is inside (``ElasticMesh.instance_roots``):
  that one instance becomes editable and holds the dent, every other instance of the same
  prototype stays instanced and unchanged;
- time-sampled mesh-local ``points`` and ``extent``, and ``normals`` (or ``primvars:normals``)
  when the input authors normals, in the input's own interpolation (faceVarying and uniform
  kept, so hard edges stay hard; vertex for vertex, varying and constant ones), flattened
  when indexed (the indices blocked);
- for meshes with ``SkinTouchColorAPI`` whose colour changed: time-sampled
  ``primvars:skintouch:blend`` (float3[], vertex: weights of base, contact and surround) and
  a baked ``primvars:displayColor`` (the three textures blended, vertex or faceVarying like
  the UVs), at the coloured frames and the frames just around them, nothing elsewhere.

Layer metadata that changes how samples compose (time codes per second, frames per second,
start and end, up axis, metres per unit) is copied from the input; provenance goes in
``customLayerData["skintouch"]``. Files are written atomically: into a private folder beside the
target, then renamed over it, so an earlier output survives any failure byte for byte.
Format by extension: ``.usda`` is text, ``.usdc`` and ``.usd`` are crate (binary).
"""

from __future__ import annotations

import os
import shutil
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pxr import Sdf, Tf, UsdGeom, Vt

from skintouch.errors import OutputError, usd_problem
from skintouch.material import author_touch_material
from skintouch.stage import ElasticMesh, Shot

__all__ = [
    "OverrideLayer",
    "check_output_path",
    "check_root_path",
    "instance_warnings",
    "write_root_layer",
]

_FORMATS = {".usdc": {}, ".usd": {"format": "usdc"}, ".usda": {}}
"""Export arguments by extension: ``.usd`` is forced to crate whatever the default is."""


@dataclass(frozen=True)
class _Sample:
    """One mesh at one time code, in mesh-local space (float32)."""

    points: np.ndarray  # (N, 3)
    extent: np.ndarray  # (2, 3): min, max of points
    normals: np.ndarray | None  # (M, 3) in the mesh's normals layout; None: no input normals
    moved: bool = True  # the dent changes it (False: it equals the input)


def _points_to_local(points_world: np.ndarray, local_to_world: np.ndarray) -> np.ndarray:
    """World points (N, 3) to mesh-local via the inverse of ``local_to_world``; float64."""
    world_to_local = np.linalg.inv(local_to_world)
    return points_world.astype(np.float64) @ world_to_local[:3, :3] + world_to_local[3, :3]


def _normals_to_local(normals_world: np.ndarray, local_to_world: np.ndarray) -> np.ndarray:
    """World normals (N, 3) to mesh-local unit normals; float64.

    Normals map by the inverse-transpose of the point map. With row vectors and the
    world-to-local linear part ``inv(A)`` (``A`` = local_to_world[:3, :3]) that is
    ``n @ inv(inv(A)).T`` = ``n @ A.T``. Zero normals stay zero.
    """
    normals = normals_world.astype(np.float64) @ local_to_world[:3, :3].T
    length = np.linalg.norm(normals, axis=1, keepdims=True)
    return np.divide(normals, length, out=np.zeros_like(normals), where=length > 0.0)


def _check_array(
    name: str, mesh: ElasticMesh, array: np.ndarray, *, rows: int | None = None
) -> np.ndarray:
    """ValueError unless ``array`` is finite with shape (rows, 3); rows: mesh.num_points
    unless given."""
    array = np.asarray(array)
    rows = mesh.num_points if rows is None else rows
    if array.shape != (rows, 3):
        raise ValueError(f"{mesh.path}: {name} has shape {array.shape}; expected ({rows}, 3)")
    if not np.isfinite(array).all():
        raise ValueError(f"{mesh.path}: {name} has non-finite values")
    return array


class OverrideLayer:
    """The override layer of one shot, filled frame by frame, then saved once.

    ``provenance`` (tool version, input path, frames, settings) is stamped in
    ``customLayerData["skintouch"]``; pass None to leave it out (golden baselines). With
    ``material``, every mesh whose colour changed also gets the render material of
    :mod:`skintouch.material`, bound in the layer.
    """

    def __init__(self, shot: Shot, provenance: dict | None, *, material: bool = False) -> None:
        self._shot = shot
        self._provenance = provenance
        self._material = material
        self._samples: dict[Sdf.Path, dict[float, _Sample]] = {}
        self._meshes: dict[Sdf.Path, ElasticMesh] = {}
        self._color: dict[Sdf.Path, dict[float, tuple[np.ndarray, np.ndarray]]] = {}
        self._color_rest: dict[Sdf.Path, tuple[np.ndarray, str]] = {}
        self._result: dict[str, object] = {}

    def set_result(self, result: dict[str, object]) -> None:
        """What the run found that a TD should know, kept in ``customLayerData`` under
        ``skintouch`` (also without provenance); None values are left out."""
        self._result = dict(result)

    def add_frame(
        self,
        mesh: ElasticMesh,
        time_code: float,
        points_world: np.ndarray,
        normals_world: np.ndarray | None,
        *,
        displaced: np.ndarray | None = None,
        turned: np.ndarray | None = None,
    ) -> None:
        """Keep ``mesh``'s result at ``time_code`` until :meth:`save`.

        ``points_world`` (N, 3) and ``normals_world`` (``mesh.normals_count``, 3: one per
        point, face-vertex or face, as ``mesh.normals_interpolation`` says) are in world
        space, stage units. Normals are required when the input authors normals
        (``mesh.normals_attr``), ignored otherwise.
        ``displaced``: the indices of the points that differ from the input (None: any may).
        Given, an unskinned mesh keeps its authored points bit for bit everywhere else, and a
        mesh whose input is static gets no sample where none differs, except next to one
        that does. ``turned``: likewise, the indices of the normals that differ from the
        input's posed normals (None: any may); given, an unskinned mesh keeps its authored
        normals bit for bit everywhere else. A second call for the same mesh and time code
        replaces the first.
        """
        points_world = _check_array("points_world", mesh, points_world)
        local_to_world = mesh.local_to_world(time_code)
        if displaced is not None and not mesh.skinned:
            # The authored points, with only the dented ones brought back from world space (a
            # round trip through float32 world space would move the others by an ulp).
            points = mesh.authored_points(time_code).copy()
            points[displaced] = _points_to_local(points_world[displaced], local_to_world)
        else:
            points = _points_to_local(points_world, local_to_world).astype(np.float32)
        normals = None
        if mesh.normals_attr is not None:
            if normals_world is None:
                raise ValueError(
                    f"{mesh.path}: the input authors {mesh.normals_attr}; pass normals_world"
                )
            normals_world = _check_array(
                "normals_world", mesh, normals_world, rows=mesh.normals_count
            )
            authored = (
                mesh.authored_normals(time_code)
                if turned is not None and not mesh.skinned
                else None
            )
            if authored is not None:
                normals = authored.copy()  # as authored, with only the turned ones brought back
                normals[turned] = _normals_to_local(normals_world[turned], local_to_world)
            else:
                normals = _normals_to_local(normals_world, local_to_world).astype(np.float32)
        extent = _extent(points)
        self._meshes[mesh.path] = mesh
        moved = displaced is None or len(displaced) > 0
        self._samples.setdefault(mesh.path, {})[float(time_code)] = _Sample(
            points, extent, normals, moved
        )

    def set_color_rest(self, mesh: ElasticMesh, base_color: np.ndarray, interpolation: str) -> None:
        """The display colour of pure base weights (the base texture at the mesh's UVs), float32
        (M, 3) with ``interpolation`` (``vertex`` or ``faceVarying``): it brackets every run
        of coloured frames, so the colour is base again before and after."""
        self._meshes[mesh.path] = mesh
        self._color_rest[mesh.path] = (np.asarray(base_color, np.float32), interpolation)

    def add_color_frame(
        self, mesh: ElasticMesh, time_code: float, blend: np.ndarray, display_color: np.ndarray
    ) -> None:
        """Keep a frame whose weights differ from pure base: ``blend`` (N, 3) weights of (base,
        contact, surround) and the baked ``display_color`` (M, 3), as :meth:`set_color_rest`."""
        if mesh.path not in self._color_rest:
            raise ValueError(f"{mesh.path}: call set_color_rest before add_color_frame")
        blend = _check_array("blend", mesh, blend).astype(np.float32)
        rest, _ = self._color_rest[mesh.path]
        display_color = np.asarray(display_color, np.float32)
        if display_color.shape != rest.shape:
            raise ValueError(
                f"{mesh.path}: display_color has shape {display_color.shape}; expected {rest.shape}"
            )
        self._color.setdefault(mesh.path, {})[float(time_code)] = (blend, display_color)

    def save(self, output_path: str | os.PathLike[str], touched: set[Sdf.Path]) -> None:
        """Write the layer to ``output_path``, with specs for the ``touched`` meshes only.

        Every touched mesh must have had frames added. Raises OutputError for an output path
        that is the input (or one of its layers), in a missing or read-only folder, or with
        an extension other than .usdc / .usd / .usda; an earlier file there is left as it was.
        """
        target = check_output_path(output_path, self._shot)
        missing = sorted(str(path) for path in touched if path not in self._samples)
        if missing:
            raise ValueError(f"touched meshes without frames: {', '.join(missing)}")
        layer = Sdf.Layer.CreateAnonymous(target.suffix)
        with Sdf.ChangeBlock():
            _copy_stage_metadata(layer, self._shot)
            data = {**(self._provenance or {}), **self._result}
            if any(v is not None for v in data.values()):
                layer.customLayerData = {"skintouch": _layer_data(data)}
            for path in sorted(touched | set(self._color)):
                mesh = self._meshes[path]
                if path in touched:
                    self._write_mesh(layer, mesh, self._samples[path])
                if path in self._color:
                    self._write_color(layer, mesh)
        if self._material:
            for path in sorted(self._color):
                mesh = self._meshes[path]
                assert mesh.color is not None
                c = mesh.color
                textures = tuple(
                    _anchored(Path(p), target.parent)
                    for p in (c.base_texture, c.contact_texture, c.surround_texture)
                )
                author_touch_material(layer, mesh, textures, mesh.params.uv_primvar)
        _export_atomic(layer, target)

    def _write_mesh(
        self, layer: Sdf.Layer, mesh: ElasticMesh, samples: dict[float, _Sample]
    ) -> None:
        """Author one touched mesh: overs, un-skinning, and its time samples."""
        prim_spec = Sdf.CreatePrimInLayer(layer, mesh.path)  # ``over`` specs along the path
        for root in mesh.instance_roots:
            # Overs below an instance are ignored while it is instanced: make it editable.
            layer.GetPrimAtPath(root).instanceable = False
        if mesh.skinned:
            skeleton = Sdf.RelationshipSpec(prim_spec, "skel:skeleton", custom=False)
            skeleton.targetPathList.ClearEditsAndMakeExplicit()  # explicitly empty: unbound
        names = Sdf.ValueTypeNames
        points = _attribute_spec(prim_spec, UsdGeom.Tokens.points, names.Point3fArray)
        extent = _attribute_spec(prim_spec, UsdGeom.Tokens.extent, names.Float3Array)
        normals = None
        if mesh.normals_attr is not None:
            normals = _attribute_spec(prim_spec, mesh.normals_attr, names.Normal3fArray)
            normals.SetInfo(UsdGeom.Tokens.interpolation, mesh.normals_interpolation)
            self._block_normal_indices(prim_spec, mesh)
        for time_code, sample in _needed_samples(mesh, samples):
            layer.SetTimeSample(points.path, time_code, Vt.Vec3fArray.FromNumpy(sample.points))
            layer.SetTimeSample(extent.path, time_code, Vt.Vec3fArray.FromNumpy(sample.extent))
            if normals is not None and sample.normals is not None:
                layer.SetTimeSample(
                    normals.path, time_code, Vt.Vec3fArray.FromNumpy(sample.normals)
                )

    def _write_color(self, layer: Sdf.Layer, mesh: ElasticMesh) -> None:
        """Author the blend weights and the baked display colour at the coloured frames, with
        pure-base samples on the simulated frames just before and after each run of them."""
        prim_spec = Sdf.CreatePrimInLayer(layer, mesh.path)
        names = Sdf.ValueTypeNames
        blend = _attribute_spec(prim_spec, "primvars:skintouch:blend", names.Float3Array)
        blend.SetInfo(UsdGeom.Tokens.interpolation, UsdGeom.Tokens.vertex)
        rest_color, interpolation = self._color_rest[mesh.path]
        display = _attribute_spec(prim_spec, "primvars:displayColor", names.Color3fArray)
        display.SetInfo(UsdGeom.Tokens.interpolation, interpolation)
        prim = self._shot.stage.GetPrimAtPath(mesh.path)
        if UsdGeom.PrimvarsAPI(prim).GetPrimvar("displayColor").GetIndicesAttr().HasAuthoredValue():
            indices = _attribute_spec(
                prim_spec, "primvars:displayColor:indices", Sdf.ValueTypeNames.IntArray
            )
            indices.default = Sdf.ValueBlock()
        colored = self._color[mesh.path]
        frames = sorted(self._samples.get(mesh.path, {}).keys() | colored.keys())
        rest_blend = np.zeros((mesh.num_points, 3), np.float32)
        rest_blend[:, 0] = 1.0
        for k, time_code in enumerate(frames):
            if time_code in colored:
                weights, color = colored[time_code]
            elif (k > 0 and frames[k - 1] in colored) or (
                k + 1 < len(frames) and frames[k + 1] in colored
            ):
                weights, color = rest_blend, rest_color
            else:
                continue
            layer.SetTimeSample(blend.path, time_code, Vt.Vec3fArray.FromNumpy(weights))
            layer.SetTimeSample(display.path, time_code, Vt.Vec3fArray.FromNumpy(color))

    def _block_normal_indices(self, prim_spec: Sdf.PrimSpec, mesh: ElasticMesh) -> None:
        """Block the input's ``primvars:normals:indices``: the layer writes flattened values
        (one per point, face-vertex or face), since the dent turns normals that shared an
        indexed value by different amounts."""
        if mesh.normals_attr != "primvars:normals":
            return
        prim = self._shot.stage.GetPrimAtPath(mesh.path)
        if UsdGeom.PrimvarsAPI(prim).GetPrimvar("normals").GetIndicesAttr().HasAuthoredValue():
            indices = _attribute_spec(
                prim_spec, "primvars:normals:indices", Sdf.ValueTypeNames.IntArray
            )
            indices.default = Sdf.ValueBlock()


def instance_warnings(shot: Shot, touched: set[Sdf.Path]) -> list[str]:
    """What a TD must know about the instances the layer makes editable: one message per
    touched mesh inside an instance (the layer sets ``instanceable = false`` on it)."""
    messages = []
    for mesh in shot.elastic_meshes:
        if mesh.path in touched and mesh.instance_roots:
            roots = ", ".join(str(root) for root in mesh.instance_roots)
            messages.append(
                f"{mesh.path}: is inside the instance {roots}; the layer sets instanceable = "
                "false there so that this one instance holds the dent (it no longer shares its "
                "prototype; the other instances are unchanged)"
            )
    return messages


def write_root_layer(
    root_path: str | os.PathLike[str], output_path: str | os.PathLike[str], shot: Shot
) -> None:
    """Write a small root layer that composes ``output_path`` over the input shot.

    Its ``subLayerPaths`` are [output, input], relative to the root's folder when possible; it
    carries the input's stage metadata and ``defaultPrim``. Written atomically, like save().
    """
    target = check_root_path(root_path, output_path, shot)
    output = Path(os.path.abspath(os.fspath(output_path)))
    input_path = Path(shot.stage.GetRootLayer().realPath or os.path.abspath(shot.path))
    layer = Sdf.Layer.CreateAnonymous(target.suffix)
    with Sdf.ChangeBlock():
        layer.subLayerPaths = [
            _anchored(output, target.parent),
            _anchored(input_path, target.parent),
        ]
        _copy_stage_metadata(layer, shot)
        input_root = shot.stage.GetRootLayer()
        if input_root.HasDefaultPrim():
            layer.defaultPrim = input_root.defaultPrim
    _export_atomic(layer, target)


# --- helpers -----------------------------------------------------------------------------


def _needed_samples(
    mesh: ElasticMesh, samples: dict[float, _Sample]
) -> list[tuple[float, _Sample]]:
    """The samples the layer must carry, by time. A mesh whose input is static (not skinned,
    nothing but its transform animated) needs only the dented frames and the undented frame
    on each side of a run of them: USD holds the outer ones and interpolates between equal
    ones, so every other frame already resolves to the input. Any other mesh is un-skinned or
    replaces animated points, so it needs every frame."""
    ordered = sorted(samples.items())
    if not mesh.input_static:
        return ordered
    moved = [sample.moved for _, sample in ordered]
    return [
        item
        for k, item in enumerate(ordered)
        if moved[k] or (k > 0 and moved[k - 1]) or (k + 1 < len(moved) and moved[k + 1])
    ]


def _attribute_spec(
    prim_spec: Sdf.PrimSpec, name: str, type_name: Sdf.ValueTypeName
) -> Sdf.AttributeSpec:
    """A non-custom varying attribute spec (a schema attribute, e.g. ``points``)."""
    return Sdf.AttributeSpec(prim_spec, name, type_name, Sdf.VariabilityVarying, False)


def _copy_stage_metadata(layer: Sdf.Layer, shot: Shot) -> None:
    """The six metadata that change how samples compose, as the input stage reports them."""
    layer.timeCodesPerSecond = shot.time_codes_per_second
    layer.framesPerSecond = shot.frames_per_second
    layer.startTimeCode = shot.start_time_code
    layer.endTimeCode = shot.end_time_code
    layer.pseudoRoot.SetInfo(UsdGeom.Tokens.upAxis, shot.up_axis)
    layer.pseudoRoot.SetInfo(UsdGeom.Tokens.metersPerUnit, shot.meters_per_unit)


def _extent(points: np.ndarray) -> np.ndarray:
    """The (2, 3) bounds of (N, 3) ``points``: reduced per coordinate over a (3, N) copy,
    which is 20 times faster than ``min(axis=0)`` over rows of three (5 ms a frame at 100k
    points) and gives the same values."""
    columns = np.ascontiguousarray(points.T)
    return np.stack([columns.min(axis=1), columns.max(axis=1)])


def _layer_data(value: object) -> object:
    """``value`` as something a layer's dictionary metadata holds in usda and usdc.

    Mappings stay dictionaries (keys as strings; None values dropped), paths become strings,
    and lists become typed arrays (crate files cannot store lists of mixed values).
    """
    if isinstance(value, Mapping):
        return {str(k): _layer_data(v) for k, v in value.items() if v is not None}
    if isinstance(value, os.PathLike):
        return os.fspath(value)
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, str | bool | int | float):
        return value
    if isinstance(value, Iterable):
        return _layer_array([_layer_data(item) for item in value])
    return str(value)


def _layer_array(items: list[object]) -> object:
    """A typed Vt array for a homogeneous list (bools, ints, numbers), else strings."""
    if items and all(isinstance(item, bool) for item in items):
        return Vt.BoolArray(items)
    if items and all(isinstance(item, int) and not isinstance(item, bool) for item in items):
        return Vt.Int64Array(items)
    if items and all(isinstance(item, int | float) for item in items):
        return Vt.DoubleArray([float(item) for item in items])  # type: ignore[arg-type]
    return Vt.StringArray([str(item) for item in items])


def _input_files(shot: Shot) -> list[Path]:
    """The files the input stage is made of (its root layer, sublayers, references...)."""
    files = [Path(layer.realPath) for layer in shot.stage.GetUsedLayers() if layer.realPath]
    return [*files, shot.path]


def check_output_path(output_path: str | os.PathLike[str], shot: Shot) -> Path:
    """The absolute output path, or OutputError saying what is wrong and how to fix it."""
    target = Path(os.path.abspath(os.fspath(output_path)))
    if target.suffix not in _FORMATS:
        raise OutputError(
            f"{target}: unsupported extension '{target.suffix}'; "
            "use .usdc (binary, the default), .usd (binary) or .usda (text)"
        )
    folder = target.parent
    if not folder.is_dir():
        raise OutputError(f"{target}: the folder {folder} does not exist; create it first")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise OutputError(f"{target}: the folder {folder} is not writable; choose another path")
    if target.is_dir():
        raise OutputError(f"{target}: is a folder; give a file name ending in .usdc or .usda")
    if target.exists() and any(
        path.exists() and os.path.samefile(target, path) for path in _input_files(shot)
    ):
        raise OutputError(
            f"{target}: is part of the input stage, which skintouch never modifies; "
            f"write to a new file such as {target.with_name(target.stem + '_touch.usdc')}"
        )
    return target


def check_root_path(
    root_path: str | os.PathLike[str], output_path: str | os.PathLike[str], shot: Shot
) -> Path:
    """:func:`check_output_path` for the root layer, which must not be the output either."""
    target = check_output_path(root_path, shot)
    if target == Path(os.path.abspath(os.fspath(output_path))):
        raise OutputError(
            f"{target}: the root layer would replace the override layer; choose another path"
        )
    return target


def _anchored(path: Path, folder: Path) -> str:
    """``path`` as an asset path relative to ``folder`` (``./x``, ``../x``) when possible."""
    try:
        relative = os.path.relpath(path, folder)
    except ValueError:  # another drive on Windows
        return path.as_posix()
    relative = Path(relative).as_posix()
    return relative if relative.startswith("../") else f"./{relative}"


def temporary_folder(target: Path) -> Path:
    """The private folder beside ``target`` that :func:`_export_atomic` writes into."""
    return target.with_name(f".{target.name}.skintouch-{os.getpid()}")


def _export_atomic(layer: Sdf.Layer, target: Path) -> None:
    """Export ``layer`` into a private folder beside ``target`` (so on the same file system),
    then rename the file over ``target``.

    On any failure the folder is removed with whatever usd-core left in it (its own
    temporary files included), and an existing ``target`` is untouched.
    """
    folder = temporary_folder(target)
    temporary = folder / target.name
    try:
        folder.mkdir(exist_ok=True)
        if not layer.Export(str(temporary), args=_FORMATS[target.suffix]):
            raise OutputError(f"{target}: usd-core could not write the layer")
        os.replace(temporary, target)
    except Tf.ErrorException as error:
        raise OutputError(
            f"{target}: usd-core could not write the layer ({usd_problem(error)}); check that "
            f"the folder {target.parent} is writable and has space"
        ) from None
    except OSError as error:
        raise OutputError(f"{target}: cannot write it ({error.strerror})") from None
    finally:
        shutil.rmtree(folder, ignore_errors=True)
