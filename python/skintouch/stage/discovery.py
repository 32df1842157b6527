"""Discovery: the input shot. :class:`Shot` opens the stage read-only (:func:`_open_stage`,
every payload loaded, never edited or saved), reads its timing and UsdGeom metadata, finds
every ``Mesh`` with ``SkinTouchElasticAPI`` (:class:`~skintouch.stage.ElasticMesh`) and every
``Gprim`` with ``PhysicsCollisionAPI`` (:class:`~skintouch.stage.Collider`, or an elastic body
when it is elastic too), and pairs them, minus the pairs ``PhysicsFilteredPairsAPI`` excludes.
The traversal goes into instances: their prims (instance proxies) are found like any other, an
elastic mesh in one with the instances it is in (``ElasticMesh.instance_roots``, which the layer
makes editable). A mesh that leaves a length unauthored on a stage without ``metersPerUnit``
gets a warning (:func:`length_fallbacks`, the problem ``skintouch check``'s
``skintouch:LengthFallbacks`` validator reports as an error).
"""

from __future__ import annotations

import logging
import math
import os
from pathlib import Path

from pxr import Sdf, Tf, Usd, UsdGeom, UsdPhysics

from skintouch import schemas
from skintouch.errors import SchemaError, StageError, usd_problem
from skintouch.params import Parameter, by_api
from skintouch.stage.authored import _STATIC_TIME
from skintouch.stage.collider import Collider, _collider_kind
from skintouch.stage.elastic_mesh import ElasticMesh
from skintouch.stage.pairs import _filtered
from skintouch.stage.posing import _PREDICATE, _Skinning, _skinning_by_path

logger = logging.getLogger("skintouch")

_ELASTIC_API = schemas.ELASTIC_API

METRE_LENGTHS: dict[str, tuple[Parameter, ...]] = {
    api: tuple(p for p in by_api(api) if p.is_length and isinstance(p.fallback, float))
    for api in (schemas.ELASTIC_API, schemas.COLOR_API)
}
"""Per API, the lengths whose fallback is defined in metres (converted with metersPerUnit)."""


def length_fallbacks(prim: Usd.Prim) -> str | None:
    """What is wrong when the stage authors no ``metersPerUnit`` and ``prim`` (an elastic
    mesh) leaves a length unauthored whose fallback is defined in metres: the fallback is then
    converted with USD's own fallback of 0.01 (centimetres), whatever unit the shot was made
    in. A message naming those lengths, what they became and how to fix it; None when no
    length falls back so. ``skintouch check`` reports it as an error
    (``skintouch:LengthFallbacks``), ``simulate`` as a warning (:class:`Shot`)."""
    stage = prim.GetStage()
    if UsdGeom.StageHasAuthoredMetersPerUnit(stage):
        return None
    apis = [schemas.ELASTIC_API] + (
        [schemas.COLOR_API] if schemas.has_api(prim, schemas.COLOR_API) else []
    )
    fallen = [
        p
        for api in apis
        for p in METRE_LENGTHS[api]
        if not (prim.GetAttribute(p.name) and prim.GetAttribute(p.name).HasAuthoredValue())
    ]
    if not fallen:
        return None
    mpu = UsdGeom.GetStageMetersPerUnit(stage)
    names = ", ".join(p.name for p in fallen)
    values = ", ".join(
        f"{p.name} {p.fallback:g} m = {p.fallback / mpu:g} stage units"  # type: ignore[operator]
        for p in fallen
    )
    return (
        f"{names} {'is' if len(fallen) == 1 else 'are'} not authored, so skintouch uses the"
        f" fallback defined in metres, converted with metersPerUnit; the stage does not author"
        f" metersPerUnit, so USD reads it as {mpu:g} ({values}). Author metersPerUnit on the"
        f" root layer ({stage.GetRootLayer().identifier}), or author {names} in stage units"
    )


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
            Among them, per elastic mesh, the lengths that fall back to metres on a stage
            that authors no ``metersPerUnit`` (:func:`length_fallbacks`).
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
        for prim in Usd.PrimRange.Stage(self.stage, _PREDICATE):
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
                fallback = length_fallbacks(prim)
                if fallback is not None:
                    self._warn(f"{prim.GetPath()}: {fallback}")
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
