"""Quality presets: the solver's speed-for-accuracy settings.

The presets live in the engine only (``_engine.quality_presets()``, the engine's own table);
:data:`QUALITIES` reads them once, and :func:`resolve_quality` applies a run's overrides
(``--iterations``, ``--substeps``, ``--substep-length``). ``docs/benchmarks.md`` has how they
were chosen.
"""

from __future__ import annotations

from dataclasses import dataclass

from skintouch import _engine

__all__ = [
    "DEFAULT_QUALITY",
    "QUALITIES",
    "Quality",
    "fraction_text",
    "markdown_table",
    "resolve_quality",
]


@dataclass(frozen=True)
class Quality:
    """A speed-for-accuracy preset of the solver (see ``docs/benchmarks.md``)."""

    iterations: int
    """Most relaxation sweeps per (sub)step."""
    tolerance: float
    """A sweep that moves no vertex more than this fraction of the largest contact
    displacement ends the relaxation."""
    substeps: int
    """Substeps per frame at least: collider and skin motion are interpolated inside a frame."""
    substep_length_fraction: float
    """More substeps are added so that no collider moves more than this fraction of the
    smallest region radius in one (0: off), so a fast tap is not missed between frames."""
    subdivision_levels: int = 0
    """Refinements of a subdivision surface's cage whose limit points contact is solved at
    (0: the cage points' own; 1: also each face's and edge's, a quarter of the depth a ball
    sinks between samples, for four times the work)."""


#: The presets (the engine's own table, ``src/quality.rs``): ``draft`` while blocking a shot,
#: ``balanced`` (the default) for everything else, ``reference`` as the converged ground truth
#: the others are measured against.
QUALITIES: dict[str, Quality] = {
    name: Quality(
        iterations=iterations,
        tolerance=tolerance,
        substeps=substeps,
        substep_length_fraction=fraction,
        subdivision_levels=levels,
    )
    for name, (iterations, tolerance, substeps, fraction, levels) in _engine.quality_presets()
}
DEFAULT_QUALITY = "balanced"


def resolve_quality(
    quality: str = DEFAULT_QUALITY,
    iterations: int | None = None,
    substeps: int | None = None,
    substep_length_fraction: float | None = None,
) -> Quality:
    """The preset named ``quality``, with the other arguments overriding it."""
    if quality not in QUALITIES:
        raise ValueError(f"quality is '{quality}'; use one of {', '.join(QUALITIES)}")
    preset = QUALITIES[quality]
    for name, value in (("iterations", iterations), ("substeps", substeps)):
        if value is not None and value < 1:
            raise ValueError(f"{name} is {value}; use at least 1")
    if substep_length_fraction is not None and not substep_length_fraction >= 0.0:
        raise ValueError(
            f"substep_length_fraction is {substep_length_fraction}; use 0 (off) or more"
        )
    return Quality(
        iterations=preset.iterations if iterations is None else iterations,
        tolerance=preset.tolerance,
        substeps=preset.substeps if substeps is None else substeps,
        substep_length_fraction=preset.substep_length_fraction
        if substep_length_fraction is None
        else substep_length_fraction,
        subdivision_levels=preset.subdivision_levels,
    )


def fraction_text(value: float) -> str:
    """``1/32`` for a unit fraction, else the number (``0.3``)."""
    if value > 0.0 and round(1.0 / value) > 1 and abs(1.0 / value - round(1.0 / value)) < 1e-6:
        return f"1/{round(1.0 / value)}"
    return f"{value:g}"


def _tolerance_text(value: float) -> str:
    """``1e-5`` for the engine's float32 tolerance."""
    mantissa, exponent = f"{value:.0e}".split("e")
    return f"{mantissa}e{int(exponent)}"


_SAMPLES = {
    0: "the cage points' limit points",
    1: "the once-refined cage's limit points (4x)",
}


def markdown_table() -> str:
    """The presets as ``docs/benchmarks.md`` shows them ("The presets"; markdown, no trailing
    newline); ``tests/test_quality.py`` checks that the page holds this table."""
    rows = [
        "| preset | CG iterations (max) | tolerance | substeps at least"
        " | substeps added so a collider moves at most … per substep"
        " | subdivision surfaces sampled at |",
        "|---|---|---|---|---|---|",
    ]
    for name, q in QUALITIES.items():
        label = f"`{name}` (default)" if name == DEFAULT_QUALITY else f"`{name}`"
        rows.append(
            f"| {label} | {q.iterations:,} | {_tolerance_text(q.tolerance)} | {q.substeps}"
            f" | {fraction_text(q.substep_length_fraction)} × the region radius"
            f" | {_SAMPLES[q.subdivision_levels]} |"
        )
    return "\n".join(rows)
