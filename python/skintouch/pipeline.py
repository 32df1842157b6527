"""The engine one frame ahead of the USD I/O, on its own thread.

:meth:`Scene.step_async` starts a step on the engine's own thread, which never takes the
GIL, and returns at once. :class:`EnginePipeline` therefore steps frame ``t`` there while the
caller writes frame ``t - 1`` and the shot is read and skinned for frame ``t + 1``. Frames
still come out in order, and the scene sees the same steps in the same order as a plain
loop, so the layer is the same bits. Any other call on the scene waits for the step in
flight (the engine holds the scene for the whole step).
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator, Sequence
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
    """Steps ``scene`` through the frames of ``shot`` one frame ahead of the caller.

    Use it as a context manager: leaving the block (also on an error) waits for the step in
    flight, so nothing runs on after the caller has stopped.
    """

    def __init__(self, scene: _engine.Scene, shot: Shot, dt_seconds: float) -> None:
        self._scene = scene
        self._shot = shot
        self._dt_seconds = dt_seconds
        self._pending: _engine.PendingStep | None = None

    def __enter__(self) -> EnginePipeline:
        return self

    def __exit__(
        self,
        kind: type[BaseException] | None,
        error: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        pending, self._pending = self._pending, None
        if pending is not None:
            # The caller stopped early: the step it did not ask for is not wanted.
            with contextlib.suppress(Exception):
                pending.wait()

    def frames(
        self, times: Sequence[float]
    ) -> Iterator[tuple[float, list[np.ndarray], list[_engine.MeshStep]]]:
        """(time code, posed mesh points (world), the scene's step) for each of ``times``, in
        order. The next frame is read and its step started before each one is yielded."""
        if not times:
            return
        inputs = frame_inputs(self._shot, times[0])
        self._pending = self._scene.step_async(self._dt_seconds, *inputs)
        for k, time_code in enumerate(times):
            current = inputs
            last = k + 1 == len(times)
            if not last:
                inputs = frame_inputs(self._shot, times[k + 1])  # while the engine steps
            pending, self._pending = self._pending, None
            steps = pending.wait()
            if not last:
                self._pending = self._scene.step_async(self._dt_seconds, *inputs)
            yield time_code, current[0], steps
