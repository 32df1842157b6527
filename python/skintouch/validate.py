"""Validation of skintouch's schemas with usd-core's ``UsdValidation``, and ``skintouch check``.

:func:`register` adds three Python validators to usd-core's ``UsdValidation.ValidationRegistry``
(idempotent; :func:`validate_stage` and :func:`check` call it), so they run beside the standard
ones in any ``UsdValidation.ValidationContext``:

- ``skintouch:ElasticParameters`` (schema type ``SkinTouchElasticAPI``):
  ``skintouch:elasticity`` and every value of ``primvars:skintouch:elasticity`` in [0, 1];
  ``skintouch:regionRadius`` and ``skintouch:recoveryTime`` finite and >= 0;
  ``skintouch:intersectionScale`` in [0, 10]; ``skintouch:regionMode`` and
  ``skintouch:contactMode`` among their allowed tokens.
- ``skintouch:ColorParameters`` (schema type ``SkinTouchColorAPI``): ``skintouch:contactRadius``,
  ``skintouch:surroundRadius``, ``skintouch:peakDepth``, ``skintouch:holdTime``,
  ``skintouch:fadeTime`` and ``skintouch:returnTime`` finite and >= 0.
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

from skintouch import _engine, schemas
from skintouch.errors import InternalError, SkinTouchError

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
_PRIMVAR_ELASTICITY = "primvars:skintouch:elasticity"
_ELASTIC_NON_NEGATIVE = (
    "skintouch:regionRadius",
    "skintouch:recoveryTime",
    "skintouch:intersectionScale",
    "skintouch:maxDepth",
)
#: Upper bounds beyond non-negative (the engine's own limits).
_MAXIMUM = {"skintouch:intersectionScale": _engine.MAX_INTERSECTION_SCALE}
_COLOR_NON_NEGATIVE = (
    "skintouch:contactRadius",
    "skintouch:surroundRadius",
    "skintouch:peakDepth",
    "skintouch:holdTime",
    "skintouch:fadeTime",
    "skintouch:returnTime",
)
_TOKENS = {
    "skintouch:regionMode": ("geodesic", "joint", "subset"),
    "skintouch:contactMode": ("push", "slide"),
}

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
    maximum: float = math.inf,
) -> list[UsdValidation.ValidationError]:
    """A float attribute finite and in [0, maximum] at every authored time."""
    rule = ">= 0" if maximum == math.inf else f"in [0, {maximum:g}]"
    for time, value in _authored_values(attr, time_range):
        number = _as_float(value)
        if number is None:
            return [
                _error(attr, "NotAFloat", f"{attr.GetName()} is {value!r}; author a float {rule}")
            ]
        if not (math.isfinite(number) and 0.0 <= number <= maximum):
            name = "OutOfRange" if math.isfinite(number) else "NotFinite"
            return [
                _error(
                    attr,
                    name,
                    f"{attr.GetName()} is {number:g}{_at(time)}; author a finite value {rule}",
                )
            ]
    return []


def _check_token(
    attr: Usd.Attribute,
    time_range: UsdValidation.ValidationTimeRange,
    allowed: tuple[str, ...],
) -> list[UsdValidation.ValidationError]:
    for _, value in _authored_values(attr, time_range):
        if value not in allowed:
            choices = ", ".join(f"'{a}'" for a in allowed[:-1]) + f" or '{allowed[-1]}'"
            return [_error(attr, "UnknownToken", f"{attr.GetName()} is '{value}'; use {choices}")]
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


def _first_elasticity_out_of_range(values: np.ndarray) -> str | None:
    values = values.ravel()
    bad = ~(np.isfinite(values) & (values >= 0.0) & (values <= 1.0))
    if not bad.any():
        return None
    first = int(np.flatnonzero(bad)[0])
    return (
        f"[{first}] is {values[first]:g} ({int(bad.sum())} of {values.size} values outside [0, 1])"
    )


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


def _elastic_parameters(
    prim: Usd.Prim, time_range: UsdValidation.ValidationTimeRange
) -> list[UsdValidation.ValidationError]:
    errors = _check_scalar(prim.GetAttribute("skintouch:elasticity"), time_range, maximum=1.0)
    for name in _ELASTIC_NON_NEGATIVE:
        errors += _check_scalar(prim.GetAttribute(name), time_range, _MAXIMUM.get(name, math.inf))
    for name, allowed in _TOKENS.items():
        errors += _check_token(prim.GetAttribute(name), time_range, allowed)
    errors += _check_arrays(
        prim.GetAttribute(_PRIMVAR_ELASTICITY),
        time_range,
        "ElasticityOutOfRange",
        _first_elasticity_out_of_range,
        "per-vertex K must be finite and in [0, 1]",
    )
    return errors


def _color_parameters(
    prim: Usd.Prim, time_range: UsdValidation.ValidationTimeRange
) -> list[UsdValidation.ValidationError]:
    errors: list[UsdValidation.ValidationError] = []
    for name in _COLOR_NON_NEGATIVE:
        errors += _check_scalar(prim.GetAttribute(name), time_range)
    return errors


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
        "SkinTouchElasticAPI: elasticity (uniform and per-vertex) in [0, 1]; regionRadius,"
        " recoveryTime and intersectionScale finite and >= 0; regionMode and contactMode among"
        " their allowed tokens. Every authored value, default and time samples.",
        _elastic_parameters,
    ),
    (
        COLOR_VALIDATOR,
        schemas.COLOR_API,
        "SkinTouchColorAPI: contactRadius, surroundRadius, peakDepth, holdTime, fadeTime and"
        " returnTime finite and >= 0. Every authored value, default and time samples.",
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
    from skintouch.simulate import frame_inputs
    from skintouch.stage import Shot, _open_stage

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
