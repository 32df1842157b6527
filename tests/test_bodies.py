"""Two elastic bodies (issue 5): an elastic mesh with PhysicsCollisionAPI dents, and is dented
by, every other elastic mesh it touches; each contact is shared by the elasticity on its two
sides, whichever of the two carries the collision API."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from pxr import Sdf, Usd, UsdGeom, UsdPhysics

import skintouch
from conftest import StageBuilder

OVERLAP = 0.08  # at frame 5: the balls' centres are 0.4 - OVERLAP apart


def _two_balls(
    builder: StageBuilder,
    name: str,
    *,
    collide: tuple[bool, bool],
    elasticity: tuple[float, float] = (1.0, 1.0),
    filtered: bool = False,
) -> Path:
    """/Left stays at x = -0.2; /Right comes in from x = 0.6 to 0.2 - OVERLAP at frame 5."""
    stage = builder.new_stage(name)
    for path, collision, k in zip(("/Left", "/Right"), collide, elasticity, strict=True):
        ball = builder.sphere_mesh(stage, path, collision=collision)
        prim = ball.GetPrim()
        prim.GetAttribute("skintouch:elasticity").Set(k)
        prim.GetAttribute("skintouch:regionRadius").Set(0.1)
    builder.animate_translate(UsdGeom.Xformable(stage.GetPrimAtPath("/Left")), {1: (-0.2, 0, 0)})
    builder.animate_translate(
        UsdGeom.Xformable(stage.GetPrimAtPath("/Right")),
        {1: (0.6, 0, 0), 3: (0.3, 0, 0), 5: (0.2 - OVERLAP, 0, 0)},
    )
    if filtered:
        UsdPhysics.FilteredPairsAPI.Apply(
            stage.GetPrimAtPath("/Left")
        ).CreateFilteredPairsRel().SetTargets([Sdf.Path("/Right")])
    return builder.save(stage)


def _simulate(builder: StageBuilder, shot: Path, name: str) -> tuple[skintouch.Summary, Path]:
    out = builder.folder / f"{name}_touch.usda"
    summary = skintouch.simulate(shot, out, provenance=False)
    return summary, out


def test_both_balls_are_dented_and_meet_half_way(builder: StageBuilder) -> None:
    shot = _two_balls(builder, "pair.usda", collide=(True, False))
    summary, out = _simulate(builder, shot, "pair")
    assert set(summary.touched_meshes) == {"/Left", "/Right"}
    assert summary.bodies == ("/Left", "/Right") and summary.colliders == ()
    assert "bodies    2: /Left, /Right (elastic)" in str(summary)
    # Compose the layer over the shot: the two dented surfaces meet in the middle of the
    # overlap (x from -OVERLAP to 0), each having moved half of it.
    composed = Usd.Stage.CreateInMemory()
    composed.GetRootLayer().subLayerPaths = [str(out), str(shot)]
    tips = {}
    for path, side in (("/Left", 1.0), ("/Right", -1.0)):
        mesh = UsdGeom.Mesh(composed.GetPrimAtPath(path))
        world = UsdGeom.Xformable(mesh).ComputeLocalToWorldTransform(5.0)
        points = np.array([world.Transform(p) for p in mesh.GetPointsAttr().Get(5.0)])
        tips[path] = float((points[:, 0] * side).max() * side)
        for m in summary.meshes:
            if m.path == path:
                assert m.max_displacement == pytest.approx(OVERLAP / 2, rel=0.1)
                assert m.max_residual_penetration == 0.0
    for tip in tips.values():
        assert tip == pytest.approx(-OVERLAP / 2, abs=0.05 * OVERLAP), tips


def test_which_ball_carries_the_collision_api_changes_nothing(builder: StageBuilder) -> None:
    layers = []
    for k, collide in enumerate([(True, False), (False, True), (True, True)]):
        shot = _two_balls(builder, f"swap{k}.usda", collide=collide, elasticity=(1.0, 0.4))
        _, out = _simulate(builder, shot, f"swap{k}")
        layers.append(out.read_text().replace(f"swap{k}.usda", "shot.usda"))
    assert layers[0] == layers[1] == layers[2]
    assert 'over "Left"' in layers[0] and 'over "Right"' in layers[0]


def test_the_softer_ball_takes_more_by_elasticity(builder: StageBuilder) -> None:
    shot = _two_balls(builder, "soft.usda", collide=(True, False), elasticity=(1.0, 0.25))
    summary, _ = _simulate(builder, shot, "soft")
    moved = {m.path: m.max_displacement for m in summary.meshes}
    # K_i / (K_i + K_j): 4/5 and 1/5 of the overlap.
    assert moved["/Left"] == pytest.approx(0.8 * OVERLAP, rel=0.1)
    assert moved["/Right"] == pytest.approx(0.2 * OVERLAP, rel=0.1)


def test_filtered_or_plain_elastic_meshes_do_not_touch(builder: StageBuilder) -> None:
    for name, collide, filtered in (
        ("filtered.usda", (True, True), True),
        ("plain.usda", (False, False), False),
    ):
        shot = _two_balls(builder, name, collide=collide, filtered=filtered)
        summary, _ = _simulate(builder, shot, name.split(".")[0])
        assert summary.touched_meshes == () and summary.bodies == ()


def test_a_body_and_a_rigid_collider_together(builder: StageBuilder) -> None:
    """A rigid sphere presses /Left from below while /Right presses it from the side."""
    shot = _two_balls(builder, "mixed.usda", collide=(False, True))
    stage = Usd.Stage.Open(str(shot))
    builder.collider(
        stage, "/Rigid", "sphere", translations={1: (-0.2, -0.5, 0), 5: (-0.2, -0.34, 0)}
    )
    summary, _ = _simulate(builder, builder.save(stage), "mixed")
    assert summary.colliders == ("/Rigid",) and summary.bodies == ("/Left", "/Right")
    moved = {m.path: m for m in summary.meshes}
    assert moved["/Left"].max_displacement == pytest.approx(0.06, rel=0.1), "the rigid press"
    assert moved["/Right"].max_displacement == pytest.approx(OVERLAP / 2, rel=0.1)
    assert moved["/Left"].max_residual_penetration < 1e-6, "pushed out of the rigid sphere"
