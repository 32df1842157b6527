"""The engine on a worker thread, so that its time hides behind the USD I/O.

:meth:`Scene.step` releases the GIL for the whole step, and USD reads and writes keep the
Python thread busy. :class:`EnginePipeline` therefore steps frame ``t`` on one worker thread
while the caller writes frame ``t - 1`` and the shot is read and skinned for frame ``t + 1``.
Frames still come out in order, and the scene sees the same calls in the same order as a
plain loop, so the layer is the same bits. Only the worker touches the scene while a step
is in flight: :meth:`EnginePipeline.idle_scene` waits for it before the caller may read the
scene (the scene is borrowed for the whole step).
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from concurrent.futures import Future, ThreadPoolExecutor, wait
from types import TracebackType

import numpy as np
from pxr import Usd

from skintouch import _engine
from skintouch.stage import Shot


def frame_inputs(
    shot: Shot, time_code: float
) -> tuple[list[np.ndarray], np.ndarray, list[np.ndarray | None]]:
    """The shot evaluated at ``time_code``, as :meth:`Scene.step` takes it: posed mesh points
    (world), collider-to-world matrices (C, 4, 4) and mesh colliders' points. The rigid
    colliders come first, then the elastic bodies (identity and None: the engine takes their
    mesh's points)."""
    code = Usd.TimeCode(time_code)
    mesh_points = [m.points_world(code) for m in shot.elastic_meshes]
    poses = [c.to_world(code) for c in shot.colliders] + [np.eye(4)] * len(shot.bodies)
    points = [c.points_local(code) for c in shot.colliders] + [None] * len(shot.bodies)
    stacked = np.ascontiguousarray(np.stack(poses)) if poses else np.zeros((0, 4, 4))
    return mesh_points, stacked, points


class EnginePipeline:
    """Steps ``scene`` through ``times`` of ``shot`` one frame ahead of the caller.

    Use it as a context manager: leaving the block (also on an error) waits for the step in
    flight, so nothing runs on after the caller has stopped.
    """

    def __init__(self, scene: _engine.Scene, shot: Shot, dt_seconds: float) -> None:
        self._scene = scene
        self._shot = shot
        self._dt_seconds = dt_seconds
        self._worker = ThreadPoolExecutor(max_workers=1, thread_name_prefix="skintouch-engine")
        self._pending: Future[list[_engine.MeshStep]] | None = None

    def __enter__(self) -> EnginePipeline:
        return self

    def __exit__(
        self,
        kind: type[BaseException] | None,
        error: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        self._worker.shutdown(wait=True)
        self._pending = None

    def frames(
        self, times: Sequence[float]
    ) -> Iterator[tuple[float, list[np.ndarray], list[_engine.MeshStep]]]:
        """(time code, posed mesh points (world), the scene's step) for each of ``times``, in
        order. The next frame is read and its step started before each one is yielded."""
        if not times:
            return
        inputs = frame_inputs(self._shot, times[0])
        self._pending = self._worker.submit(self._scene.step, self._dt_seconds, *inputs)
        for k, time_code in enumerate(times):
            current = inputs
            last = k + 1 == len(times)
            if not last:
                inputs = frame_inputs(self._shot, times[k + 1])  # while the engine steps
            steps = self._pending.result()
            self._pending = (
                None if last else self._worker.submit(self._scene.step, self._dt_seconds, *inputs)
            )
            yield time_code, current[0], steps

    def idle_scene(self) -> _engine.Scene:
        """The scene, once no step is in flight (for the calls that read it)."""
        if self._pending is not None:
            wait([self._pending])
        return self._scene
