"""The engine scene of a shot: :func:`build_scene` hands the engine a
:class:`~skintouch._engine.Scene` with the shot's elastic meshes (and their colour parameters),
its rigid colliders, its elastic bodies and the pairs that never collide; :func:`step_frame`
evaluates the shot at a frame and steps the scene once (``simulate`` runs the same steps one
frame ahead of the I/O, ``skintouch.pipeline``).
"""

from __future__ import annotations

import numpy as np

from skintouch import _engine
from skintouch.pipeline import frame_inputs
from skintouch.quality import DEFAULT_QUALITY, QUALITIES, Quality
from skintouch.stage import Collider, ElasticMesh, Shot

__all__ = ["build_scene", "step_frame"]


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
        first_copy=mesh.first_copy,
        subdivision=None if mesh.subdivision is None else mesh.subdivision.engine_args(),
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


def build_scene(shot: Shot, quality: Quality | None = None) -> _engine.Scene:
    """One engine scene for the shot: its elastic meshes, colliders and excluded pairs."""
    q = quality or QUALITIES[DEFAULT_QUALITY]
    scene = _engine.Scene(
        iterations=q.iterations,
        substeps=q.substeps,
        tolerance=q.tolerance,
        substep_length_fraction=q.substep_length_fraction,
        subdivision_levels=q.subdivision_levels,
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
