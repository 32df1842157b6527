"""Thin parts end to end (issue 20, item 4): a ball grazing a coarse thin box, with a string
lying beside it, on a real usd-core stage. Read back composed (the layer over the input)."""

from __future__ import annotations

import numpy as np
from pxr import Gf, Usd, UsdGeom, UsdPhysics, Vt

import skintouch
from conftest import StageBuilder

THICKNESS, RADIUS, GRAZE = 0.05, 0.5, 0.11
RECOVERY_SECONDS, FPS = 0.5, 24.0


def box_mesh(stage: Usd.Stage, path: str, size, cells) -> UsdGeom.Mesh:
    """A closed, outward box mesh about the origin, ``cells`` quads along each axis."""
    size, cells = np.asarray(size, float), np.asarray(cells, int)
    index: dict[tuple, int] = {}
    points, counts, indices = [], [], []
    for axis in range(3):
        u, v = (axis + 1) % 3, (axis + 2) % 3
        for high in (False, True):
            for i in range(cells[u]):
                for j in range(cells[v]):
                    quad = []
                    for di, dj in ((0, 0), (1, 0), (1, 1), (0, 1)):
                        lattice = [0, 0, 0]
                        lattice[axis] = cells[axis] if high else 0
                        lattice[u], lattice[v] = i + di, j + dj
                        key = tuple(lattice)
                        if key not in index:
                            index[key] = len(points)
                            points.append(size * (np.asarray(lattice) / cells - 0.5))
                        quad.append(index[key])
                    counts.append(4)
                    indices += quad if high else quad[::-1]
    mesh = UsdGeom.Mesh.Define(stage, path)
    array = np.asarray(points, np.float32)
    mesh.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(array))
    mesh.CreateFaceVertexCountsAttr(counts)
    mesh.CreateFaceVertexIndicesAttr(indices)
    mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
    mesh.CreateExtentAttr(Vt.Vec3fArray.FromNumpy(np.stack([array.min(0), array.max(0)])))
    return mesh


def grazed_box(builder: StageBuilder):
    """A 2 x 0.05 x 1 elastic box of 4 x 2 cells; a ball of radius 0.5 passes over it along
    x, 0.11 into it (through its thickness), frames 1-40; a thin rigid string lies above its
    far edge, clear of it. Returns the shot and the ball's centre per frame."""
    stage = builder.new_stage("thin.usda", end=80)
    box = box_mesh(stage, "/Box", (2.0, THICKNESS, 1.0), (4, 1, 2))
    builder.apply_elastic(box.GetPrim())
    box.GetPrim().GetAttribute("skintouch:regionRadius").Set(0.3)
    box.GetPrim().GetAttribute("skintouch:recoveryTime").Set(RECOVERY_SECONDS)
    ball = UsdGeom.Sphere.Define(stage, "/Ball")
    ball.CreateRadiusAttr(RADIUS)
    UsdPhysics.CollisionAPI.Apply(ball.GetPrim())
    y = THICKNESS / 2 + RADIUS - GRAZE
    centres = {t: (-2.0 + 4.0 * min(t - 1, 39) / 39, y, 0.0) for t in range(1, 81)}
    builder.animate_translate(ball, {1: centres[1], 40: centres[40]})
    string = UsdGeom.Capsule.Define(stage, "/String")
    string.CreateRadiusAttr(0.03)
    string.CreateHeightAttr(3.0)
    string.CreateAxisAttr(UsdGeom.Tokens.x)
    UsdPhysics.CollisionAPI.Apply(string.GetPrim())
    string.AddTranslateOp().Set(Gf.Vec3d(0.0, 0.2, -0.5))
    return builder.save(stage), centres


def test_a_grazed_thin_box_dents_no_deeper_than_it_is_thick_and_recovers(
    builder: StageBuilder,
) -> None:
    shot, centres = grazed_box(builder)
    out = builder.folder / "thin_touch.usda"
    summary = skintouch.simulate(shot, out)
    (box,) = summary.meshes
    composed = Usd.Stage.CreateInMemory()
    composed.GetRootLayer().subLayerPaths = [str(out), str(shot)]
    source = Usd.Stage.Open(str(shot))

    def points(stage: Usd.Stage, t: float) -> np.ndarray:
        return np.asarray(UsdGeom.Mesh(stage.GetPrimAtPath("/Box")).GetPointsAttr().Get(t))

    rest = points(source, 1)
    moved = {t: np.linalg.norm(points(composed, t) - rest, axis=1).max() for t in centres}
    # The ball touches the input box while its surface reaches it: 0.11 into it at most.
    lo, hi = rest.min(axis=0), rest.max(axis=0)

    def touching(t: float) -> bool:
        nearest = np.clip(centres[t], lo, hi)
        return np.linalg.norm(np.asarray(centres[t]) - nearest) < RADIUS

    touched = [t for t in centres if touching(t) or touching(max(t - 1, 1))]
    # Contacts only on the frames the ball is on the input (the string beside holds none).
    assert 0 < box.frames_in_contact <= len(touched)
    # No dent deeper than the push's share of the part allows (0.45 / 0.2 of its thickness):
    # 0.99, twenty times the thickness, before the fix.
    assert max(moved.values()) <= 2.25 * THICKNESS * 1.01, max(moved.values())
    # Back on the input within the recovery time after the ball leaves it.
    back = max(touched) + int(np.ceil(RECOVERY_SECONDS * FPS)) + 1
    assert all(moved[t] <= 1e-4 * 2.0 for t in centres if t >= back), {
        t: moved[t] for t in centres if t >= back and moved[t] > 2e-4
    }
