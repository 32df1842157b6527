"""The schema parameters of a mesh: ``SkinTouchElasticAPI`` and ``SkinTouchColorAPI``, read
and validated once, as :class:`ElasticParams` and :class:`ColorParams`.

Fallbacks and ranges come from the one parameter table, :data:`skintouch.params.PARAMETERS`:
:func:`_read_float` and :func:`_read_token` look each attribute up there. An unauthored length
falls back to the table's value in metres, converted with the stage's ``metersPerUnit``; times
are in seconds. Errors are :class:`~skintouch.errors.SchemaError` (a texture that does not
resolve: :class:`~skintouch.errors.TextureError`) naming the prim, the attribute and the fix.
"""

from __future__ import annotations

from dataclasses import dataclass

from pxr import Usd

from skintouch import schemas
from skintouch.errors import SchemaError, TextureError
from skintouch.params import PARAMETERS
from skintouch.stage.authored import _authored_value

__all__ = [
    "DEFAULT_RECOVERY_TIME_S",
    "DEFAULT_REGION_RADIUS_M",
    "ColorParams",
    "ElasticParams",
]

_ATTR_ELASTICITY = "skintouch:elasticity"
_ATTR_TEXTURE = "skintouch:elasticityTexture"
_ATTR_UV_PRIMVAR = "skintouch:uvPrimvar"
_ATTR_REGION_RADIUS = "skintouch:regionRadius"
_ATTR_REGION_MODE = "skintouch:regionMode"
_ATTR_RECOVERY_TIME = "skintouch:recoveryTime"
_ATTR_CONTACT_MODE = "skintouch:contactMode"
_ATTR_INTERSECTION_SCALE = "skintouch:intersectionScale"
_ATTR_MAX_DEPTH = "skintouch:maxDepth"
_COLOR_TEXTURES = ("skintouch:baseTexture", "skintouch:contactTexture", "skintouch:surroundTexture")


def _fallback(name: str) -> float:
    """The table's fallback of the float attribute ``name`` (metres for a length)."""
    fallback = PARAMETERS[name].fallback
    assert isinstance(fallback, float), f"{name} has no float fallback"
    return fallback


DEFAULT_REGION_RADIUS_M = _fallback(_ATTR_REGION_RADIUS)
"""Fallback ``skintouch:regionRadius`` in metres, converted with the stage's metersPerUnit."""
DEFAULT_RECOVERY_TIME_S = _fallback(_ATTR_RECOVERY_TIME)
"""Fallback ``skintouch:recoveryTime`` in seconds."""


@dataclass(frozen=True)
class ElasticParams:
    """The uniform parameters of one elastic mesh (``SkinTouchElasticAPI``), validated. Their
    fallbacks and ranges are the parameter table's (:mod:`skintouch.params`)."""

    elasticity: float
    """Uniform K in [0, 1] (``skintouch:elasticity``); multiplies per-vertex K."""
    region_radius_world: float
    """Spread of the spring response along the surface, stage units."""
    region_mode: str
    """``"geodesic"`` | ``"joint"`` | ``"subset"``."""
    recovery_time_seconds: float
    """Seconds to return to the input shape after contact ends."""
    contact_mode: str
    """``"push"`` | ``"slide"``."""
    intersection_scale: float
    """Scale of the penetration depth pushed out."""
    uv_primvar: str
    """Texture-coordinate primvar name without ``primvars:``."""
    max_depth_world: float | None = None
    """The deepest a contact may dent the skin, stage units; None: no cap."""


@dataclass(frozen=True)
class ColorParams:
    """The colour change of one mesh (``SkinTouchColorAPI``), validated.

    Textures are resolved file paths; lengths are stage units, times seconds; fallbacks and
    ranges are the parameter table's (:mod:`skintouch.params`)."""

    base_texture: str
    contact_texture: str
    surround_texture: str
    contact_radius_world: float
    """Reach of the contact colour along the surface."""
    surround_radius_world: float
    """Reach of the surround colour along the surface."""
    peak_depth_world: float
    """Press depth at full strength."""
    hold_seconds: float
    """Contact colour held after release."""
    fade_seconds: float
    """Contact to surround colour."""
    return_seconds: float
    """Surround to base colour."""


def _read_float(prim: Usd.Prim, name: str, fallback: float | None = None) -> float:
    """The finite float attribute ``name`` of ``prim``, within its range in the parameter table;
    errors name the prim, the attribute and the range. Unauthored: ``fallback`` when given (a
    length's, already in stage units), else the table's fallback."""
    parameter = PARAMETERS[name]
    value = _authored_value(prim, name)
    if value is None:
        return _fallback(name) if fallback is None else fallback
    try:
        number = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise SchemaError(
            f"{prim.GetPath()}: {name} is {value!r}; author a float {parameter.rule()}"
        ) from None
    if not parameter.accepts(number):
        raise SchemaError(
            f"{prim.GetPath()}: {name} is {number!r}; use a finite value {parameter.rule(number)}"
        )
    return number


def _read_token(prim: Usd.Prim, name: str) -> str:
    """A token attribute among its allowed tokens in the parameter table (the first is the
    fallback)."""
    parameter = PARAMETERS[name]
    value = _authored_value(prim, name)
    if value is None:
        return str(parameter.fallback)
    if value not in parameter.tokens:
        raise SchemaError(f"{prim.GetPath()}: {name} is '{value}'; use {parameter.choices()}")
    return str(value)


def _read_uv_primvar_name(prim: Usd.Prim) -> str:
    fallback = str(PARAMETERS[_ATTR_UV_PRIMVAR].fallback)
    value = _authored_value(prim, _ATTR_UV_PRIMVAR)
    if value is None:
        return fallback
    name = str(value).removeprefix("primvars:")
    if not name:
        raise SchemaError(
            f"{prim.GetPath()}: {_ATTR_UV_PRIMVAR} is empty; name a texture-coordinate "
            f"primvar such as '{fallback}'"
        )
    return name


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


def _read_elastic_params(prim: Usd.Prim, meters_per_unit: float) -> ElasticParams:
    """Read and validate the uniform ``SkinTouchElasticAPI`` attributes of ``prim``.

    Unauthored attributes take the table's fallbacks; the region radius falls back to
    ``DEFAULT_REGION_RADIUS_M / meters_per_unit`` stage units.
    """
    return ElasticParams(
        elasticity=_read_float(prim, _ATTR_ELASTICITY),
        region_radius_world=_read_float(
            prim, _ATTR_REGION_RADIUS, _fallback(_ATTR_REGION_RADIUS) / meters_per_unit
        ),
        region_mode=_read_token(prim, _ATTR_REGION_MODE),
        recovery_time_seconds=_read_float(prim, _ATTR_RECOVERY_TIME),
        contact_mode=_read_token(prim, _ATTR_CONTACT_MODE),
        intersection_scale=_read_float(prim, _ATTR_INTERSECTION_SCALE),
        uv_primvar=_read_uv_primvar_name(prim),
        # Unauthored (the table's "no cap") and 0 both read as no cap.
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
    # The colour lengths' fallbacks are metres times 1 / metersPerUnit (the region radius's
    # are divided by it): the two can differ in the last bit, and results must not change.
    per_metre = 1.0 / meters_per_unit

    def length(name: str) -> float:
        return _read_float(prim, name, _fallback(name) * per_metre)

    return ColorParams(
        base_texture=textures[0],
        contact_texture=textures[1],
        surround_texture=textures[2],
        contact_radius_world=length("skintouch:contactRadius"),
        surround_radius_world=length("skintouch:surroundRadius"),
        peak_depth_world=length("skintouch:peakDepth"),
        hold_seconds=_read_float(prim, "skintouch:holdTime"),
        fade_seconds=_read_float(prim, "skintouch:fadeTime"),
        return_seconds=_read_float(prim, "skintouch:returnTime"),
    )
