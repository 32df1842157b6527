"""The exception tree. Every failure skintouch reports is a :class:`SkinTouchError`.

The classes are created once, in the Rust module (``src/python/exceptions.rs``), so that engine
errors and Python-side errors are the same types::

    SkinTouchError
    ├── StageError      the input file: missing, not a stage, nothing to simulate
    ├── SchemaError     an attribute of our schemas: out of range, wrong type or length
    ├── GeometryError   a mesh or collider: empty, non-finite, indices out of range
    ├── TextureError    a texture: missing, unreadable, no UVs
    ├── OutputError     the output path: not writable, the input itself
    └── InternalError   a bug in skintouch (its Python and its engine disagree), not the input
"""

import re

from skintouch._engine import (
    GeometryError,
    InternalError,
    OutputError,
    SchemaError,
    SkinTouchError,
    StageError,
    TextureError,
)

__all__ = [
    "GeometryError",
    "InternalError",
    "OutputError",
    "SchemaError",
    "SkinTouchError",
    "StageError",
    "TextureError",
    "usd_problem",
]

_NAMESPACE = re.compile(r"pxrInternal_\w+?__pxrReserved___?::")


def usd_problem(error: BaseException) -> str:
    """What a ``Tf.ErrorException`` (or any exception) says, on one line: the commentary of
    each Tf error, without the C++ function, file and line, joined by "; "."""
    texts = [str(getattr(a, "commentary", "")) for a in error.args] or [str(error)]
    texts = [" ".join(_NAMESPACE.sub("", t).split()) for t in texts]
    unique = list(dict.fromkeys(t for t in texts if t))
    return "; ".join(unique) or type(error).__name__
