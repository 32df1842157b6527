"""Textures and per-vertex elasticity: the UVs texture lookups use (:func:`_read_uv`), the
engine's bilinear samples of a texture at them (:func:`_sample_texture`, with the decoder's
size for the smaller-than-2x2 warning and its colour space), and a mesh's final per-vertex K
(:func:`_compute_elasticity`): ``primvars:skintouch:elasticity`` if authored, else the
``skintouch:elasticityTexture`` sampled through the UV primvar, else 1; times the uniform
``skintouch:elasticity``.

Errors name the prim and the attribute: :class:`~skintouch.errors.TextureError` for textures
and UVs, :class:`~skintouch.errors.SchemaError` for the per-vertex K primvar (its range is the
parameter table's).
"""

from __future__ import annotations

import numpy as np
from pxr import Usd, UsdGeom

from skintouch import _engine
from skintouch.errors import SchemaError, TextureError
from skintouch.params import PARAMETERS
from skintouch.stage.authored import _PER_POINT_INTERPOLATIONS, _STATIC_TIME, _Warn
from skintouch.stage.parameters import (
    _ATTR_TEXTURE,
    _ATTR_UV_PRIMVAR,
    ElasticParams,
    _texture_path,
)
from skintouch.stage.topology import _Topology

_PRIMVAR_ELASTICITY = "skintouch:elasticity"  # primvars:skintouch:elasticity
_K_TOLERANCE = 1e-6  # authored per-vertex K may stray this far outside [0, 1] before clipping


def _range(name: str) -> tuple[float, float]:
    """The parameter table's (minimum, maximum) of ``name``."""
    parameter = PARAMETERS[name]
    assert parameter.minimum is not None and parameter.maximum is not None
    return parameter.minimum, parameter.maximum


_K_RANGE = _range(f"primvars:{_PRIMVAR_ELASTICITY}")


def _primvar_elasticity(mesh: UsdGeom.Mesh, num_points: int) -> np.ndarray | None:
    """``primvars:skintouch:elasticity`` as float64 (N,), or None when unauthored."""
    primvar = UsdGeom.PrimvarsAPI(mesh).GetPrimvar(_PRIMVAR_ELASTICITY)
    if not primvar or not primvar.HasAuthoredValue():
        return None
    name = f"primvars:{_PRIMVAR_ELASTICITY}"
    path = mesh.GetPath()
    interpolation = primvar.GetInterpolation()
    if interpolation not in _PER_POINT_INTERPOLATIONS:
        raise SchemaError(
            f"{path}: {name} has '{interpolation}' interpolation; author it with "
            "'vertex' interpolation, one value per point"
        )
    values = np.asarray(primvar.ComputeFlattened(_STATIC_TIME), dtype=np.float64).ravel()
    if values.size != num_points:
        raise SchemaError(
            f"{path}: {name} has {values.size} values but the mesh has {num_points} points; "
            "author one value per point"
        )
    low, high = _K_RANGE
    bad = ~np.isfinite(values) | (values < low - _K_TOLERANCE) | (values > high + _K_TOLERANCE)
    if bad.any():
        first = int(np.flatnonzero(bad)[0])
        raise SchemaError(
            f"{path}: {name}[{first}] is {values[first]:g}; per-vertex K must be in "
            f"[{low:g}, {high:g}] ({int(bad.sum())} of {values.size} values are not)"
        )
    return values


def _sample_texture(
    prim: Usd.Prim, attribute: str, texture: str, uv: np.ndarray, rgb: bool, warn: _Warn
) -> tuple[np.ndarray, bool]:
    """The engine's bilinear samples of ``texture`` at ``uv`` (grey (M,) or ``rgb`` (M, 3)),
    and whether the file stores linear values (the decoder says: a floating-point image) rather
    than sRGB-encoded ones; TextureError naming the prim and the attribute; a warning for an
    image smaller than 2x2 (bilinear filtering then has nothing to interpolate: the texture is
    one flat value)."""
    sample = _engine.sample_texture_rgb_bilinear if rgb else _engine.sample_texture_bilinear
    try:
        values, ((width, height), color_space) = sample(texture, uv)
    except TextureError as error:
        raise TextureError(f"{prim.GetPath()}: {attribute}: {error}") from None
    if width < 2 or height < 2:
        warn(
            f"{prim.GetPath()}: {attribute} {texture} is {width}x{height} pixels, smaller "
            "than 2x2: it gives one flat value; use a larger image or a uniform value"
        )
    return np.asarray(values), color_space == "linear"


def _read_uv(
    mesh: UsdGeom.Mesh, topology: _Topology, uv_primvar: str, attribute: str
) -> tuple[np.ndarray, str]:
    """The UVs texture lookups use: float32 (M, 2) and their interpolation (``vertex``, one
    per point, or ``faceVarying``, one per face-vertex). ``attribute`` names the texture
    attribute that needs them, for the message."""
    path = mesh.GetPath()
    primvar = UsdGeom.PrimvarsAPI(mesh).GetPrimvar(uv_primvar)
    if not primvar or not primvar.HasValue():
        raise TextureError(
            f"{path}: {attribute} is set but the UV primvar 'primvars:{uv_primvar}' "
            f"(named by {_ATTR_UV_PRIMVAR}) is not authored; author it or point "
            f"{_ATTR_UV_PRIMVAR} at the mesh's texture coordinates"
        )
    uv = np.asarray(primvar.ComputeFlattened(_STATIC_TIME), dtype=np.float32)
    interpolation = primvar.GetInterpolation()
    expected = {
        UsdGeom.Tokens.vertex: topology.num_points,
        UsdGeom.Tokens.varying: topology.num_points,
        UsdGeom.Tokens.faceVarying: topology.face_vertex_indices.size,
    }.get(interpolation)
    if expected is None or uv.ndim != 2 or uv.shape != (expected, 2):
        count = uv.shape[0] if uv.ndim else 0
        width = "" if uv.ndim == 2 and uv.shape[1] == 2 else f" of shape {uv.shape[1:]}"
        raise TextureError(
            f"{path}: primvars:{uv_primvar}, the UVs of {attribute}, has {count} values{width}"
            f" with '{interpolation}' interpolation; author float2 UVs, "
            f"one per point ({topology.num_points}, 'vertex') or one per face-vertex "
            f"({topology.face_vertex_indices.size}, 'faceVarying')"
        )
    if interpolation == UsdGeom.Tokens.varying:
        interpolation = UsdGeom.Tokens.vertex
    return np.ascontiguousarray(uv), str(interpolation)


def _texture_elasticity(
    mesh: UsdGeom.Mesh, topology: _Topology, texture: str, uv_primvar: str, warn: _Warn
) -> np.ndarray:
    """K from the texture sampled through the UV primvar, float64 (N,).

    Vertex/varying UVs give one sample per point; faceVarying UVs are sampled per
    face-vertex and averaged per point (points used by no face get K = 1). The sampler is
    bilinear, grey = Rec. 709 luma.
    """
    uv, interpolation = _read_uv(mesh, topology, uv_primvar, _ATTR_TEXTURE)
    samples, _ = _sample_texture(mesh.GetPrim(), _ATTR_TEXTURE, texture, uv, rgb=False, warn=warn)
    samples = samples.astype(np.float64)
    if interpolation != UsdGeom.Tokens.faceVarying:
        return samples
    indices = topology.face_vertex_indices
    sums = np.bincount(indices, weights=samples, minlength=topology.num_points)
    uses = np.bincount(indices, minlength=topology.num_points)
    return np.divide(sums, uses, out=np.ones_like(sums), where=uses > 0)


def _compute_elasticity(
    mesh: UsdGeom.Mesh, topology: _Topology, params: ElasticParams, warn: _Warn
) -> np.ndarray:
    """Final per-vertex K, float32 (N,) in [0, 1].

    ``primvars:skintouch:elasticity`` if authored, else the elasticity texture if authored,
    else 1; times the uniform ``skintouch:elasticity``.
    """
    per_vertex = _primvar_elasticity(mesh, topology.num_points)
    if per_vertex is None:
        texture = _texture_path(mesh.GetPrim())
        if texture is not None:
            per_vertex = _texture_elasticity(mesh, topology, texture, params.uv_primvar, warn)
    if per_vertex is None:
        per_vertex = np.ones(topology.num_points)
    return np.clip(per_vertex * params.elasticity, 0.0, 1.0).astype(np.float32)
