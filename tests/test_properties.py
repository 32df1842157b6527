"""Property tests at the extremes, end to end on real usd-core stages (hypothesis): frame rates
from 1 to 1000, elasticity 0 and 1, region radii 0 to beyond the mesh, presses from 1e-9 to
through the skin, colliders up to 100x the mesh a frame. The bounded profile runs in
``make test``; ``HYPOTHESIS_PROFILE=long`` runs 500 examples."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pxr import Gf, Sdf, Usd, UsdGeom, Vt

import skintouch
from conftest import StageBuilder

settings.register_profile(
    "ci", max_examples=20, deadline=None, suppress_health_check=[HealthCheck.too_slow]
)
settings.register_profile(
    "long", max_examples=500, deadline=None, suppress_health_check=[HealthCheck.too_slow]
)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))

RADIUS = 0.2  # the builder's sphere
#: How far below its centre each builder collider reaches: the sphere, and the capsule along X
#: (0.2 thick, thinner than twice the plate's faces: found at edges, src/edge_contact.rs).
REACH = {"sphere": RADIUS, "capsule": 0.1}
LENGTH = 2.0  # the plate


def _shot(
    folder: Path,
    tcps: float,
    k: float,
    region: float,
    depth: float,
    speed: float,
    kind: str = "sphere",
) -> Path:
    builder = StageBuilder(folder)
    stage = builder.new_stage("shot.usda", time_codes_per_second=tcps, start=1, end=6)
    plate = builder.grid_mesh(stage, "/Plate", cols=12, rows=6, length=LENGTH, width=1.0)
    prim = plate.GetPrim()
    prim.GetAttribute("skintouch:elasticity").Set(k)
    prim.GetAttribute("skintouch:regionRadius").Set(region)
    prim.GetAttribute("skintouch:recoveryTime").Set(0.25)
    collider = builder.collider(stage, "/Ball", kind, translations={1: (1.0, 0.0, 3.0)})
    op = UsdGeom.Xformable(collider).GetOrderedXformOps()[0]
    for t in range(1, 7):
        z = REACH[kind] - depth if t <= 3 else RADIUS + 3.0  # pressed, then lifted clear
        op.Set(Gf.Vec3d(1.0 + speed * LENGTH * (t - 1), 0.0, z), t)
    return builder.save(stage)


def _points(stage: Usd.Stage, t: float) -> np.ndarray:
    return np.asarray(UsdGeom.Mesh(stage.GetPrimAtPath("/Plate")).GetPointsAttr().Get(t))


@given(
    tcps=st.sampled_from([1.0, 24.0, 1000.0]) | st.integers(1, 1000).map(float),
    k=st.sampled_from([0.0, 1.0]) | st.floats(0.0, 1.0),
    region=st.sampled_from([0.0, 1e-6, 10.0]) | st.floats(0.01, 1.0),
    depth=st.sampled_from([1e-9, 3.0]) | st.floats(1e-6, 0.3),
    speed=st.sampled_from([0.0, 100.0]) | st.floats(0.0, 1.0),
    kind=st.sampled_from(sorted(REACH)),
)
def test_any_press_gives_a_finite_deterministic_layer_and_rigid_skin_never_moves(
    tcps, k, region, depth, speed, kind
):
    with tempfile.TemporaryDirectory() as folder:
        folder = Path(folder)
        shot = _shot(folder, tcps, k, region, depth, speed, kind)
        first, second = folder / "a.usda", folder / "b.usda"
        summary = skintouch.simulate(shot, first, provenance=False)
        skintouch.simulate(shot, second, provenance=False)
        assert first.read_bytes() == second.read_bytes(), "deterministic"
        assert np.isfinite(summary.max_residual_penetration)
        root = Sdf.Layer.CreateAnonymous(".usda")
        root.subLayerPaths = [str(first), str(shot)]
        composed, original = Usd.Stage.Open(root), Usd.Stage.Open(str(shot))
        for t in range(1, 7):
            points, rest = _points(composed, t), _points(original, t)
            assert np.isfinite(points).all(), t
            moved = np.linalg.norm(points - rest, axis=1).max()
            if k == 0.0:
                assert moved == 0.0, f"K = 0 moved at frame {t}"
            # Bounded by the press, its sideways share and the collider's travel (the region
            # only spreads what the contacts push). A collider that starts wholly behind the
            # open plate pushes it from behind as it lifts, and carries it (README, known
            # limits): its lift is travel too. Measured with HYPOTHESIS_PROFILE=long (500
            # examples, 3,000 frames): at most 0.865 of that bound (the plate carried up on the
            # capsule), and 1.2e-7 over it at a press of 1e-9 (float32); margin 10 %.
            lift = RADIUS + 3.0 - (REACH[kind] - depth) if depth >= 2 * REACH[kind] else 0.0
            travel = speed * LENGTH * 5 + lift
            assert moved <= 0.865 * 1.1 * (2 * depth + travel) + 1e-6, (t, moved, depth, travel)


# --- degenerate geometry ---------------------------------------------------------------------

# A defect of the plate, on face `face` (modulo the number of faces then): ("duplicate", face,
# rewire) a new point where the face's first corner is, unused or taking that corner over (a
# crack); ("zero_area", face, on_row) a triangle on three collinear points (the ends of the
# face's first edge and a new point half way, or three points along a row); ("flip", face, _)
# the face wound the other way.
_DEFECT = st.tuples(
    st.sampled_from(["duplicate", "zero_area", "flip"]), st.integers(0, 10**6), st.booleans()
)
COLS, ROWS = 12, 6
GRID_POINTS = (COLS + 1) * (ROWS + 1)


def _degenerate_plate(
    builder: StageBuilder, stage: Usd.Stage, defects: list, left_handed: bool
) -> UsdGeom.Mesh:
    plate = builder.grid_mesh(stage, "/Plate", cols=COLS, rows=ROWS, length=LENGTH, width=1.0)
    points = [tuple(p) for p in np.asarray(plate.GetPointsAttr().Get())]
    faces = [
        list(face)
        for face in np.split(
            np.asarray(plate.GetFaceVertexIndicesAttr().Get()),
            np.cumsum(plate.GetFaceVertexCountsAttr().Get())[:-1],
        )
    ]
    for kind, face, flag in defects:
        f = faces[face % len(faces)]
        if kind == "duplicate":
            points.append(points[f[0]])
            if flag:
                f[0] = len(points) - 1
        elif kind == "zero_area" and flag:
            # The row of a corner of the grid's own (a duplicate may have taken the first).
            row, col = divmod(int(next(v for v in f if v < GRID_POINTS)), COLS + 1)
            first = row * (COLS + 1) + min(col, COLS - 2)
            faces.append([first, first + 1, first + 2])
        elif kind == "zero_area":
            a, b = f[0], f[1]
            points.append(tuple((np.asarray(points[a]) + np.asarray(points[b])) / 2))
            faces.append([a, len(points) - 1, b])
        else:
            f.reverse()
    array = np.asarray(points, dtype=np.float32)
    plate.GetPointsAttr().Set(Vt.Vec3fArray.FromNumpy(array))
    plate.GetFaceVertexCountsAttr().Set([len(f) for f in faces])
    plate.GetFaceVertexIndicesAttr().Set([int(v) for f in faces for v in f])
    plate.GetExtentAttr().Set(Vt.Vec3fArray.FromNumpy(np.stack([array.min(0), array.max(0)])))
    UsdGeom.PrimvarsAPI(plate).RemovePrimvar("st")  # one UV per point; none are needed here
    if left_handed:
        plate.GetOrientationAttr().Set(UsdGeom.Tokens.leftHanded)
    return plate


@given(
    defects=st.lists(_DEFECT, min_size=1, max_size=4),
    left_handed=st.booleans(),
    k=st.sampled_from([0.0, 1.0]) | st.floats(0.0, 1.0),
    region=st.sampled_from([0.0, 10.0]) | st.floats(0.01, 1.0),
    depth=st.sampled_from([0.0, 0.0, 1e-9]) | st.floats(1e-6, 0.3),
)
def test_degenerate_plates_give_a_finite_deterministic_layer_and_rigid_skin_never_moves(
    defects, left_handed, k, region, depth
):
    """Duplicate points, zero-area faces, faces wound the other way (or the whole plate as
    leftHanded) and a ball exactly tangent to the plate (depth 0, on a vertex): the shot
    simulates (none of these is an error), and the same invariants hold."""
    with tempfile.TemporaryDirectory() as folder:
        folder = Path(folder)
        builder = StageBuilder(folder)
        stage = builder.new_stage("shot.usda", start=1, end=6)
        plate = _degenerate_plate(builder, stage, defects, left_handed).GetPrim()
        plate.GetAttribute("skintouch:elasticity").Set(k)
        plate.GetAttribute("skintouch:regionRadius").Set(region)
        plate.GetAttribute("skintouch:recoveryTime").Set(0.25)
        # Coming down on to the vertex at (1, 0) from just above the plate (so that its
        # motion tells which side it comes from, also to a plate wound the other way: inside
        # it on the first frame, the normal would decide, and a leftHanded plate would be
        # pressed from behind, right through the ball; tests/degenerate.rs,
        # `a_collider_inside_on_the_first_frame_...`), pressing there for two frames, then
        # away to the side and up.
        keys = {1: (1.0, 0.0, RADIUS + 0.05)}
        keys |= {t: (1.0, 0.0, RADIUS - depth) for t in (2, 3)} | {4: (6.0, 0.0, 1.0)}
        builder.collider(stage, "/Ball", "sphere", translations=keys)
        shot = builder.save(stage)
        first, second = folder / "a.usda", folder / "b.usda"
        summary = skintouch.simulate(shot, first, provenance=False)
        skintouch.simulate(shot, second, provenance=False)
        assert first.read_bytes() == second.read_bytes(), "deterministic"
        assert np.isfinite(summary.max_residual_penetration)
        root = Sdf.Layer.CreateAnonymous(".usda")
        root.subLayerPaths = [str(first), str(shot)]
        composed, original = Usd.Stage.Open(root), Usd.Stage.Open(str(shot))
        for t in range(1, 7):
            points, rest = _points(composed, t), _points(original, t)
            assert np.isfinite(points).all(), t
            moved = np.linalg.norm(points - rest, axis=1).max()
            if k == 0.0:
                assert moved == 0.0, f"K = 0 moved at frame {t}"
            # Whichever way its faces are wound, no skin is pushed across the ball: while it
            # presses, none moves further than the press (the vertex under it is held on its
            # surface); as it leaves sideways, it drags the skin by less than twice that.
            # Measured with HYPOTHESIS_PROFILE=long (500 examples, 3,000 frames): 1.0000022 x
            # the depth while pressed (float32), 1.223 x as it leaves, nothing at a depth under
            # 1e-6; margins 1e-4 and 50 %.
            most = 1.0000022 * (1 + 1e-4) if t <= 3 else 1.223 * 1.5
            assert moved <= most * depth + 1e-6, (t, moved, depth)
