"""Build the fingertip example: a small box presses the pad of the index fingertip.

``python examples/build_fingertip_press.py OUT_DIR`` writes ``OUT_DIR/fingertip_press.usda``:

* like ``hand_press.usda`` it sublayers ``assets/generic_hand/left_curl.usda`` (relative
  path), copies its stage metadata and makes ``/Hand/Geom`` elastic with the nail
  texture, here with ``skintouch:regionRadius`` 0.012 m (a fingertip is small) and
  ``skintouch:recoveryTime`` 0.3 s;
* ``/Prop`` is a Cube (edge 0.012 m) with ``PhysicsCollisionAPI``, moved by translate and
  orient samples on every frame so that one face stays square to the pad: it approaches
  along the pad normal, presses 3 mm into the volar pad over frames 12-30 (full depth
  17-26) and withdraws by frame 36. The nail on the other side of the finger is rigid
  (K = 0 in the texture), so only the pad gives.

As for the palm, the pad point and normal are measured per frame on the skinned points
and the cube is placed by bisection so that the deepest skin vertex is exactly at the
intended depth. The report lists the depth per frame, which joints the vertices inside
belong to (only the index finger's) and the clearance to every other vertex.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
from pxr import Gf, Usd, UsdGeom, UsdPhysics

import skintouch

sys.path.insert(0, str(Path(__file__).resolve().parent))
from hand_scene import (
    SkinnedHand,
    SkinTracker,
    box_penetration,
    measure_press,
    new_scene,
    press_depths,
    print_report,
    solve_offset,
    summary_line,
)

PROP_PATH = "/Prop"
PROP_SIZE = 0.012  # m, cube edge
PROP_COLOR = (0.85, 0.62, 0.25)
FINGER = "index_finger"
# (frame, penetration in mm); negative = gap between the box and the skin
DEPTH_KEYS = ((1, -30.0), (12, 0.0), (17, 3.0), (26, 3.0), (30, 0.0), (36, -25.0), (48, -30.0))
PAD_ALONG = 0.5  # where the pad is, as a fraction of the distal segment from the joint
PAD_PATCH_RADIUS = 0.007  # m, skin around the pad point that defines its normal


def pad_tracker(hand: SkinnedHand, rest_time: float) -> tuple[SkinTracker, np.ndarray]:
    """The volar pad of the fingertip, tracked on the skin, and the rest bone axis.

    Volar is minus the distal joint's OpenXR +Y (dorsal) axis, made square to the bone.
    """
    distal = f"{FINGER}_phalanx_distal"
    origin = hand.joint_position(distal)
    axis = hand.joint_position(f"{FINGER}_tip") - origin
    axis /= np.linalg.norm(axis)
    dorsal = hand.bind_transforms[hand.joint_names.index(distal), 1, :3]
    volar = -(dorsal - axis * (dorsal @ axis))
    volar /= np.linalg.norm(volar)
    segment = hand.vertices_of([distal])
    extent = ((hand.points(rest_time)[segment] - origin) @ axis).max()
    start = origin + PAD_ALONG * extent * axis
    return SkinTracker(hand, start, volar, rest_time, PAD_PATCH_RADIUS), axis


def frame_axes(normal: np.ndarray, along: np.ndarray) -> np.ndarray:
    """Rows: the cube's local x (along the finger), y (the pad normal) and z, in world."""
    x = along - normal * (along @ normal)
    x /= np.linalg.norm(x)
    return np.stack([x, normal, np.cross(x, normal)])


def depth_keys(depth_mm: float) -> tuple[tuple[int, float], ...]:
    """DEPTH_KEYS with the held press at ``depth_mm`` instead of 3 mm."""
    return tuple((f, d * depth_mm / 3.0 if d > 0 else d) for f, d in DEPTH_KEYS)


def place_prop(hand: SkinnedHand, frames: np.ndarray, size: float, depth_mm: float = 3.0):
    """Cube centres (world) and local axes (rows) per frame, pressing by DEPTH_KEYS."""
    pad, axis = pad_tracker(hand, frames[0])
    half = size / 2
    centres, rotations = [], []
    keys = depth_keys(depth_mm)
    for frame, target in zip(frames, press_depths(keys, frames), strict=True):
        surface, normal = pad.point(frame), pad.normal(frame)
        axes = frame_axes(normal, axis)
        points = hand.points(frame)

        def deepest(h, points=points, surface=surface, normal=normal, axes=axes):
            return box_penetration(points, surface + h * normal, axes, half).max()

        h = solve_offset(deepest, target, half - target - 0.002, half - target + 0.01)
        centre = surface + h * normal
        centres.append(centre)
        rotations.append(axes)
    return np.array(centres), np.array(rotations)


def build(out_dir: Path, size: float = PROP_SIZE, depth_mm: float = 3.0) -> tuple[Path, list[dict]]:
    """Write ``out_dir/fingertip_press.usda``; returns its path and the contact report.
    ``depth_mm``: the held press (beyond the finger's thickness, the deep-press picture)."""
    skintouch.schemas.register()  # idempotent; importing skintouch already did it
    out_path = Path(out_dir) / "fingertip_press.usda"
    stage = new_scene(
        out_path,
        region_radius=0.012,
        recovery_time=0.3,
        comment="skintouch example: a box presses the index fingertip pad of the generic hand",
    )
    hand = SkinnedHand(stage)
    frames = np.arange(stage.GetStartTimeCode(), stage.GetEndTimeCode() + 0.5)
    centres, rotations = place_prop(hand, frames, size, depth_mm)

    cube = UsdGeom.Cube.Define(stage, PROP_PATH)
    cube.CreateSizeAttr(size)
    cube.CreateExtentAttr([Gf.Vec3f(-size / 2), Gf.Vec3f(size / 2)])
    cube.CreateDisplayColorAttr([Gf.Vec3f(*PROP_COLOR)])
    UsdPhysics.CollisionAPI.Apply(cube.GetPrim())
    translate = cube.AddTranslateOp(UsdGeom.XformOp.PrecisionDouble)
    orient = cube.AddOrientOp(UsdGeom.XformOp.PrecisionDouble)
    for frame, centre, axes in zip(frames, centres, rotations, strict=True):
        time = Usd.TimeCode(float(frame))
        translate.Set(Gf.Vec3d(*centre.tolist()), time)
        rotation = Gf.Matrix3d(*axes.reshape(-1).tolist())  # rows = local axes (row vectors)
        orient.Set(rotation.ExtractRotation().GetQuat(), time)
    stage.GetRootLayer().customLayerData = {
        "skintouch:example": "fingertip_press",
        "skintouch:pressDepthKeys": " ".join(f"{f}:{d:g}mm" for f, d in depth_keys(depth_mm)),
    }
    stage.Save()
    finger = hand.vertices_of([j for j in hand.joint_names if j.startswith(FINGER)])
    targets = press_depths(depth_keys(depth_mm), frames)
    rows = measure_press(stage, hand, PROP_PATH, frames, targets, finger)
    return out_path, rows


def main(argv: list[str] | None = None) -> None:
    """Command line entry point."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("out_dir", type=Path, help="folder for fingertip_press.usda")
    parser.add_argument("--size", type=float, default=PROP_SIZE, help="cube edge, m")
    parser.add_argument("--depth", type=float, default=3.0, help="held press depth, mm")
    parser.add_argument("--quiet", action="store_true", help="no per-frame report")
    args = parser.parse_args(argv)
    out_path, rows = build(args.out_dir, args.size, args.depth)
    if not args.quiet:
        print_report(rows, "index", "other")
    print(summary_line(out_path, rows, "index finger"))


if __name__ == "__main__":
    main()
