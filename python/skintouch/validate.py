"""Validation of skintouch's schemas with usd-core's ``UsdValidation``, and ``skintouch check``.

:func:`register` adds three Python validators to usd-core's ``UsdValidation.ValidationRegistry``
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

Every authored value is checked: the default and each time sample inside the validation time
range. Texture-sampled elasticity is not a validator's business (the texture is read when the
shot is opened). The three are grouped in the suite ``skintouch:Validators``.

:func:`check` is what ``skintouch check INPUT`` runs: every registered validator (the standard
ones and ours), then the shot opened as ``simulate`` opens it (:class:`skintouch.stage.Shot`,
which reads the geometry and the textures), without simulating or writing anything. Each
problem is a :class:`Problem`, printed as one line that names the prim and the attribute.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pxr import Usd, UsdValidation

from skintouch import schemas
from skintouch.errors import InternalError, SkinTouchError
from skintouch.params import Parameter, by_api

__all__ = [
    "BLEND_VALIDATOR",
    "COLOR_VALIDATOR",
    "ELASTIC_VALIDATOR",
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
                isTimeDependent=True,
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


def _problem(error: UsdValidation.ValidationError) -> Problem:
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
        severity = "warning"
        message += (
            "; expected where USD has no MaterialX node definitions (usd-core ships none):"
            " a MaterialX-enabled USD or renderer resolves it"
        )
    return Problem(
        prim=prim, attribute=attribute, message=message, severity=severity, source=source
    )


def _is_missing_materialx_node(source: str, message: str) -> bool:
    """A MaterialX standard node (``ND_*``) that this USD build cannot look up: not an
    error of the shot (``--material`` writes them)."""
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
    problems = [_problem(e) for e in errors if not e.HasNoError()]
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
