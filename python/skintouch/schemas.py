"""Registration of skintouch's codeless USD schemas (``usd_schemas/`` in the package).

The package calls :func:`register` on import, before any stage is opened, so that
``SkinTouchElasticAPI`` and its fallbacks are known to usd-core. usdview users point
``PXR_PLUGINPATH_NAME`` at :func:`plugin_path` instead (``skintouch plugin-path`` prints it).
A stage authored without the plugin still works: :func:`has_api` reads the authored
``apiSchemas`` list, and the readers fall back to the documented defaults.
"""

from __future__ import annotations

from pathlib import Path

from pxr import Plug, Usd

ELASTIC_API = "SkinTouchElasticAPI"
COLOR_API = "SkinTouchColorAPI"

_registered = False


def plugin_path() -> Path:
    """The folder that holds ``plugInfo.json``; use it as ``PXR_PLUGINPATH_NAME``."""
    return Path(__file__).resolve().parent / "usd_schemas"


def register() -> None:
    """Register the schemas with usd-core's plugin registry (idempotent)."""
    global _registered
    if _registered:
        return
    Plug.Registry().RegisterPlugins(str(plugin_path()))
    _registered = True


def is_registered() -> bool:
    """True when usd-core knows ``SkinTouchElasticAPI`` (from us or from PXR_PLUGINPATH_NAME)."""
    return Usd.SchemaRegistry().FindAppliedAPIPrimDefinition(ELASTIC_API) is not None


def has_api(prim: Usd.Prim, name: str) -> bool:
    """Whether ``name`` is among the prim's applied API schemas, registered or not."""
    if name in prim.GetAppliedSchemas():
        return True
    list_op = prim.GetMetadata("apiSchemas")
    return list_op is not None and name in list_op.ApplyOperations([])
