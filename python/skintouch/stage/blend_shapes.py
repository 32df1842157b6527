"""Blend shapes: UsdSkel's ``BlendShape`` targets of one skinned mesh, applied as usd-core's own
``UsdSkel.BakeSkinning`` applies them, before any joint skinning (:class:`_BlendShapes`).

At a time code: the bound ``SkelAnimation``'s ``blendShapeWeights`` (in its ``blendShapes``
order), remapped to the mesh's ``skel:blendShapes`` order, resolved into sub-shape weights
(the inbetweens), and the weighted offsets added to the mesh-local points, all by usd-core's
``UsdSkel.BlendShapeQuery``. Like ``BakeSkinning``, nothing is applied when the skeleton has
no animation with authored weights, or the mesh's targets hold no point offsets.
"""

from __future__ import annotations

import numpy as np
from pxr import Sdf, Tf, Usd, UsdSkel, Vt

from skintouch.errors import GeometryError, usd_problem


class _BlendShapes:
    """The blend shapes of one mesh (``skel:blendShapes`` / ``skel:blendShapeTargets``),
    their point indices and sub-shape offsets read once; :meth:`apply` deforms points."""

    def __init__(
        self,
        path: Sdf.Path,
        skinning_query: UsdSkel.SkinningQuery,
        anim_query: UsdSkel.AnimQuery,
        query: UsdSkel.BlendShapeQuery,
        offsets: list[Vt.Vec3fArray],
        num_points: int,
    ) -> None:
        self._path = path
        self._anim_query = anim_query
        self._mapper = skinning_query.GetBlendShapeMapper()
        self._query = query
        self._offsets = offsets
        self._point_indices = query.ComputeBlendShapePointIndices()
        self._check_point_indices(num_points)

    @classmethod
    def find(
        cls,
        skinning_query: UsdSkel.SkinningQuery,
        skel_query: UsdSkel.SkeletonQuery,
        num_points: int,
    ) -> _BlendShapes | None:
        """The mesh's blend shapes when ``BakeSkinning`` would apply them, else None."""
        if not skinning_query.HasBlendShapes():
            return None
        anim_query = skel_query.GetAnimQuery()
        if not anim_query:
            return None
        weights = anim_query.GetPrim().GetAttribute(UsdSkel.Tokens.blendShapeWeights)
        if not weights or not weights.HasAuthoredValue():
            return None
        prim = skinning_query.GetPrim()
        query = UsdSkel.BlendShapeQuery(UsdSkel.BindingAPI(prim))
        offsets = query.ComputeSubShapePointOffsets()
        if not any(len(o) for o in offsets):
            return None
        return cls(prim.GetPath(), skinning_query, anim_query, query, offsets, num_points)

    def _check_point_indices(self, num_points: int) -> None:
        """GeometryError naming the BlendShape whose ``pointIndices`` leave the mesh."""
        for k, indices in enumerate(self._point_indices):
            values = np.asarray(indices, dtype=np.int64)
            if values.size and (values.min() < 0 or values.max() >= num_points):
                shape = self._query.GetBlendShape(k).GetPrim().GetPath()
                raise GeometryError(
                    f"{shape}: pointIndices must be in [0, {num_points - 1}] (the points of "
                    f"{self._path}); found values in [{int(values.min())}, {int(values.max())}]"
                )

    def with_normal_offsets(self) -> list[str]:
        """The paths of the blend shapes that author ``normalOffsets`` (not applied)."""
        shapes = (self._query.GetBlendShape(k) for k in range(self._query.GetNumBlendShapes()))
        return [
            str(shape.GetPrim().GetPath())
            for shape in shapes
            if shape.GetNormalOffsetsAttr().HasAuthoredValue()
        ]

    def offset_rows(self, num_points: int) -> np.ndarray:
        """Each point's offset in every sub-shape (each blend shape and its inbetweens), as
        one row (N, 3 x sub-shapes), float64: points with equal rows move alike."""
        rows = np.zeros((num_points, 3 * len(self._offsets)))
        for k, offsets in enumerate(self._offsets):
            values = np.asarray(offsets, dtype=np.float64).reshape(-1, 3)
            indices = self._point_indices[self._query.GetBlendShapeIndex(k)]
            if not len(values):  # the null sub-shape UsdSkel keeps at weight 0
                continue
            if len(indices):
                rows[np.asarray(indices, dtype=np.int64), 3 * k : 3 * k + 3] = values
            elif len(values) == num_points:
                rows[:, 3 * k : 3 * k + 3] = values
        return rows

    def apply(self, points: Vt.Vec3fArray, time: Usd.TimeCode) -> None:
        """Add the blend shapes' weighted offsets at ``time`` to mesh-local ``points`` (in
        place). No weights at ``time``: the points are left as they are, as ``BakeSkinning``
        leaves them."""
        anim = self._anim_query.GetPrim().GetPath()
        try:
            weights = self._anim_query.ComputeBlendShapeWeights(time)
            if weights is None:
                return
            weights = self._mapper.Remap(weights)
            sub_weights, shape_indices, sub_indices = self._query.ComputeSubShapeWeights(weights)
            deformed = self._query.ComputeDeformedPoints(
                sub_weights,
                shape_indices,
                sub_indices,
                self._point_indices,
                self._offsets,
                points,
            )
        except Tf.ErrorException as error:
            deformed, problem = False, f" ({usd_problem(error)})"
        else:
            problem = ""
        if not deformed:
            raise GeometryError(
                f"{self._path}: UsdSkel could not apply its blend shapes at time {time}"
                f"{problem}; check {anim}.blendShapeWeights against its blendShapes, and the "
                "offsets of the skel:blendShapeTargets against their pointIndices"
            )
