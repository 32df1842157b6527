"""Colour bake: the ``primvars:displayColor`` preview of a mesh's three colour textures.

:class:`ColorBake` decodes the textures sampled once at the mesh's UVs (sRGB to linear light,
:func:`srgb_to_linear`, unless the decoder says the file stores linear values:
``ElasticMesh.color_linear``) and blends them per frame by the engine's blend weights.
"""

from __future__ import annotations

import numpy as np

from skintouch.stage import ElasticMesh

__all__ = ["ColorBake", "srgb_to_linear"]


def srgb_to_linear(values: np.ndarray) -> np.ndarray:
    """sRGB-encoded values in [0, 1] to linear light (the sRGB transfer function)."""
    v = np.clip(values, 0.0, 1.0)
    return np.where(v <= 0.04045, v / 12.92, ((v + 0.055) / 1.055) ** 2.4)


class ColorBake:
    """The three colour textures of one mesh sampled once at its UVs, blended per frame.

    ``primvars:displayColor`` is linear (USD's default ``lin_rec709``, as usdview shows it),
    so 8- and 16-bit (sRGB-encoded) textures are decoded first and blended in linear light."""

    def __init__(self, mesh: ElasticMesh) -> None:
        assert mesh.color is not None and mesh.color_samples is not None
        assert mesh.color_uv is not None
        _, self.interpolation = mesh.color_uv
        samples = []
        for linear, rgb in zip(mesh.color_linear, mesh.color_samples, strict=True):
            samples.append(rgb if linear else srgb_to_linear(rgb))
        self.textures = np.stack(samples).astype(np.float32)  # (3, M, 3)
        self.vertex_of = (
            mesh.face_vertex_indices
            if self.interpolation == "faceVarying"
            else np.arange(mesh.num_points, dtype=np.int32)
        )

    def display_color(self, blend: np.ndarray) -> np.ndarray:
        """float32 (M, 3): sum over the three textures of weight times texture colour."""
        weights = blend[self.vertex_of]  # (M, 3)
        return np.einsum("mk,kmc->mc", weights, self.textures).astype(np.float32)
