"""The elastic mesh: one ``Mesh`` prim with ``SkinTouchElasticAPI``, as the engine takes it.

:class:`ElasticMesh` gathers, when the shot is opened, what the other stage modules read (its
parameters, topology and winding, the copies to weld, its subdivision surface, per-vertex K,
region labels, filtered pairs, and with ``SkinTouchColorAPI`` the colour parameters, UVs and
texture samples), and evaluates its pose per time code: posed points and normals in world
space (the normals in the input's own interpolation: per point, face-vertex or face), its
authored points and normals, its local-to-world. Inside an instance it also knows the
instances it is in (:func:`_instance_roots`).
"""

from __future__ import annotations

import numpy as np
from pxr import Sdf, Usd, UsdGeom

from skintouch.stage.authored import _Warn
from skintouch.stage.pairs import _filtered_paths
from skintouch.stage.parameters import _COLOR_TEXTURES, _read_color_params, _read_elastic_params
from skintouch.stage.posing import (
    _authored_normals,
    _local_to_world,
    _MeshPoints,
    _normals_attr_name,
    _normals_layout,
    _NormalsLayout,
    _Skinning,
)
from skintouch.stage.regions import _compute_region_labels
from skintouch.stage.subdivision import _read_subdivision
from skintouch.stage.textures import _compute_elasticity, _read_uv, _sample_texture
from skintouch.stage.topology import _check_winding, _read_topology
from skintouch.stage.welding import _first_copies


def _instance_roots(prim: Usd.Prim) -> tuple[Sdf.Path, ...]:
    """The instances ``prim`` is inside (nested ones too), outermost first: the prims above it
    whose ``instanceable`` makes their children shared prototype prims. Empty when it is not
    an instance proxy."""
    roots: list[Sdf.Path] = []
    if not prim.IsInstanceProxy():
        return ()
    parent = prim.GetParent()
    while parent and not parent.IsPseudoRoot():
        if parent.IsInstance():
            roots.append(parent.GetPath())
        parent = parent.GetParent()
    return tuple(reversed(roots))


_ELEMENT = {"vertex": "point", "faceVarying": "face-vertex", "uniform": "face"}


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
        skinned: whether UsdSkel poses the mesh (a skinning target of a SkelRoot's binding: joint
            influences, blend shapes or both).
        instance_roots: the instances the mesh is inside (outermost first; empty when it is
            not in one): the layer makes each of them editable to hold the dent.
        input_static: not skinned, and its points, extent and normals are not animated (its
            transform may be): frames where it is not dented need no samples in the layer.
        normals_attr: ``"normals"`` / ``"primvars:normals"`` when the input authors normals.
        normals_interpolation: with normals, the interpolation the layer writes them in: the
            input's own ``"faceVarying"`` or ``"uniform"`` (hard edges stay hard), else
            ``"vertex"``; None without normals. normals_count: values per sample (points,
            face-vertices or faces); 0 without normals.
        filtered_paths: targets of ``physics:filteredPairs`` on this prim.
        first_copy: int32 (N,): for each point the first point it is a copy of (a UV seam's
            or a split shell's, :mod:`skintouch.stage.welding`), or None when there are none;
            the engine welds each set of copies into one vertex.
        welded_count: how many points are copies of an earlier one (0 without).
        subdivision: the subdivision surface the engine solves contact on (``catmullClark``,
            ``loop``), or None for a mesh drawn as its cage (``none``, ``bilinear``):
            :mod:`skintouch.stage.subdivision`.
        color: the ``SkinTouchColorAPI`` parameters, or None without colour.
        color_uv: with colour, the UVs of the texture lookups (float32 (M, 2)) and their
            interpolation (``"vertex"`` or ``"faceVarying"``).
        color_samples: with colour, the base, contact and surround textures sampled at those
            UVs, as stored (float32 (3, M, 3); read once, when the shot is opened).
        color_linear: with colour, per texture, whether its file stores linear values (the
            decoder says: a floating-point image) rather than sRGB-encoded ones.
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
        self.instance_roots = _instance_roots(prim)
        normals_name = _normals_attr_name(mesh)
        self.input_static = not self.skinned and not any(
            attr.ValueMightBeTimeVarying()
            for attr in (mesh.GetPointsAttr(), mesh.GetExtentAttr())
            + ((prim.GetAttribute(normals_name),) if normals_name else ())
        )
        self.elasticity = _compute_elasticity(mesh, topology, self.params, warn)
        self.region_labels = _compute_region_labels(mesh, topology, self.params, skinning, warn)
        self.normals_attr = _normals_attr_name(mesh)
        self._normals_layout: _NormalsLayout | None = (
            None
            if self.normals_attr is None
            else _normals_layout(mesh, self.normals_attr, topology)
        )
        self.normals_interpolation: str | None = (
            None if self._normals_layout is None else self._normals_layout.interpolation
        )
        self.normals_count = 0 if self._normals_layout is None else self._normals_layout.count
        self.filtered_paths = _filtered_paths(prim)
        self._points = _MeshPoints(mesh, skinning, topology.num_points)
        self.first_copy = _first_copies(
            mesh, skinning, self._points.blend_shapes, topology.num_points
        )
        self.subdivision = _read_subdivision(mesh, warn)
        if self.normals_attr is not None and self._points.blend_shapes is not None:
            with_normals = self._points.blend_shapes.with_normal_offsets()
            if with_normals:
                warn(
                    f"{self.path}: the blend shapes {', '.join(with_normals)} author"
                    " normalOffsets, which skintouch does not apply: the layer's normals are"
                    " posed by the joints only"
                )
        self.welded_count = (
            0
            if self.first_copy is None
            else int(np.count_nonzero(self.first_copy != np.arange(topology.num_points)))
        )
        self.color = _read_color_params(prim, meters_per_unit)
        self.color_uv: tuple[np.ndarray, str] | None = None
        self.color_samples: np.ndarray | None = None
        self.color_linear: tuple[bool, ...] = ()
        if self.color is not None:
            self.color_uv = _read_uv(mesh, topology, self.params.uv_primvar, _COLOR_TEXTURES[0])
            c, (uv, _) = self.color, self.color_uv
            textures = (c.base_texture, c.contact_texture, c.surround_texture)
            # Read now, so a broken texture fails before any frame is simulated, with a
            # message that names the attribute.
            sampled = [
                _sample_texture(prim, name, texture, uv, rgb=True, warn=warn)
                for name, texture in zip(_COLOR_TEXTURES, textures, strict=True)
            ]
            self.color_samples = np.stack([values for values, _ in sampled]).astype(np.float32)
            self.color_linear = tuple(linear for _, linear in sampled)
        self._topology = topology
        self._warn = warn
        self._warned_normals = False

    def points_world(self, time: Usd.TimeCode | float) -> np.ndarray:
        """Posed points at ``time``, world space, float32 (N, 3): as ``UsdSkel.BakeSkinning``
        poses them when bound (blend shapes, then joints), else by the mesh's transform."""
        return self._points.world(Usd.TimeCode(time))

    def authored_points(self, time: Usd.TimeCode | float) -> np.ndarray:
        """The mesh's own points at ``time`` as authored (before blend shapes and skinning),
        mesh-local, float32 (N, 3)."""
        return self._points.authored(Usd.TimeCode(time))

    def authored_normals(self, time: Usd.TimeCode | float) -> np.ndarray | None:
        """The input's own normals at ``time`` as authored, mesh-local, float32
        (:attr:`normals_count`, 3), in :attr:`normals_interpolation`; None when the input
        authors none, or authors them in a way that cannot be read so (then a warning was
        given once)."""
        if self._normals_layout is None or self.normals_attr is None:
            return None
        local = _authored_normals(
            UsdGeom.Mesh(self._prim), self.normals_attr, self._normals_layout, Usd.TimeCode(time)
        )
        if local is None and not self._warned_normals:
            self._warn(
                f"{self.path}: {self.normals_attr} cannot be read as"
                f" {self._normals_layout.interpolation} normals (one per"
                f" {_ELEMENT[self._normals_layout.interpolation]}) at time {time}; the layer"
                " gets normals computed from the dented points there"
            )
            self._warned_normals = True
        return local

    def normals_world(self, time: Usd.TimeCode | float) -> np.ndarray | None:
        """The input's own normals at ``time``, posed like the points: world space, unit,
        float32 (:attr:`normals_count`, 3), in :attr:`normals_interpolation` (one per point,
        face-vertex or face). None as :meth:`authored_normals`."""
        local = self.authored_normals(time)
        if local is None:
            return None
        assert self._normals_layout is not None
        return self._points.normals_world(Usd.TimeCode(time), local, self._normals_layout)

    @property
    def normals_layout(self) -> _NormalsLayout | None:
        """Which point each normal belongs to (:class:`~skintouch.stage.posing._NormalsLayout`);
        None without normals."""
        return self._normals_layout

    def local_to_world(self, time: Usd.TimeCode | float) -> np.ndarray:
        """The mesh prim's own local-to-world at ``time``, float64 (4, 4), row vectors.

        For a skinned mesh too: the override layer un-skins it and writes mesh-local points.
        """
        return _local_to_world(self._prim, Usd.TimeCode(time))

    def __repr__(self) -> str:
        return f"ElasticMesh({self.path}, {self.num_points} points, skinned={self.skinned})"
