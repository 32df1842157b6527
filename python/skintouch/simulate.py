"""The pipeline stage end to end: stage → engine → layer.

:func:`simulate` reads the shot (:mod:`skintouch.stage`), steps one engine
:class:`~skintouch._engine.Scene` frame by frame (:mod:`skintouch.scene`, one frame ahead of the
I/O: :mod:`skintouch.pipeline`), and writes the override layer (:mod:`skintouch.layer`), with the
colour preview of :mod:`skintouch.color_bake` and the input's normals turned by the dent
(:mod:`skintouch.normals`); each mesh's steps are tallied into the
:class:`~skintouch.summary.Summary` it returns. The input is never modified; the output replaces
an earlier one only once it is complete.

It also re-exports what callers used to find here: the presets (:mod:`skintouch.quality`), the
summary types, :func:`build_scene`, :func:`step_frame`, :func:`frame_inputs`,
:func:`parse_frames` and :func:`srgb_to_linear`.
"""

from __future__ import annotations

import logging
import os
import time
from collections.abc import Sequence
from pathlib import Path

from pxr import Sdf

from skintouch import _engine
from skintouch.color_bake import ColorBake
from skintouch.color_bake import srgb_to_linear as srgb_to_linear
from skintouch.errors import SchemaError
from skintouch.frames import frame_range, parse_frames
from skintouch.layer import (
    OverrideLayer,
    check_output_path,
    check_root_path,
    instance_warnings,
    write_root_layer,
)
from skintouch.normals import output_normals
from skintouch.pipeline import EnginePipeline, frame_inputs
from skintouch.quality import DEFAULT_QUALITY, QUALITIES, Quality, resolve_quality
from skintouch.scene import build_scene, step_frame
from skintouch.stage import Shot
from skintouch.summary import RESIDUAL_TOLERANCE as RESIDUAL_TOLERANCE
from skintouch.summary import MeshSummary, MeshTally, Summary, mesh_warnings

log = logging.getLogger("skintouch")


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
    times = frame_range(shot, frames)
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
    bakes = {mesh.path: ColorBake(mesh) for mesh in shot.elastic_meshes if mesh.color is not None}
    for mesh in shot.elastic_meshes:
        if mesh.path in bakes:
            layer.set_color_rest(mesh, bakes[mesh.path].textures[0], bakes[mesh.path].interpolation)
    tallies = [
        MeshTally(
            str(mesh.path),
            mesh.params.region_radius_world,
            welded_points=mesh.welded_count,
            surface="cage" if mesh.subdivision is None else mesh.subdivision.describe(),
        )
        for mesh in shot.elastic_meshes
    ]
    any_contact_frames = 0
    max_substeps = 1
    # The engine steps the next frame while this one is written (pipeline.py).
    with EnginePipeline(scene, shot, dt_seconds) as pipeline:
        for t, mesh_points, steps in pipeline.frames(times):
            max_substeps = max([max_substeps, *(step.substeps for step in steps)])
            meshes = zip(shot.elastic_meshes, tallies, steps, strict=True)
            for k, (mesh, tally, step) in enumerate(meshes):
                written = output_normals(scene, k, mesh, t, step, mesh_points[k])
                normals, turned = written if written is not None else (None, None)
                layer.add_frame(
                    mesh,
                    t,
                    step.points_world,
                    normals,
                    displaced=step.displaced_vertices,
                    turned=turned,
                )
                if step.colored:
                    bake = bakes[mesh.path]
                    layer.add_color_frame(
                        mesh, t, step.blend_weights, bake.display_color(step.blend_weights)
                    )
                tally.add(step, t)
            any_contact_frames += any(step.contact_vertex_count for step in steps)

    mesh_summaries = tuple(tally.summary() for tally in tallies)
    warnings = list(shot.warnings)
    capped = {str(m.path): m.params.max_depth_world is not None for m in shot.elastic_meshes}
    for message in mesh_warnings(mesh_summaries, capped, times, shot.meters_per_unit):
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
    for message in instance_warnings(shot, touched):
        log.warning(message)
        warnings.append(message)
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
        max_depth=max((m.max_depth for m in mesh_summaries), default=0.0),
        max_residual_penetration=max(
            (m.max_residual_penetration for m in mesh_summaries), default=0.0
        ),
        seconds=time.perf_counter() - started,
        max_substeps=max_substeps,
        meters_per_unit=shot.meters_per_unit,
        warnings=tuple(warnings),
    )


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
