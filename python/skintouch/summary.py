"""The summary of a run: what :func:`skintouch.simulate` did, per mesh and in all.

:class:`MeshTally` adds up one elastic mesh's engine steps, frame by frame, and gives its
:class:`MeshSummary`; :class:`Summary` is the whole run, printed by the CLI (``str()``).
:func:`mesh_warnings` words what the summaries tell a TD to look at (a mesh nothing touches,
skin left inside a collider). Lengths are in stage units, also shown in millimetres.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from skintouch import _engine
from skintouch.frames import frame_list

__all__ = ["RESIDUAL_TOLERANCE", "MeshSummary", "MeshTally", "Summary", "mesh_warnings"]


@dataclass(frozen=True)
class MeshSummary:
    """What happened to one elastic mesh over the range (lengths in stage units)."""

    path: str
    touched: bool
    frames_in_contact: int
    max_depth: float
    max_residual_penetration: float
    max_displacement: float
    frames_colored: int = 0
    """Frames whose colour weights differ from pure base (meshes with SkinTouchColorAPI)."""
    frames_with_residual: tuple[float, ...] = ()
    """Frames where skin is left inside a collider (deeper than ``skintouch:maxDepth`` or
    half the local thickness allows): the animation sinks the collider too far there."""
    frames_thickness_capped: tuple[float, ...] = ()
    """Frames where a dent was held within half the skin's local thickness (a collider sinking
    through a thin part, such as a finger)."""
    welded_points: int = 0
    """Points that are copies of another (UV seams, split shells), welded into one vertex."""
    surface: str = "cage"
    """Where contact was solved: ``cage`` (``subdivisionScheme`` none or bilinear) or ``limit
    surface (scheme, interpolateBoundary)`` for a subdivision surface."""


@dataclass(frozen=True)
class Summary:
    """What :func:`simulate` did. Lengths are in stage units (``meters_per_unit`` metres each),
    times in seconds."""

    input: Path
    output: Path
    root: Path | None
    frames: tuple[float, float]
    frame_count: int
    meshes: tuple[MeshSummary, ...]
    colliders: tuple[str, ...]
    frames_in_contact: int
    max_depth: float
    max_residual_penetration: float
    seconds: float
    max_substeps: int = 1
    """The most substeps a frame took (fast colliders get more than the preset's)."""
    bodies: tuple[str, ...] = ()
    """Elastic meshes in a two-body contact (each dented by the other)."""
    meters_per_unit: float = 1.0
    warnings: tuple[str, ...] = field(default=())

    @property
    def touched_meshes(self) -> tuple[str, ...]:
        """Paths of the meshes whose points were written to the layer."""
        return tuple(m.path for m in self.meshes if m.touched)

    def _length(self, value: float) -> str:
        """A stage-unit length, also in millimetres."""
        return f"{value:.6g} ({value * self.meters_per_unit * 1000.0:.3f} mm)"

    def __str__(self) -> str:
        lines = [
            f"input     {self.input}",
            f"output    {self.output}",
        ]
        if self.root is not None:
            lines.append(f"root      {self.root}")
        lines += [
            f"frames    {self.frames[0]:g}..{self.frames[1]:g} ({self.frame_count} frames,"
            f" {self.frames_in_contact} in contact, up to {self.max_substeps}"
            f" substep{'s' if self.max_substeps > 1 else ''} a frame)",
            f"colliders {len(self.colliders)}: {', '.join(self.colliders) or '-'}",
        ]
        if self.bodies:
            lines.append(f"bodies    {len(self.bodies)}: {', '.join(self.bodies)} (elastic)")
        lines += [
            f"meshes    {len(self.meshes)}",
        ]
        for m in self.meshes:
            if m.touched:
                state = "touched"
            elif m.frames_colored:
                state = "colour only (points not written)"
            else:
                state = "untouched (not written)"
            lines.append(
                f"  {m.path}: {state} (on its {m.surface});"
                f" {m.frames_in_contact} frames in contact,"
                f" max depth {self._length(m.max_depth)},"
                f" max displacement {self._length(m.max_displacement)},"
                f" residual penetration {self._length(m.max_residual_penetration)}"
                + (f"; colour on {m.frames_colored} frames" if m.frames_colored else "")
                + (
                    f"; {m.welded_points} seam copies welded to the points they coincide with"
                    if m.welded_points
                    else ""
                )
                + (
                    f"; left inside a collider on frames {frame_list(m.frames_with_residual)}"
                    if m.frames_with_residual
                    else ""
                )
                + (
                    "; held within half its thickness on frames"
                    f" {frame_list(m.frames_thickness_capped)}"
                    if m.frames_thickness_capped
                    else ""
                )
            )
        lines.append(f"time      {self.seconds:.3f} s")
        lines += [f"warning   {w}" for w in self.warnings]
        return "\n".join(lines)


#: Residual penetration deeper than this fraction of the region radius is reported.
RESIDUAL_TOLERANCE = 1e-4


@dataclass
class MeshTally:
    """One elastic mesh's steps over the run, added up frame by frame (:meth:`add`)."""

    path: str
    region_radius_world: float
    """The mesh's region radius: residual penetration beyond :data:`RESIDUAL_TOLERANCE` of it
    is reported."""
    frames_in_contact: int = 0
    frames_colored: int = 0
    max_depth: float = 0.0
    max_residual: float = 0.0
    max_displacement: float = 0.0
    residual_frames: list[float] = field(default_factory=list)
    thickness_frames: list[float] = field(default_factory=list)
    welded_points: int = 0
    surface: str = "cage"

    def add(self, step: _engine.MeshStep, t: float) -> None:
        """Count the mesh's step at time code ``t``."""
        if step.colored:
            self.frames_colored += 1
        if step.contact_vertex_count:
            self.frames_in_contact += 1
        self.max_depth = max(self.max_depth, step.max_depth_world)
        self.max_residual = max(self.max_residual, step.max_residual_penetration_world)
        if step.max_residual_penetration_world > RESIDUAL_TOLERANCE * self.region_radius_world:
            self.residual_frames.append(t)
        if step.thickness_capped_count:
            self.thickness_frames.append(t)
        self.max_displacement = max(self.max_displacement, step.max_displacement_world)

    def summary(self) -> MeshSummary:
        """What the steps added up to."""
        return MeshSummary(
            path=self.path,
            touched=self.max_displacement > 0.0,
            frames_in_contact=self.frames_in_contact,
            frames_colored=self.frames_colored,
            max_depth=self.max_depth,
            max_residual_penetration=self.max_residual,
            max_displacement=self.max_displacement,
            frames_with_residual=tuple(self.residual_frames),
            frames_thickness_capped=tuple(self.thickness_frames),
            welded_points=self.welded_points,
            surface=self.surface,
        )


def _mm(length: float, meters_per_unit: float) -> str:
    return f"{length * meters_per_unit * 1000.0:.3f} mm"


def mesh_warnings(
    meshes: Sequence[MeshSummary],
    capped: Mapping[str, bool],
    times: Sequence[float],
    meters_per_unit: float,
) -> list[str]:
    """The warnings the mesh summaries call for, in order: a mesh no collider touches in the
    frames ``times``, and skin left inside a collider (``capped``: by path, whether the mesh
    authors ``skintouch:maxDepth``)."""
    warnings = []
    for m in meshes:
        if m.frames_in_contact == 0:
            message = f"{m.path}: no collider touches it in frames {times[0]:g}..{times[-1]:g}"
            warnings.append(message)
        if m.frames_with_residual:
            frames = m.frames_with_residual
            worst = _mm(m.max_residual_penetration, meters_per_unit)
            message = (
                f"{m.path}: skin is left up to {worst} inside a"
                f" collider on {len(frames)} frame{'s' if len(frames) > 1 else ''}"
                f" ({frame_list(frames)})"
                + (", deeper than skintouch:maxDepth lets it dent" if capped[m.path] else "")
                + (
                    f", through a thin part (dents held within half its thickness on frames"
                    f" {frame_list(m.frames_thickness_capped)})"
                    if m.frames_thickness_capped
                    else ""
                )
                + "; fix the animation there"
            )
            warnings.append(message)
    return warnings
