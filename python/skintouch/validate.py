"""Validation of skintouch's schemas with usd-core's ``UsdValidation``, and ``skintouch check``.

:func:`register` adds four Python validators to usd-core's ``UsdValidation.ValidationRegistry``
(idempotent; :func:`validate_stage` and :func:`check` call it), so they run beside the standard
ones in any ``UsdValidation.ValidationContext``:

- ``skintouch:ElasticParameters`` (schema type ``SkinTouchElasticAPI``) and
  ``skintouch:ColorParameters`` (schema type ``SkinTouchColorAPI``): every attribute of the
  API in the parameter table (:data:`skintouch.params.PARAMETERS`) that has a range or tokens,
  against them: floats finite and in their range (``skintouch:elasticity`` in [0, 1],
  ``skintouch:intersectionScale`` in [0, 10], lengths and times >= 0, up to the engine's
  limits), every value of ``primvars:skintouch:elasticity`` likewise, tokens among the allowed
  ones. The validator's own doc lists them (:func:`skintouch.params.Parameter.describe`).
- ``skintouch:BlendWeights`` (any prim that authors it): every ``primvars:skintouch:blend``
  triple on the simplex, each weight >= 0 and the three summing to 1 within
  :data:`SIMPLEX_TOLERANCE`.
- ``skintouch:LengthFallbacks`` (schema type ``SkinTouchElasticAPI``): the stage authors no
  ``metersPerUnit`` and the mesh leaves a length unauthored whose fallback is defined in metres
  (``skintouch:regionRadius``; with ``SkinTouchColorAPI`` the contact and surround radii and
  the peak depth): the fallback is then converted with USD's fallback of 0.01 m per unit,
  whatever unit the shot was made in. The error names the attributes and says to author
  ``metersPerUnit`` on the root layer or the lengths themselves.

Every authored value is checked: the default and each time sample inside the validation time
range. Texture-sampled elasticity is not a validator's business (the texture is read when the
shot is opened). The four are grouped in the suite ``skintouch:Validators``.

:func:`check` is what ``skintouch check INPUT`` runs: every registered validator (the standard
ones and ours), then the shot opened as ``simulate`` opens it (:class:`skintouch.stage.Shot`,
which reads the geometry and the textures), without simulating or writing anything. Each
problem is a :class:`Problem`, printed as one line that names the prim and the attribute.

``check`` answers one question: will ``simulate`` do the right thing? So a problem is an error
(exit 3) only when it stops skintouch or makes its result wrong:

- anything skintouch's own validators report as an error;
- the shot failing to open as ``simulate`` opens it (``skintouch:Shot``);
- an error of one of the usd-core validators in :data:`ERROR_VALIDATORS` that concerns a prim
  skintouch reads (:class:`_ReadPrims`: the elastic meshes and colliders, their subsets, the
  skeletons, animations and SkelRoots that pose them, and the prims above them): a
  composition error (or any failed sublayer), a schema attribute of the wrong type, a skel
  binding UsdSkel ignores, a malformed ``skintouch:region`` subset family.

Every other usd-core finding, whatever its validator calls it, is a warning, listed with its
validator's name: materials and shaders (a shader input typed token where Sdr says string),
unresolved assets skintouch does not read (a sound's file), ``defaultPrim``, an unauthored
``metersPerUnit`` or ``upAxis`` when every length is authored, physics checks of what
skintouch does not simulate. :data:`ERROR_VALIDATORS` says why each listed one counts, and
why the others do not.
"""

from __future__ import annotations

import math
import os
import re
from collections.abc import Callable, Iterable
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from pxr import Sdf, Usd, UsdGeom, UsdPhysics, UsdSkel, UsdValidation

from skintouch import schemas
from skintouch.errors import InternalError, SkinTouchError
from skintouch.params import Parameter, by_api
from skintouch.stage.discovery import METRE_LENGTHS, length_fallbacks

__all__ = [
    "BLEND_VALIDATOR",
    "COLOR_VALIDATOR",
    "ELASTIC_VALIDATOR",
    "ERROR_VALIDATORS",
    "LENGTHS_VALIDATOR",
    "SIMPLEX_TOLERANCE",
    "SUITE",
    "Problem",
    "check",
    "register",
    "validate_stage",
]

ELASTIC_VALIDATOR = "skintouch:ElasticParameters"
COLOR_VALIDATOR = "skintouch:ColorParameters"
BLEND_VALIDATOR = "skintouch:BlendWeights"
LENGTHS_VALIDATOR = "skintouch:LengthFallbacks"
SUITE = "skintouch:Validators"
SIMPLEX_TOLERANCE = 1e-4
"""How far the three blend weights of a vertex may sum from 1."""

_BLEND = "primvars:skintouch:blend"


def _checked(
    api: str,
) -> tuple[tuple[Parameter, ...], tuple[Parameter, ...], tuple[Parameter, ...]]:
    """The parameters of ``api`` a validator checks, from the parameter table: the float
    scalars with a range, the float arrays with a range (per value), the tokens."""
    ranged = [p for p in by_api(api) if p.minimum is not None and p.maximum is not None]
    return (
        tuple(p for p in ranged if p.usd_type == "float"),
        tuple(p for p in ranged if p.usd_type == "float[]"),
        tuple(p for p in by_api(api) if p.tokens),
    )


_ELASTIC_SCALARS, _ELASTIC_ARRAYS, _ELASTIC_TOKENS = _checked(schemas.ELASTIC_API)
_COLOR_SCALARS, _COLOR_ARRAYS, _COLOR_TOKENS = _checked(schemas.COLOR_API)

_Error = UsdValidation.ValidationError
_ErrorType = UsdValidation.ValidationErrorType


# --- reading authored values -----------------------------------------------------------------


def _at(time: Usd.TimeCode) -> str:
    """ "" for the default value, " at time 12" for a time sample."""
    return "" if time.IsDefault() else f" at time {time.GetValue():g}"


def _authored_values(
    attr: Usd.Attribute, time_range: UsdValidation.ValidationTimeRange
) -> list[tuple[Usd.TimeCode, object]]:
    """The attribute's authored default (if the range includes it) and its time samples
    inside the range, as (time, value). Fallbacks of the schema are not authored values."""
    if not attr or not attr.HasAuthoredValue():
        return []
    values: list[tuple[Usd.TimeCode, object]] = []
    default = Usd.TimeCode.Default()
    if (
        time_range.IncludesTimeCodeDefault()
        and attr.GetResolveInfo(default).GetSource() == Usd.ResolveInfoSourceDefault
    ):
        values.append((default, attr.Get(default)))
    for t in attr.GetTimeSamplesInInterval(time_range.GetInterval()):
        values.append((Usd.TimeCode(t), attr.Get(t)))
    return values


def _error(attr: Usd.Attribute, name: str, message: str) -> UsdValidation.ValidationError:
    """An error whose site is the attribute; ``message`` starts with the attribute's name."""
    site = UsdValidation.ValidationErrorSite(attr.GetStage(), attr.GetPath())
    return _Error(name, _ErrorType.Error, [site], message)


def _as_float(value: object) -> float | None:
    try:
        return float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        return None


def _check_scalar(
    attr: Usd.Attribute,
    time_range: UsdValidation.ValidationTimeRange,
    parameter: Parameter,
) -> list[UsdValidation.ValidationError]:
    """A float attribute finite and in the parameter's range at every authored time."""
    for time, value in _authored_values(attr, time_range):
        number = _as_float(value)
        if number is None:
            return [
                _error(
                    attr,
                    "NotAFloat",
                    f"{attr.GetName()} is {value!r}; author a float {parameter.rule()}",
                )
            ]
        if not parameter.accepts(number):
            name = "OutOfRange" if math.isfinite(number) else "NotFinite"
            return [
                _error(
                    attr,
                    name,
                    f"{attr.GetName()} is {number:g}{_at(time)}; author a finite value"
                    f" {parameter.rule(number)}",
                )
            ]
    return []


def _check_token(
    attr: Usd.Attribute,
    time_range: UsdValidation.ValidationTimeRange,
    parameter: Parameter,
) -> list[UsdValidation.ValidationError]:
    for _, value in _authored_values(attr, time_range):
        if value not in parameter.tokens:
            return [
                _error(
                    attr,
                    "UnknownToken",
                    f"{attr.GetName()} is '{value}'; use {parameter.choices()}",
                )
            ]
    return []


def _check_arrays(
    attr: Usd.Attribute,
    time_range: UsdValidation.ValidationTimeRange,
    name: str,
    first_bad: Callable[[np.ndarray], str | None],
    rule: str,
) -> list[UsdValidation.ValidationError]:
    """Run ``first_bad`` on every authored array; one error naming the first bad sample and
    how many there are. ``first_bad`` returns None when the array is fine, else what is wrong,
    starting with an index (``"[3] is 2"``) or a verb (``"has shape ..."``)."""
    bad: list[tuple[Usd.TimeCode, str]] = []
    samples = _authored_values(attr, time_range)
    for time, value in samples:
        if value is None:
            continue
        problem = first_bad(np.asarray(value, dtype=np.float64))
        if problem is not None:
            bad.append((time, problem))
    if not bad:
        return []
    time, problem = bad[0]
    count = f", and {len(bad) - 1} more of {len(samples)} samples" if len(bad) > 1 else ""
    separator = "" if problem.startswith("[") else " "
    message = f"{attr.GetName()}{separator}{problem}{_at(time)}{count}; {rule}"
    return [_error(attr, name, message)]


def _first_out_of_range(parameter: Parameter) -> Callable[[np.ndarray], str | None]:
    """The ``first_bad`` of :func:`_check_arrays` for a float array with a range per value."""
    low, high = parameter.minimum, parameter.maximum

    def first_bad(values: np.ndarray) -> str | None:
        values = values.ravel()
        bad = ~(np.isfinite(values) & (values >= low) & (values <= high))
        if not bad.any():
            return None
        first = int(np.flatnonzero(bad)[0])
        return (
            f"[{first}] is {values[first]:g} ({int(bad.sum())} of {values.size} values outside"
            f" [{low:g}, {high:g}])"
        )

    return first_bad


def _first_off_simplex(weights: np.ndarray) -> str | None:
    if weights.size == 0:
        return None
    if weights.ndim != 2 or weights.shape[1] != 3:
        return f"has shape {weights.shape}, not one (base, contact, surround) triple per vertex"
    sums = weights.sum(axis=1)
    bad = ~(
        np.isfinite(weights).all(axis=1)
        & (weights >= 0.0).all(axis=1)
        & (np.abs(sums - 1.0) <= SIMPLEX_TOLERANCE)
    )
    if not bad.any():
        return None
    first = int(np.flatnonzero(bad)[0])
    w = ", ".join(f"{x:g}" for x in weights[first])
    return (
        f"[{first}] is ({w}), summing to {sums[first]:g}"
        f" ({int(bad.sum())} of {len(weights)} vertices off the simplex)"
    )


# --- the validators --------------------------------------------------------------------------


def _guarded(
    task: Callable[[Usd.Prim, UsdValidation.ValidationTimeRange], list],
) -> Callable[[Usd.Prim, UsdValidation.ValidationTimeRange], list]:
    """A validator task that reports its own failure as an error instead of a Tf error."""

    def run(prim: Usd.Prim, time_range: UsdValidation.ValidationTimeRange) -> list:
        try:
            return task(prim, time_range)
        except Exception as error:  # a validator must never take the validation down
            site = UsdValidation.ValidationErrorSite(prim.GetStage(), prim.GetPath())
            return [
                _Error(
                    "ValidatorFailed",
                    _ErrorType.Error,
                    [site],
                    f"skintouch's validator could not read the prim ({error}); check its "
                    "skintouch: attributes",
                )
            ]

    return run


def _check_parameters(
    prim: Usd.Prim,
    time_range: UsdValidation.ValidationTimeRange,
    scalars: tuple[Parameter, ...],
    arrays: tuple[Parameter, ...],
    tokens: tuple[Parameter, ...],
) -> list[UsdValidation.ValidationError]:
    """Every parameter of one API against its range or tokens in the parameter table."""
    errors: list[UsdValidation.ValidationError] = []
    for p in scalars:
        errors += _check_scalar(prim.GetAttribute(p.name), time_range, p)
    for p in tokens:
        errors += _check_token(prim.GetAttribute(p.name), time_range, p)
    for p in arrays:  # per-vertex K, the one array parameter
        errors += _check_arrays(
            prim.GetAttribute(p.name),
            time_range,
            "ElasticityOutOfRange",
            _first_out_of_range(p),
            f"per-vertex K must be finite and {p.rule()}",
        )
    return errors


def _elastic_parameters(
    prim: Usd.Prim, time_range: UsdValidation.ValidationTimeRange
) -> list[UsdValidation.ValidationError]:
    return _check_parameters(prim, time_range, _ELASTIC_SCALARS, _ELASTIC_ARRAYS, _ELASTIC_TOKENS)


def _color_parameters(
    prim: Usd.Prim, time_range: UsdValidation.ValidationTimeRange
) -> list[UsdValidation.ValidationError]:
    return _check_parameters(prim, time_range, _COLOR_SCALARS, _COLOR_ARRAYS, _COLOR_TOKENS)


def _doc(api: str, checked: tuple[tuple[Parameter, ...], ...]) -> str:
    """A validator's doc: what it checks, from the parameter table."""
    rules = "; ".join(p.describe() for group in checked for p in group)
    return f"{api}: {rules}. Every authored value, default and time samples."


def _blend_weights(
    prim: Usd.Prim, time_range: UsdValidation.ValidationTimeRange
) -> list[UsdValidation.ValidationError]:
    if prim.IsPseudoRoot():
        return []
    return _check_arrays(
        prim.GetAttribute(_BLEND),
        time_range,
        "BlendNotOnSimplex",
        _first_off_simplex,
        f"each (base, contact, surround) triple must be >= 0 and sum to 1 (within"
        f" {SIMPLEX_TOLERANCE:g})",
    )


def _length_fallbacks(
    prim: Usd.Prim, time_range: UsdValidation.ValidationTimeRange
) -> list[UsdValidation.ValidationError]:
    """An error when the stage authors no ``metersPerUnit`` and the prim leaves a length
    unauthored whose fallback is defined in metres (:func:`skintouch.stage.discovery.
    length_fallbacks`, which ``simulate`` reports as a warning)."""
    message = length_fallbacks(prim)
    if message is None:
        return []
    site = UsdValidation.ValidationErrorSite(prim.GetStage(), prim.GetPath())
    return [_Error("MetersPerUnitNotAuthored", _ErrorType.Error, [site], message)]


_VALIDATORS = (
    (
        ELASTIC_VALIDATOR,
        schemas.ELASTIC_API,
        _doc(schemas.ELASTIC_API, (_ELASTIC_SCALARS, _ELASTIC_ARRAYS, _ELASTIC_TOKENS)),
        _elastic_parameters,
    ),
    (
        COLOR_VALIDATOR,
        schemas.COLOR_API,
        _doc(schemas.COLOR_API, (_COLOR_SCALARS, _COLOR_ARRAYS, _COLOR_TOKENS)),
        _color_parameters,
    ),
    (
        BLEND_VALIDATOR,
        None,
        "primvars:skintouch:blend: every (base, contact, surround) triple >= 0 and summing to 1"
        f" within {SIMPLEX_TOLERANCE:g}, at every authored time sample.",
        _blend_weights,
    ),
    (
        LENGTHS_VALIDATOR,
        schemas.ELASTIC_API,
        "Lengths with fallbacks in metres ("
        + ", ".join(p.name for api in METRE_LENGTHS for p in METRE_LENGTHS[api])
        + ") left unauthored on a stage that does not author metersPerUnit.",
        _length_fallbacks,
    ),
)


def register() -> None:
    """Register skintouch's validators and their suite with usd-core (idempotent).

    Called lazily (by :func:`validate_stage` and :func:`check`), not on ``import skintouch``:
    creating the validation registry earlier would keep validator plugins registered after
    the import from being found.
    """
    schemas.register()  # the schema types must be known before validators name them
    registry = UsdValidation.ValidationRegistry()
    validators = []
    for name, schema_type, doc, task in _VALIDATORS:
        if not registry.HasValidator(name):
            metadata = UsdValidation.ValidatorMetadata(
                name=name,
                doc=doc,
                keywords=["skintouch"],
                schemaTypes=[schema_type] if schema_type else [],
                isTimeDependent=name != LENGTHS_VALIDATOR,
            )
            registry.RegisterPrimValidator(metadata, _guarded(task))
        validators.append(registry.GetOrLoadValidatorByName(name))
    if not registry.HasValidatorSuite(SUITE):
        suite = UsdValidation.ValidatorMetadata(
            name=SUITE,
            doc="All of skintouch's validators.",
            keywords=["skintouch"],
            isSuite=True,
        )
        registry.RegisterValidatorSuite(suite, validators)


# --- running them ----------------------------------------------------------------------------


@dataclass(frozen=True)
class Problem:
    """One thing wrong with (or worth knowing about) a shot."""

    prim: str
    """The prim path ("" when the problem is the file or the stage as a whole)."""
    attribute: str | None
    """The attribute or relationship name, when the problem is one."""
    message: str
    """What is wrong and how to fix it (for our validators it starts with the attribute)."""
    severity: str
    """``"error"``, ``"warning"`` or ``"info"``; only errors fail ``skintouch check``."""
    source: str
    """The validator's name, or ``"skintouch:Shot"`` for what opening the shot reported."""

    def __str__(self) -> str:
        where = f"{self.prim}: " if self.prim and not self.message.startswith(self.prim) else ""
        return f"{where}{self.message} [{self.source}]"


_SEVERITY = {
    _ErrorType.Error: "error",
    _ErrorType.Warn: "warning",
    _ErrorType.Info: "info",
}


ERROR_VALIDATORS: dict[str, str] = {
    "usdValidation:CompositionErrorTest": "an arc that does not compose (a sublayer of the"
    " shot, or a reference, payload, inherit or specialize on a prim skintouch reads, above"
    " or below one): the opinions it would bring are missing, so skintouch would read another"
    " shot than the one authored",
    "usdValidation:AttributeTypeMismatch": "an attribute of a prim skintouch reads (or an"
    " xformOp above one) not of its schema's type: USD reads no value from it",
    "usdSkelValidators:SkelBindingApiAppliedValidator": "skel: binding properties without"
    " SkelBindingAPI on a prim skintouch reads or above one: UsdSkel ignores them, so the"
    " mesh is not posed as its rig says",
    "usdSkelValidators:SkelBindingApiValidator": "SkelBindingAPI on a prim skintouch reads or"
    " above one that is not under a SkelRoot: UsdSkel does not skin it",
    "usdGeomValidators:SubsetFamilies": "the skintouch:region GeomSubset family of an elastic"
    " mesh is not what its family type says (other families: a warning)",
}
"""The usd-core validators whose errors fail ``skintouch check`` (exit 3), with why, when
they concern what skintouch reads (:func:`_concerns_read_prims`). Every other usd-core
finding is a warning. Deliberately warnings: ``usdGeomValidators:StageMetadataChecker`` (an
unauthored ``metersPerUnit`` is an error only when a length falls back:
:data:`LENGTHS_VALIDATOR`; ``upAxis`` is copied, never used), ``usdUtilsValidators:*``
(an unresolved asset: the textures skintouch reads are resolved when the shot opens, the
layers by composition), ``usdShadeValidators:*`` and ``usdLuxValidators:*`` (materials and
lights are not read), ``usdPhysicsValidators:ColliderChecker`` (it flags non-uniform scale
on primitives, which skintouch takes exactly: a scaled sphere is an ellipsoid) and the other
physics checkers (rigid bodies, joints and articulations are not simulated),
``usdGeomValidators:EncapsulationChecker`` (a nested Gprim is read as any other),
``usdGeomValidators:SubsetParentIsImageable`` (the subsets skintouch reads are children of
its meshes), ``usdValidation:StageMetadataChecker`` (``defaultPrim``), ``usdMediaValidators:*``
(sound and authorship records)."""


@dataclass(frozen=True)
class _ReadPrims:
    """The prims skintouch reads: the elastic meshes, the colliders, and the skeletons,
    animations and SkelRoots that pose them (found as :class:`skintouch.stage.Shot` finds
    them, without reading their geometry)."""

    posed: frozenset[Sdf.Path]
    """Elastic meshes and colliders: their subsets (descendants) are read too."""
    rigs: frozenset[Sdf.Path]
    """Skeletons, their animations and SkelRoots binding one of :attr:`posed`."""

    @staticmethod
    def of(stage: Usd.Stage) -> _ReadPrims:
        predicate = Usd.PrimDefaultPredicate
        posed: set[Sdf.Path] = set()
        roots: list[UsdSkel.Root] = []
        for prim in Usd.PrimRange.Stage(stage, predicate):
            if schemas.has_api(prim, schemas.ELASTIC_API) or (
                prim.HasAPI(UsdPhysics.CollisionAPI) and prim.IsA(UsdGeom.Gprim)
            ):
                posed.add(prim.GetPath())
            if prim.IsA(UsdSkel.Root):
                roots.append(UsdSkel.Root(prim))
        rigs: set[Sdf.Path] = set()
        cache = UsdSkel.Cache()
        for root in roots:
            cache.Populate(root, predicate)
            for binding in cache.ComputeSkelBindings(root, predicate):
                targets = {q.GetPrim().GetPath() for q in binding.GetSkinningTargets()}
                if targets & posed:
                    skel_query = cache.GetSkelQuery(binding.GetSkeleton())
                    rigs |= {root.GetPath(), skel_query.GetSkeleton().GetPath()}
                    animation = skel_query.GetAnimQuery().GetPrim()
                    if animation:
                        rigs.add(animation.GetPath())
        return _ReadPrims(frozenset(posed), frozenset(rigs))

    def concerns(self, prim: str, attribute: str | None, *, ancestors_all: bool) -> bool:
        """Whether a finding at ``prim`` (and ``attribute``) concerns what skintouch reads:
        the prim is read, or is below an elastic mesh or collider (its subsets), or is above
        a read prim (its transform, its composition; with ``ancestors_all`` False only an
        xformOp there counts)."""
        if not prim:
            return False
        path = Sdf.Path(prim)
        read = self.posed | self.rigs
        if path in read or any(path.HasPrefix(p) for p in self.posed):
            return True
        above = any(p.HasPrefix(path) for p in read)
        return above and (ancestors_all or (attribute or "").startswith("xformOp"))


def _concerns_read_prims(source: str, problem: Problem, read: _ReadPrims) -> bool:
    """Whether a usd-core finding of one of :data:`ERROR_VALIDATORS` concerns what
    skintouch reads (then an error fails the check)."""
    if source == "usdValidation:CompositionErrorTest":
        # No prim: a sublayer of the root layer stack, which may hold any of the shot.
        return not problem.prim or read.concerns(problem.prim, None, ancestors_all=True)
    if source == "usdValidation:AttributeTypeMismatch":
        return read.concerns(problem.prim, problem.attribute, ancestors_all=False)
    if source == "usdGeomValidators:SubsetFamilies":
        family = re.search(r"subset family '([^']*)'", problem.message)
        return (
            problem.prim != ""
            and Sdf.Path(problem.prim) in read.posed
            and (family is None or family.group(1) == _REGION_FAMILY)
        )
    return read.concerns(problem.prim, problem.attribute, ancestors_all=True)


_REGION_FAMILY = "skintouch:region"


def _problem(error: UsdValidation.ValidationError, read: _ReadPrims) -> Problem:
    prim, attribute = "", None
    for site in error.GetSites():
        if site.IsProperty():
            path = site.GetProperty().GetPath()
            prim, attribute = str(path.GetPrimPath()), path.name
            break
        if site.IsPrim() and not site.GetPrim().IsPseudoRoot():
            prim = str(site.GetPrim().GetPath())
            break
    source = error.GetValidator().GetMetadata().name if error.GetValidator() else ""
    message, severity = error.GetMessage(), _SEVERITY.get(error.GetType(), "error")
    if _is_missing_materialx_node(source, message):
        message += (
            "; expected where USD has no MaterialX node definitions (usd-core ships none):"
            " a MaterialX-enabled USD or renderer resolves it"
        )
    problem = Problem(
        prim=prim, attribute=attribute, message=message, severity=severity, source=source
    )
    if source.startswith("skintouch:"):
        return problem
    if severity == "error" and source in ERROR_VALIDATORS:
        if _concerns_read_prims(source, problem, read):
            return problem
        if source == "usdValidation:CompositionErrorTest":
            message += (
                "; skintouch reads no prim there, but it would miss a collider or an elastic"
                " mesh the missing layer holds"
            )
    return replace(problem, message=message, severity="warning")


def _is_missing_materialx_node(source: str, message: str) -> bool:
    """A MaterialX standard node (``ND_*``) that this USD build cannot look up (``--material``
    writes them): a MaterialX-enabled USD resolves it."""
    return (
        source == "usdShadeValidators:ShaderSdrCompliance"
        and "shaderId 'ND_" in message
        and "not found in sdrRegistry" in message
    )


def validate_stage(
    stage: Usd.Stage,
    time_range: UsdValidation.ValidationTimeRange | None = None,
    *,
    standard: bool = True,
) -> list[Problem]:
    """Run skintouch's validators on ``stage`` (and, with ``standard``, every other
    registered UsdValidation validator); problems sorted by prim path.

    Severities are ``skintouch check``'s: skintouch's own validators keep theirs; a usd-core
    error is an error only from one of :data:`ERROR_VALIDATORS` and about a prim skintouch
    reads; every other usd-core finding is a warning.

    ``time_range``: the time samples to check (default: all of them and the default value).
    """
    register()
    registry = UsdValidation.ValidationRegistry()
    if standard:
        validators = registry.GetOrLoadAllValidators()
    else:
        validators = registry.GetOrLoadValidatorsByName([n for n, *_ in _VALIDATORS])
    context = UsdValidation.ValidationContext(validators)
    errors = context.Validate(stage) if time_range is None else context.Validate(stage, time_range)
    read = _ReadPrims.of(stage)
    problems = [_problem(e, read) for e in errors if not e.HasNoError()]
    return sorted(problems, key=lambda p: (p.prim, p.attribute or "", p.message))


def _already_reported(error: SkinTouchError, problems: Iterable[Problem]) -> bool:
    """Whether opening the shot failed on an attribute a validator has already named."""
    text = str(error)
    return any(
        p.severity == "error" and p.attribute and text.startswith(f"{p.prim}: {p.attribute} ")
        for p in problems
    )


def check(input: str | os.PathLike[str]) -> list[Problem]:
    """What ``skintouch check INPUT`` reports: every UsdValidation validator's problems
    (standard and skintouch's), then what opening the shot for simulation reports: the shot
    is read as ``simulate`` reads it (parameters, geometry, textures) and evaluated at every
    frame of its range (skinned points, collider poses), but nothing is simulated or
    written. Opening stops at the first schema, geometry or texture error; warnings are
    problems of severity ``"warning"``. The input is opened read-only.

    Raises StageError when ``input`` is missing or is not a USD stage.
    """
    from skintouch.pipeline import frame_inputs
    from skintouch.stage import Shot
    from skintouch.stage.discovery import _open_stage

    path = Path(input)
    problems = validate_stage(_open_stage(path))
    shot = None
    try:
        shot = Shot(path)
        for time_code in shot.frame_time_codes():
            frame_inputs(shot, time_code)
    except InternalError:
        raise  # a bug in skintouch, not a problem of the input
    except SkinTouchError as error:
        if not _already_reported(error, problems):
            problems.append(Problem("", None, str(error), "error", "skintouch:Shot"))
    if shot is not None:
        problems += [Problem("", None, w, "warning", "skintouch:Shot") for w in shot.warnings]
    return problems
