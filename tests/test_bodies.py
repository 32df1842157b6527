"""Two elastic bodies (issue 5): an elastic mesh with PhysicsCollisionAPI dents, and is dented
by, every other elastic mesh it touches; each contact is shared by the elasticity on its two
sides, whichever of the two carries the collision API."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from pxr import Gf, Sdf, Usd, UsdGeom, UsdPhysics, UsdSkel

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


# --- Two hands palm to palm, deep (issue 20, item 9) -------------------------------------------

HAND = Path(__file__).parent / "real" / "generic_hand" / "left_curl.usda"  # MIT, LICENSE.md
PRESS = 0.016  # past the first touch, along the press
HAND_FRAMES = 9


def _triangles(mesh: UsdGeom.Mesh) -> np.ndarray:
    counts = mesh.GetFaceVertexCountsAttr().Get()
    indices = np.asarray(mesh.GetFaceVertexIndicesAttr().Get())
    tris, k = [], 0
    for count in counts:
        tris += [(indices[k], indices[k + j], indices[k + j + 1]) for j in range(1, count - 1)]
        k += count
    return np.array(tris)


def _line_hits(origins: np.ndarray, d: np.ndarray, corners: np.ndarray) -> np.ndarray:
    """Where each line ``origin + t d`` crosses each triangle (``t``; inf where it does not)."""
    a, e1, e2 = corners[:, 0], corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]
    p = np.cross(d, e2)
    det = np.einsum("ij,ij->i", e1, p)
    inv = np.where(np.abs(det) > 1e-18, 1.0 / np.where(det == 0, 1.0, det), 0.0)
    s = origins[:, None, :] - a[None]
    u = np.einsum("ijk,jk->ij", s, p) * inv
    q = np.cross(s, e1[None])
    v = (q @ d) * inv
    t = np.einsum("ijk,jk->ij", q, e2) * inv
    hit = (inv != 0) & (u >= 0) & (v >= 0) & (u + v <= 1)
    return np.where(hit, t, np.inf)


def _inside(points: np.ndarray, corners: np.ndarray, d: np.ndarray) -> np.ndarray:
    """Inside a closed surface: an odd number of crossings ahead along ``d``."""
    t = _line_hits(points, d, corners)
    return (np.isfinite(t) & (t > 0)).sum(1) % 2 == 1


def _distance(points: np.ndarray, corners: np.ndarray) -> np.ndarray:
    """Each point's distance to the nearest of the triangles (Ericson's closest point)."""
    a, b, c = corners[:, 0], corners[:, 1], corners[:, 2]
    ab, ac, bc = b - a, c - a, c - b
    p = points[:, None, :]

    def dot(x: np.ndarray, y: np.ndarray) -> np.ndarray:
        return np.einsum("ijk,jk->ij", x, y)

    d1, d2, d3, d4, d5, d6 = (
        dot(p - a, ab),
        dot(p - a, ac),
        dot(p - b, ab),
        dot(p - b, ac),
        dot(p - c, ab),
        dot(p - c, ac),
    )
    va, vb, vc = d3 * d6 - d5 * d4, d5 * d2 - d1 * d6, d1 * d4 - d3 * d2
    with np.errstate(divide="ignore", invalid="ignore"):
        total = va + vb + vc
        face = a + (vb / total)[..., None] * ab + (vc / total)[..., None] * ac
        on_ab = a + np.clip(d1 / (d1 - d3), 0, 1)[..., None] * ab
        on_ac = a + np.clip(d2 / (d2 - d6), 0, 1)[..., None] * ac
        on_bc = b + np.clip((d4 - d3) / ((d4 - d3) + (d5 - d6)), 0, 1)[..., None] * bc
    inner = (va >= 0) & (vb >= 0) & (vc >= 0) & (total > 0)
    candidates = [np.where(inner, np.linalg.norm(p - face, axis=-1), np.inf)]
    candidates += [np.linalg.norm(p - q, axis=-1) for q in (on_ab, on_ac, on_bc)]
    return np.min(np.min(np.stack(candidates), axis=0), axis=1)


def _world(stage: Usd.Stage, path: str, t: float) -> np.ndarray:
    mesh = UsdGeom.Mesh(stage.GetPrimAtPath(path))
    local = np.asarray(mesh.GetPointsAttr().Get(t), np.float64)
    m = np.asarray(mesh.ComputeLocalToWorldTransform(t))
    return local @ m[:3, :3] + m[3, :3]


def _baked(shot: Path, t: float) -> dict[str, np.ndarray]:
    """The input hands at ``t``, world, skinned by ``UsdSkel.BakeSkinning`` (session layer)."""
    stage = Usd.Stage.Open(str(shot))
    stage.SetEditTarget(stage.GetSessionLayer())
    found = {}
    for root in ("/A", "/B"):
        assert UsdSkel.BakeSkinning(UsdSkel.Root(stage.GetPrimAtPath(root)))
        found[root] = _world(stage, f"{root}/Geom", t)
    return found


def _palm_frame(stage: Usd.Stage) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The palm's centre, its (volar) normal and the hand's long axis, from the joints."""
    skeleton = UsdSkel.Skeleton(stage.GetPrimAtPath("/A/Skel"))
    names = [str(n).split("/")[-1] for n in skeleton.GetJointsAttr().Get()]
    binds = np.asarray(skeleton.GetBindTransformsAttr().Get(), np.float64).reshape(-1, 4, 4)
    at = {name: binds[k, 3, :3] for k, name in enumerate(names)}
    fingers = ("index", "middle", "ring", "pinky")
    base = np.array([at["wrist"]] + [at[f"{f}_finger_metacarpal"] for f in fingers])
    normal = np.linalg.svd(base - base.mean(0))[2][2]
    normal *= np.sign((at["thumb_tip"] - base.mean(0)) @ normal)
    centre = 0.5 * (at["middle_finger_metacarpal"] + at["middle_finger_phalanx_proximal"])
    axis = at["middle_finger_phalanx_proximal"] - at["wrist"]
    axis -= normal * (axis @ normal)
    return centre, normal, axis / np.linalg.norm(axis)


def _palm_to_palm(builder: StageBuilder) -> tuple[Path, np.ndarray, np.ndarray]:
    """Two copies of the generic hand in its rest pose, both elastic bodies (K 1): /B is /A
    turned half round its long axis (palm to palm) and moved 15 mm along it (so no symmetry
    swaps the two), and comes in along the palm normal from 2 mm clear at frame 1 to 16 mm
    past the first touch at frame 9. Returns the shot, the press direction and the triangles."""
    stage = builder.new_stage("hands.usda", end=HAND_FRAMES)
    for root in ("/A", "/B"):
        stage.DefinePrim(root).GetReferences().AddReference(str(HAND), "/Hand")
        stage.GetPrimAtPath(f"{root}/Skel").GetRelationship("skel:animationSource").SetTargets([])
        geom = stage.GetPrimAtPath(f"{root}/Geom")
        geom.ApplyAPI("SkinTouchElasticAPI")
        UsdPhysics.CollisionAPI.Apply(geom)
        geom.CreateAttribute("skintouch:regionRadius", Sdf.ValueTypeNames.Float).Set(0.012)
    shot = builder.save(stage)
    centre, normal, axis = _palm_frame(stage)
    tris = _triangles(UsdGeom.Mesh(stage.GetPrimAtPath("/A/Geom")))
    a = _baked(shot, 1.0)["/A"]
    turn = 2 * np.outer(axis, axis) - np.eye(3)
    offset = centre - turn @ centre + 0.015 * axis
    b = a @ turn.T + offset
    # /B at offset + s normal: a point of /A is inside it where its line along the normal
    # crosses /B's surface behind it, a point of /B inside /A where ahead: first touch at the
    # largest such s.
    behind = _line_hits(a, normal, b[tris])
    ahead = _line_hits(b, normal, a[tris])
    touch = max(-np.min(behind[np.isfinite(behind)]), np.max(ahead[np.isfinite(ahead)]))
    op = UsdGeom.Xformable(stage.GetPrimAtPath("/B")).AddTransformOp()
    for frame in range(1, HAND_FRAMES + 1):
        s = touch + 0.002 - (PRESS + 0.002) * (frame - 1) / (HAND_FRAMES - 1)
        matrix = np.eye(4)
        matrix[:3, :3], matrix[3, :3] = turn.T, offset + s * normal
        op.Set(Gf.Matrix4d(matrix.tolist()), frame)
    return builder.save(stage), normal, tris


def test_two_hands_palm_to_palm_deep_meet_half_way(builder: StageBuilder) -> None:
    """Equal elasticities, 16 mm past the first touch: on the composed stage (the shot and
    the layer, usd-core's evaluation) the two hands dent equally, end on each other, and the
    summary's max depth is their overlap."""
    shot, normal, tris = _palm_to_palm(builder)
    summary, out = _simulate(builder, shot, "hands")
    t = float(HAND_FRAMES)
    given = _baked(shot, t)
    composed = Usd.Stage.CreateInMemory()
    composed.GetRootLayer().subLayerPaths = [str(out), str(shot)]
    dented = {root: _world(composed, f"{root}/Geom", t) for root in ("/A", "/B")}
    dents = {root: np.linalg.norm(dented[root] - given[root], axis=1).max() for root in given}
    assert dents["/A"] == pytest.approx(dents["/B"], rel=0.03), dents
    gaps, inside, overlap = [], 0.0, 0.0
    for root, other, ahead in (("/A", "/B", normal), ("/B", "/A", -normal)):
        contact = _inside(given[root], given[other][tris], ahead)
        # The overlap: how deep the deepest input point is in the other input.
        overlap = max(overlap, _distance(given[root][contact], given[other][tris]).max())
        # Each contact point's signed distance to the other's dented surface (- inside).
        dented_other = dented[other][tris]
        distance = _distance(dented[root][contact], dented_other)
        within = _inside(dented[root][contact], dented_other, ahead)
        gaps.append(np.where(within, -distance, distance))
        anywhere = _inside(dented[root], dented_other, ahead)
        if anywhere.any():
            inside = max(inside, _distance(dented[root][anywhere], dented_other).max())
    gap = float(np.median(np.concatenate(gaps)))
    largest = max(dents.values())
    assert 0.45 * overlap < largest < 0.55 * overlap, (dents, overlap)
    assert abs(gap) < 0.05 * largest, f"median gap {gap} for dents {dents}"
    # The faces of 6.5 mm edges on the ball of the thumb (radius about 15 mm): their vertices
    # on the surface where the two meet are up to about 0.35 mm inside the other's faces.
    assert inside < 0.05 * largest, f"{inside} inside the other hand"
    for mesh in summary.meshes:
        assert mesh.max_depth == pytest.approx(overlap, rel=0.03), (mesh.path, overlap)
