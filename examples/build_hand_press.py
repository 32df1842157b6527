"""Build the palm-press example: a sphere presses into the palm while the hand animates.

``python examples/build_hand_press.py OUT_DIR`` writes ``OUT_DIR/hand_press.usda``:

* it sublayers ``assets/generic_hand/left_curl.usda`` by a relative path (the scene stays
  portable) and copies its stage metadata (metres, Y up, 24 fps, frames 1-48);
* ``/Hand/Geom`` gets ``SkinTouchElasticAPI`` with the nail texture
  (``hand_elasticity.png``), ``skintouch:regionRadius`` 0.02 m and
  ``skintouch:recoveryTime`` 0.3 s;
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
from pxr import Gf, Usd, UsdGeom, UsdPhysics

import skintouch

sys.path.insert(0, str(Path(__file__).resolve().parent))
from hand_scene import (  # noqa: E402
    PALM_JOINTS,
    SkinnedHand,
    monotone_cubic,
    new_scene,
    ray_cast,
    solve_offset,
    sphere_penetration,
)

PROP_PATH = "/Prop"
PROP_RADIUS = 0.018  # m
PROP_COLOR = (0.30, 0.50, 0.78)
# (frame, penetration in mm); negative = gap between sphere and skin
DEPTH_KEYS = ((1, -45.0), (10, 0.0), (15, 5.0), (24, 5.0), (29, 0.0), (34, -30.0), (48, -45.0))
PALM_PATCH_RADIUS = 0.015  # m, skin around the palm point that defines the palm normal
PALM_PATCH_MIN_DOT = 0.5  # rest normal . palm normal, for that patch


class PalmTracker:
    """A point on the palm skin and the palm normal, followed through the animation.

    At rest, a ray from OpenXR's palm joint along the palm normal finds the volar skin;
    the hit triangle and barycentrics then give the same skin point on every frame's
    skinned points, and the normal is the mean vertex normal of the skin within
    ``PALM_PATCH_RADIUS`` of it that faces the palm side.
    """

    def __init__(self, hand: SkinnedHand, rest_time: float) -> None:
        self.hand = hand
        normal = hand.palm_normal_rest()
        hit = ray_cast(hand.points(rest_time), hand.tris, hand.palm_centre_rest(), normal)
        if hit is None:
            raise RuntimeError("no palm skin in front of the palm joint")
        _, tri, bary = hit
        self.corners, self.bary = hand.tris[tri], bary
        rest = hand.points(rest_time)
        near = np.linalg.norm(rest - self.point(rest_time), axis=1) < PALM_PATCH_RADIUS
        facing = hand.normals(rest_time) @ normal > PALM_PATCH_MIN_DOT
        self.patch = np.nonzero(near & facing)[0]

    def point(self, time: float) -> np.ndarray:
        """The tracked palm skin point at ``time``."""
        return self.bary @ self.hand.points(time)[self.corners]

    def normal(self, time: float) -> np.ndarray:
        """The palm's unit normal (volar side) at ``time``."""
        n = self.hand.normals(time)[self.patch].sum(0)
        return n / np.linalg.norm(n)


def place_prop(hand: SkinnedHand, frames: np.ndarray, radius: float):
    """Sphere centres per frame, and a per-frame report of the resulting contact."""
    palm_skin = PalmTracker(hand, frames[0])
    palm = hand.vertices_of(PALM_JOINTS)
    target = monotone_cubic([k[0] for k in DEPTH_KEYS], [k[1] for k in DEPTH_KEYS], frames)
    target *= 1e-3
    centres, rows = [], []
    for frame, depth in zip(frames, target, strict=True):
        surface, normal = palm_skin.point(frame), palm_skin.normal(frame)
        points = hand.points(frame)

        def deepest(h, points=points, surface=surface, normal=normal):
            return sphere_penetration(points, surface + h * normal, radius).max()

        h = solve_offset(deepest, depth, radius - depth - 0.02, radius - depth + 0.02)
        centre = surface + h * normal
        pen = sphere_penetration(points, centre, radius)
        inside = pen > 0
        joints = sorted({hand.joint_names[j] for j in hand.dominant[inside]})
        rows.append(
            {
                "frame": frame,
                "target_mm": depth * 1e3,
                "max_depth_mm": pen.max() * 1e3,
                "inside": int(inside.sum()),
                "only_palm": bool(np.all(palm[inside])),
                "clearance_mm": -pen[~palm].max() * 1e3,
                "joints": joints,
            }
        )
        centres.append(centre)
    return np.array(centres), rows


def print_report(rows: list[dict]) -> None:
    """The per-frame contact table."""
    print("frame  target  max depth  inside  only palm  finger clearance  joints inside")
    for r in rows:
        print(
            f"{r['frame']:5.0f}  {r['target_mm']:6.2f}  {r['max_depth_mm']:9.3f}  "
            f"{r['inside']:6d}  {('yes' if r['only_palm'] else 'NO'):>9}  "
            f"{r['clearance_mm']:13.1f} mm  {', '.join(r['joints'])}"
        )


def build(out_dir: Path, radius: float = PROP_RADIUS) -> tuple[Path, list[dict]]:
    """Write ``out_dir/hand_press.usda``; returns its path and the contact report."""
    skintouch.schemas.register()  # idempotent; importing skintouch already did it
    out_path = Path(out_dir) / "hand_press.usda"
    stage = new_scene(
        out_path,
        region_radius=0.02,
        recovery_time=0.3,
        comment="skintouch example: a sphere presses the palm of the generic hand",
    )
    hand = SkinnedHand(stage)
    frames = np.arange(stage.GetStartTimeCode(), stage.GetEndTimeCode() + 0.5)
    centres, rows = place_prop(hand, frames, radius)

    sphere = UsdGeom.Sphere.Define(stage, PROP_PATH)
    sphere.CreateRadiusAttr(radius)
    sphere.CreateExtentAttr([Gf.Vec3f(-radius), Gf.Vec3f(radius)])
    sphere.CreateDisplayColorAttr([Gf.Vec3f(*PROP_COLOR)])
    UsdPhysics.CollisionAPI.Apply(sphere.GetPrim())
    translate = sphere.AddTranslateOp(UsdGeom.XformOp.PrecisionDouble)
    for frame, centre in zip(frames, centres, strict=True):
        translate.Set(Gf.Vec3d(*centre.tolist()), Usd.TimeCode(float(frame)))
    stage.GetRootLayer().customLayerData = {
        "skintouch:example": "hand_press",
        "skintouch:pressDepthKeys": " ".join(f"{f}:{d:g}mm" for f, d in DEPTH_KEYS),
    }
    stage.Save()
    return out_path, rows


def main(argv: list[str] | None = None) -> None:
    """Command line entry point."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("out_dir", type=Path, help="folder for hand_press.usda")
    parser.add_argument("--radius", type=float, default=PROP_RADIUS, help="sphere radius, m")
    parser.add_argument("--quiet", action="store_true", help="no per-frame report")
    args = parser.parse_args(argv)
    out_path, rows = build(args.out_dir, args.radius)
    if not args.quiet:
        print_report(rows)
    pressed = [r for r in rows if r["inside"]]
    print(
        f"wrote {out_path}: contact on frames {pressed[0]['frame']:g}-{pressed[-1]['frame']:g}, "
        f"max depth {max(r['max_depth_mm'] for r in rows):.2f} mm, "
        f"only palm vertices inside: {all(r['only_palm'] for r in rows)}"
    )


if __name__ == "__main__":
    main()
