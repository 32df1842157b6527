"""Build the string example: the index fingertip presses a guitar string 3 mm deep.

``python examples/build_string_press.py OUT_DIR`` writes ``OUT_DIR/string_press.usda``:

* like ``fingertip_press.usda`` it sublayers ``assets/generic_hand/left_curl.usda``, makes
  ``/Hand/Geom`` elastic with the nail texture (``skintouch:regionRadius`` 0.012 m,
  ``skintouch:recoveryTime`` 0.3 s) and gives it the colour change;
* ``/String`` is a Capsule 1 mm thick and 60 mm long (a wound guitar string) with
  ``PhysicsCollisionAPI``, lying across the volar pad of the fingertip, square to the
  finger. It touches the skin at frame 12, is 3 mm into the pad (three times its own
  thickness) from frame 17 to 26 and is clear again by frame 36.

The string is thinner than the hand's faces there (about 4 mm across), so it lies between
vertices: no input vertex is ever more than a hair inside it, and the paper's per-vertex
contacts alone would not see the press at all. The report lists, per frame, the string's
depth below the pad and how deep the deepest input vertex is inside it.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
from pxr import Gf, Usd, UsdGeom, UsdPhysics

import skintouch

sys.path.insert(0, str(Path(__file__).resolve().parent))
from build_fingertip_press import frame_axes, pad_tracker
from hand_scene import SkinnedHand, add_color_change, new_scene, press_depths

STRING_PATH = "/String"
STRING_RADIUS = 0.0005  # m
STRING_LENGTH = 0.06  # m, the cylinder part
STRING_COLOR = (0.75, 0.72, 0.62)
# (frame, depth of the string's underside below the pad, mm); negative: a gap
DEPTH_KEYS = ((1, -20.0), (12, 0.0), (17, 3.0), (26, 3.0), (30, 0.0), (36, -15.0), (48, -20.0))
# SkinTouchColorAPI: lengths in m, times in seconds
COLOR_CHANGE = {
    "contact_radius": 0.003,
    "surround_radius": 0.008,
    "hold_time": 0.2,
    "fade_time": 0.3,
    "return_time": 0.3,
    "peak_depth": 0.003,
}


def string_depth(points: np.ndarray, centre: np.ndarray, across: np.ndarray) -> np.ndarray:
    """Signed depth of ``points`` into the string (axis through ``centre`` along the unit
    ``across``; the ends are far off the finger)."""
    offset = points - centre
    radial = offset - np.outer(offset @ across, across)
    return STRING_RADIUS - np.linalg.norm(radial, axis=1)


def build(out_dir: Path) -> tuple[Path, list[dict]]:
    """Write ``out_dir/string_press.usda``; returns its path and the per-frame report."""
    skintouch.schemas.register()
    out_path = Path(out_dir) / "string_press.usda"
    stage = new_scene(
        out_path,
        region_radius=0.012,
        recovery_time=0.3,
        comment="skintouch example: the index fingertip presses a guitar string",
    )
    add_color_change(stage, **COLOR_CHANGE)
    hand = SkinnedHand(stage)
    frames = np.arange(stage.GetStartTimeCode(), stage.GetEndTimeCode() + 0.5)
    pad, along = pad_tracker(hand, frames[0])

    string = UsdGeom.Capsule.Define(stage, STRING_PATH)
    string.CreateRadiusAttr(STRING_RADIUS)
    string.CreateHeightAttr(STRING_LENGTH)
    string.CreateAxisAttr(UsdGeom.Tokens.z)
    half = STRING_LENGTH / 2 + STRING_RADIUS
    string.CreateExtentAttr(
        [
            Gf.Vec3f(-STRING_RADIUS, -STRING_RADIUS, -half),
            Gf.Vec3f(*(STRING_RADIUS, STRING_RADIUS, half)),
        ]
    )
    string.CreateDisplayColorAttr([Gf.Vec3f(*STRING_COLOR)])
    UsdPhysics.CollisionAPI.Apply(string.GetPrim())
    translate = string.AddTranslateOp(UsdGeom.XformOp.PrecisionDouble)
    orient = string.AddOrientOp(UsdGeom.XformOp.PrecisionDouble)
    rows = []
    for frame, depth in zip(frames, press_depths(DEPTH_KEYS, frames), strict=True):
        surface, normal = pad.point(frame), pad.normal(frame)
        axes = frame_axes(normal, along)  # rows: along the finger, the pad normal, across
        centre = surface + normal * (STRING_RADIUS - depth)
        time = Usd.TimeCode(float(frame))
        translate.Set(Gf.Vec3d(*centre.tolist()), time)
        orient.Set(Gf.Matrix3d(*axes.reshape(-1).tolist()).ExtractRotation().GetQuat(), time)
        inside = string_depth(hand.points(frame), centre, axes[2]).max()
        rows.append({"frame": float(frame), "depth_mm": depth * 1e3, "vertex_mm": inside * 1e3})
    stage.GetRootLayer().customLayerData = {
        "skintouch:example": "string_press",
        "skintouch:pressDepthKeys": " ".join(f"{f}:{d:g}mm" for f, d in DEPTH_KEYS),
    }
    stage.Save()
    return out_path, rows


def main(argv: list[str] | None = None) -> None:
    """Command line entry point."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("out_dir", type=Path, help="folder for string_press.usda")
    parser.add_argument("--quiet", action="store_true", help="no per-frame report")
    args = parser.parse_args(argv)
    out_path, rows = build(args.out_dir)
    if not args.quiet:
        print(f"{'frame':>5} {'string mm':>9} {'deepest vertex in it, mm':>24}")
        for row in rows:
            if row["depth_mm"] > -1.0:
                print(f"{row['frame']:5.0f} {row['depth_mm']:9.2f} {row['vertex_mm']:24.3f}")
    deepest = max(r["vertex_mm"] for r in rows)
    where = f"{deepest:.2f} mm inside" if deepest > 0 else f"{-deepest:.2f} mm outside"
    print(f"wrote {out_path}: the string goes 3 mm into the pad; the deepest vertex is {where} it")


if __name__ == "__main__":
    main()
