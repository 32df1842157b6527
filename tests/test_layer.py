"""skintouch.layer: the override layer and the root layer, composed with real usd-core stages.

The "engine result" here is the posed input plus a seeded random displacement, so every check
is against numbers the test chose.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
from pxr import Gf, Sdf, Usd, UsdGeom, UsdSkel, Vt

from skintouch import layer as layer_module
from skintouch.errors import OutputError
from skintouch.layer import OverrideLayer, write_root_layer
from skintouch.stage import ElasticMesh, Shot

SKIN, OTHER, PLATE = Sdf.Path("/Rig/Skin"), Sdf.Path("/Rig/Other"), Sdf.Path("/World/Plate")


def _mesh(shot: Shot, path: Sdf.Path) -> ElasticMesh:
    return next(m for m in shot.elastic_meshes if m.path == path)


def _result(mesh: ElasticMesh, time_code: float) -> np.ndarray:
    """A stand-in engine result: posed points plus a seeded displacement, world space."""
    rng = np.random.default_rng(int(time_code) * 1000 + len(str(mesh.path)))
    offset = rng.normal(0.0, 0.01, (mesh.num_points, 3))
    return (mesh.points_world(time_code) + offset).astype(np.float32)


def _unit_normals(mesh: ElasticMesh, time_code: float) -> np.ndarray:
    """Seeded unit normals, one per point, face-vertex or face as the mesh's normals are."""
    rng = np.random.default_rng(int(time_code))
    normals = rng.normal(size=(mesh.normals_count, 3))
    return (normals / np.linalg.norm(normals, axis=1, keepdims=True)).astype(np.float32)


def _filled(shot: Shot, meshes: list[ElasticMesh], provenance: dict | None = None):
    """An OverrideLayer with every frame of ``meshes``; also returns what it was given."""
    override = OverrideLayer(shot, provenance)
    given: dict[tuple[Sdf.Path, float], tuple[np.ndarray, np.ndarray | None]] = {}
    for mesh in meshes:
        for t in shot.frame_time_codes():
            normals = _unit_normals(mesh, t) if mesh.normals_attr else None
            given[mesh.path, t] = (_result(mesh, t), normals)
            override.add_frame(mesh, t, *given[mesh.path, t])
    return override, given


def _composed(tmp_path: Path, output: Path, shot: Shot) -> Usd.Stage:
    root = tmp_path / "root.usda"
    write_root_layer(root, output, shot)
    return Usd.Stage.Open(str(root))


def _world_points(stage: Usd.Stage, path: Sdf.Path, time_code: float) -> np.ndarray:
    """The composed mesh's points at ``time_code`` as a consumer sees them, world space."""
    mesh = UsdGeom.Mesh(stage.GetPrimAtPath(path))
    local = np.asarray(mesh.GetPointsAttr().Get(time_code), dtype=np.float64)
    to_world = np.asarray(mesh.ComputeLocalToWorldTransform(time_code))
    return local @ to_world[:3, :3] + to_world[3, :3]


def _skinned_paths(stage: Usd.Stage) -> set[Sdf.Path]:
    cache = UsdSkel.Cache()
    skinned = set()
    for prim in stage.Traverse():
        if prim.IsA(UsdSkel.Root):
            root = UsdSkel.Root(prim)
            cache.Populate(root, Usd.PrimDefaultPredicate)
            for binding in cache.ComputeSkelBindings(root, Usd.PrimDefaultPredicate):
                skinned |= {q.GetPrim().GetPath() for q in binding.GetSkinningTargets()}
    return skinned


@pytest.fixture
def shot(scene_path: Path) -> Shot:
    return Shot(scene_path)


# --- what the layer holds --------------------------------------------------------------------


@pytest.mark.parametrize(
    ("name", "header"),
    [("out.usdc", b"PXR-USDC"), ("out.usd", b"PXR-USDC"), ("out.usda", b"#usda 1.0")],
)
def test_format_follows_the_extension(shot: Shot, tmp_path: Path, name: str, header: bytes):
    override, _ = _filled(shot, [_mesh(shot, PLATE)])

    override.save(tmp_path / name, {PLATE})

    assert (tmp_path / name).read_bytes().startswith(header)
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([name, "shot.usda"])


def test_only_touched_meshes_are_written_as_overs(shot: Shot, tmp_path: Path) -> None:
    override, _ = _filled(shot, shot.elastic_meshes)

    override.save(tmp_path / "out.usda", {SKIN})

    written = Sdf.Layer.FindOrOpen(str(tmp_path / "out.usda"))
    specs = []
    written.Traverse(Sdf.Path.absoluteRootPath, specs.append)
    prims = {p for p in specs if p.IsPrimPath()}
    assert prims == {Sdf.Path("/Rig"), SKIN}
    assert all(written.GetPrimAtPath(p).specifier == Sdf.SpecifierOver for p in prims)
    assert not written.GetPrimAtPath("/Rig").properties
    assert set(written.GetPrimAtPath(SKIN).properties.keys()) == {
        "points",
        "extent",
        "skel:skeleton",
    }


def test_nothing_touched_writes_no_prims(shot: Shot, tmp_path: Path) -> None:
    override, _ = _filled(shot, shot.elastic_meshes)

    override.save(tmp_path / "out.usda", set())

    assert not Sdf.Layer.FindOrOpen(str(tmp_path / "out.usda")).rootPrims


def test_unskinned_input_mesh_gets_no_skeleton_relationship(shot: Shot, tmp_path: Path):
    override, _ = _filled(shot, [_mesh(shot, PLATE)])

    override.save(tmp_path / "out.usda", {PLATE})

    written = Sdf.Layer.FindOrOpen(str(tmp_path / "out.usda"))
    plate = written.GetPrimAtPath(PLATE)
    assert "skel:skeleton" not in plate.properties
    assert set(plate.properties.keys()) == {"points", "extent", "normals"}


@pytest.mark.parametrize("bind_on_root", [False, True], ids=["on-mesh", "inherited"])
def test_touched_skinned_mesh_is_unbound_and_its_sibling_stays_bound(
    builder, tmp_path: Path, bind_on_root: bool
) -> None:
    stage = builder.new_stage()
    rig = builder.skinned_grid(stage, bind_on_root=bind_on_root)
    builder.bind_grid(stage, rig.skeleton, "/Rig/Other", bind_skeleton=not bind_on_root)
    shot = Shot(builder.save(stage))
    assert _skinned_paths(shot.stage) == {SKIN, OTHER}  # the input binds both
    override, _ = _filled(shot, shot.elastic_meshes)

    override.save(tmp_path / "out.usdc", {SKIN})
    composed = _composed(tmp_path, tmp_path / "out.usdc", shot)

    assert _skinned_paths(composed) == {OTHER}


def test_composed_points_are_the_given_world_points(shot: Shot, tmp_path: Path) -> None:
    override, given = _filled(shot, shot.elastic_meshes)

    override.save(tmp_path / "out.usdc", {SKIN, PLATE})
    composed = _composed(tmp_path, tmp_path / "out.usdc", shot)

    for (path, t), (points_world, _) in given.items():
        np.testing.assert_allclose(_world_points(composed, path, t), points_world, atol=1e-6)
        extent = np.asarray(UsdGeom.Mesh(composed.GetPrimAtPath(path)).GetExtentAttr().Get(t))
        local = np.asarray(UsdGeom.Mesh(composed.GetPrimAtPath(path)).GetPointsAttr().Get(t))
        np.testing.assert_array_equal(extent, [local.min(axis=0), local.max(axis=0)])
    # The skinned mesh's own translate now applies: its local points differ from world ones.
    skin_local = np.asarray(composed.GetAttributeAtPath(f"{SKIN}.points").Get(1.0))
    assert np.abs(skin_local - given[SKIN, 1.0][0]).max() > 0.5


def test_normals_are_vertex_interpolated_and_transformed_by_the_inverse_transpose(
    builder, tmp_path: Path
) -> None:
    stage = builder.new_stage()
    plate = builder.grid_mesh(stage, "/Plate", normals="normals")
    plate.AddRotateZOp().Set(30.0)
    plate.AddScaleOp().Set(Gf.Vec3f(2.0, 1.0, 0.5))  # non-uniform: normals != points' map
    plate.SetNormalsInterpolation(UsdGeom.Tokens.faceVarying)
    shot = Shot(builder.save(stage))
    override, given = _filled(shot, shot.elastic_meshes)

    override.save(tmp_path / "out.usda", {Sdf.Path("/Plate")})
    stage = _composed(tmp_path, tmp_path / "out.usda", shot)
    composed = UsdGeom.Mesh(stage.GetPrimAtPath("/Plate"))
    assert composed.GetNormalsInterpolation() == UsdGeom.Tokens.vertex
    for t in shot.frame_time_codes():
        local = np.asarray(composed.GetNormalsAttr().Get(t), dtype=np.float64)
        linear = np.asarray(composed.ComputeLocalToWorldTransform(t))[:3, :3]
        world = local @ np.linalg.inv(linear).T
        world /= np.linalg.norm(world, axis=1, keepdims=True)
        np.testing.assert_allclose(world, given[Sdf.Path("/Plate"), t][1], atol=1e-6)
        np.testing.assert_allclose(np.linalg.norm(local, axis=1), 1.0, atol=1e-6)


def test_indexed_normal_primvar_is_written_flattened_in_its_interpolation(
    builder, tmp_path: Path
) -> None:
    """Indexed faceVarying ``primvars:normals``: the layer writes one value per face-vertex
    (the dent turns face-vertices that shared an index by different amounts) and blocks the
    input's indices, so the composed primvar is faceVarying, not indexed, and holds them."""
    stage = builder.new_stage()
    mesh = builder.grid_mesh(stage, "/Plate")
    face_vertices = len(mesh.GetFaceVertexIndicesAttr().Get())
    primvar = UsdGeom.PrimvarsAPI(mesh).CreatePrimvar(
        "normals", Sdf.ValueTypeNames.Normal3fArray, UsdGeom.Tokens.faceVarying
    )
    primvar.Set(Vt.Vec3fArray([Gf.Vec3f(0, 0, 1)]))
    primvar.SetIndices(Vt.IntArray([0] * face_vertices))
    shot = Shot(builder.save(stage))
    (plate,) = shot.elastic_meshes
    assert (plate.normals_interpolation, plate.normals_count) == ("faceVarying", face_vertices)
    override, given = _filled(shot, shot.elastic_meshes)

    override.save(tmp_path / "out.usdc", {Sdf.Path("/Plate")})
    composed = _composed(tmp_path, tmp_path / "out.usdc", shot)

    normals = UsdGeom.PrimvarsAPI(composed.GetPrimAtPath("/Plate")).GetPrimvar("normals")
    assert not normals.IsIndexed()
    assert normals.GetInterpolation() == UsdGeom.Tokens.faceVarying
    np.testing.assert_allclose(
        np.asarray(normals.ComputeFlattened(2.0)), given[Sdf.Path("/Plate"), 2.0][1], atol=1e-6
    )


def test_stage_metadata_is_copied(builder, tmp_path: Path) -> None:
    stage = builder.new_stage(
        meters_per_unit=0.01, up_axis="Z", time_codes_per_second=30.0, start=2.0, end=4.0
    )
    stage.SetFramesPerSecond(15.0)
    builder.grid_mesh(stage, "/Plate")
    shot = Shot(builder.save(stage))
    override, _ = _filled(shot, shot.elastic_meshes)

    override.save(tmp_path / "out.usdc", {Sdf.Path("/Plate")})

    written = Sdf.Layer.FindOrOpen(str(tmp_path / "out.usdc"))
    assert (written.timeCodesPerSecond, written.framesPerSecond) == (30.0, 15.0)
    assert (written.startTimeCode, written.endTimeCode) == (2.0, 4.0)
    assert written.pseudoRoot.GetInfo("upAxis") == "Z"
    assert written.pseudoRoot.GetInfo("metersPerUnit") == 0.01


def test_provenance_goes_in_custom_layer_data(shot: Shot, tmp_path: Path) -> None:
    provenance = {
        "version": "0.1.0",
        "input": Path("/shots/a.usda"),
        "frames": [1.0, 5.0],
        "settings": {"iterations": 64, "modes": ("push", "slide")},
    }
    stamped, _ = _filled(shot, [], provenance)
    bare, _ = _filled(shot, [])

    stamped.save(tmp_path / "stamped.usdc", set())
    bare.save(tmp_path / "bare.usdc", set())

    data = Sdf.Layer.FindOrOpen(str(tmp_path / "stamped.usdc")).customLayerData["skintouch"]
    assert data["version"] == "0.1.0" and data["input"] == "/shots/a.usda"
    assert list(data["frames"]) == [1.0, 5.0]
    assert data["settings"]["iterations"] == 64
    assert list(data["settings"]["modes"]) == ["push", "slide"]
    assert "skintouch" not in Sdf.Layer.FindOrOpen(str(tmp_path / "bare.usdc")).customLayerData


# --- saving safely ----------------------------------------------------------------------------


def _export_fails(*args: object, **kwargs: object) -> bool:
    raise RuntimeError("injected failure")


def _replace_fails(*args: object) -> None:
    raise OSError(5, "Input/output error")


@pytest.mark.parametrize(
    ("target", "error"),
    [(Sdf.Layer, RuntimeError), (os, OutputError)],
    ids=["export-fails", "rename-fails"],
)
def test_a_failed_save_leaves_the_earlier_output_byte_identical(
    shot: Shot, tmp_path: Path, monkeypatch, target: object, error: type
) -> None:
    output = tmp_path / "out.usdc"
    first, _ = _filled(shot, [_mesh(shot, PLATE)])
    first.save(output, {PLATE})
    before = output.read_bytes()
    second, _ = _filled(shot, shot.elastic_meshes)
    if target is os:
        monkeypatch.setattr(os, "replace", _replace_fails)
    else:
        monkeypatch.setattr(Sdf.Layer, "Export", _export_fails)

    with pytest.raises(error):
        second.save(output, {SKIN, PLATE})

    monkeypatch.undo()
    assert output.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.usdc", "shot.usda"]


def test_refuses_the_input_as_output(shot: Shot, scene_path: Path) -> None:
    override, _ = _filled(shot, [_mesh(shot, PLATE)])
    before = scene_path.read_bytes()
    other_spelling = scene_path.parent / "sub" / ".." / scene_path.name
    (scene_path.parent / "sub").mkdir()
    link = scene_path.parent / "link.usda"
    link.symlink_to(scene_path)

    for path in (scene_path, other_spelling, link):
        with pytest.raises(OutputError, match=r"is part of the input stage"):
            override.save(path, {PLATE})
    assert scene_path.read_bytes() == before


def test_refuses_a_layer_of_the_input_stage(builder, tmp_path: Path) -> None:
    stage = builder.new_stage()
    builder.grid_mesh(stage, "/Plate")
    sub = Sdf.Layer.CreateNew(str(tmp_path / "anim.usda"))
    sub.Save()
    stage.GetRootLayer().subLayerPaths.append("./anim.usda")
    shot = Shot(builder.save(stage))
    override, _ = _filled(shot, shot.elastic_meshes)

    with pytest.raises(OutputError, match=r"anim\.usda: is part of the input stage"):
        override.save(tmp_path / "anim.usda", {Sdf.Path("/Plate")})


@pytest.mark.parametrize(
    ("name", "message"),
    [
        ("missing/out.usdc", r"missing/out\.usdc: the folder .*missing does not exist"),
        ("out.abc", r"out\.abc: unsupported extension '\.abc'; use \.usdc"),
    ],
)
def test_refuses_unusable_output_paths(shot: Shot, tmp_path: Path, name: str, message: str):
    override, _ = _filled(shot, [_mesh(shot, PLATE)])

    with pytest.raises(OutputError, match=message):
        override.save(tmp_path / name, {PLATE})
    assert not (tmp_path / "missing").exists()


def test_add_frame_checks_what_it_is_given(shot: Shot) -> None:
    override = OverrideLayer(shot, None)
    plate = _mesh(shot, PLATE)
    points = plate.points_world(1.0)

    with pytest.raises(ValueError, match=r"/World/Plate: points_world has shape \(26, 3\)"):
        override.add_frame(plate, 1.0, points[:-1], _unit_normals(plate, 1.0))
    with pytest.raises(ValueError, match="authors normals; pass normals_world"):
        override.add_frame(plate, 1.0, points, None)
    with pytest.raises(ValueError, match="touched meshes without frames: /World/Plate"):
        override.save(Path(shot.path).parent / "out.usdc", {PLATE})


# --- the root layer -------------------------------------------------------------------------


def test_root_layer_sublayers_output_over_input_with_metadata(shot: Shot, tmp_path: Path):
    override, given = _filled(shot, [_mesh(shot, PLATE)])
    (tmp_path / "layers").mkdir()
    output = tmp_path / "layers" / "out.usdc"
    override.save(output, {PLATE})
    (tmp_path / "views").mkdir()
    root = tmp_path / "views" / "root.usda"

    write_root_layer(root, output, shot)

    written = Sdf.Layer.FindOrOpen(str(root))
    assert list(written.subLayerPaths) == ["../layers/out.usdc", "../shot.usda"]
    assert written.defaultPrim == "Rig"
    assert written.timeCodesPerSecond == shot.time_codes_per_second
    assert (written.startTimeCode, written.endTimeCode) == (1.0, 5.0)
    assert written.pseudoRoot.GetInfo("metersPerUnit") == shot.meters_per_unit
    assert root.read_bytes().startswith(b"#usda 1.0")
    composed = Usd.Stage.Open(str(root))
    assert composed.GetDefaultPrim().GetPath() == Sdf.Path("/Rig")
    np.testing.assert_allclose(_world_points(composed, PLATE, 3.0), given[PLATE, 3.0][0], atol=1e-6)


def test_root_layer_beside_the_shot_uses_dot_relative_paths(shot: Shot, tmp_path: Path):
    write_root_layer(tmp_path / "root.usda", tmp_path / "out.usdc", shot)

    written = Sdf.Layer.FindOrOpen(str(tmp_path / "root.usda"))
    assert list(written.subLayerPaths) == ["./out.usdc", "./shot.usda"]


def test_root_layer_refuses_the_input_and_the_output(shot: Shot, scene_path: Path):
    output = scene_path.parent / "out.usdc"

    with pytest.raises(OutputError, match="is part of the input stage"):
        write_root_layer(scene_path, output, shot)
    with pytest.raises(OutputError, match="would replace the override layer"):
        write_root_layer(output, output, shot)


def test_save_writes_through_a_temporary_file_beside_the_target(
    shot: Shot, tmp_path: Path, monkeypatch
) -> None:
    seen: list[str] = []
    real_replace = os.replace

    def spy(source: str, target: str) -> None:
        seen.append(os.fspath(source))
        real_replace(source, target)

    monkeypatch.setattr(layer_module.os, "replace", spy)
    override, _ = _filled(shot, [_mesh(shot, PLATE)])

    override.save(tmp_path / "out.usdc", {PLATE})

    assert [Path(s).parent.parent for s in seen] == [tmp_path]
    assert Path(seen[0]).parent.name == f".out.usdc.skintouch-{os.getpid()}"
    assert Path(seen[0]).name == "out.usdc"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.usdc", "shot.usda"]
