"""What usd-core itself says a stage holds, for tests to compare skintouch against (never our
own code): a mesh's points as UsdSkel skins them, in world space."""

from __future__ import annotations

import numpy as np
from pxr import Usd, UsdGeom, UsdSkel, Vt


def usdskel_world_points(stage: Usd.Stage, mesh_path: str, time: float) -> np.ndarray:
    """The points of the mesh at ``mesh_path`` at ``time`` as usd-core's UsdSkel skins them
    (its SkelRoot's one binding), in world space (float64)."""
    cache = UsdSkel.Cache()
    root = UsdSkel.Root.Find(stage.GetPrimAtPath(mesh_path))
    cache.Populate(root, Usd.PrimDefaultPredicate)
    (binding,) = cache.ComputeSkelBindings(root, Usd.PrimDefaultPredicate)
    skel_query = cache.GetSkelQuery(binding.GetSkeleton())
    (skinning,) = binding.GetSkinningTargets()
    points = Vt.Vec3fArray(UsdGeom.Mesh(stage.GetPrimAtPath(mesh_path)).GetPointsAttr().Get())
    assert skinning.ComputeSkinnedPoints(skel_query.ComputeSkinningTransforms(time), points, time)
    skeleton = UsdGeom.Imageable(binding.GetSkeleton().GetPrim())
    m = np.asarray(skeleton.ComputeLocalToWorldTransform(time))
    return np.asarray(points, np.float64) @ m[:3, :3] + m[3, :3]
