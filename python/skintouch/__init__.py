"""skintouch: the visible reaction to touch, as a USD pipeline stage.

Read a shot, dent the skin of every ``SkinTouchElasticAPI`` mesh where a
``PhysicsCollisionAPI`` prim presses it, and write the result as an override layer::

    import skintouch
    summary = skintouch.simulate("shot.usda", "shot_touch.usdc")
    print(summary)
"""

from skintouch import schemas as _schemas

_schemas.register()  # before any stage is opened

from skintouch._engine import __version__  # noqa: E402
from skintouch.errors import (  # noqa: E402
    GeometryError,
    InternalError,
    OutputError,
    SchemaError,
    SkinTouchError,
    StageError,
    TextureError,
)
from skintouch.schemas import plugin_path  # noqa: E402
from skintouch.simulate import Summary, simulate  # noqa: E402

__all__ = [
    "GeometryError",
    "InternalError",
    "OutputError",
    "SchemaError",
    "SkinTouchError",
    "StageError",
    "Summary",
    "TextureError",
    "__version__",
    "plugin_path",
    "simulate",
]
