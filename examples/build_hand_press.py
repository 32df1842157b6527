"""Build the palm-press example: a sphere presses into the palm while the hand animates.

``python examples/build_hand_press.py OUT_DIR`` writes ``OUT_DIR/hand_press.usda``:

* it sublayers ``assets/generic_hand/left_curl.usda`` by a relative path (the scene stays
  portable) and copies its stage metadata (metres, Y up, 24 fps, frames 1-48);
* ``/Hand/Geom`` gets ``SkinTouchElasticAPI`` with the nail texture
  (``hand_elasticity.png``), ``skintouch:regionRadius`` 0.02 m and
  ``skintouch:recoveryTime`` 0.3 s;
* it also gets ``SkinTouchColorAPI`` (paper 3.4): the base, contact (blanched) and
  surround (flushed) textures made by ``make_color_textures.py``, the contact colour
  within 6 mm of the contact and the surround colour within 18 mm, at full strength from
  a 4 mm press; after release the contact colour is held 0.3 s, fades to the surround
  colour over 0.5 s and returns to the base over 0.8 s (short, so that the 48 frames
  show every stage);
* ``/Prop`` is a Sphere (radius 0.018 m) with ``PhysicsCollisionAPI``, moved by translate
  samples on every frame: it approaches the palm along the palm normal, presses 5 mm
  into it over frames 10-29 (full depth 15-24) and withdraws by frame 34.

The hand moves during its animation, so the palm point and normal are measured per
frame on the skinned points (usd-core UsdSkel) and the sphere is placed by bisection so
that the deepest skinned vertex is inside it by exactly the intended depth. The script
prints that depth per frame, how many vertices are inside, which joints they belong to
(only the palm's: wrist and metacarpals) and the clearance to every other vertex.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

import skintouch

sys.path.insert(0, str(Path(__file__).resolve().parent))
from hand_scene import (
    PALM_JOINTS,
    SkinnedHand,
    SkinTracker,
    add_color_change,
    add_sphere_prop,
    measure_press,
    new_scene,
    press_depths,
    print_report,
    solve_offset,
    sphere_penetration,
    summary_line,
)

PROP_PATH = "/Prop"
PROP_RADIUS = 0.018  # m
PROP_COLOR = (0.30, 0.50, 0.78)
# (frame, penetration in mm); negative = gap between sphere and skin
DEPTH_KEYS = ((1, -45.0), (10, 0.0), (15, 5.0), (24, 5.0), (29, 0.0), (34, -30.0), (48, -45.0))
PALM_PATCH_RADIUS = 0.015  # m, skin around the palm point that defines the palm normal
# SkinTouchColorAPI: lengths in m (the asset has metersPerUnit = 1), times in seconds
COLOR_CHANGE = {
    "contact_radius": 0.006,
    "surround_radius": 0.018,
    "hold_time": 0.2,
    "fade_time": 0.3,
    "return_time": 0.3,
    "peak_depth": 0.004,
}


def place_prop(hand: SkinnedHand, frames: np.ndarray, radius: float) -> np.ndarray:
    """Sphere centres per frame (world), pressing the palm by :data:`DEPTH_KEYS`."""
    palm_normal = hand.palm_normal_rest()
    palm_skin = SkinTracker(
        hand, hand.palm_centre_rest(), palm_normal, frames[0], PALM_PATCH_RADIUS
    )
    centres = []
    for frame, target in zip(frames, press_depths(DEPTH_KEYS, frames), strict=True):
        surface, normal = palm_skin.point(frame), palm_skin.normal(frame)
        points = hand.points(frame)

        def deepest(h, points=points, surface=surface, normal=normal):
            return sphere_penetration(points, surface + h * normal, radius).max()

        h = solve_offset(deepest, target, radius - target - 0.02, radius - target + 0.02)
        centre = surface + h * normal
        centres.append(centre)
    return np.array(centres)


def build(
    out_dir: Path, radius: float = PROP_RADIUS, color: bool = True
) -> tuple[Path, list[dict]]:
    """Write ``out_dir/hand_press.usda``; returns its path and the contact report."""
    skintouch.schemas.register()  # idempotent; importing skintouch already did it
    out_path = Path(out_dir) / "hand_press.usda"
    stage = new_scene(
        out_path,
        region_radius=0.02,
        recovery_time=0.3,
        comment="skintouch example: a sphere presses the palm of the generic hand",
    )
    if color:
        add_color_change(stage, **COLOR_CHANGE)
    hand = SkinnedHand(stage)
    frames = np.arange(stage.GetStartTimeCode(), stage.GetEndTimeCode() + 0.5)
    centres = place_prop(hand, frames, radius)

    add_sphere_prop(stage, PROP_PATH, radius, PROP_COLOR, frames, centres)
    stage.GetRootLayer().customLayerData = {
        "skintouch:example": "hand_press",
        "skintouch:pressDepthKeys": " ".join(f"{f}:{d:g}mm" for f, d in DEPTH_KEYS),
    }
    stage.Save()
    palm = hand.vertices_of(PALM_JOINTS)
    rows = measure_press(stage, hand, PROP_PATH, frames, press_depths(DEPTH_KEYS, frames), palm)
    return out_path, rows


def main(argv: list[str] | None = None) -> None:
    """Command line entry point."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("out_dir", type=Path, help="folder for hand_press.usda")
    parser.add_argument("--radius", type=float, default=PROP_RADIUS, help="sphere radius, m")
    parser.add_argument("--quiet", action="store_true", help="no per-frame report")
    parser.add_argument(
        "--no-color", action="store_true", help="leave out SkinTouchColorAPI (the dent only)"
    )
    args = parser.parse_args(argv)
    out_path, rows = build(args.out_dir, args.radius, color=not args.no_color)
    if not args.quiet:
        print_report(rows, "palm", "finger")
    print(summary_line(out_path, rows, "palm"))


if __name__ == "__main__":
    main()
