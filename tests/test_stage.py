"""skintouch.stage: discovery, parameters, per-vertex K, regions and posed points.

Every test builds a real usd-core stage in ``tmp_path`` (see conftest.py).
"""

from __future__ import annotations

import dataclasses
import gc
import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from pxr import Gf, Sdf, Usd, UsdGeom, UsdPhysics, UsdSkel, Vt

import skintouch
from skintouch.errors import GeometryError, SchemaError, StageError, TextureError
from skintouch.stage import (
    DEFAULT_RECOVERY_TIME_S,
    DEFAULT_REGION_RADIUS_M,
    ElasticParams,
    Shot,
)

START, END = 1.0, 5.0  # the frame range conftest's builders author
SKIN, OTHER, PLATE = Sdf.Path("/Rig/Skin"), Sdf.Path("/Rig/Other"), Sdf.Path("/World/Plate")


def _mesh(shot: Shot, path: Sdf.Path | str):
    return next(m for m in shot.elastic_meshes if m.path == Sdf.Path(str(path)))


def _collider(shot: Shot, path: Sdf.Path | str):
    return next(c for c in shot.colliders if c.path == Sdf.Path(str(path)))


def _plate_shot(builder, **attributes) -> Shot:
    """A shot with one elastic grid at /Plate whose prim has ``attributes`` authored
    (name -> (Sdf value type, value)), through Sdf as a hand-written file may have them."""
    stage = builder.new_stage()
    builder.grid_mesh(stage, "/Plate")
    prim_spec = stage.GetRootLayer().GetPrimAtPath("/Plate")
    for name, (type_name, value) in attributes.items():
        Sdf.AttributeSpec(prim_spec, name, type_name).default = value
    return Shot(builder.save(stage))


# --- discovery ---------------------------------------------------------------------------


def test_discovers_elastic_meshes_and_every_collider_kind(scene_path: Path) -> None:
    shot = Shot(scene_path)

    assert [m.path for m in shot.elastic_meshes] == [SKIN, PLATE]
    assert {c.path.name: c.kind for c in shot.colliders} == {
        "Sphere": "sphere",
        "Cube": "cube",
        "Capsule": "capsule",
        "Cylinder": "cylinder",
        "Cone": "cone",
        "Mesh": "mesh",
    }
    assert _mesh(shot, SKIN).skinned and not _mesh(shot, PLATE).skinned
    assert shot.warnings == []


def test_reads_stage_metadata(builder) -> None:
    stage = builder.new_stage(
        meters_per_unit=0.01, up_axis="Z", time_codes_per_second=30.0, start=2.0, end=6.0
    )
    builder.grid_mesh(stage, "/Plate")
    shot = Shot(builder.save(stage))

    assert shot.time_codes_per_second == 30.0
    assert shot.frames_per_second == 30.0
    assert (shot.start_time_code, shot.end_time_code) == (2.0, 6.0)
    assert shot.meters_per_unit == 0.01
    assert shot.up_axis == "Z"
    assert shot.frame_time_codes() == [2.0, 3.0, 4.0, 5.0, 6.0]


def test_discovers_api_authored_as_raw_api_schemas_list_op(builder) -> None:
    stage = builder.new_stage()
    mesh = builder.grid_mesh(stage, "/Plate", elastic=False)
    builder.apply_elastic(mesh.GetPrim(), raw_list_op=True)
    builder.grid_mesh(stage, "/NotElastic", elastic=False)

    shot = Shot(builder.save(stage))

    assert [m.path for m in shot.elastic_meshes] == [Sdf.Path("/Plate")]


def test_opening_a_shot_leaves_the_input_untouched(scene_path: Path) -> None:
    before = scene_path.read_bytes()

    shot = Shot(scene_path)
    _mesh(shot, SKIN).points_world(START)

    assert not shot.stage.GetRootLayer().dirty
    assert scene_path.read_bytes() == before


def test_api_on_a_non_mesh_is_a_schema_error(builder) -> None:
    stage = builder.new_stage()
    builder.grid_mesh(stage, "/Plate")
    xform = UsdGeom.Xform.Define(stage, "/Hand")
    builder.apply_elastic(xform.GetPrim())

    with pytest.raises(
        SchemaError, match=r"/Hand: SkinTouchElasticAPI .* Xform .*apply it to a Mesh"
    ):
        Shot(builder.save(stage))


def test_no_elastic_mesh_is_a_stage_error_naming_the_file(builder) -> None:
    stage = builder.new_stage("empty.usda")
    builder.grid_mesh(stage, "/Plate", elastic=False)
    path = builder.save(stage)

    with pytest.raises(StageError, match=r"empty\.usda: no Mesh has SkinTouchElasticAPI"):
        Shot(path)


def test_missing_or_broken_file_is_a_stage_error(tmp_path: Path) -> None:
    broken = tmp_path / "broken.usda"
    broken.write_text("#usda 1.0\ndef Mesh {\n")

    with pytest.raises(StageError, match=r"missing\.usda: no such file"):
        Shot(tmp_path / "missing.usda")
    with pytest.raises(StageError, match=r"broken\.usda: cannot open it"):
        Shot(broken)


def test_an_elastic_mesh_that_collides_is_a_body_not_a_rigid_collider(builder) -> None:
    stage = builder.new_stage()
    mesh = builder.grid_mesh(stage, "/Both")
    UsdPhysics.CollisionAPI.Apply(mesh.GetPrim())
    builder.grid_mesh(stage, "/Other")
    builder.grid_mesh(stage, "/Apart")
    builder.collider(stage, "/Ball", "sphere")
    UsdPhysics.FilteredPairsAPI.Apply(
        stage.GetPrimAtPath("/Apart")
    ).CreateFilteredPairsRel().SetTargets([Sdf.Path("/Both")])
    shot = Shot(builder.save(stage))

    assert [c.path for c in shot.colliders] == [Sdf.Path("/Ball")]
    assert [m.path for m in shot.bodies] == [Sdf.Path("/Both"), Sdf.Path("/Other")]
    assert shot.body_pairs == {(Sdf.Path("/Both"), Sdf.Path("/Other"))}
    both, other, apart = (_mesh(shot, p) for p in ("/Both", "/Other", "/Apart"))
    assert shot.touches_as_bodies(both, other) and shot.touches_as_bodies(other, both)
    assert not shot.touches_as_bodies(apart, both), "filtered"
    assert not shot.touches_as_bodies(apart, other), "neither collides"


def test_filtered_pairs_on_either_prim_exclude_the_pair(builder) -> None:
    stage = builder.new_stage()
    mesh = builder.grid_mesh(stage, "/Plate")
    ball = builder.collider(stage, "/Ball", "sphere")
    builder.collider(stage, "/Body/Box", "cube")
    builder.collider(stage, "/Free", "cone")
    UsdPhysics.FilteredPairsAPI.Apply(ball.GetPrim()).CreateFilteredPairsRel().SetTargets(
        [mesh.GetPath()]
    )
    # The mesh filters a rigid body: every collider under it is excluded.
    UsdPhysics.FilteredPairsAPI.Apply(mesh.GetPrim()).CreateFilteredPairsRel().SetTargets(
        [Sdf.Path("/Body")]
    )
    shot = Shot(builder.save(stage))
    plate = _mesh(shot, "/Plate")

    assert _collider(shot, "/Ball").filtered_paths == frozenset({Sdf.Path("/Plate")})
    assert shot.is_filtered(plate, _collider(shot, "/Ball"))
    assert shot.is_filtered(plate, _collider(shot, "/Body/Box"))
    assert not shot.is_filtered(plate, _collider(shot, "/Free"))


def test_unsupported_colliders_warn_and_disabled_ones_are_skipped(builder, caplog) -> None:
    stage = builder.new_stage()
    builder.grid_mesh(stage, "/Plate")
    builder.collider(stage, "/Floor", "plane")
    off = builder.collider(stage, "/Off", "sphere")
    UsdPhysics.CollisionAPI(off.GetPrim()).CreateCollisionEnabledAttr(False)
    builder.collider(stage, "/On", "sphere")

    with caplog.at_level("WARNING", logger="skintouch"):
        shot = Shot(builder.save(stage))

    assert [c.path for c in shot.colliders] == [Sdf.Path("/On")]
    assert len(shot.warnings) == 1
    assert "/Floor" in shot.warnings[0] and "Plane" in shot.warnings[0]
    assert [r.getMessage() for r in caplog.records] == shot.warnings


# --- colliders ------------------------------------------------------------------------------


def test_collider_sizes_in_local_units(scene_path: Path) -> None:
    shot = Shot(scene_path)

    sphere = _collider(shot, "/World/Colliders/Sphere")
    cube = _collider(shot, "/World/Colliders/Cube")
    capsule = _collider(shot, "/World/Colliders/Capsule")
    cylinder = _collider(shot, "/World/Colliders/Cylinder")
    cone = _collider(shot, "/World/Colliders/Cone")
    assert sphere.radius == pytest.approx(0.2)
    assert cube.half_extents == pytest.approx((0.15, 0.15, 0.15))
    assert (capsule.radius, capsule.half_height, capsule.axis) == pytest.approx((0.1, 0.2, "X"))
    assert (cylinder.radius, cylinder.half_height, cylinder.axis) == pytest.approx((0.1, 0.15, "Y"))
    assert (cone.radius, cone.half_height, cone.axis) == pytest.approx((0.15, 0.15, "Z"))


def test_collider_poses_follow_their_animated_translate(scene_path: Path) -> None:
    shot = Shot(scene_path)

    for collider in shot.colliders:
        start, end = collider.to_world(START), collider.to_world(END)
        assert start.dtype == np.float64 and start.shape == (4, 4)
        np.testing.assert_allclose(start[3, :3], [0.0, 0.5, 0.0])
        np.testing.assert_allclose(end[3, :3], [0.0, 0.0, 0.0])
        np.testing.assert_allclose(start[:3, :3], np.eye(3))


def test_mesh_collider_points_are_local_and_primitives_have_none(scene_path: Path) -> None:
    shot = Shot(scene_path)
    box = _collider(shot, "/World/Colliders/Mesh")
    authored = np.asarray(
        shot.stage.GetAttributeAtPath("/World/Colliders/Mesh.points").Get(), dtype=np.float32
    )

    points = box.points_local(END)
    assert points.dtype == np.float32
    np.testing.assert_array_equal(points, authored)
    assert (box.num_points, box.face_vertex_counts.size, box.left_handed) == (8, 6, False)
    assert box.face_vertex_indices.dtype == np.int32
    assert _collider(shot, "/World/Colliders/Sphere").points_local(END) is None


def test_skinned_mesh_collider_is_given_in_world_space(builder) -> None:
    stage = builder.new_stage()
    rig = builder.skinned_grid(stage)
    # Bound like the elastic skin, so posed at the same points; not elastic, so rigid.
    other = builder.bind_grid(stage, rig.skeleton, "/Rig/Other")
    UsdPhysics.CollisionAPI.Apply(other.GetPrim())
    shot = Shot(builder.save(stage))
    collider, mesh = _collider(shot, "/Rig/Other"), _mesh(shot, SKIN)

    assert collider.skinned
    np.testing.assert_array_equal(collider.to_world(END), np.eye(4))
    np.testing.assert_array_equal(collider.points_local(END), mesh.points_world(END))


# --- parameters -----------------------------------------------------------------------------


@pytest.mark.parametrize(("meters_per_unit", "radius"), [(1.0, 0.02), (0.01, 2.0)])
def test_unauthored_parameters_fall_back_to_the_documented_defaults(
    builder, meters_per_unit: float, radius: float
) -> None:
    stage = builder.new_stage(meters_per_unit=meters_per_unit)
    builder.grid_mesh(stage, "/Plate")
    mesh = Shot(builder.save(stage)).elastic_meshes[0]

    assert mesh.params == ElasticParams(
        elasticity=1.0,
        region_radius_world=pytest.approx(radius),
        region_mode="geodesic",
        recovery_time_seconds=DEFAULT_RECOVERY_TIME_S,
        contact_mode="push",
        intersection_scale=1.0,
        uv_primvar="st",
    )
    assert mesh.params.region_radius_world == pytest.approx(
        DEFAULT_REGION_RADIUS_M / meters_per_unit
    )
    np.testing.assert_array_equal(mesh.elasticity, np.ones(mesh.num_points, np.float32))
    np.testing.assert_array_equal(mesh.region_labels, np.zeros(mesh.num_points, np.int32))


def test_authored_parameters_are_read(builder) -> None:
    T = Sdf.ValueTypeNames
    mesh = _plate_shot(
        builder,
        **{
            "skintouch:elasticity": (T.Float, 0.5),
            "skintouch:regionRadius": (T.Float, 0.25),
            "skintouch:regionMode": (T.Token, "geodesic"),
            "skintouch:recoveryTime": (T.Float, 1.5),
            "skintouch:contactMode": (T.Token, "slide"),
            "skintouch:intersectionScale": (T.Float, 0.75),
        },
    ).elastic_meshes[0]

    assert mesh.params == ElasticParams(0.5, 0.25, "geodesic", 1.5, "slide", 0.75, "st")
    np.testing.assert_array_equal(mesh.elasticity, np.full(mesh.num_points, 0.5, np.float32))


def test_contact_mode_error_names_prim_attribute_and_fix(builder) -> None:
    with pytest.raises(SchemaError) as error:
        _plate_shot(builder, **{"skintouch:contactMode": (Sdf.ValueTypeNames.Token, "foo")})

    assert str(error.value) == "/Plate: skintouch:contactMode is 'foo'; use 'push' or 'slide'"


@pytest.mark.parametrize(
    ("name", "type_name", "value", "fix"),
    [
        ("skintouch:elasticity", "Float", 1.5, r"in \[0, 1\]"),
        ("skintouch:elasticity", "Float", -0.1, r"in \[0, 1\]"),
        ("skintouch:regionRadius", "Float", -1.0, ">= 0"),
        ("skintouch:recoveryTime", "Float", float("nan"), ">= 0"),
        ("skintouch:recoveryTime", "Float", float("inf"), ">= 0"),
        ("skintouch:intersectionScale", "Float", -2.0, r"in \[0, 10\]"),
        ("skintouch:regionRadius", "String", "wide", "author a float"),
        ("skintouch:regionMode", "Token", "bogus", "'geodesic', 'joint' or 'subset'"),
        ("skintouch:uvPrimvar", "Token", "", "name a texture-coordinate primvar"),
    ],
)
def test_invalid_parameters_are_schema_errors_naming_prim_and_attribute(
    builder, name: str, type_name: str, value: object, fix: str
) -> None:
    with pytest.raises(SchemaError, match=rf"^/Plate: {name} .*{fix}"):
        _plate_shot(builder, **{name: (getattr(Sdf.ValueTypeNames, type_name), value)})


_NO_PLUGIN_SCRIPT = textwrap.dedent(
    """
    import dataclasses, json, sys, types
    package = types.ModuleType("skintouch")  # skip __init__, which registers the plugin
    package.__path__ = [sys.argv[1]]
    sys.modules["skintouch"] = package
    from skintouch import schemas
    from skintouch.stage import Shot
    mesh = Shot(sys.argv[2]).elastic_meshes[0]
    print(json.dumps({"registered": schemas.is_registered(),
                      "params": dataclasses.asdict(mesh.params),
                      "elasticity": mesh.elasticity.tolist()}))
    """
)


def test_a_stage_reads_the_same_without_the_plugin(builder) -> None:
    stage = builder.new_stage(meters_per_unit=0.01)
    mesh = builder.grid_mesh(stage, "/Plate", elastic=False)
    builder.apply_elastic(mesh.GetPrim(), raw_list_op=True)
    mesh.GetPrim().CreateAttribute("skintouch:contactMode", Sdf.ValueTypeNames.Token).Set("slide")
    path = builder.save(stage)
    env = {k: v for k, v in os.environ.items() if k != "PXR_PLUGINPATH_NAME"}
    package = str(Path(skintouch.__file__).parent)

    run = subprocess.run(
        [sys.executable, "-c", _NO_PLUGIN_SCRIPT, package, str(path)],
        capture_output=True,
        text=True,
        env=env,
        check=True,
    )
    without_plugin = json.loads(run.stdout)
    with_plugin = Shot(path).elastic_meshes[0]

    assert without_plugin["registered"] is False
    assert without_plugin["params"] == dataclasses.asdict(with_plugin.params)
    assert without_plugin["params"]["region_radius_world"] == pytest.approx(2.0)
    assert without_plugin["params"]["contact_mode"] == "slide"
    assert without_plugin["elasticity"] == with_plugin.elasticity.tolist()


# --- per-vertex elasticity ------------------------------------------------------------------


def _gradient_png(builder, name: str = "gradient.png", width: int = 256) -> Path:
    """A horizontal gradient whose pixel centres hold u, so bilinear lookups give K = u."""
    u = (np.arange(width) + 0.5) / width
    return builder.grey_png(name, np.tile(u, (4, 1)))


def _with_texture(builder, stage: Usd.Stage, mesh: UsdGeom.Mesh, asset: str) -> Shot:
    prim = mesh.GetPrim()
    prim.CreateAttribute("skintouch:elasticityTexture", Sdf.ValueTypeNames.Asset).Set(asset)
    return Shot(builder.save(stage))


def test_texture_elasticity_through_vertex_uvs(builder) -> None:
    _gradient_png(builder)
    stage = builder.new_stage()
    mesh = builder.grid_mesh(stage, "/Plate")
    mesh.GetPrim().CreateAttribute("skintouch:elasticity", Sdf.ValueTypeNames.Float).Set(0.5)
    u = np.asarray(mesh.GetPointsAttr().Get())[:, 0] / 2.0

    elastic = _with_texture(builder, stage, mesh, "./gradient.png").elastic_meshes[0]

    assert elastic.elasticity.dtype == np.float32
    np.testing.assert_allclose(elastic.elasticity, 0.5 * u, atol=1.0 / 255)


def test_texture_elasticity_through_indexed_face_varying_uvs_is_averaged(builder) -> None:
    _gradient_png(builder)
    stage = builder.new_stage()
    mesh = builder.grid_mesh(stage, "/Plate")
    counts = np.asarray(mesh.GetFaceVertexCountsAttr().Get())
    indices = np.asarray(mesh.GetFaceVertexIndicesAttr().Get())
    face = np.repeat(np.arange(counts.size), counts)
    # Each face-vertex gets its vertex's u plus 0.05 on odd faces: shared points see both.
    u = np.asarray(mesh.GetPointsAttr().Get())[indices, 0] / 2.0 * 0.9 + 0.05 * (face % 2)
    values = np.stack([u, np.full_like(u, 0.5)], axis=1).astype(np.float32)
    primvar = UsdGeom.PrimvarsAPI(mesh).CreatePrimvar(
        "uv", Sdf.ValueTypeNames.TexCoord2fArray, UsdGeom.Tokens.faceVarying
    )
    primvar.Set(Vt.Vec2fArray.FromNumpy(values[::-1].copy()))
    primvar.SetIndices(Vt.IntArray.FromNumpy(np.arange(u.size)[::-1].astype(np.int32)))
    mesh.GetPrim().CreateAttribute("skintouch:uvPrimvar", Sdf.ValueTypeNames.Token).Set("uv")
    expected = np.zeros(len(mesh.GetPointsAttr().Get()))
    for point in range(expected.size):  # an independent, per-point reference
        expected[point] = u[indices == point].mean()

    elastic = _with_texture(builder, stage, mesh, "./gradient.png").elastic_meshes[0]

    np.testing.assert_allclose(elastic.elasticity, expected, atol=1.0 / 255)
    assert not np.allclose(elastic.elasticity, expected.round(1))  # the test sees averaging


def test_primvar_elasticity_overrides_the_texture_and_is_scaled(builder) -> None:
    _gradient_png(builder)
    stage = builder.new_stage()
    mesh = builder.grid_mesh(stage, "/Plate")
    prim = mesh.GetPrim()
    count = len(mesh.GetPointsAttr().Get())
    k = np.random.default_rng(7).uniform(0.0, 1.0, count).astype(np.float32)
    UsdGeom.PrimvarsAPI(mesh).CreatePrimvar(
        "skintouch:elasticity", Sdf.ValueTypeNames.FloatArray, UsdGeom.Tokens.vertex
    ).Set(Vt.FloatArray.FromNumpy(k))
    prim.CreateAttribute("skintouch:elasticity", Sdf.ValueTypeNames.Float).Set(0.5)

    elastic = _with_texture(builder, stage, mesh, "./gradient.png").elastic_meshes[0]

    np.testing.assert_allclose(elastic.elasticity, 0.5 * k, rtol=1e-6)


@pytest.mark.parametrize(
    ("interpolation", "count", "scale", "message"),
    [
        ("uniform", 16, 1.0, "'uniform' interpolation"),
        ("vertex", 5, 1.0, "has 5 values but the mesh has 27 points"),
        ("vertex", 27, 2.0, r"per-vertex K must be in \[0, 1\]"),
    ],
)
def test_invalid_primvar_elasticity_is_a_schema_error(
    builder, interpolation: str, count: int, scale: float, message: str
) -> None:
    stage = builder.new_stage()
    mesh = builder.grid_mesh(stage, "/Plate")
    UsdGeom.PrimvarsAPI(mesh).CreatePrimvar(
        "skintouch:elasticity", Sdf.ValueTypeNames.FloatArray, interpolation
    ).Set(Vt.FloatArray.FromNumpy(np.linspace(0, scale, count).astype(np.float32)))

    with pytest.raises(SchemaError, match=rf"^/Plate: primvars:skintouch:elasticity.*{message}"):
        Shot(builder.save(stage))


def test_unresolved_texture_is_a_texture_error_naming_prim_attribute_and_path(builder) -> None:
    stage = builder.new_stage()
    mesh = builder.grid_mesh(stage, "/Plate")

    with pytest.raises(TextureError, match=r"^/Plate: skintouch:elasticityTexture @\./nope\.png@"):
        _with_texture(builder, stage, mesh, "./nope.png")


def test_texture_without_its_uv_primvar_is_a_texture_error(builder) -> None:
    _gradient_png(builder)
    stage = builder.new_stage()
    mesh = builder.grid_mesh(stage, "/Plate")
    mesh.GetPrim().CreateAttribute("skintouch:uvPrimvar", Sdf.ValueTypeNames.Token).Set("uvMap")

    with pytest.raises(TextureError, match=r"^/Plate: .*'primvars:uvMap'.*not authored"):
        _with_texture(builder, stage, mesh, "./gradient.png")


# --- region labels ---------------------------------------------------------------------------


def _set_region_mode(prim: Usd.Prim, mode: str) -> None:
    prim.CreateAttribute("skintouch:regionMode", Sdf.ValueTypeNames.Token).Set(mode)


def test_joint_region_labels_are_the_dominant_joint(builder) -> None:
    stage = builder.new_stage()
    rig = builder.skinned_grid(stage)
    _set_region_mode(rig.mesh.GetPrim(), "joint")
    x = np.asarray(rig.mesh.GetPointsAttr().Get())[:, 0]

    mesh = Shot(builder.save(stage)).elastic_meshes[0]

    # The tip's weight passes 0.5 at x = 1 (a tie there goes to the first influence, joint 0).
    np.testing.assert_array_equal(mesh.region_labels, (x > 1.0).astype(np.int32))
    assert mesh.region_labels.dtype == np.int32


def test_joint_region_mode_on_an_unskinned_mesh_warns_and_uses_one_region(builder) -> None:
    stage = builder.new_stage()
    _set_region_mode(builder.grid_mesh(stage, "/Plate").GetPrim(), "joint")

    shot = Shot(builder.save(stage))

    assert not shot.elastic_meshes[0].region_labels.any()
    assert len(shot.warnings) == 1 and "/Plate" in shot.warnings[0]
    assert "not skinned" in shot.warnings[0]


def test_subset_region_labels_give_border_points_the_lower_label(builder) -> None:
    stage = builder.new_stage()
    mesh = builder.grid_mesh(stage, "/Plate", cols=4, rows=1)  # 10 points, 4 faces
    _set_region_mode(mesh.GetPrim(), "subset")
    family = "skintouch:region"
    UsdGeom.Subset.CreateGeomSubset(mesh, "Right", UsdGeom.Tokens.face, [2, 3], family)
    UsdGeom.Subset.CreateGeomSubset(mesh, "Left", UsdGeom.Tokens.face, [0, 1], family)
    UsdGeom.Subset.CreateGeomSubset(mesh, "Other", UsdGeom.Tokens.face, [0, 1, 2, 3], "other")

    labels = Shot(builder.save(stage)).elastic_meshes[0].region_labels

    # Points of row 0 are 0..4 and of row 1 are 5..9; column x = 1 (points 2, 7) is shared.
    np.testing.assert_array_equal(labels, [2, 2, 1, 1, 1, 2, 2, 1, 1, 1])


def test_subset_region_mode_without_subsets_warns_and_uses_one_region(builder) -> None:
    stage = builder.new_stage()
    _set_region_mode(builder.grid_mesh(stage, "/Plate").GetPrim(), "subset")

    shot = Shot(builder.save(stage))

    assert not shot.elastic_meshes[0].region_labels.any()
    assert len(shot.warnings) == 1 and "skintouch:region" in shot.warnings[0]


# --- geometry and posed points ---------------------------------------------------------------


def test_topology_and_normals_attribute(builder) -> None:
    stage = builder.new_stage()
    builder.grid_mesh(stage, "/A", normals="normals")
    builder.grid_mesh(stage, "/B", normals="primvars:normals")
    left = builder.grid_mesh(stage, "/C")
    left.CreateOrientationAttr(UsdGeom.Tokens.leftHanded)

    a, b, c = Shot(builder.save(stage)).elastic_meshes

    assert (a.normals_attr, b.normals_attr, c.normals_attr) == ("normals", "primvars:normals", None)
    assert (a.left_handed, c.left_handed) == (False, True)
    assert a.num_points == 27 and a.face_vertex_counts.tolist() == [4] * 16
    assert a.face_vertex_counts.dtype == a.face_vertex_indices.dtype == np.int32


def test_skinned_points_match_usdskel_bake_skinning(scene_path: Path, tmp_path: Path) -> None:
    shot = Shot(scene_path)
    copy = tmp_path / "baked.usda"
    shot.stage.GetRootLayer().Export(str(copy))
    baked = Usd.Stage.Open(str(copy))
    assert UsdSkel.BakeSkinning(baked.Traverse())
    baked_mesh = UsdGeom.Mesh(baked.GetPrimAtPath(SKIN))
    mesh = _mesh(shot, SKIN)

    for t in shot.frame_time_codes():
        local = np.asarray(baked_mesh.GetPointsAttr().Get(t), dtype=np.float64)
        to_world = np.asarray(baked_mesh.ComputeLocalToWorldTransform(t))
        expected = local @ to_world[:3, :3] + to_world[3, :3]
        points = mesh.points_world(t)
        assert points.dtype == np.float32 and points.shape == (mesh.num_points, 3)
        np.testing.assert_allclose(points, expected, atol=1e-5)
    # The bend moves the tip: the comparison is not between two rest poses.
    assert np.abs(mesh.points_world(END) - mesh.points_world(START)).max() > 0.5


def test_skinned_points_by_hand_at_the_first_frame(scene_path: Path) -> None:
    """At START the tip is unbent and the root unmoved: points are the rest points through
    geomBindTransform (z + 0.1), the Skeleton (z + 0.25) and the SkelRoot (x + 0.5); the mesh's
    own translate (y + 1) is ignored while it is skinned."""
    shot = Shot(scene_path)
    rest = np.asarray(shot.stage.GetAttributeAtPath(f"{SKIN}.points").Get(), dtype=np.float64)

    np.testing.assert_allclose(
        _mesh(shot, SKIN).points_world(START), rest + np.array([0.5, 0.0, 0.35]), atol=1e-6
    )


def test_unskinned_points_follow_the_mesh_transform(scene_path: Path) -> None:
    shot = Shot(scene_path)
    plate = _mesh(shot, PLATE)
    rest = np.asarray(shot.stage.GetAttributeAtPath(f"{PLATE}.points").Get(), dtype=np.float64)

    np.testing.assert_allclose(
        plate.points_world(START), rest + np.array([0.0, -1.0, 0.0]), atol=1e-6
    )
    np.testing.assert_allclose(
        plate.points_world(END), rest + np.array([0.5, -1.0, 0.2]), atol=1e-6
    )
    np.testing.assert_allclose(plate.local_to_world(END)[3, :3], [0.5, -1.0, 0.2])


def test_local_to_world_of_a_skinned_mesh_is_its_own_transform(scene_path: Path) -> None:
    to_world = _mesh(Shot(scene_path), SKIN).local_to_world(END)

    assert to_world.dtype == np.float64
    expected = Gf.Matrix4d().SetTranslate(Gf.Vec3d(0.5, 1.0, 0.0))
    np.testing.assert_allclose(to_world, np.asarray(expected))


def _author_bad_geometry(mesh: UsdGeom.Mesh, problem: str) -> None:
    if problem == "empty":
        mesh.GetPointsAttr().Set(Vt.Vec3fArray())
    elif problem == "index out of range":
        indices = list(mesh.GetFaceVertexIndicesAttr().Get())
        mesh.GetFaceVertexIndicesAttr().Set([*indices[:-1], 99])
    elif problem == "counts mismatch":
        mesh.GetFaceVertexCountsAttr().Set([4] * 15 + [5])
    elif problem == "non-finite point":
        points = np.array(mesh.GetPointsAttr().Get())
        points[3, 1] = np.nan
        mesh.GetPointsAttr().Set(Vt.Vec3fArray.FromNumpy(points))


@pytest.mark.parametrize(
    ("problem", "message"),
    [
        ("empty", "the mesh is empty"),
        ("index out of range", r"indices must be in \[0, 26\]"),
        ("counts mismatch", "does not match faceVertexIndices"),
        ("non-finite point", r"points\[3\] is \(.*nan.*\) \(1 of 27 points not finite\)"),
    ],
)
def test_bad_geometry_is_a_geometry_error_naming_the_prim(
    builder, problem: str, message: str
) -> None:
    stage = builder.new_stage()
    _author_bad_geometry(builder.grid_mesh(stage, "/Plate"), problem)

    with pytest.raises(GeometryError, match=rf"^/Plate: .*{message}"):
        Shot(builder.save(stage))


def test_point_count_changing_over_time_is_a_geometry_error(builder) -> None:
    stage = builder.new_stage()
    mesh = builder.grid_mesh(stage, "/Plate")
    points = np.asarray(mesh.GetPointsAttr().Get(), dtype=np.float32)
    mesh.GetPointsAttr().Set(Vt.Vec3fArray.FromNumpy(points), START)
    mesh.GetPointsAttr().Set(Vt.Vec3fArray.FromNumpy(points[:-1]), END)
    plate = Shot(builder.save(stage)).elastic_meshes[0]

    plate.points_world(START)
    with pytest.raises(GeometryError, match=r"^/Plate: points has 26 entries at time 5"):
        plate.points_world(END)


def test_meshes_and_colliders_outlive_their_shot(scene_path: Path) -> None:
    """Regression: ElasticMesh and Collider keep the stage (and UsdSkel cache) alive; a
    dropped Shot used to leave them with expired prims ("Accessed schema on invalid prim")."""
    shot = Shot(scene_path)
    skin, box = _mesh(shot, SKIN), _collider(shot, "/World/Colliders/Mesh")
    expected = skin.points_world(END)
    del shot
    gc.collect()

    np.testing.assert_array_equal(skin.points_world(END), expected)
    assert box.points_local(END).shape == (8, 3)


def test_posed_points_of_a_rigid_mesh_are_usds_own_transform_of_each_point(builder) -> None:
    # A grid under a rotated, scaled, moving Xform, and points far from the origin: each posed
    # point is Gf.Matrix4d.Transform of the authored point (float64), rounded to float32.
    stage = builder.new_stage()
    xform = UsdGeom.Xform.Define(stage, "/Rig")
    xform.AddTranslateOp().Set(Gf.Vec3d(1.25, -3.5, 0.125), START)
    xform.AddTranslateOp(opSuffix="moved").Set(Gf.Vec3d(0.3, 0.7, -2.0), END)
    xform.AddRotateXYZOp().Set(Gf.Vec3f(17.0, -41.0, 73.0))
    xform.AddScaleOp().Set(Gf.Vec3f(1.5, 0.75, 2.25))
    mesh = builder.grid_mesh(stage, "/Rig/Plate", cols=16, rows=16)
    points = np.asarray(mesh.GetPointsAttr().Get(), np.float32) * 1000.0 + 12345.678
    mesh.GetPointsAttr().Set(Vt.Vec3fArray.FromNumpy(points.astype(np.float32)))
    shot = Shot(builder.save(stage))
    plate = _mesh(shot, "/Rig/Plate")
    for time in (START, 3.0, END):
        to_world = UsdGeom.Xformable(
            shot.stage.GetPrimAtPath("/Rig/Plate")
        ).ComputeLocalToWorldTransform(Usd.TimeCode(time))
        expected = np.array(
            [to_world.Transform(Gf.Vec3d(*map(float, p))) for p in plate.authored_points(time)],
            np.float64,
        ).astype(np.float32)
        np.testing.assert_array_equal(plate.points_world(time), expected)


# --- winding ---------------------------------------------------------------------------------


def _reverse_faces(mesh: UsdGeom.Mesh, faces: slice = slice(None)) -> None:
    """Wind the faces in ``faces`` the other way round."""
    counts = list(mesh.GetFaceVertexCountsAttr().Get())
    indices = list(mesh.GetFaceVertexIndicesAttr().Get())
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    for f in range(len(counts))[faces]:
        s, c = starts[f], counts[f]
        indices[s : s + c] = indices[s : s + c][::-1]
    mesh.GetFaceVertexIndicesAttr().Set(indices)


@pytest.mark.parametrize("role", ["elastic", "collider"])
def test_a_closed_mesh_wound_inward_is_an_error_that_says_how_to_fix_it(builder, role) -> None:
    stage = builder.new_stage()
    builder.grid_mesh(stage, "/Plate")
    ball = builder.sphere_mesh(stage, "/Ball", elastic=role == "elastic", collision=True)
    _reverse_faces(ball)
    shot = builder.save(stage)
    with pytest.raises(GeometryError, match=r"^/Ball: it is closed but its faces wind inward") as e:
        Shot(shot)
    assert 'set orientation to "leftHanded"' in str(e.value) and "\n" not in str(e.value)
    # The same faces with orientation = leftHanded are wound outward again: fine.
    ball.GetOrientationAttr().Set(UsdGeom.Tokens.leftHanded)
    fixed = Shot(builder.save(stage))
    found = fixed.bodies if role == "elastic" else fixed.colliders
    assert Sdf.Path("/Ball") in [c.path for c in found], role
    assert not any("/Ball" in w for w in fixed.warnings), fixed.warnings


def test_faces_flipped_against_their_neighbours_are_a_warning(builder) -> None:
    stage = builder.new_stage()
    plate = builder.grid_mesh(stage, "/Plate")
    _reverse_faces(plate, slice(0, 2))
    shot = Shot(builder.save(stage))
    assert any(
        w.startswith("/Plate: ") and "faces wound the same way round" in w for w in shot.warnings
    ), shot.warnings
