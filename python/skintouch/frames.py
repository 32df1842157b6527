"""Frame ranges: the time codes a run simulates (:func:`frame_range`), the CLI's ``--frames``
(:func:`parse_frames`), and frames listed as runs for messages (:func:`frame_list`).
"""

from __future__ import annotations

import numpy as np

from skintouch.errors import StageError
from skintouch.stage import Shot

__all__ = ["frame_list", "frame_range", "parse_frames"]


def frame_list(frames: tuple[float, ...]) -> str:
    """``3-7, 12`` for frames 3, 4, 5, 6, 7 and 12."""
    runs: list[list[float]] = []
    for t in frames:
        if runs and t - runs[-1][-1] == 1.0:
            runs[-1].append(t)
        else:
            runs.append([t])
    return ", ".join(f"{r[0]:g}" if len(r) == 1 else f"{r[0]:g}-{r[-1]:g}" for r in runs)


def frame_range(shot: Shot, frames: tuple[float, float] | None) -> list[float]:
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
