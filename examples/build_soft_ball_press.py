"""Build the two-body example: the index fingertip presses a soft ball, and both give.

``python examples/build_soft_ball_press.py OUT_DIR`` writes ``OUT_DIR/soft_ball_press.usda``:

* like ``fingertip_press.usda`` it sublayers ``assets/generic_hand/left_curl.usda`` and makes
  ``/Hand/Geom`` elastic with the nail texture (``skintouch:regionRadius`` 0.012 m);
* ``/Ball`` is a UV-sphere Mesh (radius 15 mm) with both ``SkinTouchElasticAPI`` and
  ``PhysicsCollisionAPI``: an elastic body. It is touched by the hand's skin as much as it
  touches it, and each contact is shared by the elasticity on its two sides,
  ``K_skin / (K_skin + K_ball)``. ``--ball-elasticity`` (default 1, the pad's K) sets how soft
  it is: at 1 each side takes half of the overlap, at 0 the ball is rigid.
* The ball moves along the pad normal, tracked on the skinned points every frame, so that the
  analytic sphere overlaps the pad by 6 mm over frames 17-26 and is clear again by frame 36.

The report lists the overlap per frame; ``skintouch simulate`` then dents both meshes.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
from pxr import Gf, Sdf, Usd, UsdGeom, UsdPhysics, Vt

import skintouch

sys.path.insert(0, str(Path(__file__).resolve().parent))
from build_fingertip_press import FINGER, pad_tracker
from hand_scene import (
    SkinnedHand,
    contact_row,
    new_scene,
    press_depths,
    print_report,
    solve_offset,
    sphere_penetration,
    summary_line,
)

BALL_PATH = "/Ball"
BALL_RADIUS = 0.015  # m
BALL_COLOR = (0.25, 0.55, 0.85)
# (frame, overlap of the analytic sphere and the skin in mm); negative = gap
DEPTH_KEYS = ((1, -30.0), (12, 0.0), (17, 6.0), (26, 6.0), (30, 0.0), (36, -25.0), (48, -30.0))


def ball_mesh(stage: Usd.Stage, path: str, radius: float, rings: int = 24) -> UsdGeom.Mesh:
    """A closed, outward-facing UV sphere Mesh about its origin (poles on +-Y)."""
    segments = 2 * rings
    theta = np.pi * np.arange(1, rings) / rings
    phi = 2 * np.pi * np.arange(segments) / segments
    t, p = np.meshgrid(theta, phi, indexing="ij")
    ring_points = np.stack([np.sin(t) * np.cos(p), np.cos(t), np.sin(t) * np.sin(p)], -1)
    points = np.vstack([[0, 1, 0], ring_points.reshape(-1, 3), [0, -1, 0]]) * radius
    bottom = len(points) - 1

    def ring(r: int, s: int) -> int:
        return 1 + (r - 1) * segments + s % segments

    counts, indices = [], []
    for s in range(segments):
        counts += [3, 3]
        indices += [0, ring(1, s + 1), ring(1, s)]
        indices += [bottom, ring(rings - 1, s), ring(rings - 1, s + 1)]
        for r in range(1, rings - 1):
            counts.append(4)
            indices += [ring(r, s), ring(r, s + 1), ring(r + 1, s + 1), ring(r + 1, s)]
    mesh = UsdGeom.Mesh.Define(stage, path)
    mesh.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(points.astype(np.float32)))
    mesh.CreateFaceVertexCountsAttr(counts)
    mesh.CreateFaceVertexIndicesAttr(indices)
    mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
    mesh.CreateExtentAttr([Gf.Vec3f(-radius), Gf.Vec3f(radius)])
    mesh.CreateDisplayColorAttr([Gf.Vec3f(*BALL_COLOR)])
    return mesh


def place_ball(hand: SkinnedHand, frames: np.ndarray, radius: float) -> np.ndarray:
    """Ball centres (world) per frame, overlapping the pad by DEPTH_KEYS."""
    pad, _ = pad_tracker(hand, frames[0])
    centres = []
    for frame, target in zip(frames, press_depths(DEPTH_KEYS, frames), strict=True):
        surface, normal, points = pad.point(frame), pad.normal(frame), hand.points(frame)

        def deepest(h, points=points, surface=surface, normal=normal):
            return sphere_penetration(points, surface + h * normal, radius).max()

        h = solve_offset(deepest, target, radius - target - 0.003, radius - target + 0.01)
        centres.append(surface + h * normal)
    return np.array(centres)


def build(
    out_dir: Path, ball_elasticity: float = 1.0, radius: float = BALL_RADIUS
) -> tuple[Path, list[dict]]:
    """Write ``out_dir/soft_ball_press.usda``; returns its path and the overlap report."""
    skintouch.schemas.register()
    out_path = Path(out_dir) / "soft_ball_press.usda"
    stage = new_scene(
        out_path,
        region_radius=0.012,
        recovery_time=0.3,
        comment="skintouch example: the index fingertip presses a soft ball; both are elastic",
    )
    hand = SkinnedHand(stage)
    frames = np.arange(stage.GetStartTimeCode(), stage.GetEndTimeCode() + 0.5)
    centres = place_ball(hand, frames, radius)

    ball = ball_mesh(stage, BALL_PATH, radius)
    prim = ball.GetPrim()
    if not prim.ApplyAPI("SkinTouchElasticAPI"):
        raise RuntimeError("SkinTouchElasticAPI is not registered; import skintouch first")
    UsdPhysics.CollisionAPI.Apply(prim)
    prim.CreateAttribute("skintouch:elasticity", Sdf.ValueTypeNames.Float).Set(ball_elasticity)
    prim.CreateAttribute("skintouch:regionRadius", Sdf.ValueTypeNames.Float).Set(radius)
    prim.CreateAttribute("skintouch:recoveryTime", Sdf.ValueTypeNames.Float).Set(0.5)
    translate = ball.AddTranslateOp(UsdGeom.XformOp.PrecisionDouble)
    for frame, centre in zip(frames, centres, strict=True):
        translate.Set(Gf.Vec3d(*centre.tolist()), Usd.TimeCode(float(frame)))
    stage.GetRootLayer().customLayerData = {
        "skintouch:example": "soft_ball_press",
        "skintouch:pressDepthKeys": " ".join(f"{f}:{d:g}mm" for f, d in DEPTH_KEYS),
    }
    stage.Save()
    finger = hand.vertices_of([j for j in hand.joint_names if j.startswith(FINGER)])
    targets = press_depths(DEPTH_KEYS, frames)
    rows = [
        contact_row(
            hand, frame, target, sphere_penetration(hand.points(frame), centre, radius), finger
        )
        for frame, target, centre in zip(frames, targets, centres, strict=True)
    ]
    return out_path, rows


def main(argv: list[str] | None = None) -> None:
    """Command line entry point."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("out_dir", type=Path, help="folder for soft_ball_press.usda")
    parser.add_argument(
        "--ball-elasticity", type=float, default=1.0, help="the ball's K in [0, 1] (0: rigid)"
    )
    parser.add_argument("--quiet", action="store_true", help="no per-frame report")
    args = parser.parse_args(argv)
    out_path, rows = build(args.out_dir, args.ball_elasticity)
    if not args.quiet:
        print_report(rows, "index", "other")
    print(summary_line(out_path, rows, "index finger"))


if __name__ == "__main__":
    main()
