"""Build the Cesium Man example: a ball presses into a walking character's chest.

``python examples/build_cesium_press.py OUT_DIR`` writes ``OUT_DIR/cesium_press.usda``,
a shot over a real third-party character, Cesium Man (``assets/cesium_man/``: donated by
Cesium for glTF testing, CC-BY 4.0; the USD working group's usdz conversion, used
unchanged; "Cesium" is a trademark of Cesium GS, Inc., used only to name the model, and
Cesium does not endorse skintouch):

* it sublayers ``assets/cesium_man/CesiumMan.usdz`` by a relative path (the scene stays
  portable) and restates the asset's stage metadata on its own root layer (metres, Y up,
  24 time codes a second, frames 1-48), since a stage reads those from its root layer
  only: without them the shot would be read in USD's fallback centimetres, at 1/100 scale;
* the character's mesh ``Cesium_Man_2`` gets ``SkinTouchElasticAPI`` with
  ``skintouch:regionRadius`` 0.06 m and ``skintouch:recoveryTime`` 0.3 s. His torso is
  coarse (5-9 cm between vertices), so the dent is the few vertices under the ball and
  the faces around them; their neighbours, at the edge of the region, move little;
* ``/Prop`` is a Sphere (radius 0.06 m) with ``PhysicsCollisionAPI``, moved by translate
  samples on every frame: while he walks in place it comes at his chest from the front,
  presses 30 mm into it over frames 10-34 (full depth 16-28) and withdraws by frame 40.

``--aim-height 0.64`` presses his lower belly instead, across the UV seam that runs round
his waist (three copies of one point meet there): skintouch welds them, so they dent as
one and the seam stays closed (the front of his chest has no seam). The tests build both.

He sways as he walks, so the pressed point and its normal are measured per frame on the
skinned points (usd-core UsdSkel, welded across the mesh's UV seams) and the sphere is
placed by bisection so that the deepest skinned vertex is inside it by exactly the
intended depth. The script prints that depth per frame, how many vertices are inside,
which joints they belong to (only the torso's) and the clearance to every other vertex
(his limbs). Building takes a few seconds.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
from pxr import Sdf, Usd, UsdGeom

import skintouch

sys.path.insert(0, str(Path(__file__).resolve().parent))
from hand_scene import (
    STAGE_METADATA,
    SkinnedMesh,
    SkinTracker,
    add_sphere_prop,
    measure_press,
    press_depths,
    print_report,
    relative_asset_path,
    solve_offset,
    sphere_penetration,
    summary_line,
)

HERE = Path(__file__).resolve().parent
ASSET = HERE / "assets" / "cesium_man" / "CesiumMan.usdz"
SKEL_ROOT_PATH = "/CesiumMan/Geom/Z_UP/Armature/Skeleton_torso_joint_1_3"
MESH_PATH = f"{SKEL_ROOT_PATH}/Cesium_Man_2"
SKELETON_PATH = f"{SKEL_ROOT_PATH}/Skeleton"
# The torso's joints (leaf names of the skeleton's joint paths): only their skin is pressed.
TORSO_JOINTS = ("Skeleton_torso_joint_1", "Skeleton_torso_joint_2", "torso_joint_3")
# Where the ball aims: this high (m, at frame 1, on the torso's middle line). The chest there
# is clear of the swinging arms (about 2 cm at worst) and of the big head's overhang (higher
# up the ball would touch it); the belly 4 cm above the seam round his waist, of the hands and
# thighs.
CHEST_HEIGHT = 0.94
BELLY_HEIGHT = 0.64
FORWARD = np.array([0.0, 0.0, 1.0])  # he faces +Z (world) as he walks in place
PROP_PATH = "/Prop"
PROP_RADIUS = 0.06  # m
PROP_COLOR = (0.30, 0.50, 0.78)
REGION_RADIUS = 0.06  # m, along the surface
RECOVERY_TIME = 0.3  # s
# (frame, penetration in mm); negative = gap between sphere and skin
DEPTH_KEYS = ((1, -60.0), (10, 0.0), (16, 30.0), (28, 30.0), (34, 0.0), (40, -40.0), (48, -60.0))
PATCH_RADIUS = 0.04  # m, skin around the pressed point that defines its normal


def leaf(joint: str) -> str:
    """A joint's own name, the last element of its path in ``skel:joints``."""
    return joint.rsplit("/", 1)[-1]


class CesiumMan(SkinnedMesh):
    """Cesium Man's mesh on a stage, evaluated per frame in world space."""

    def __init__(self, stage: Usd.Stage) -> None:
        super().__init__(stage, MESH_PATH, SKELETON_PATH)
        self.joint_names = [leaf(j) for j in self.joint_names]

    def torso_point(self, time: float, height: float) -> np.ndarray:
        """A point inside the torso: on its middle line, ``height`` above the ground."""
        middle = self.points(time)[self.vertices_of(TORSO_JOINTS)].mean(0)
        return np.array([middle[0], height, middle[2]])


def place_prop(
    man: CesiumMan, frames: np.ndarray, radius: float, height: float = CHEST_HEIGHT
) -> np.ndarray:
    """Sphere centres per frame (world), pressing the torso's front at ``height`` (m, at
    the first frame) by :data:`DEPTH_KEYS`."""
    origin = man.torso_point(frames[0], height)
    skin = SkinTracker(man, origin, FORWARD, frames[0], PATCH_RADIUS)
    centres = []
    for frame, target in zip(frames, press_depths(DEPTH_KEYS, frames), strict=True):
        surface, normal = skin.point(frame), skin.normal(frame)
        points = man.points(frame)

        def deepest(h, points=points, surface=surface, normal=normal):
            return sphere_penetration(points, surface + h * normal, radius).max()

        h = solve_offset(deepest, target, radius - target - 0.05, radius - target + 0.05)
        centres.append(surface + h * normal)
    return np.array(centres)


def new_shot(out_path: Path) -> Usd.Stage:
    """A new stage at ``out_path`` over the asset, the asset's stage metadata restated and
    the character's mesh elastic. Requires skintouch's schemas to be registered."""
    out_path.parent.mkdir(parents=True, exist_ok=True)
    asset = Sdf.Layer.FindOrOpen(str(ASSET))
    stage = Usd.Stage.CreateNew(str(out_path))
    root = stage.GetRootLayer()
    root.subLayerPaths.append(relative_asset_path(ASSET, out_path.parent))
    for key in STAGE_METADATA:
        if asset.pseudoRoot.HasInfo(key):
            root.pseudoRoot.SetInfo(key, asset.pseudoRoot.GetInfo(key))
    root.defaultPrim = asset.defaultPrim
    root.comment = (
        "skintouch example: a ball presses the torso of Cesium Man (donated by Cesium for"
        " glTF testing, CC-BY 4.0; see examples/assets/cesium_man/README.md)"
    )
    if UsdGeom.GetStageMetersPerUnit(stage) != 1.0 or UsdGeom.GetStageUpAxis(stage) != "Y":
        raise RuntimeError(f"{ASSET} no longer authors metres and Y up; update this script")

    prim = stage.GetPrimAtPath(MESH_PATH)
    if not prim.ApplyAPI("SkinTouchElasticAPI"):
        raise RuntimeError("SkinTouchElasticAPI is not registered; import skintouch first")
    prim.CreateAttribute("skintouch:regionRadius", Sdf.ValueTypeNames.Float).Set(REGION_RADIUS)
    prim.CreateAttribute("skintouch:recoveryTime", Sdf.ValueTypeNames.Float).Set(RECOVERY_TIME)
    return stage


def build(
    out_dir: Path, radius: float = PROP_RADIUS, aim_height: float = CHEST_HEIGHT
) -> tuple[Path, list[dict]]:
    """Write ``out_dir/cesium_press.usda``; returns its path and the contact report."""
    skintouch.schemas.register()  # idempotent; importing skintouch already did it
    out_path = Path(out_dir) / "cesium_press.usda"
    stage = new_shot(out_path)
    man = CesiumMan(stage)
    frames = np.arange(stage.GetStartTimeCode(), stage.GetEndTimeCode() + 0.5)
    centres = place_prop(man, frames, radius, aim_height)

    add_sphere_prop(stage, PROP_PATH, radius, PROP_COLOR, frames, centres)
    stage.GetRootLayer().customLayerData = {
        "skintouch:example": "cesium_press",
        "skintouch:pressDepthKeys": " ".join(f"{f}:{d:g}mm" for f, d in DEPTH_KEYS),
        "skintouch:aimHeight": aim_height,
        "skintouch:assetAttribution": (
            "Cesium Man, donated by Cesium for glTF testing, CC-BY 4.0"
            " (http://creativecommons.org/licenses/by/4.0/), unmodified"
        ),
    }
    stage.Save()
    torso = man.vertices_of(TORSO_JOINTS)
    rows = measure_press(stage, man, PROP_PATH, frames, press_depths(DEPTH_KEYS, frames), torso)
    return out_path, rows


def main(argv: list[str] | None = None) -> None:
    """Command line entry point."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("out_dir", type=Path, help="folder for cesium_press.usda")
    parser.add_argument("--radius", type=float, default=PROP_RADIUS, help="sphere radius, m")
    parser.add_argument(
        "--aim-height",
        type=float,
        default=CHEST_HEIGHT,
        help=f"m above the ground: {CHEST_HEIGHT} the chest, {BELLY_HEIGHT} the belly's seam",
    )
    parser.add_argument("--quiet", action="store_true", help="no per-frame report")
    args = parser.parse_args(argv)
    out_path, rows = build(args.out_dir, args.radius, args.aim_height)
    if not args.quiet:
        print_report(rows, "torso", "limb")
    print(summary_line(out_path, rows, "torso"))


if __name__ == "__main__":
    main()
