"""The exception tree. Every failure skintouch reports is a :class:`SkinTouchError`.

The classes are created once, in the Rust module (``src/python/exceptions.rs``), so that engine
errors and Python-side errors are the same types::

    SkinTouchError
    ├── StageError      the input file: missing, not a stage, nothing to simulate
    ├── SchemaError     an attribute of our schemas: out of range, wrong type or length
    ├── GeometryError   a mesh or collider: empty, non-finite, indices out of range
    ├── TextureError    a texture: missing, unreadable, no UVs
    └── OutputError     the output path: not writable, the input itself
"""

from skintouch._engine import (
    GeometryError,
    OutputError,
    SchemaError,
    SkinTouchError,
    StageError,
    TextureError,
)

__all__ = [
    "GeometryError",
    "OutputError",
    "SchemaError",
    "SkinTouchError",
    "StageError",
    "TextureError",
]
