"""The pipeline stage end to end: stage → engine → layer.

:func:`simulate` reads the shot (:mod:`skintouch.stage`), steps one engine
:class:`~skintouch._engine.Scene` frame by frame, and writes the override layer
(:mod:`skintouch.layer`). The input is never modified; the output replaces an earlier one only
once it is complete.
"""

from __future__ import annotations

import logging
import os
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from pxr import Sdf

from skintouch import _engine
from skintouch.errors import SchemaError, StageError
from skintouch.layer import OverrideLayer, check_output_path, check_root_path, write_root_layer
from skintouch.pipeline import EnginePipeline, frame_inputs
from skintouch.stage import Collider, ElasticMesh, Shot

log = logging.getLogger("skintouch")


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


#: The presets (the engine's own table, ``sim::PRESETS``): ``draft`` while blocking a shot,
#: ``balanced`` (the default) for everything else, ``reference`` as the converged ground truth
#: the others are measured against.
QUALITIES: dict[str, Quality] = {
    name: Quality(
        iterations=iterations,
        tolerance=tolerance,
        substeps=substeps,
        substep_length_fraction=fraction,
    )
    for name, (iterations, tolerance, substeps, fraction) in _engine.quality_presets()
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
    )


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
                f"  {m.path}: {state}; {m.frames_in_contact} frames in contact,"
                f" max depth {self._length(m.max_depth)},"
                f" max displacement {self._length(m.max_displacement)},"
                f" residual penetration {self._length(m.max_residual_penetration)}"
                + (f"; colour on {m.frames_colored} frames" if m.frames_colored else "")
                + (
                    f"; left inside a collider on frames {_frame_list(m.frames_with_residual)}"
                    if m.frames_with_residual
                    else ""
                )
                + (
                    "; held within half its thickness on frames"
                    f" {_frame_list(m.frames_thickness_capped)}"
                    if m.frames_thickness_capped
                    else ""
                )
            )
        lines.append(f"time      {self.seconds:.3f} s")
        lines += [f"warning   {w}" for w in self.warnings]
        return "\n".join(lines)


#: Residual penetration deeper than this fraction of the region radius is reported.
RESIDUAL_TOLERANCE = 1e-4


def _mm(length: float, shot: Shot) -> str:
    return f"{length * shot.meters_per_unit * 1000.0:.3f} mm"


def _frame_list(frames: tuple[float, ...]) -> str:
    """``3-7, 12`` for frames 3, 4, 5, 6, 7 and 12."""
    runs: list[list[float]] = []
    for t in frames:
        if runs and t - runs[-1][-1] == 1.0:
            runs[-1].append(t)
        else:
            runs.append([t])
    return ", ".join(f"{r[0]:g}" if len(r) == 1 else f"{r[0]:g}-{r[-1]:g}" for r in runs)


def _frame_range(shot: Shot, frames: tuple[float, float] | None) -> list[float]:
    """The time codes to simulate: the shot's frames, or those of ``frames`` (inclusive)."""
    if frames is None:
        return shot.frame_time_codes()
    start, end = frames
    if not (np.isfinite(start) and np.isfinite(end)):
        raise StageError(f"{shot.path}: frame range {start}:{end} is not finite")
    if end < start:
        raise StageError(
            f"{shot.path}: frame range {start:g}:{end:g} is reversed; give START:END with"
            " START <= END"
        )
    count = int(np.floor(end - start + 1e-9)) + 1
    return [float(start + k) for k in range(count)]


def _add_mesh(scene: _engine.Scene, mesh: ElasticMesh) -> int:
    p = mesh.params
    return scene.add_mesh(
        str(mesh.path),
        mesh.face_vertex_counts,
        mesh.face_vertex_indices,
        mesh.num_points,
        mesh.elasticity.astype(np.float32),
        mesh.region_labels.astype(np.int32),
        p.region_radius_world,
        p.recovery_time_seconds,
        p.contact_mode,
        p.intersection_scale,
        mesh.left_handed,
        output_normals=mesh.normals_attr is not None,
        max_depth_world=p.max_depth_world,
    )


def _add_collider(scene: _engine.Scene, collider: Collider) -> int:
    name = str(collider.path)
    if collider.kind == "sphere":
        return scene.add_sphere_collider(name, collider.radius)
    if collider.kind == "cube":
        return scene.add_cuboid_collider(name, tuple(collider.half_extents))
    if collider.kind == "capsule":
        return scene.add_capsule_collider(
            name, collider.radius, collider.half_height, collider.axis
        )
    if collider.kind == "cylinder":
        return scene.add_cylinder_collider(
            name, collider.radius, collider.half_height, collider.axis
        )
    if collider.kind == "cone":
        return scene.add_cone_collider(name, collider.radius, collider.half_height, collider.axis)
    return scene.add_mesh_collider(
        name,
        collider.face_vertex_counts,
        collider.face_vertex_indices,
        collider.num_points,
        collider.left_handed,
    )


def _output_normals(
    scene: _engine.Scene,
    index: int,
    mesh: ElasticMesh,
    time_code: float,
    step: _engine.MeshStep,
    points_world: np.ndarray,
) -> np.ndarray | None:
    """Normals for the layer when the input authors them: the input's own normals, posed,
    turned by exactly the change the dent made to the vertex normal (only the vertices the
    engine lists in ``step.normal_vertices`` change), so that untouched vertices keep their
    authored normals bit for bit."""
    if mesh.normals_attr is None:
        return None
    authored = mesh.normals_world(time_code, points_world)
    if authored is None:
        return scene.vertex_normals(index, step.points_world)
    changed = step.normal_vertices
    if len(changed) == 0:
        return authored
    turned = authored.copy()
    turned[changed] = _engine.turn_normals(
        np.ascontiguousarray(authored[changed]), step.input_normals_world, step.normals_world
    )
    return turned


def srgb_to_linear(values: np.ndarray) -> np.ndarray:
    """sRGB-encoded values in [0, 1] to linear light (the sRGB transfer function)."""
    v = np.clip(values, 0.0, 1.0)
    return np.where(v <= 0.04045, v / 12.92, ((v + 0.055) / 1.055) ** 2.4)


#: Texture files whose values are already linear; every other format is taken as sRGB.
LINEAR_TEXTURE_SUFFIXES = (".exr", ".hdr")


class _ColorBake:
    """The three colour textures of one mesh sampled once at its UVs, blended per frame.

    ``primvars:displayColor`` is linear (USD's default ``lin_rec709``, as usdview shows it),
    so 8- and 16-bit textures are decoded from sRGB first and blended in linear light."""

    def __init__(self, mesh: ElasticMesh) -> None:
        assert mesh.color is not None and mesh.color_samples is not None
        assert mesh.color_uv is not None
        _, self.interpolation = mesh.color_uv
        c = mesh.color
        samples = []
        for path, rgb in zip(
            (c.base_texture, c.contact_texture, c.surround_texture), mesh.color_samples, strict=True
        ):
            linear = path.lower().endswith(LINEAR_TEXTURE_SUFFIXES)
            samples.append(rgb if linear else srgb_to_linear(rgb))
        self.textures = np.stack(samples).astype(np.float32)  # (3, M, 3)
        self.vertex_of = (
            mesh.face_vertex_indices
            if self.interpolation == "faceVarying"
            else np.arange(mesh.num_points, dtype=np.int32)
        )

    def display_color(self, blend: np.ndarray) -> np.ndarray:
        """float32 (M, 3): sum over the three textures of weight times texture colour."""
        weights = blend[self.vertex_of]  # (M, 3)
        return np.einsum("mk,kmc->mc", weights, self.textures).astype(np.float32)


def build_scene(shot: Shot, quality: Quality | None = None) -> _engine.Scene:
    """One engine scene for the shot: its elastic meshes, colliders and excluded pairs."""
    q = quality or QUALITIES[DEFAULT_QUALITY]
    scene = _engine.Scene(
        iterations=q.iterations,
        substeps=q.substeps,
        tolerance=q.tolerance,
        substep_length_fraction=q.substep_length_fraction,
    )
    mesh_ids = [_add_mesh(scene, m) for m in shot.elastic_meshes]
    for m, mesh in zip(mesh_ids, shot.elastic_meshes, strict=True):
        if mesh.color is not None:
            c = mesh.color
            scene.set_mesh_color(
                m,
                c.contact_radius_world,
                c.surround_radius_world,
                c.peak_depth_world,
                c.hold_seconds,
                c.fade_seconds,
                c.return_seconds,
            )
    collider_ids = [_add_collider(scene, c) for c in shot.colliders]
    index = {mesh.path: m for m, mesh in zip(mesh_ids, shot.elastic_meshes, strict=True)}
    # After the rigid ones, in shot.bodies order (frame_inputs gives their inputs so).
    body_ids = [scene.add_body_collider(index[body.path]) for body in shot.bodies]
    for m, mesh in zip(mesh_ids, shot.elastic_meshes, strict=True):
        for c, collider in zip(collider_ids, shot.colliders, strict=True):
            if shot.is_filtered(mesh, collider):
                scene.exclude_pair(m, c)
        for c, body in zip(body_ids, shot.bodies, strict=True):
            if body.path != mesh.path and not shot.touches_as_bodies(mesh, body):
                scene.exclude_pair(m, c)  # its own surface is excluded by the engine
    return scene


def step_frame(
    scene: _engine.Scene, shot: Shot, time_code: float, dt_seconds: float
) -> list[_engine.MeshStep]:
    """Evaluate the shot at ``time_code`` and advance the scene one frame."""
    return scene.step(dt_seconds, *frame_inputs(shot, time_code))


def simulate(
    input: str | os.PathLike[str],
    output: str | os.PathLike[str],
    frames: tuple[float, float] | None = None,
    *,
    root: str | os.PathLike[str] | None = None,
    quality: str = DEFAULT_QUALITY,
    iterations: int | None = None,
    substeps: int | None = None,
    substep_length_fraction: float | None = None,
    provenance: bool = True,
    material: bool = False,
) -> Summary:
    """Simulate touch on the shot ``input`` and write the override layer ``output``.

    ``frames`` is an inclusive (start, end) range of time codes (default: the stage's start and
    end time codes). ``output`` is usdc unless it ends in ``.usda``. With ``root``, a small
    root layer that sublayers [output, input] is written as well, for usdview. ``quality``
    (``draft``, ``balanced`` or ``reference``) picks the solver's speed-for-accuracy preset;
    ``iterations``, ``substeps`` (at least, per frame) and ``substep_length_fraction`` (more
    substeps for fast colliders; 0 turns them off) override it. ``provenance=False`` leaves the tool
    version and settings out of ``customLayerData`` (for golden baselines). ``material=True``
    also writes and binds a render material (MaterialX mixing the three colour textures by the
    blend weights, with a UsdPreviewSurface fallback) for each mesh whose colour changed.
    """
    started = time.perf_counter()
    input_path, output_path = Path(input), Path(output)
    shot = Shot(input_path)
    check_output_path(output_path, shot)  # before the work, not only when saving
    root_path = Path(root) if root is not None else None
    if root_path is not None:
        check_root_path(root_path, output_path, shot)
    times = _frame_range(shot, frames)
    dt_seconds = 1.0 / shot.time_codes_per_second

    try:
        solver = resolve_quality(quality, iterations, substeps, substep_length_fraction)
    except ValueError as error:
        raise SchemaError(str(error)) from None
    scene = build_scene(shot, solver)

    settings = {
        "quality": quality,
        "iterations": solver.iterations,
        "tolerance": solver.tolerance,
        "substeps": solver.substeps,
        "substep_length_fraction": solver.substep_length_fraction,
        "material": material,
    }
    layer = OverrideLayer(
        shot,
        provenance={
            "version": _engine.__version__,
            "input": str(shot.path),
            "frames": [times[0], times[-1]],
            "settings": settings,
        }
        if provenance
        else None,
        material=material,
    )
    bakes = {mesh.path: _ColorBake(mesh) for mesh in shot.elastic_meshes if mesh.color is not None}
    for mesh in shot.elastic_meshes:
        if mesh.path in bakes:
            layer.set_color_rest(mesh, bakes[mesh.path].textures[0], bakes[mesh.path].interpolation)
    n_meshes = len(shot.elastic_meshes)
    frames_colored = [0] * len(shot.elastic_meshes)
    frames_in_contact = [0] * n_meshes
    max_depth = [0.0] * n_meshes
    max_residual = [0.0] * n_meshes
    max_displacement = [0.0] * n_meshes
    residual_frames: list[list[float]] = [[] for _ in range(n_meshes)]
    thickness_frames: list[list[float]] = [[] for _ in range(n_meshes)]
    any_contact_frames = 0
    max_substeps = 1
    # The engine steps the next frame while this one is written (pipeline.py).
    with EnginePipeline(scene, shot, dt_seconds) as pipeline:
        for t, mesh_points, steps in pipeline.frames(times):
            max_substeps = max([max_substeps, *(step.substeps for step in steps)])
            in_contact = False
            for k, (mesh, step) in enumerate(zip(shot.elastic_meshes, steps, strict=True)):
                normals = _output_normals(scene, k, mesh, t, step, mesh_points[k])
                layer.add_frame(
                    mesh, t, step.points_world, normals, displaced=step.displaced_vertices
                )
                if step.colored:
                    bake = bakes[mesh.path]
                    layer.add_color_frame(
                        mesh, t, step.blend_weights, bake.display_color(step.blend_weights)
                    )
                    frames_colored[k] += 1
                if step.contact_vertex_count:
                    frames_in_contact[k] += 1
                    in_contact = True
                max_depth[k] = max(max_depth[k], step.max_depth_world)
                max_residual[k] = max(max_residual[k], step.max_residual_penetration_world)
                if (
                    step.max_residual_penetration_world
                    > RESIDUAL_TOLERANCE * mesh.params.region_radius_world
                ):
                    residual_frames[k].append(t)
                if step.thickness_capped_count:
                    thickness_frames[k].append(t)
                max_displacement[k] = max(max_displacement[k], step.max_displacement_world)
            any_contact_frames += in_contact

    mesh_summaries = tuple(
        MeshSummary(
            path=str(mesh.path),
            touched=max_displacement[k] > 0.0,
            frames_in_contact=frames_in_contact[k],
            frames_colored=frames_colored[k],
            max_depth=max_depth[k],
            max_residual_penetration=max_residual[k],
            max_displacement=max_displacement[k],
            frames_with_residual=tuple(residual_frames[k]),
            frames_thickness_capped=tuple(thickness_frames[k]),
        )
        for k, mesh in enumerate(shot.elastic_meshes)
    )
    warnings = list(shot.warnings)
    capped = {str(m.path): m.params.max_depth_world is not None for m in shot.elastic_meshes}
    for m in mesh_summaries:
        if m.frames_in_contact == 0:
            message = f"{m.path}: no collider touches it in frames {times[0]:g}..{times[-1]:g}"
            log.warning(message)
            warnings.append(message)
        if m.frames_with_residual:
            frames = m.frames_with_residual
            message = (
                f"{m.path}: skin is left up to {_mm(m.max_residual_penetration, shot)} inside a"
                f" collider on {len(frames)} frame{'s' if len(frames) > 1 else ''}"
                f" ({_frame_list(frames)})"
                + (", deeper than skintouch:maxDepth lets it dent" if capped[m.path] else "")
                + (
                    f", through a thin part (dents held within half its thickness on frames"
                    f" {_frame_list(m.frames_thickness_capped)})"
                    if m.frames_thickness_capped
                    else ""
                )
                + "; fix the animation there"
            )
            log.warning(message)
            warnings.append(message)
    layer.set_result(
        {
            "residualPenetration": {
                m.path: {
                    "worst": m.max_residual_penetration,
                    "frames": list(m.frames_with_residual),
                    "thicknessCappedFrames": list(m.frames_thickness_capped),
                }
                for m in mesh_summaries
                if m.frames_with_residual
            }
            or None
        }
    )
    touched = {Sdf.Path(m.path) for m in mesh_summaries if m.touched}
    layer.save(output_path, touched)
    if root_path is not None:
        write_root_layer(root_path, output_path, shot)
    return Summary(
        input=shot.path,
        output=output_path,
        root=root_path,
        frames=(times[0], times[-1]),
        frame_count=len(times),
        meshes=mesh_summaries,
        colliders=tuple(str(c.path) for c in shot.colliders),
        bodies=tuple(str(b.path) for b in shot.bodies),
        frames_in_contact=any_contact_frames,
        max_depth=max(max_depth, default=0.0),
        max_residual_penetration=max(max_residual, default=0.0),
        seconds=time.perf_counter() - started,
        max_substeps=max_substeps,
        meters_per_unit=shot.meters_per_unit,
        warnings=tuple(warnings),
    )


def parse_frames(text: str) -> tuple[float, float]:
    """Parse ``START:END`` (inclusive time codes) as the CLI's ``--frames`` takes it."""
    parts = text.split(":")
    if len(parts) != 2:
        raise ValueError(f"--frames is '{text}'; give START:END, e.g. 1:48")
    try:
        start, end = float(parts[0]), float(parts[1])
    except ValueError:
        raise ValueError(f"--frames is '{text}'; START and END must be numbers") from None
    if end < start:
        raise ValueError(f"--frames is '{text}'; the range is reversed, give START <= END")
    return start, end


__all__: Sequence[str] = [
    "QUALITIES",
    "MeshSummary",
    "Quality",
    "Summary",
    "build_scene",
    "frame_inputs",
    "parse_frames",
    "resolve_quality",
    "simulate",
    "step_frame",
]
