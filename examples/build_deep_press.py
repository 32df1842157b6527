"""Build the deep-press example: a ball sinks right through a soft, finger-thick pad.

``python examples/build_deep_press.py OUT_DIR`` writes ``OUT_DIR/deep_press.usda`` (default
prim ``/World``):

* ``/World/Pad``: a closed ellipsoid Mesh 40 mm long, 14 mm thick and 30 mm wide with
  ``SkinTouchElasticAPI`` (K = 1, ``skintouch:regionRadius`` 12 mm);
* ``/World/Ball``: an 8 mm Sphere with ``PhysicsCollisionAPI`` that comes down on the pad's
  middle, sinks 16 mm (2 mm past the pad's underside) over frames 10-20, holds until frame 26
  and lifts clear by frame 36.

No skin may be pushed out through the far side: each side the ball presses gives at most
0.45 of the thickness there, and the run reports the rest as residual penetration.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
from pxr import Gf, Sdf, Usd, UsdGeom, UsdPhysics

import skintouch

sys.path.insert(0, str(Path(__file__).resolve().parent))
from build_soft_ball_press import ball_mesh

SIZE = (0.040, 0.014, 0.030)  # m: length (X), thickness (Y), width (Z)
BALL_RADIUS = 0.008
# (frame, depth of the ball's bottom below the pad's top, mm)
DEPTH_KEYS = ((1, -15.0), (10, 0.0), (20, 16.0), (26, 16.0), (36, -15.0), (48, -15.0))


def build(out_dir: Path) -> Path:
    """Write ``out_dir/deep_press.usda``; returns its path."""
    skintouch.schemas.register()
    out_path = Path(out_dir) / "deep_press.usda"
    out_path.parent.mkdir(parents=True, exist_ok=True)
    stage = Usd.Stage.CreateNew(str(out_path))
    stage.SetTimeCodesPerSecond(24)
    stage.SetFramesPerSecond(24)
    stage.SetStartTimeCode(1)
    stage.SetEndTimeCode(48)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    stage.GetRootLayer().comment = "skintouch example: a ball sinks through a finger-thick pad"

    world = UsdGeom.Xform.Define(stage, "/World")
    stage.SetDefaultPrim(world.GetPrim())
    pad = ball_mesh(stage, "/World/Pad", 1.0, rings=32)
    pad.AddScaleOp().Set(Gf.Vec3f(*(s / 2 for s in SIZE)))
    pad.CreateDisplayColorAttr([Gf.Vec3f(0.93, 0.75, 0.65)])
    prim = pad.GetPrim()
    if not prim.ApplyAPI("SkinTouchElasticAPI"):
        raise RuntimeError("SkinTouchElasticAPI is not registered; import skintouch first")
    prim.CreateAttribute("skintouch:elasticity", Sdf.ValueTypeNames.Float).Set(1.0)
    prim.CreateAttribute("skintouch:regionRadius", Sdf.ValueTypeNames.Float).Set(0.012)
    prim.CreateAttribute("skintouch:recoveryTime", Sdf.ValueTypeNames.Float).Set(0.3)

    ball = UsdGeom.Sphere.Define(stage, "/World/Ball")
    ball.CreateRadiusAttr(BALL_RADIUS)
    ball.CreateExtentAttr([Gf.Vec3f(-BALL_RADIUS), Gf.Vec3f(BALL_RADIUS)])
    ball.CreateDisplayColorAttr([Gf.Vec3f(0.85, 0.62, 0.25)])
    UsdPhysics.CollisionAPI.Apply(ball.GetPrim())
    translate = ball.AddTranslateOp(UsdGeom.XformOp.PrecisionDouble)
    frames, depths = zip(*DEPTH_KEYS, strict=True)
    top = SIZE[1] / 2
    for frame in range(1, 49):
        depth = float(np.interp(frame, frames, depths)) / 1000.0
        translate.Set(Gf.Vec3d(0.0, top - depth + BALL_RADIUS, 0.0), Usd.TimeCode(frame))
    stage.GetRootLayer().customLayerData = {"skintouch:example": "deep_press"}
    stage.Save()
    return out_path


def main(argv: list[str] | None = None) -> None:
    """Command line entry point."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("out_dir", type=Path, help="folder for deep_press.usda")
    args = parser.parse_args(argv)
    print(f"wrote {build(args.out_dir)}")


if __name__ == "__main__":
    main()
