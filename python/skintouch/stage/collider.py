"""Colliders: one ``Gprim`` with ``PhysicsCollisionAPI``, as the engine takes it.

:class:`Collider` reads a primitive's sizes (sphere, cube, capsule, cylinder, cone: exact
shapes, never tessellated) or a mesh collider's topology and winding once, and evaluates its
pose per time code as USD composes it: collider-to-world (through any instance it is in; for a
primitive with constant joint influences, UsdSkel's skinned transform), and for a mesh its
points (authored or point-animated; posed by UsdSkel when bound: blend shapes, then joints).
:func:`_collider_kind` tells the supported types apart.
"""

from __future__ import annotations

import math

import numpy as np
from pxr import Sdf, Usd, UsdGeom

from skintouch.errors import GeometryError
from skintouch.stage.authored import _STATIC_TIME, _Warn
from skintouch.stage.pairs import _filtered_paths
from skintouch.stage.posing import _local_to_world, _MeshPoints, _Skinning
from skintouch.stage.topology import _check_winding, _read_topology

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
      (None / 0 / False otherwise). ``skinned``: a mesh collider posed by UsdSkel (its points
      come in world space), or a primitive whose transform UsdSkel skins (constant joint
      influences).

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
        self._rigid_skinning: _Skinning | None = None
        if kind == "mesh":
            self._read_mesh(skinning, warn)
        else:
            self._read_primitive(warn)
            self._read_rigid_skinning(skinning, warn)

    def _read_rigid_skinning(self, skinning: _Skinning | None, warn: _Warn) -> None:
        """A primitive bound by UsdSkel: its joints move its transform when its influences are
        constant (``BakeSkinning`` bakes them into its transform). Varying influences (or
        none) cannot move a primitive's transform, in USD or here: warned once."""
        if skinning is None:
            return
        if skinning.has_joints and skinning.skinning_query.IsRigidlyDeformed():
            self._rigid_skinning = skinning
            self.skinned = True
            return
        found = "varying ones" if skinning.has_joints else "none"
        warn(
            f"{self.path}: this {self.kind} is bound to {skinning.skeleton_prim.GetPath()}, but "
            "UsdSkel moves a primitive only by constant joint influences (skel:jointIndices "
            f"with interpolation 'constant') and it has {found}; it is used at its transform's "
            "pose. Author constant joint influences, or make it a Mesh"
        )

    def _read_mesh(self, skinning: _Skinning | None, warn: _Warn) -> None:
        topology = _read_topology(UsdGeom.Mesh(self._prim))
        _check_winding(UsdGeom.Mesh(self._prim), topology, warn)
        self.face_vertex_counts = topology.face_vertex_counts
        self.face_vertex_indices = topology.face_vertex_indices
        self.num_points = topology.num_points
        self.left_handed = topology.left_handed
        self.skinned = skinning is not None
        self._points = _MeshPoints(UsdGeom.Mesh(self._prim), skinning, topology.num_points)
        scheme = UsdGeom.Mesh(self._prim).GetSubdivisionSchemeAttr().Get(_STATIC_TIME)
        if scheme not in (UsdGeom.Tokens.none, UsdGeom.Tokens.bilinear):
            warn(
                f"{self.path}: a {scheme} mesh collider is used at its cage, not at the limit"
                " surface a renderer draws; where the two differ the skin meets the cage"
                ' (author subdivisionScheme = "none" if it is a polygon mesh)'
            )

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
        """Collider-local to world at ``time``, float64 (4, 4) (identity for skinned meshes;
        a skinned primitive's skinned transform)."""
        code = Usd.TimeCode(time)
        if self._rigid_skinning is not None:
            posed = self._rigid_skinning.rigid_to_world(self.path, code)
            assert posed is not None  # rigidly deformed, checked when read
            return posed
        if self.skinned:
            return np.eye(4)
        return _local_to_world(self._prim, code)

    def points_local(self, time: Usd.TimeCode | float) -> np.ndarray | None:
        """Mesh colliders: points at ``time`` in collider space, float32 (N, 3) (world space
        if skinned, matching the identity :meth:`to_world`). None for primitives."""
        if self._points is None:
            return None
        time = Usd.TimeCode(time)
        return self._points.world(time) if self.skinned else self._points.authored(time)

    def __repr__(self) -> str:
        return f"Collider({self.path}, {self.kind})"
