"""Reading the shot: discovery, parameters and per-frame evaluation of the input stage.

This package owns everything skintouch reads from USD. :class:`Shot` opens the input stage
(never saving or editing it), finds every ``Mesh`` with ``SkinTouchElasticAPI``
(:class:`ElasticMesh`) and every ``Gprim`` with ``PhysicsCollisionAPI`` (:class:`Collider`),
inside instances too, reads and validates their parameters once, and evaluates them per time code:

- posed points in world space, posed by usd-core's own ``UsdSkel`` (blend shapes, then joints) as
  ``UsdSkel.BakeSkinning`` poses them (``ElasticMesh.points_world``);
- collider poses (``Collider.to_world``) and, for mesh colliders, their points (``points_local``).

Spaces and units: "world" is the stage's world space, in stage units (``meters_per_unit`` metres
each); "local" is a prim's own space. Matrices are float64 (4, 4) in USD's row-vector convention
(a point ``p`` maps to ``[p, 1] @ M``), as ``numpy.asarray(Gf.Matrix4d)`` gives them. Times are
USD time codes unless a name says ``seconds``. Per-vertex work is numpy only, never Python loops.

A stage authored without the skintouch plugin is read the same way: unauthored attributes fall
back to the fallbacks of the parameter table (:mod:`skintouch.params`).

The modules, in the order data flows (each imports only those before it):

- ``authored``: how a value is read (the static time, authored values only, the warn callback);
- ``parameters``: the schema attributes, as :class:`ElasticParams` and :class:`ColorParams`;
- ``topology``: a mesh's faces, winding and points, checked;
- ``blend_shapes``: a mesh's UsdSkel blend shapes (with inbetweens);
- ``posing``: matrices, UsdSkel skinning, posed points and normals, the traversal predicate
  (into instances);
- ``textures``: UVs, texture sampling and per-vertex elasticity;
- ``regions``: joint and subset region labels;
- ``welding``: which points are copies of one another (UV seams, split shells);
- ``subdivision``: the subdivision surface contact is solved on (``catmullClark``, ``loop``);
- ``pairs``: ``PhysicsFilteredPairsAPI``;
- ``elastic_mesh``: :class:`ElasticMesh`; ``collider``: :class:`Collider`;
- ``discovery``: :class:`Shot`, opening the stage and finding the prims.
"""

from skintouch.stage.collider import Collider
from skintouch.stage.discovery import Shot
from skintouch.stage.elastic_mesh import ElasticMesh
from skintouch.stage.parameters import (
    DEFAULT_RECOVERY_TIME_S,
    DEFAULT_REGION_RADIUS_M,
    ColorParams,
    ElasticParams,
)

__all__ = [
    "DEFAULT_RECOVERY_TIME_S",
    "DEFAULT_REGION_RADIUS_M",
    "Collider",
    "ColorParams",
    "ElasticMesh",
    "ElasticParams",
    "Shot",
]
