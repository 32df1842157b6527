"""Seams on third-party content: Cesium's CesiumMan (glTF-derived, CC-BY 4.0, tests/real/usdwg)
is split at its UV seams (1,589 of its 3,273 points are in groups of copies), and the bundled
generic hand (MIT, examples/assets) is two shells that meet without sharing points. Pressed
on a seam, the copies dent as one point: no crack opens (unwelded, they open by 2.1 mm of a
1 cm press on CesiumMan's side and 1.5 mm of a 2 mm press on the hand's side). The copies are
found here from the asset's own points (exact duplicates, with numpy), and the result read
from the stage usd-core composes (input + layer), not from our code.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from pxr import Gf, Sdf, Usd, UsdGeom, UsdPhysics

import skintouch
from skintouch.schemas import ELASTIC_API
from usd_truth import usdskel_world_points

CESIUM = Path(__file__).parent / "real" / "usdwg" / "CesiumMan.usdz"
CESIUM_MESH = "/CesiumMan/Geom/Z_UP/Armature/Skeleton_torso_joint_1_3/Cesium_Man_2"
HAND = Path(__file__).parents[1] / "examples" / "assets" / "generic_hand" / "left_curl.usda"
HAND_MESH = "/Hand/Geom"
FRAMES = (1.0, 12.0)


def _composed_world(stage: Usd.Stage, mesh_path: str, time: float) -> np.ndarray:
    """A mesh's points at ``time`` in the composed stage, world space (the layer un-skins
    a touched mesh, so these are its own points under its transform)."""
    mesh = UsdGeom.Mesh(stage.GetPrimAtPath(mesh_path))
    matrix = np.array(mesh.ComputeLocalToWorldTransform(time))
    return np.asarray(mesh.GetPointsAttr().Get(time), np.float64) @ matrix[:3, :3] + matrix[3, :3]


def _press_at_a_seam(folder: Path, asset_path: Path, mesh_path: str, pick, *, radius, depth):
    """A shot over ``asset_path``: its mesh elastic, a still ball pressing ``depth`` into the
    seam copy ``pick(world points at the first frame, copies)`` chooses, along +X from it.
    Returns the shot's and the root layer's paths, each point's copy group, whether it has
    copies, the pressed point and the run's summary."""
    asset = Usd.Stage.Open(str(asset_path))
    authored = np.asarray(UsdGeom.Mesh(asset.GetPrimAtPath(mesh_path)).GetPointsAttr().Get())
    _, group, count = np.unique(authored, axis=0, return_inverse=True, return_counts=True)
    group = group.reshape(-1)
    copies = count[group] > 1
    world = usdskel_world_points(asset, mesh_path, FRAMES[0])
    pressed = pick(world, copies)
    shot_path = folder / "press.usda"
    stage = Usd.Stage.CreateNew(str(shot_path))
    stage.GetRootLayer().subLayerPaths.append(str(asset_path))
    stage.SetStartTimeCode(FRAMES[0])
    stage.SetEndTimeCode(FRAMES[1])
    # Stage metadata is the root layer's: the asset's own, restated.
    stage.SetTimeCodesPerSecond(asset.GetTimeCodesPerSecond())
    UsdGeom.SetStageMetersPerUnit(stage, UsdGeom.GetStageMetersPerUnit(asset))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.GetStageUpAxis(asset))
    prim = stage.OverridePrim(mesh_path)
    prim.SetMetadata("apiSchemas", Sdf.TokenListOp.Create(prependedItems=[ELASTIC_API]))
    prim.CreateAttribute("skintouch:regionRadius", Sdf.ValueTypeNames.Float).Set(5 * depth)
    ball = UsdGeom.Sphere.Define(stage, "/Ball")
    ball.CreateRadiusAttr(radius)
    centre = world[pressed] + np.array([radius - depth, 0.0, 0.0])
    ball.AddTranslateOp().Set(Gf.Vec3d(*centre.tolist()))
    UsdPhysics.CollisionAPI.Apply(ball.GetPrim())
    stage.GetRootLayer().Save()
    layer, root = folder / "touch.usdc", folder / "touched.usda"
    summary = skintouch.simulate(shot_path, layer, root=root, provenance=False)
    return shot_path, root, group, copies, pressed, summary


def _side_of_the_chest(world: np.ndarray, copies: np.ndarray) -> int:
    """The seam copy farthest along +X at chest height near z = 0: on CesiumMan's side (he
    faces +Z, and the front of his chest has no seam), where a seam runs under his arm."""
    chest = copies & (world[:, 1] > 1.0) & (world[:, 1] < 1.25) & (np.abs(world[:, 2]) < 0.12)
    return int(np.flatnonzero(chest)[np.argmax(world[chest, 0])])


def _side_of_the_hand(world: np.ndarray, copies: np.ndarray) -> int:
    """The border between the hand's shells farthest along +X."""
    return int(np.flatnonzero(copies)[np.argmax(world[copies, 0])])


@pytest.fixture(scope="module", params=["cesium", "hand"])
def pressed_on_a_seam(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory):
    folder = tmp_path_factory.mktemp(request.param)
    if request.param == "cesium":
        run = _press_at_a_seam(
            folder, CESIUM, CESIUM_MESH, _side_of_the_chest, radius=0.06, depth=0.01
        )
        return CESIUM_MESH, 0.01, *run
    run = _press_at_a_seam(folder, HAND, HAND_MESH, _side_of_the_hand, radius=0.01, depth=0.002)
    return HAND_MESH, 0.002, *run


def test_copies_on_a_seam_dent_together(pressed_on_a_seam):
    mesh_path, depth, shot_path, root, group, copies, pressed, _ = pressed_on_a_seam
    composed, shot = Usd.Stage.Open(str(root)), Usd.Stage.Open(str(shot_path))
    size = float(np.linalg.norm(np.ptp(usdskel_world_points(shot, mesh_path, FRAMES[0]), axis=0)))
    dented_copies, pressed_dent = 0, 0.0
    for t in np.arange(FRAMES[0], FRAMES[1] + 1):
        out = _composed_world(composed, mesh_path, t)
        displacement = np.linalg.norm(out - usdskel_world_points(shot, mesh_path, t), axis=1)
        dented_copies += int(np.count_nonzero(copies & (displacement > depth / 10)))
        pressed_dent = max(pressed_dent, float(displacement[pressed]))
        # Within each group of copies, every copy is where the group's first one is.
        first = np.zeros(group.max() + 1, dtype=np.int64)
        first[group[::-1]] = np.arange(len(group))[::-1]
        gap = np.linalg.norm(out - out[first[group]], axis=1)
        assert gap.max() <= 1e-6 * size, f"frame {t}: copies {gap.max():.3g} apart"
    assert dented_copies > 10, "the ball dents seam copies"
    assert pressed_dent > depth / 2, "the ball dents the copy it was put on"


def test_the_summary_says_how_many_copies_were_welded(pressed_on_a_seam):
    _, _, _, _, group, *_, summary = pressed_on_a_seam
    welded = len(group) - len(np.unique(group))
    assert welded == {"/Hand/Geom": 201}.get(summary.meshes[0].path, 935)
    assert summary.meshes[0].welded_points == welded
    assert f"{welded} seam copies welded" in str(summary)
