"""Reading the shot: discovery, parameters and per-frame evaluation of the input stage.

This module owns everything skintouch reads from USD. :class:`Shot` opens the input stage
(never saving or editing it), finds every ``Mesh`` with ``SkinTouchElasticAPI``
(:class:`ElasticMesh`) and every ``Gprim`` with ``PhysicsCollisionAPI`` (:class:`Collider`),
reads and validates their parameters once, and evaluates them per time code:

- posed points in world space, skinned by usd-core's own ``UsdSkel`` (``ElasticMesh.points_world``);
- collider poses (``Collider.to_world``) and, for mesh colliders, their points (``points_local``).

Spaces and units: "world" is the stage's world space, in stage units (``meters_per_unit`` metres
each); "local" is a prim's own space. Matrices are float64 (4, 4) in USD's row-vector convention
(a point ``p`` maps to ``[p, 1] @ M``), as ``numpy.asarray(Gf.Matrix4d)`` gives them. Times are
USD time codes unless a name says ``seconds``. Per-vertex work is numpy only, never Python loops.

A stage authored without the skintouch plugin is read the same way: unauthored attributes fall
back to the documented defaults defined here.
"""

from __future__ import annotations

import logging
import math
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pxr import Sdf, Tf, Usd, UsdGeom, UsdPhysics, UsdSkel, Vt

from skintouch import _engine, schemas
from skintouch.errors import GeometryError, SchemaError, StageError, TextureError, usd_problem

__all__ = [
    "DEFAULT_RECOVERY_TIME_S",
    "DEFAULT_REGION_RADIUS_M",
    "Collider",
    "ColorParams",
    "ElasticMesh",
    "ElasticParams",
    "Shot",
]

logger = logging.getLogger("skintouch")

DEFAULT_REGION_RADIUS_M = 0.02
"""Fallback ``skintouch:regionRadius`` in metres, converted with the stage's metersPerUnit."""
DEFAULT_RECOVERY_TIME_S = 0.4
"""Fallback ``skintouch:recoveryTime`` in seconds."""
DEFAULT_ELASTICITY = 1.0
DEFAULT_UV_PRIMVAR = "st"
DEFAULT_INTERSECTION_SCALE = 1.0
REGION_MODES = ("geodesic", "joint", "subset")
CONTACT_MODES = ("push", "slide")
REGION_SUBSET_FAMILY = "skintouch:region"

# SkinTouchColorAPI fallbacks (see usd_schemas/schema.usda for the physiology behind them).
DEFAULT_CONTACT_RADIUS_M = 0.003
DEFAULT_SURROUND_RADIUS_M = 0.012
DEFAULT_PEAK_DEPTH_M = 0.003
DEFAULT_HOLD_TIME_S = 0.3
DEFAULT_FADE_TIME_S = 1.2
DEFAULT_RETURN_TIME_S = 3.0
_COLOR_TEXTURES = ("skintouch:baseTexture", "skintouch:contactTexture", "skintouch:surroundTexture")

_ELASTIC_API = schemas.ELASTIC_API
_ATTR_ELASTICITY = "skintouch:elasticity"
_ATTR_TEXTURE = "skintouch:elasticityTexture"
_PRIMVAR_ELASTICITY = "skintouch:elasticity"  # primvars:skintouch:elasticity
_ATTR_UV_PRIMVAR = "skintouch:uvPrimvar"
_ATTR_REGION_RADIUS = "skintouch:regionRadius"
_ATTR_REGION_MODE = "skintouch:regionMode"
_ATTR_RECOVERY_TIME = "skintouch:recoveryTime"
_ATTR_CONTACT_MODE = "skintouch:contactMode"
_ATTR_INTERSECTION_SCALE = "skintouch:intersectionScale"
_ATTR_MAX_DEPTH = "skintouch:maxDepth"
_FILTERED_PAIRS_REL = "physics:filteredPairs"

_PER_POINT_INTERPOLATIONS = (UsdGeom.Tokens.vertex, UsdGeom.Tokens.varying)
_K_TOLERANCE = 1e-6  # authored per-vertex K may stray this far outside [0, 1] before clipping

# Values that do not vary per frame (parameters, topology, UVs) are read at the earliest time:
# the default value if there is one, else the first time sample.
_STATIC_TIME = Usd.TimeCode.EarliestTime()

_Warn = Callable[[str], None]


@dataclass(frozen=True)
class ElasticParams:
    """The uniform parameters of one elastic mesh (``SkinTouchElasticAPI``), validated."""

    elasticity: float
    """Uniform K in [0, 1] (``skintouch:elasticity``, default 1.0); multiplies per-vertex K."""
    region_radius_world: float
    """Spread of the spring response along the surface, stage units (default 0.02 m)."""
    region_mode: str
    """``"geodesic"`` | ``"joint"`` | ``"subset"`` (default ``"geodesic"``)."""
    recovery_time_seconds: float
    """Seconds to return to the input shape after contact ends (default 0.4)."""
    contact_mode: str
    """``"push"`` | ``"slide"`` (default ``"push"``)."""
    intersection_scale: float
    """Scale of the penetration depth pushed out (default 1.0)."""
    uv_primvar: str
    """Texture-coordinate primvar name without ``primvars:`` (default ``"st"``)."""
    max_depth_world: float | None = None
    """The deepest a contact may dent the skin, stage units; None: no cap (default)."""


@dataclass(frozen=True)
class ColorParams:
    """The colour change of one mesh (``SkinTouchColorAPI``), validated.

    Textures are resolved file paths; lengths are stage units, times seconds."""

    base_texture: str
    contact_texture: str
    surround_texture: str
    contact_radius_world: float
    """Reach of the contact colour along the surface (default 0.003 m)."""
    surround_radius_world: float
    """Reach of the surround colour along the surface (default 0.012 m)."""
    peak_depth_world: float
    """Press depth at full strength (default 0.003 m)."""
    hold_seconds: float
    """Contact colour held after release (default 0.3)."""
    fade_seconds: float
    """Contact to surround colour (default 1.2)."""
    return_seconds: float
    """Surround to base colour (default 3.0)."""


# --- small helpers --------------------------------------------------------------------------


def _matrix(m: object) -> np.ndarray:
    """A Gf.Matrix4d as float64 (4, 4), row-vector convention."""
    return np.array(m, dtype=np.float64).reshape(4, 4)


def _transform_points(points: np.ndarray, matrix: np.ndarray) -> np.ndarray:
    """``[p, 1] @ M`` for each row of ``points`` (N, 3), in float64."""
    p = np.asarray(points, dtype=np.float64)
    return p @ matrix[:3, :3] + matrix[3, :3]


def _local_to_world(prim: Usd.Prim, time: Usd.TimeCode) -> np.ndarray:
    """The prim's local-to-world matrix at ``time``, float64 (4, 4)."""
    return _matrix(UsdGeom.Imageable(prim).ComputeLocalToWorldTransform(time))


def _authored_value(prim: Usd.Prim, name: str) -> object | None:
    """The attribute's authored value (default or earliest sample), or None when unauthored.

    Schema fallbacks are deliberately ignored: the stage may be read without our plugin, so the
    callers apply the documented defaults themselves, and both cases behave the same.
    """
    attr = prim.GetAttribute(name)
    if not attr or not attr.HasAuthoredValue():
        return None
    return attr.Get(_STATIC_TIME)


def _max_intersection_scale() -> float:
    """The largest ``skintouch:intersectionScale`` the engine accepts."""
    from skintouch import _engine

    return _engine.MAX_INTERSECTION_SCALE


def _read_float(prim: Usd.Prim, name: str, default: float, maximum: float = math.inf) -> float:
    """A finite float attribute in [0, maximum]; errors name the prim, attribute and range."""
    rule = ">= 0" if maximum == math.inf else f"in [0, {maximum:g}]"
    value = _authored_value(prim, name)
    if value is None:
        return default
    try:
        number = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise SchemaError(f"{prim.GetPath()}: {name} is {value!r}; author a float {rule}") from None
    if not (math.isfinite(number) and 0.0 <= number <= maximum):
        raise SchemaError(f"{prim.GetPath()}: {name} is {number!r}; use a finite value {rule}")
    return number


def _read_token(prim: Usd.Prim, name: str, default: str, allowed: tuple[str, ...]) -> str:
    """A token attribute among ``allowed``."""
    value = _authored_value(prim, name)
    if value is None:
        return default
    if value not in allowed:
        choices = ", ".join(f"'{a}'" for a in allowed[:-1]) + f" or '{allowed[-1]}'"
        raise SchemaError(f"{prim.GetPath()}: {name} is '{value}'; use {choices}")
    return str(value)


def _read_uv_primvar_name(prim: Usd.Prim) -> str:
    value = _authored_value(prim, _ATTR_UV_PRIMVAR)
    if value is None:
        return DEFAULT_UV_PRIMVAR
    name = str(value).removeprefix("primvars:")
    if not name:
        raise SchemaError(
            f"{prim.GetPath()}: {_ATTR_UV_PRIMVAR} is empty; name a texture-coordinate "
            f"primvar such as '{DEFAULT_UV_PRIMVAR}'"
        )
    return name


def _read_elastic_params(prim: Usd.Prim, meters_per_unit: float) -> ElasticParams:
    """Read and validate the uniform ``SkinTouchElasticAPI`` attributes of ``prim``.

    Unauthored attributes take the documented defaults; the region radius falls back to
    ``DEFAULT_REGION_RADIUS_M / meters_per_unit`` stage units.
    """
    return ElasticParams(
        elasticity=_read_float(prim, _ATTR_ELASTICITY, DEFAULT_ELASTICITY, maximum=1.0),
        region_radius_world=_read_float(
            prim, _ATTR_REGION_RADIUS, DEFAULT_REGION_RADIUS_M / meters_per_unit
        ),
        region_mode=_read_token(prim, _ATTR_REGION_MODE, REGION_MODES[0], REGION_MODES),
        recovery_time_seconds=_read_float(prim, _ATTR_RECOVERY_TIME, DEFAULT_RECOVERY_TIME_S),
        contact_mode=_read_token(prim, _ATTR_CONTACT_MODE, CONTACT_MODES[0], CONTACT_MODES),
        intersection_scale=_read_float(
            prim,
            _ATTR_INTERSECTION_SCALE,
            DEFAULT_INTERSECTION_SCALE,
            maximum=_max_intersection_scale(),
        ),
        uv_primvar=_read_uv_primvar_name(prim),
        max_depth_world=_read_float(prim, _ATTR_MAX_DEPTH, 0.0) or None,
    )


def _read_color_params(prim: Usd.Prim, meters_per_unit: float) -> ColorParams | None:
    """``SkinTouchColorAPI`` of ``prim``, validated, or None when it is not applied."""
    if not schemas.has_api(prim, schemas.COLOR_API):
        return None
    textures = []
    for name in _COLOR_TEXTURES:
        texture = _texture_path(prim, name)
        if texture is None:
            raise TextureError(
                f"{prim.GetPath()}: {schemas.COLOR_API} is applied but {name} is not set; "
                "author the base, contact and surround textures (or remove the API)"
            )
        textures.append(texture)
    metres = 1.0 / meters_per_unit
    return ColorParams(
        base_texture=textures[0],
        contact_texture=textures[1],
        surround_texture=textures[2],
        contact_radius_world=_read_float(
            prim, "skintouch:contactRadius", DEFAULT_CONTACT_RADIUS_M * metres
        ),
        surround_radius_world=_read_float(
            prim, "skintouch:surroundRadius", DEFAULT_SURROUND_RADIUS_M * metres
        ),
        peak_depth_world=_read_float(prim, "skintouch:peakDepth", DEFAULT_PEAK_DEPTH_M * metres),
        hold_seconds=_read_float(prim, "skintouch:holdTime", DEFAULT_HOLD_TIME_S),
        fade_seconds=_read_float(prim, "skintouch:fadeTime", DEFAULT_FADE_TIME_S),
        return_seconds=_read_float(prim, "skintouch:returnTime", DEFAULT_RETURN_TIME_S),
    )


def _filtered_paths(prim: Usd.Prim) -> frozenset[Sdf.Path]:
    """Targets of ``physics:filteredPairs`` on ``prim`` (PhysicsFilteredPairsAPI), if any."""
    rel = prim.GetRelationship(_FILTERED_PAIRS_REL)
    if not rel:
        return frozenset()
    return frozenset(rel.GetForwardedTargets())


def _names(filtered: frozenset[Sdf.Path], path: Sdf.Path) -> bool:
    """Whether a filtered-pairs target is ``path`` or one of its ancestors (e.g. a body)."""
    return any(path.HasPrefix(target) for target in filtered)


def _filtered(
    a: Sdf.Path, a_filtered: frozenset[Sdf.Path], b: Sdf.Path, b_filtered: frozenset[Sdf.Path]
) -> bool:
    """Whether ``physics:filteredPairs`` on either of two prims names the other."""
    return _names(a_filtered, b) or _names(b_filtered, a)


# --- mesh geometry ---------------------------------------------------------------------------


@dataclass(frozen=True)
class _Topology:
    """Validated topology of one Mesh prim."""

    face_vertex_counts: np.ndarray  # int32 (F,)
    face_vertex_indices: np.ndarray  # int32 (sum of counts,)
    num_points: int
    left_handed: bool


def _read_topology(mesh: UsdGeom.Mesh) -> _Topology:
    """Read and check a mesh's faces and point count (GeometryError naming the prim)."""
    path = mesh.GetPath()
    counts = np.asarray(mesh.GetFaceVertexCountsAttr().Get(_STATIC_TIME) or [], dtype=np.int64)
    indices = np.asarray(mesh.GetFaceVertexIndicesAttr().Get(_STATIC_TIME) or [], dtype=np.int64)
    points = mesh.GetPointsAttr().Get(_STATIC_TIME)
    num_points = 0 if points is None else len(points)
    if num_points == 0 or counts.size == 0:
        raise GeometryError(
            f"{path}: the mesh is empty ({num_points} points, {counts.size} faces); "
            "author points, faceVertexCounts and faceVertexIndices"
        )
    if np.any(counts < 3) or int(counts.sum()) != indices.size:
        raise GeometryError(
            f"{path}: faceVertexCounts (sum {int(counts.sum())}, smallest {int(counts.min())}) "
            f"does not match faceVertexIndices ({indices.size} entries); every face needs "
            "at least 3 vertices and the counts must sum to the number of indices"
        )
    if indices.min() < 0 or indices.max() >= num_points:
        raise GeometryError(
            f"{path}: faceVertexIndices has values in [{int(indices.min())}, "
            f"{int(indices.max())}] but the mesh has {num_points} points; "
            f"indices must be in [0, {num_points - 1}]"
        )
    _check_points(path, np.asarray(points, dtype=np.float32), num_points, _STATIC_TIME)
    orientation = mesh.GetOrientationAttr().Get(_STATIC_TIME)
    return _Topology(
        face_vertex_counts=counts.astype(np.int32),
        face_vertex_indices=indices.astype(np.int32),
        num_points=num_points,
        left_handed=orientation == UsdGeom.Tokens.leftHanded,
    )


def _check_winding(mesh: UsdGeom.Mesh, topology: _Topology, warn: _Warn) -> None:
    """GeometryError for a closed mesh whose faces wind inward (its normals point in, so every
    contact would push the skin the wrong way); a warning for faces wound against their
    neighbours (an edge both faces run the same way)."""
    counts = topology.face_vertex_counts.astype(np.int64)
    indices = topology.face_vertex_indices.astype(np.int64)
    n = topology.num_points
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    face = np.repeat(np.arange(counts.size), counts)
    position = np.arange(indices.size)
    ends = starts[face] + counts[face]
    following = indices[np.where(position + 1 < ends, position + 1, starts[face])]
    directed, uses = np.unique(indices * n + following, return_counts=True)
    against = int((uses > 1).sum())
    path = mesh.GetPath()
    if against:
        warn(
            f"{path}: {against} edge{'s are' if against > 1 else ' is'} shared by faces wound the"
            " same way round (some faces are flipped against their neighbours); skin there can be"
            " pushed the wrong way by a contact, so fix the winding"
        )
        return
    low, high = np.minimum(directed // n, directed % n), np.maximum(directed // n, directed % n)
    _, sides = np.unique(low * n + high, return_counts=True)
    if not np.all(sides == 2):
        return  # open: no inside to check
    points = np.asarray(mesh.GetPointsAttr().Get(_STATIC_TIME), dtype=np.float64)
    corner = position - starts[face]
    fan = (corner >= 1) & (corner <= counts[face] - 2)
    a, b, c = points[indices[starts[face[fan]]]], points[indices[fan]], points[following[fan]]
    volume = float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum()) / 6.0
    if topology.left_handed:
        volume = -volume
    if volume < 0.0:
        orientation = "leftHanded" if topology.left_handed else "rightHanded"
        other = "rightHanded" if topology.left_handed else "leftHanded"
        raise GeometryError(
            f'{path}: it is closed but its faces wind inward for orientation = "{orientation}"'
            f" (its normals point in, so contacts would push it the wrong way); set orientation"
            f' to "{other}" or reverse its faces'
        )


def _at_time(time: object) -> str:
    """ " at time 12" for a time code; "" for the static read (default or first sample)."""
    if isinstance(time, Usd.TimeCode) and (time.IsEarliestTime() or time.IsDefault()):
        return ""
    return f" at time {time}"


def _check_points(
    path: Sdf.Path, points: np.ndarray, num_points: int, time: object, posed: bool = False
) -> None:
    """GeometryError unless ``points`` is finite with shape (num_points, 3). ``posed``: the
    points are the skinned / transformed ones (the message then blames the pose)."""
    if points.shape != (num_points, 3):
        count = len(points) if points.ndim else 0
        raise GeometryError(
            f"{path}: points has {count} entries{_at_time(time)}, but the topology needs "
            f"{num_points}; author the same number of points at every time sample"
        )
    if np.isfinite(points).all():  # one flat pass; the rows only to name the bad point
        return
    finite = np.isfinite(points).all(axis=1)
    if not finite.all():
        bad = int(np.flatnonzero(~finite)[0])
        value = ", ".join(f"{v:g}" for v in points[bad])
        if posed:
            raise GeometryError(
                f"{path}: point {bad} is ({value}) after posing{_at_time(time)}, though "
                "points is finite; check the mesh's transforms and skel:jointWeights"
            )
        raise GeometryError(
            f"{path}: points[{bad}] is ({value}){_at_time(time)} ({int((~finite).sum())} of "
            f"{num_points} points not finite); author finite positions"
        )


class _Skinning:
    """UsdSkel skinning of one mesh: its skinning query and its skeleton's query."""

    def __init__(
        self,
        cache: UsdSkel.Cache,
        skinning_query: UsdSkel.SkinningQuery,
        skel_query: UsdSkel.SkeletonQuery,
    ):
        self._cache = cache  # the queries point into it: keep it alive with them
        self.skinning_query = skinning_query
        self.skel_query = skel_query
        self.skeleton_prim = skel_query.GetSkeleton().GetPrim()

    def points_world(self, path: Sdf.Path, points: Vt.Vec3fArray, time: Usd.TimeCode) -> np.ndarray:
        """Skin the mesh's authored ``points`` at ``time`` (in place); world space, float64."""
        xforms = self.skel_query.ComputeSkinningTransforms(time)
        if xforms is None or not self.skinning_query.ComputeSkinnedPoints(xforms, points, time):
            raise GeometryError(
                f"{path}: UsdSkel could not skin the mesh at time {time}; check its "
                "skel:jointIndices/skel:jointWeights against the skeleton's joints"
            )
        return _transform_points(np.asarray(points), _local_to_world(self.skeleton_prim, time))


def _skinning_by_path(stage: Usd.Stage) -> dict[Sdf.Path, _Skinning]:
    """Every skinning target of every SkelRoot's bindings, keyed by prim path."""
    cache = UsdSkel.Cache()
    targets: dict[Sdf.Path, _Skinning] = {}
    predicate = Usd.PrimDefaultPredicate
    for prim in Usd.PrimRange.Stage(stage, predicate):
        root = UsdSkel.Root(prim)
        if not root:
            continue
        cache.Populate(root, predicate)
        for binding in cache.ComputeSkelBindings(root, predicate):
            skel_query = cache.GetSkelQuery(binding.GetSkeleton())
            for skinning_query in binding.GetSkinningTargets():
                targets[skinning_query.GetPrim().GetPath()] = _Skinning(
                    cache, skinning_query, skel_query
                )
    return targets


class _MeshPoints:
    """Point evaluation of one Mesh prim: skinned when bound by UsdSkel, else rigid."""

    def __init__(self, mesh: UsdGeom.Mesh, skinning: _Skinning | None, num_points: int):
        self._mesh = mesh
        self._skinning = skinning
        self._num_points = num_points
        # The last read, by time: a frame reads its points for the engine, its normals and the
        # layer; the attribute is read and checked once.
        self._last: tuple[Usd.TimeCode, np.ndarray] | None = None

    def _read(self, time: Usd.TimeCode) -> np.ndarray:
        """The mesh's own points at ``time``, checked, as numpy (read-only)."""
        if self._last is None or self._last[0] != time:
            points = self._mesh.GetPointsAttr().Get(time)
            values = (
                np.zeros((0, 3), np.float32) if points is None else np.array(points, np.float32)
            )
            _check_points(self._mesh.GetPath(), values, self._num_points, time)
            values.flags.writeable = False
            self._last = (time, values)
        return self._last[1]

    def authored(self, time: Usd.TimeCode) -> np.ndarray:
        """The mesh's own (unskinned) points at ``time``, mesh-local, float32 (N, 3)."""
        return self._read(time)

    def normals_world(
        self, time: Usd.TimeCode, normals_local: np.ndarray, points_world: np.ndarray | None
    ) -> np.ndarray:
        """Posed unit normals at ``time`` in world space, float32 (N, 3), from per-vertex
        ``normals_local`` (the mesh's own space). ``points_world``: :meth:`world` at ``time``
        when the caller has it already (it is not skinned again).

        Rigid meshes: the inverse-transpose of the local-to-world. Skinned meshes: usd-core
        skins a second set of points offset along the normals and the normals are the
        differences, i.e. the blended skinning transform applied to each normal (LBS normal
        skinning, by UsdSkel itself).
        """
        if self._skinning is None:
            linear = _local_to_world(self._mesh, time)[:3, :3]
            normals = normals_local.astype(np.float64) @ np.linalg.inv(linear).T
        else:
            values = self._read(time)
            base = self.world(time) if points_world is None else points_world
            span = float(np.linalg.norm(values.max(axis=0) - values.min(axis=0))) or 1.0
            offset = 0.01 * span
            tips = Vt.Vec3fArray.FromNumpy((values + offset * normals_local).astype(np.float32))
            tip = self._skinning.points_world(self._mesh.GetPath(), tips, time)
            normals = tip - base.astype(np.float64)
        length = np.linalg.norm(normals, axis=1, keepdims=True)
        unit = np.divide(normals, length, out=np.zeros_like(normals), where=length > 0.0)
        return unit.astype(np.float32)

    def world(self, time: Usd.TimeCode) -> np.ndarray:
        """Posed points at ``time`` in world space, float32 (N, 3)."""
        values = self._read(time)
        if self._skinning is None:
            result = _engine.transform_points(values, _local_to_world(self._mesh, time))
        else:
            # A fresh usd-core array: skinning overwrites it.
            points = Vt.Vec3fArray.FromNumpy(values)
            skinned = self._skinning.points_world(self._mesh.GetPath(), points, time)
            result = skinned.astype(np.float32)
        _check_points(self._mesh.GetPath(), result, self._num_points, time, posed=True)
        return result


# --- per-vertex elasticity --------------------------------------------------------------------


def _primvar_elasticity(mesh: UsdGeom.Mesh, num_points: int) -> np.ndarray | None:
    """``primvars:skintouch:elasticity`` as float64 (N,), or None when unauthored."""
    primvar = UsdGeom.PrimvarsAPI(mesh).GetPrimvar(_PRIMVAR_ELASTICITY)
    if not primvar or not primvar.HasAuthoredValue():
        return None
    name = f"primvars:{_PRIMVAR_ELASTICITY}"
    path = mesh.GetPath()
    interpolation = primvar.GetInterpolation()
    if interpolation not in _PER_POINT_INTERPOLATIONS:
        raise SchemaError(
            f"{path}: {name} has '{interpolation}' interpolation; author it with "
            "'vertex' interpolation, one value per point"
        )
    values = np.asarray(primvar.ComputeFlattened(_STATIC_TIME), dtype=np.float64).ravel()
    if values.size != num_points:
        raise SchemaError(
            f"{path}: {name} has {values.size} values but the mesh has {num_points} points; "
            "author one value per point"
        )
    bad = ~np.isfinite(values) | (values < -_K_TOLERANCE) | (values > 1.0 + _K_TOLERANCE)
    if bad.any():
        first = int(np.flatnonzero(bad)[0])
        raise SchemaError(
            f"{path}: {name}[{first}] is {values[first]:g}; per-vertex K must be in [0, 1] "
            f"({int(bad.sum())} of {values.size} values are not)"
        )
    return values


def _texture_path(prim: Usd.Prim, name: str = _ATTR_TEXTURE) -> str | None:
    """The resolved texture of attribute ``name``, or None when no texture is authored."""
    asset = _authored_value(prim, name)
    if asset is None or not getattr(asset, "path", ""):
        return None
    resolved = asset.resolvedPath
    if not resolved:
        raise TextureError(
            f"{prim.GetPath()}: {name} @{asset.path}@ does not resolve to a file; "
            "check the path (relative paths are anchored at the layer that authors it)"
        )
    return str(resolved)


def _image_size(path: str) -> tuple[int, int] | None:
    """(width, height) from a PNG or JPEG file's header, None for other formats or when the
    header cannot be read (the engine reports unreadable files when it decodes them)."""
    try:
        with open(path, "rb") as file:
            head = file.read(32)
            if head[:8] == b"\x89PNG\r\n\x1a\n" and head[12:16] == b"IHDR":
                return int.from_bytes(head[16:20], "big"), int.from_bytes(head[20:24], "big")
            if head[:2] != b"\xff\xd8":
                return None
            file.seek(2)
            while True:  # JPEG segments up to the first start-of-frame
                marker = file.read(4)
                if len(marker) < 4 or marker[0] != 0xFF:
                    return None
                kind, length = marker[1], int.from_bytes(marker[2:4], "big")
                if 0xC0 <= kind <= 0xCF and kind not in (0xC4, 0xC8, 0xCC):
                    frame = file.read(5)
                    if len(frame) < 5:
                        return None
                    return int.from_bytes(frame[3:5], "big"), int.from_bytes(frame[1:3], "big")
                file.seek(length - 2, os.SEEK_CUR)
    except OSError:
        return None


def _sample_texture(
    prim: Usd.Prim, attribute: str, texture: str, uv: np.ndarray, rgb: bool, warn: _Warn
) -> np.ndarray:
    """The engine's bilinear samples of ``texture`` at ``uv`` (grey (M,) or ``rgb`` (M, 3));
    TextureError naming the prim and the attribute; a warning for an image smaller than 2x2
    (bilinear filtering then has nothing to interpolate: the texture is one flat value)."""
    from skintouch import _engine  # the compiled sampler

    sample = _engine.sample_texture_rgb_bilinear if rgb else _engine.sample_texture_bilinear
    try:
        values = sample(texture, uv)
    except TextureError as error:
        raise TextureError(f"{prim.GetPath()}: {attribute}: {error}") from None
    size = _image_size(texture)
    if size is not None and (size[0] < 2 or size[1] < 2):
        warn(
            f"{prim.GetPath()}: {attribute} {texture} is {size[0]}x{size[1]} pixels, smaller "
            "than 2x2: it gives one flat value; use a larger image or a uniform value"
        )
    return np.asarray(values)


def _read_uv(
    mesh: UsdGeom.Mesh, topology: _Topology, uv_primvar: str, attribute: str
) -> tuple[np.ndarray, str]:
    """The UVs texture lookups use: float32 (M, 2) and their interpolation (``vertex``, one
    per point, or ``faceVarying``, one per face-vertex). ``attribute`` names the texture
    attribute that needs them, for the message."""
    path = mesh.GetPath()
    primvar = UsdGeom.PrimvarsAPI(mesh).GetPrimvar(uv_primvar)
    if not primvar or not primvar.HasValue():
        raise TextureError(
            f"{path}: {attribute} is set but the UV primvar 'primvars:{uv_primvar}' "
            f"(named by {_ATTR_UV_PRIMVAR}) is not authored; author it or point "
            f"{_ATTR_UV_PRIMVAR} at the mesh's texture coordinates"
        )
    uv = np.asarray(primvar.ComputeFlattened(_STATIC_TIME), dtype=np.float32)
    interpolation = primvar.GetInterpolation()
    expected = {
        UsdGeom.Tokens.vertex: topology.num_points,
        UsdGeom.Tokens.varying: topology.num_points,
        UsdGeom.Tokens.faceVarying: topology.face_vertex_indices.size,
    }.get(interpolation)
    if expected is None or uv.ndim != 2 or uv.shape != (expected, 2):
        count = uv.shape[0] if uv.ndim else 0
        width = "" if uv.ndim == 2 and uv.shape[1] == 2 else f" of shape {uv.shape[1:]}"
        raise TextureError(
            f"{path}: primvars:{uv_primvar}, the UVs of {attribute}, has {count} values{width}"
            f" with '{interpolation}' interpolation; author float2 UVs, "
            f"one per point ({topology.num_points}, 'vertex') or one per face-vertex "
            f"({topology.face_vertex_indices.size}, 'faceVarying')"
        )
    if interpolation == UsdGeom.Tokens.varying:
        interpolation = UsdGeom.Tokens.vertex
    return np.ascontiguousarray(uv), str(interpolation)


def _texture_elasticity(
    mesh: UsdGeom.Mesh, topology: _Topology, texture: str, uv_primvar: str, warn: _Warn
) -> np.ndarray:
    """K from the texture sampled through the UV primvar, float64 (N,).

    Vertex/varying UVs give one sample per point; faceVarying UVs are sampled per
    face-vertex and averaged per point (points used by no face get K = 1). The sampler is
    bilinear, grey = Rec. 709 luma.
    """
    uv, interpolation = _read_uv(mesh, topology, uv_primvar, _ATTR_TEXTURE)
    samples = _sample_texture(
        mesh.GetPrim(), _ATTR_TEXTURE, texture, uv, rgb=False, warn=warn
    ).astype(np.float64)
    if interpolation != UsdGeom.Tokens.faceVarying:
        return samples
    indices = topology.face_vertex_indices
    sums = np.bincount(indices, weights=samples, minlength=topology.num_points)
    uses = np.bincount(indices, minlength=topology.num_points)
    return np.divide(sums, uses, out=np.ones_like(sums), where=uses > 0)


def _compute_elasticity(
    mesh: UsdGeom.Mesh, topology: _Topology, params: ElasticParams, warn: _Warn
) -> np.ndarray:
    """Final per-vertex K, float32 (N,) in [0, 1].

    ``primvars:skintouch:elasticity`` if authored, else the elasticity texture if authored,
    else 1; times the uniform ``skintouch:elasticity``.
    """
    per_vertex = _primvar_elasticity(mesh, topology.num_points)
    if per_vertex is None:
        texture = _texture_path(mesh.GetPrim())
        if texture is not None:
            per_vertex = _texture_elasticity(mesh, topology, texture, params.uv_primvar, warn)
    if per_vertex is None:
        per_vertex = np.ones(topology.num_points)
    return np.clip(per_vertex * params.elasticity, 0.0, 1.0).astype(np.float32)


# --- region labels -------------------------------------------------------------------------


def _joint_labels(path: Sdf.Path, skinning: _Skinning, num_points: int) -> np.ndarray:
    """The dominant joint (index in the mesh's joint order) of each point, int32 (N,)."""
    query = skinning.skinning_query
    influences = query.ComputeJointInfluences(_STATIC_TIME)
    if not influences:
        raise GeometryError(f"{path}: cannot read skel:jointIndices/skel:jointWeights")
    joint_indices, joint_weights = influences
    per_component = query.GetNumInfluencesPerComponent()
    indices = np.asarray(joint_indices, dtype=np.int64).reshape(-1, per_component)
    weights = np.asarray(joint_weights, dtype=np.float64).reshape(-1, per_component)
    dominant = np.take_along_axis(indices, weights.argmax(axis=1)[:, None], axis=1)[:, 0]
    if query.IsRigidlyDeformed():  # constant interpolation: one set for the whole mesh
        return np.full(num_points, dominant[0], dtype=np.int32)
    if dominant.size != num_points:
        raise GeometryError(
            f"{path}: skel:jointIndices has {dominant.size} entries of {per_component} "
            f"influences, but the mesh has {num_points} points"
        )
    return dominant.astype(np.int32)


def _subset_labels(mesh: UsdGeom.Mesh, topology: _Topology, warn: _Warn) -> np.ndarray:
    """Label k + 1 for points of faces in the k-th ``skintouch:region`` face subset, int32 (N,).

    Subsets are taken in the mesh's child order. A point on the border of several subsets
    gets the lowest label among them; points in no subset get 0.
    """
    path = mesh.GetPath()
    labels = np.zeros(topology.num_points, dtype=np.int32)
    subsets = UsdGeom.Subset.GetGeomSubsets(
        UsdGeom.Imageable(mesh), UsdGeom.Tokens.face, REGION_SUBSET_FAMILY
    )
    if not subsets:
        warn(
            f"{path}: {_ATTR_REGION_MODE} is 'subset' but the mesh has no face GeomSubset of "
            f"family '{REGION_SUBSET_FAMILY}'; the spread is bounded by the radius only"
        )
        return labels
    num_faces = topology.face_vertex_counts.size
    face_of_face_vertex = np.repeat(np.arange(num_faces), topology.face_vertex_counts)
    # Lowest label wins: assign the last subset first so earlier ones overwrite shared points.
    for label in range(len(subsets), 0, -1):
        subset = subsets[label - 1]
        faces = np.asarray(subset.GetIndicesAttr().Get(_STATIC_TIME) or [], dtype=np.int64)
        if faces.size and (faces.min() < 0 or faces.max() >= num_faces):
            raise SchemaError(
                f"{subset.GetPath()}: indices must be face indices in [0, {num_faces - 1}] "
                f"of {path}; found values in [{int(faces.min())}, {int(faces.max())}]"
            )
        in_subset = np.isin(face_of_face_vertex, faces)
        labels[topology.face_vertex_indices[in_subset]] = label
    return labels


def _compute_region_labels(
    mesh: UsdGeom.Mesh,
    topology: _Topology,
    params: ElasticParams,
    skinning: _Skinning | None,
    warn: _Warn,
) -> np.ndarray:
    """Region label per point, int32 (N,), for ``params.region_mode`` (see ElasticMesh)."""
    path = mesh.GetPath()
    if params.region_mode == "joint":
        if skinning is not None:
            return _joint_labels(path, skinning, topology.num_points)
        warn(
            f"{path}: {_ATTR_REGION_MODE} is 'joint' but the mesh is not skinned; "
            "the spread is bounded by the radius only"
        )
    elif params.region_mode == "subset":
        return _subset_labels(mesh, topology, warn)
    return np.zeros(topology.num_points, dtype=np.int32)


def _authored_vertex_normals(
    mesh: UsdGeom.Mesh, attr_name: str, topology: _Topology, time: Usd.TimeCode
) -> np.ndarray | None:
    """The input's normals at ``time`` as one unit normal per point (mesh-local, float64), or
    None when they cannot be read that way. faceVarying and uniform normals are averaged per
    point (their hard edges are not kept)."""
    if attr_name == "primvars:normals":
        primvar = UsdGeom.PrimvarsAPI(mesh).GetPrimvar("normals")
        value, interpolation = primvar.ComputeFlattened(time), primvar.GetInterpolation()
    else:
        value, interpolation = mesh.GetNormalsAttr().Get(time), mesh.GetNormalsInterpolation()
    if value is None:
        return None
    normals = np.asarray(value, dtype=np.float64).reshape(-1, 3)
    n, indices = topology.num_points, topology.face_vertex_indices
    if interpolation == UsdGeom.Tokens.uniform and len(normals) == len(topology.face_vertex_counts):
        normals = np.repeat(normals, topology.face_vertex_counts, axis=0)
        interpolation = UsdGeom.Tokens.faceVarying
    if interpolation == UsdGeom.Tokens.constant and len(normals) == 1:
        normals = np.repeat(normals, n, axis=0)
    elif interpolation == UsdGeom.Tokens.faceVarying and len(normals) == len(indices):
        summed = np.zeros((n, 3))
        np.add.at(summed, indices, normals)
        normals = summed
    elif interpolation not in _PER_POINT_INTERPOLATIONS or len(normals) != n:
        return None
    length = np.linalg.norm(normals, axis=1, keepdims=True)
    if not np.all(np.isfinite(normals)):
        return None
    return np.divide(normals, length, out=np.zeros_like(normals), where=length > 0.0)


def _normals_attr_name(mesh: UsdGeom.Mesh) -> str | None:
    """``"primvars:normals"`` or ``"normals"`` if the input authors normals (the primvar wins)."""
    primvar = UsdGeom.PrimvarsAPI(mesh).GetPrimvar("normals")
    if primvar and primvar.HasAuthoredValue():
        return "primvars:normals"
    if mesh.GetNormalsAttr().HasAuthoredValue():
        return "normals"
    return None


# --- the public classes ---------------------------------------------------------------------


class ElasticMesh:
    """One ``Mesh`` prim with ``SkinTouchElasticAPI``: its parameters, topology and pose.

    Attributes:
        path: the prim path.
        params: the validated uniform parameters.
        face_vertex_counts: int32 (F,). face_vertex_indices: int32 (sum of counts,).
        num_points: N. left_handed: ``orientation == "leftHanded"``.
        elasticity: float32 (N,), final per-vertex K in [0, 1].
        region_labels: int32 (N,): zeros for ``geodesic``; the dominant joint (index in the
            mesh's joint order) for ``joint``; k + 1 for the k-th ``skintouch:region`` face
            subset for ``subset`` (lowest label on subset borders, 0 outside every subset).
        skinned: whether UsdSkel skins the mesh (a skinning target of a SkelRoot's binding).
        input_static: not skinned, and its points, extent and normals are not animated (its
            transform may be): frames where it is not dented need no samples in the layer.
        normals_attr: ``"normals"`` / ``"primvars:normals"`` when the input authors normals.
        filtered_paths: targets of ``physics:filteredPairs`` on this prim.
        color: the ``SkinTouchColorAPI`` parameters, or None without colour.
        color_uv: with colour, the UVs of the texture lookups (float32 (M, 2)) and their
            interpolation (``"vertex"`` or ``"faceVarying"``).
        color_samples: with colour, the base, contact and surround textures sampled at those
            UVs, as stored (float32 (3, M, 3); read once, when the shot is opened).
    """

    def __init__(
        self, prim: Usd.Prim, skinning: _Skinning | None, meters_per_unit: float, warn: _Warn
    ) -> None:
        mesh = UsdGeom.Mesh(prim)
        topology = _read_topology(mesh)
        _check_winding(mesh, topology, warn)
        self._stage = prim.GetStage()  # keeps the stage alive as long as the mesh
        self._prim = prim
        self.path: Sdf.Path = prim.GetPath()
        self.params = _read_elastic_params(prim, meters_per_unit)
        self.face_vertex_counts = topology.face_vertex_counts
        self.face_vertex_indices = topology.face_vertex_indices
        self.num_points = topology.num_points
        self.left_handed = topology.left_handed
        self.skinned = skinning is not None
        normals_name = _normals_attr_name(mesh)
        self.input_static = not self.skinned and not any(
            attr.ValueMightBeTimeVarying()
            for attr in (mesh.GetPointsAttr(), mesh.GetExtentAttr())
            + ((prim.GetAttribute(normals_name),) if normals_name else ())
        )
        self.elasticity = _compute_elasticity(mesh, topology, self.params, warn)
        self.region_labels = _compute_region_labels(mesh, topology, self.params, skinning, warn)
        self.normals_attr = _normals_attr_name(mesh)
        self.filtered_paths = _filtered_paths(prim)
        self.color = _read_color_params(prim, meters_per_unit)
        self.color_uv: tuple[np.ndarray, str] | None = None
        self.color_samples: np.ndarray | None = None
        if self.color is not None:
            self.color_uv = _read_uv(mesh, topology, self.params.uv_primvar, _COLOR_TEXTURES[0])
            c, (uv, _) = self.color, self.color_uv
            textures = (c.base_texture, c.contact_texture, c.surround_texture)
            # Read now, so a broken texture fails before any frame is simulated, with a
            # message that names the attribute.
            self.color_samples = np.stack(
                [
                    _sample_texture(prim, name, texture, uv, rgb=True, warn=warn)
                    for name, texture in zip(_COLOR_TEXTURES, textures, strict=True)
                ]
            ).astype(np.float32)
        self._points = _MeshPoints(mesh, skinning, topology.num_points)
        self._topology = topology
        self._warn = warn
        self._warned_normals = False
        if skinning is not None and skinning.skinning_query.HasBlendShapes():
            warn(f"{self.path}: blend shapes are not applied yet; points are skinned only")

    def points_world(self, time: Usd.TimeCode | float) -> np.ndarray:
        """Posed points at ``time``, world space, float32 (N, 3) (skinned by UsdSkel)."""
        return self._points.world(Usd.TimeCode(time))

    def authored_points(self, time: Usd.TimeCode | float) -> np.ndarray:
        """The mesh's own points at ``time`` as authored (before skinning), mesh-local,
        float32 (N, 3)."""
        return self._points.authored(Usd.TimeCode(time))

    def normals_world(
        self, time: Usd.TimeCode | float, points_world: np.ndarray | None = None
    ) -> np.ndarray | None:
        """The input's own normals at ``time``, posed like the points: world space, unit,
        float32 (N, 3), one per point. None when the input authors no normals, or authors
        them in a way that cannot be read per point (then a warning was given once).
        ``points_world``: :meth:`points_world` at ``time`` if the caller has it (saves a
        second skinning)."""
        if self.normals_attr is None:
            return None
        code = Usd.TimeCode(time)
        local = _authored_vertex_normals(
            UsdGeom.Mesh(self._prim), self.normals_attr, self._topology, code
        )
        if local is None:
            if not self._warned_normals:
                self._warn(
                    f"{self.path}: {self.normals_attr} cannot be read per point at time {time};"
                    " the layer gets normals computed from the dented points there"
                )
                self._warned_normals = True
            return None
        return self._points.normals_world(code, local, points_world)

    def local_to_world(self, time: Usd.TimeCode | float) -> np.ndarray:
        """The mesh prim's own local-to-world at ``time``, float64 (4, 4), row vectors.

        For a skinned mesh too: the override layer un-skins it and writes mesh-local points.
        """
        return _local_to_world(self._prim, Usd.TimeCode(time))

    def __repr__(self) -> str:
        return f"ElasticMesh({self.path}, {self.num_points} points, skinned={self.skinned})"


_PRIMITIVES: tuple[tuple[str, type], ...] = (
    ("sphere", UsdGeom.Sphere),
    ("cube", UsdGeom.Cube),
    ("capsule", UsdGeom.Capsule),
    ("cylinder", UsdGeom.Cylinder),
    ("cone", UsdGeom.Cone),
    ("mesh", UsdGeom.Mesh),
)


def _collider_kind(prim: Usd.Prim) -> str | None:
    """``"sphere"`` ... ``"mesh"`` for supported collider types, else None."""
    for kind, schema in _PRIMITIVES:
        if prim.IsA(schema):
            return kind
    return None


class Collider:
    """One ``Gprim`` with ``PhysicsCollisionAPI`` (and ``physics:collisionEnabled`` not false).

    Sizes are in the prim's local space, read at the earliest time:

    - ``radius``: sphere, capsule, cylinder, cone.
    - ``half_height``: USD ``height`` / 2 (for a capsule, half its cylinder part).
    - ``axis``: ``"X"`` | ``"Y"`` | ``"Z"`` for capsule, cylinder, cone.
    - ``half_extents``: cube, ``size`` / 2 on each axis.
    - ``face_vertex_counts``, ``face_vertex_indices``, ``num_points``, ``left_handed``: mesh only
      (None / 0 / False otherwise). ``skinned``: a mesh collider skinned by UsdSkel.

    Fields that do not apply to the kind keep neutral values (0.0, ``"Z"``, zeros).
    """

    def __init__(self, prim: Usd.Prim, kind: str, skinning: _Skinning | None, warn: _Warn):
        self._stage = prim.GetStage()  # keeps the stage alive as long as the collider
        self._prim = prim
        self.path: Sdf.Path = prim.GetPath()
        self.kind = kind
        self.radius = 0.0
        self.half_height = 0.0
        self.axis = "Z"
        self.half_extents: tuple[float, float, float] = (0.0, 0.0, 0.0)
        self.face_vertex_counts: np.ndarray | None = None
        self.face_vertex_indices: np.ndarray | None = None
        self.num_points = 0
        self.left_handed = False
        self.skinned = False
        self.filtered_paths = _filtered_paths(prim)
        self._points: _MeshPoints | None = None
        if kind == "mesh":
            self._read_mesh(skinning, warn)
        else:
            self._read_primitive(warn)

    def _read_mesh(self, skinning: _Skinning | None, warn: _Warn) -> None:
        topology = _read_topology(UsdGeom.Mesh(self._prim))
        _check_winding(UsdGeom.Mesh(self._prim), topology, warn)
        self.face_vertex_counts = topology.face_vertex_counts
        self.face_vertex_indices = topology.face_vertex_indices
        self.num_points = topology.num_points
        self.left_handed = topology.left_handed
        self.skinned = skinning is not None
        self._points = _MeshPoints(UsdGeom.Mesh(self._prim), skinning, topology.num_points)

    def _size(self, name: str, warn: _Warn) -> float:
        """A positive finite size attribute (radius, height, size), local units."""
        attr = self._prim.GetAttribute(name)
        value = attr.Get(_STATIC_TIME)
        if value is None or not math.isfinite(value) or value <= 0.0:
            raise GeometryError(
                f"{self.path}: {name} is {value!r}; a {self.kind} collider needs a finite "
                f"{name} > 0"
            )
        if attr.ValueMightBeTimeVarying():
            warn(f"{self.path}: {name} is animated; the value at the first sample is used")
        return float(value)

    def _read_primitive(self, warn: _Warn) -> None:
        if self.kind == "cube":
            half = self._size("size", warn) / 2.0
            self.half_extents = (half, half, half)
            return
        self.radius = self._size("radius", warn)
        if self.kind != "sphere":
            self.half_height = self._size("height", warn) / 2.0
            self.axis = str(self._prim.GetAttribute("axis").Get(_STATIC_TIME))

    def to_world(self, time: Usd.TimeCode | float) -> np.ndarray:
        """Collider-local to world at ``time``, float64 (4, 4) (identity for skinned meshes)."""
        if self.skinned:
            return np.eye(4)
        return _local_to_world(self._prim, Usd.TimeCode(time))

    def points_local(self, time: Usd.TimeCode | float) -> np.ndarray | None:
        """Mesh colliders: points at ``time`` in collider space, float32 (N, 3) (world space
        if skinned, matching the identity :meth:`to_world`). None for primitives."""
        if self._points is None:
            return None
        time = Usd.TimeCode(time)
        return self._points.world(time) if self.skinned else self._points.authored(time)

    def __repr__(self) -> str:
        return f"Collider({self.path}, {self.kind})"


class Shot:
    """The input shot: one stage opened read-only, its elastic meshes and colliders.

    The stage is opened with ``Usd.Stage.LoadAll`` and never edited or saved.

    Attributes:
        path: the input file. stage: the opened ``Usd.Stage``.
        time_codes_per_second, frames_per_second, start_time_code, end_time_code: as the
            stage reports them. meters_per_unit, up_axis: from UsdGeom's stage metadata.
        elastic_meshes: in traversal order.
        colliders: the rigid colliders (Gprims with ``PhysicsCollisionAPI`` and no
            ``SkinTouchElasticAPI``), in traversal order.
        bodies: the elastic meshes in a two-body contact, in ``elastic_meshes`` order. A pair of
            elastic meshes is one when either has ``PhysicsCollisionAPI`` (and the pair is not
            filtered): each is then touched by the other's input surface, and each contact is
            shared by the elasticity on its two sides.
        body_pairs: those pairs, as (first, second) paths in ``elastic_meshes`` order.
        warnings: everything worth telling the user; each is also logged to ``skintouch``.
    """

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.path = Path(path)
        self.stage = _open_stage(self.path)
        self.warnings: list[str] = []
        stage = self.stage
        self.time_codes_per_second = float(stage.GetTimeCodesPerSecond())
        self.frames_per_second = float(stage.GetFramesPerSecond())
        self.start_time_code = float(stage.GetStartTimeCode())
        self.end_time_code = float(stage.GetEndTimeCode())
        self.meters_per_unit = float(UsdGeom.GetStageMetersPerUnit(stage))
        self.up_axis = str(UsdGeom.GetStageUpAxis(stage))
        skinning = _skinning_by_path(stage)
        self.elastic_meshes: list[ElasticMesh] = []
        self.colliders: list[Collider] = []
        self._collision_meshes: set[Sdf.Path] = set()
        self._discover(skinning)
        self.body_pairs: frozenset[tuple[Sdf.Path, Sdf.Path]] = frozenset(
            (a.path, b.path)
            for i, a in enumerate(self.elastic_meshes)
            for b in self.elastic_meshes[i + 1 :]
            if (a.path in self._collision_meshes or b.path in self._collision_meshes)
            and not _filtered(a.path, a.filtered_paths, b.path, b.filtered_paths)
        )
        in_pairs = {path for pair in self.body_pairs for path in pair}
        self.bodies: list[ElasticMesh] = [m for m in self.elastic_meshes if m.path in in_pairs]
        if not self.elastic_meshes:
            raise StageError(
                f"{self.path}: no Mesh has {_ELASTIC_API}; apply it to the skin mesh "
                f'(prepend apiSchemas = ["{_ELASTIC_API}"])'
            )

    def _warn(self, message: str) -> None:
        self.warnings.append(message)
        logger.warning(message)

    def _discover(self, skinning: dict[Sdf.Path, _Skinning]) -> None:
        for prim in Usd.PrimRange.Stage(self.stage, Usd.PrimDefaultPredicate):
            if schemas.has_api(prim, _ELASTIC_API):
                if not prim.IsA(UsdGeom.Mesh):
                    raise SchemaError(
                        f"{prim.GetPath()}: {_ELASTIC_API} is applied to a prim of type "
                        f"{prim.GetTypeName() or '(none)'} (not a Mesh); apply it to a Mesh"
                    )
                self.elastic_meshes.append(
                    ElasticMesh(
                        prim, skinning.get(prim.GetPath()), self.meters_per_unit, self._warn
                    )
                )
            if prim.HasAPI(UsdPhysics.CollisionAPI) and prim.IsA(UsdGeom.Gprim):
                self._add_collider(prim, skinning.get(prim.GetPath()))

    def _add_collider(self, prim: Usd.Prim, skinning: _Skinning | None) -> None:
        if UsdPhysics.CollisionAPI(prim).GetCollisionEnabledAttr().Get(_STATIC_TIME) is False:
            return
        if schemas.has_api(prim, _ELASTIC_API):
            # An elastic mesh that collides is an elastic body, not a rigid collider.
            self._collision_meshes.add(prim.GetPath())
            return
        kind = _collider_kind(prim)
        if kind is None:
            self._warn(
                f"{prim.GetPath()}: {prim.GetTypeName()} colliders are not supported "
                "(use Sphere, Cube, Capsule, Cylinder, Cone or Mesh); skipped"
            )
            return
        self.colliders.append(Collider(prim, kind, skinning, self._warn))

    def frame_time_codes(self) -> list[float]:
        """The frames of the shot: integer-spaced time codes from start to end, inclusive."""
        count = math.floor(self.end_time_code - self.start_time_code + 1e-9) + 1
        return [self.start_time_code + k for k in range(max(count, 1))]

    def is_filtered(self, mesh: ElasticMesh, collider: Collider) -> bool:
        """Whether this pair never collides: ``physics:filteredPairs`` on either prim names
        the other (or an ancestor of it, e.g. its rigid body)."""
        return _filtered(mesh.path, mesh.filtered_paths, collider.path, collider.filtered_paths)

    def touches_as_bodies(self, mesh: ElasticMesh, body: ElasticMesh) -> bool:
        """Whether ``body``'s input surface touches ``mesh`` (a pair in :attr:`body_pairs`)."""
        return (mesh.path, body.path) in self.body_pairs or (
            body.path,
            mesh.path,
        ) in self.body_pairs

    def __repr__(self) -> str:
        return (
            f"Shot({self.path}, {len(self.elastic_meshes)} elastic meshes, "
            f"{len(self.colliders)} colliders, {len(self.bodies)} elastic bodies)"
        )


def _open_stage(path: Path) -> Usd.Stage:
    """Open ``path`` with every payload loaded; StageError naming the file on failure."""
    if path.is_dir():
        raise StageError(f"{path}: is a folder; pass the path of the shot's USD file")
    if not path.is_file():
        raise StageError(f"{path}: no such file; pass the path of the shot's USD file")
    try:
        stage = Usd.Stage.Open(str(path), Usd.Stage.LoadAll)
    except Tf.ErrorException as error:
        raise StageError(
            f"{path}: cannot open it as a USD stage ({usd_problem(error)}); pass a .usd, .usda "
            "or .usdc file"
        ) from None
    if stage is None:
        raise StageError(f"{path}: cannot open it as a USD stage")
    return stage
