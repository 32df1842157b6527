"""The parameter table: every schema attribute skintouch reads, in one place.

Each attribute of ``SkinTouchElasticAPI`` and ``SkinTouchColorAPI`` (``usd_schemas/schema.usda``)
is one :class:`Parameter` of :data:`PARAMETERS`: its USD type, its unit, its fallback (in
metres for a length), what it allows (a range or tokens), the API it belongs to and one line of
doc. The table drives

- the stage reader (:mod:`skintouch.stage.parameters`): fallbacks and ranges;
- the UsdValidation validators (:mod:`skintouch.validate`): what each one checks;
- the README's attribute tables (:func:`markdown_table`, :func:`readme_tables`);

and ``tests/test_params.py`` checks it against ``schema.usda`` and ``generatedSchema.usda``.

Units: a length is authored in stage units, and its fallback is in metres, converted with the
stage's ``metersPerUnit`` (so the schema declares no fallback for lengths); a time is in
seconds. Ranges are inclusive. The maximum of every length and every time is the engine's own
limit (:data:`MAX_COORDINATE`, :data:`MAX_SECONDS`), far beyond any real value: messages quote
it only for a value above it, and otherwise ask for a value ">= 0".
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

from skintouch import _engine
from skintouch.schemas import COLOR_API, ELASTIC_API

__all__ = [
    "LENGTH",
    "MAX_COORDINATE",
    "MAX_SECONDS",
    "PARAMETERS",
    "SECONDS",
    "Parameter",
    "by_api",
    "markdown_table",
    "readme_tables",
]

MAX_SECONDS, MAX_COORDINATE = _engine.MAX_SECONDS, _engine.MAX_COORDINATE
"""The engine's limits on any time (seconds) and any length or coordinate (stage units; 1e15
as the engine's float32 holds it)."""

LENGTH = "stage units"
"""The unit of a length. Its fallback is in metres, converted with ``metersPerUnit``."""
SECONDS = "s"
"""The unit of a time."""


@dataclass(frozen=True)
class Parameter:
    """One schema attribute skintouch reads."""

    name: str
    """The attribute's full name, e.g. ``"skintouch:regionRadius"``."""
    api: str
    """The applied API schema that declares it (``SkinTouchElasticAPI``, ``SkinTouchColorAPI``)."""
    usd_type: str
    """Its Sdf value type name as the schema declares it (``float``, ``token``, ...)."""
    doc: str
    """One line: what it does (the README's "meaning" column)."""
    unit: str = ""
    """:data:`LENGTH`, :data:`SECONDS` or ``""`` (no unit)."""
    fallback: float | str | None = None
    """What an unauthored attribute reads as: in metres for a length, seconds for a time.
    None: nothing (see :attr:`unauthored`)."""
    minimum: float | None = None
    """The smallest value allowed (inclusive), for numbers; per value, for arrays."""
    maximum: float | None = None
    """The largest value allowed (inclusive), for numbers; per value, for arrays."""
    tokens: tuple[str, ...] = ()
    """The allowed tokens, for tokens (the first is the fallback)."""
    uniform: bool = False
    """Declared ``uniform`` (not animatable)."""
    unauthored: str = "–"
    """What not authoring it means when there is no fallback value (the README's fallback
    column)."""
    required: bool = False
    """It must be authored when its API is applied (a ``TextureError`` otherwise)."""

    @property
    def is_length(self) -> bool:
        return self.unit == LENGTH

    def accepts(self, number: float) -> bool:
        """Whether ``number`` is finite and within the range (numbers only)."""
        low = -math.inf if self.minimum is None else self.minimum
        high = math.inf if self.maximum is None else self.maximum
        return math.isfinite(number) and low <= number <= high

    def rule(self, number: float | None = None) -> str:
        """How a value must be, for messages: ``"in [0, 1]"``, or ``">= 0"`` for a length or a
        time, whose maximum is only the engine's limit and is quoted (``"in [0, 1e+09]"``) only
        when ``number`` is finite and above it."""
        if self.minimum is None or self.maximum is None:
            raise ValueError(f"{self.name} has no range")
        above = number is not None and math.isfinite(number) and number > self.maximum
        if self.unit in (LENGTH, SECONDS) and not above:
            return f">= {self.minimum:g}"
        return f"in [{self.minimum:g}, {self.maximum:g}]"

    def choices(self) -> str:
        """The allowed tokens, for messages: ``'push' or 'slide'``."""
        allowed = self.tokens
        return ", ".join(f"'{a}'" for a in allowed[:-1]) + f" or '{allowed[-1]}'"

    def describe(self) -> str:
        """What a validator checks, in words: ``skintouch:elasticity finite and in [0, 1]``."""
        if self.tokens:
            return f"{self.name} among {', '.join(self.tokens)}"
        each = " (each value)" if self.usd_type.endswith("[]") else ""
        return f"{self.name}{each} finite and {self.rule()}"


def _length(
    name: str, api: str, fallback: float | None, doc: str, unauthored: str = "–"
) -> Parameter:
    return Parameter(
        name, api, "float", doc, LENGTH, fallback, 0.0, MAX_COORDINATE, unauthored=unauthored
    )


def _time(name: str, api: str, fallback: float, doc: str) -> Parameter:
    return Parameter(name, api, "float", doc, SECONDS, fallback, 0.0, MAX_SECONDS)


def _texture(name: str, api: str, doc: str, *, required: bool = False) -> Parameter:
    return Parameter(name, api, "asset", doc, required=required)


_E, _C = ELASTIC_API, COLOR_API

#: Every schema attribute skintouch reads, by name, in the schema's order.
PARAMETERS: Mapping[str, Parameter] = {
    p.name: p
    for p in (
        Parameter(
            "skintouch:elasticity",
            _E,
            "float",
            "uniform K in [0, 1]; multiplies the texture. 0 = rigid",
            fallback=1.0,
            minimum=0.0,
            maximum=1.0,
        ),
        _texture(
            "skintouch:elasticityTexture",
            _E,
            "grey image, brightness = K, bilinear through the UV primvar (vertex or faceVarying)",
        ),
        Parameter(
            "primvars:skintouch:elasticity",
            _E,
            "float[]",
            "per-vertex K (vertex interpolation); replaces the texture when authored",
            minimum=0.0,
            maximum=1.0,
        ),
        Parameter(
            "skintouch:uvPrimvar",
            _E,
            "token",
            "UV primvar for texture lookups",
            fallback="st",
            uniform=True,
        ),
        _length(
            "skintouch:regionRadius",
            _E,
            0.02,
            "how far the dent spreads, along the surface",
        ),
        Parameter(
            "skintouch:regionMode",
            _E,
            "token",
            "also bound the spread by the dominant skin `joint`, or by the `GeomSubset` of family"
            " `skintouch:region` (`subset`)",
            fallback="geodesic",
            tokens=("geodesic", "joint", "subset"),
            uniform=True,
        ),
        _time("skintouch:recoveryTime", _E, 0.4, "time to ease back to the input after contact"),
        Parameter(
            "skintouch:contactMode",
            _E,
            "token",
            "`push` (eq. 1: along the collider's motion relative to the skin) or `slide` (eq. 2)",
            fallback="push",
            tokens=("push", "slide"),
            uniform=True,
        ),
        Parameter(
            "skintouch:intersectionScale",
            _E,
            "float",
            "scales the pushed-out depth (the paper's user control of the collision magnitude)",
            fallback=1.0,
            minimum=0.0,
            maximum=_engine.MAX_INTERSECTION_SCALE,
        ),
        _length(
            "skintouch:maxDepth",
            _E,
            None,
            "the deepest a contact may dent the skin; 0: no cap. A collider that goes deeper"
            " leaves the skin inside it; the summary, a warning and the layer's"
            " `customLayerData` (`skintouch.residualPenetration`) name the prim, the frames and"
            " the worst residual, so the animation can be fixed. Without it a dent is still"
            " never deeper than 0.45 of the local thickness",
            unauthored="no cap",
        ),
        _texture(
            "skintouch:baseTexture",
            _C,
            "base skin colour (Fig. 11a), through the UV primvar",
            required=True,
        ),
        _texture(
            "skintouch:contactTexture",
            _C,
            "colour of pressed skin (Fig. 11b): pale, blanched",
            required=True,
        ),
        _texture(
            "skintouch:surroundTexture",
            _C,
            "colour around the contact and after it (Fig. 11c): flushed",
            required=True,
        ),
        _length(
            "skintouch:contactRadius",
            _C,
            0.003,
            "how far from the contact the contact colour reaches, along the surface",
        ),
        _length(
            "skintouch:surroundRadius",
            _C,
            0.012,
            "how far the surround (flushed) colour reaches",
        ),
        _length(
            "skintouch:peakDepth",
            _C,
            0.003,
            "press depth at full colour strength; a lighter press shows proportionally less",
        ),
        _time("skintouch:holdTime", _C, 0.3, "contact colour held after release"),
        _time(
            "skintouch:fadeTime",
            _C,
            1.2,
            "contact → surround; hold + fade stays within the normal capillary refill time of"
            " ≤ 2 s (Champion et al. 1981; Pickard et al. 2011)",
        ),
        _time(
            "skintouch:returnTime",
            _C,
            3.0,
            "surround → base (an artistic default: the flush outlasts the refill by seconds)",
        ),
    )
}


def by_api(api: str) -> tuple[Parameter, ...]:
    """The parameters of one API schema, in table order."""
    return tuple(p for p in PARAMETERS.values() if p.api == api)


# --- the README's tables ---------------------------------------------------------------------


def _fallback_text(p: Parameter) -> str:
    if p.required:
        return "required"
    if p.fallback is None:
        return p.unauthored
    if isinstance(p.fallback, str):
        return f"`{p.fallback}`"
    unit = {LENGTH: " m", SECONDS: " s"}.get(p.unit, "")
    return f"{p.fallback!r}{unit}"


def _allowed_text(p: Parameter) -> str:
    if p.tokens:
        return " \\| ".join(f"`{t}`" for t in p.tokens)
    if p.minimum is None or p.maximum is None:
        return "–"
    if p.unit in (LENGTH, SECONDS):
        return f"≥ {p.minimum:g} (at most {p.maximum:g})"
    return f"[{p.minimum:g}, {p.maximum:g}]"


def markdown_table(api: str) -> str:
    """The README's table of one API's attributes (markdown, one row per attribute, no
    trailing newline)."""
    rows = [
        "| attribute | type | unit | fallback | allowed | meaning |",
        "|---|---|---|---|---|---|",
    ]
    for p in by_api(api):
        kind = f"uniform {p.usd_type}" if p.uniform else p.usd_type
        rows.append(
            f"| `{p.name}` | {kind} | {p.unit or '–'} | {_fallback_text(p)} | {_allowed_text(p)}"
            f" | {p.doc} |"
        )
    return "\n".join(rows)


def readme_tables() -> str:
    """Both of the README's tables, as they stand under its "The schema" heading (paste them
    there when the table changes; ``tests/test_params.py`` checks that they are)."""
    return f"{markdown_table(ELASTIC_API)}\n\n{markdown_table(COLOR_API)}"
