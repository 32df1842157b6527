"""A small, dependency-light renderer for the example scenes (numpy + Pillow).

It draws a USD stage's geometry exactly as usd-core evaluates it at a time code: every
Mesh in world space (skinned through UsdSkel while it is still bound, otherwise its
``points`` times its local-to-world transform) and Sphere / Cube Gprims as shaded
primitives. It is a picture-making tool for the examples and docs, not a production
renderer: a vectorised z-buffer triangle rasteriser with perspective-correct smooth
normals, a three-light Lambert model with a faint specular term, supersampled
anti-aliasing and optional silhouette outlines.

Colliders (prims with ``PhysicsCollisionAPI``) can be drawn ``solid``, as a translucent
``ghost``, as a depth-tested ``wire`` frame, or hidden, so a dent under a prop stays visible.

Library use::

    from render import render_stage
    image = render_stage("hand_press.usda", 18, camera_eye=(0.25, 0, 0),
                         camera_target=(0, -0.03, 0.02), up=(0, 1, 0))
    image.save("frame18.png")

Command line::

    python examples/render.py OUT/hand_press.usda frame18.png --frame 18 \\
        --eye 0.25 0 0 --target 0 -0.03 0.02 --collider-style ghost
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray
from PIL import Image, ImageDraw
from pxr import Usd, UsdGeom, UsdPhysics

from usd_eval import (
    StageEvaluator,
    time_code,
    transform_directions,
    transform_points,
    triangulate,
    vertex_normals,
    weld_map,
)

SKIN_FALLBACK = (0.8, 0.62, 0.52)
COLLIDER_STYLES = ("solid", "ghost", "wire", "hide")
BACKGROUND_TOP = (0.93, 0.94, 0.96)
BACKGROUND_BOTTOM = (0.78, 0.80, 0.84)


# --------------------------------------------------------------------------- camera


@dataclass
class Camera:
    """A pinhole camera. ``fov_deg`` is the vertical field of view; ``size`` is (w, h)."""

    eye: NDArray[np.float64]
    target: NDArray[np.float64]
    up: NDArray[np.float64]
    fov_deg: float = 30.0
    size: tuple[int, int] = (800, 600)

    def __post_init__(self) -> None:
        self.eye = np.asarray(self.eye, np.float64)
        self.target = np.asarray(self.target, np.float64)
        self.up = np.asarray(self.up, np.float64)
        forward = self.target - self.eye
        forward /= np.linalg.norm(forward)
        right = np.cross(forward, self.up)
        if np.linalg.norm(right) < 1e-9:
            raise ValueError("camera up is parallel to the view direction")
        right /= np.linalg.norm(right)
        # rows: camera x (right), y (up), z (forward, depth grows into the scene)
        self.basis = np.stack([right, np.cross(right, forward), forward])

    def to_view(self, points: NDArray[np.float64]) -> NDArray[np.float64]:
        """World points to camera coordinates (x right, y up, z = depth along the view)."""
        return (points - self.eye) @ self.basis.T

    def project(self, points: NDArray[np.float64], scale: int = 1):
        """World points to pixel coordinates (x right, y down) and depth, at ``scale``x size."""
        view = self.to_view(points)
        w, h = self.size[0] * scale, self.size[1] * scale
        focal = 0.5 * h / math.tan(math.radians(self.fov_deg) / 2)
        depth = view[:, 2]
        safe = np.where(depth > 1e-9, depth, 1e-9)
        px = 0.5 * w + focal * view[:, 0] / safe
        py = 0.5 * h - focal * view[:, 1] / safe
        return np.stack([px, py], axis=1), depth


def frame_bounds(
    lo: NDArray, hi: NDArray, direction: Sequence[float], up: Sequence[float], fov_deg: float
) -> tuple[NDArray, NDArray]:
    """An eye and target that fit the box ``lo``..``hi``, looking along ``-direction``."""
    centre = 0.5 * (np.asarray(lo) + np.asarray(hi))
    radius = 0.5 * float(np.linalg.norm(np.asarray(hi) - np.asarray(lo)))
    d = np.asarray(direction, np.float64)
    d /= np.linalg.norm(d)
    distance = radius / math.sin(math.radians(fov_deg) / 2) * 1.05
    return centre + d * distance, centre


# --------------------------------------------------------------------------- scene


@dataclass
class Drawable:
    """Triangles in world space with per-vertex normals and colours (linear RGB)."""

    path: str
    points: NDArray[np.float64]
    tris: NDArray[np.int64]
    normals: NDArray[np.float64]
    colors: NDArray[np.float64]
    is_collider: bool = False
    wire: list[NDArray[np.float64]] = field(default_factory=list)  # world polylines


def srgb_to_linear(c: NDArray) -> NDArray:
    """sRGB-encoded values in [0, 1] to linear light."""
    c = np.clip(c, 0.0, 1.0)
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def linear_to_srgb(c: NDArray) -> NDArray:
    """Linear light to sRGB-encoded values in [0, 1]."""
    c = np.clip(c, 0.0, 1.0)
    return np.where(c <= 0.0031308, c * 12.92, 1.055 * c ** (1 / 2.4) - 0.055)


def _gprim_colors(prim: Usd.Prim, count: int, default) -> NDArray[np.float64]:
    """``primvars:displayColor`` per vertex (constant or vertex interpolation), linear RGB.

    Display colours are treated as display-referred (sRGB) values, as viewers show them.
    """
    primvar = UsdGeom.PrimvarsAPI(prim).GetPrimvar("displayColor")
    values = primvar.ComputeFlattened() if primvar and primvar.HasValue() else None
    if values is None or len(values) == 0:
        colors = np.tile(np.asarray(default, np.float64), (count, 1))
    else:
        values = np.asarray(values, np.float64)
        colors = values if len(values) == count else np.tile(values[0], (count, 1))
    return srgb_to_linear(colors)


def _uv_sphere(radius: float, n_lon: int = 64, n_lat: int = 32):
    """A closed UV sphere: points, outward unit normals, triangles."""
    theta = np.linspace(0.0, np.pi, n_lat + 1)  # from +Y pole down
    phi = np.linspace(0.0, 2 * np.pi, n_lon, endpoint=False)
    t, p = np.meshgrid(theta, phi, indexing="ij")
    normals = np.stack([np.sin(t) * np.cos(p), np.cos(t), np.sin(t) * np.sin(p)], -1)
    normals = normals.reshape(-1, 3)
    i, j = np.meshgrid(np.arange(n_lat), np.arange(n_lon), indexing="ij")
    a = i * n_lon + j
    b = i * n_lon + (j + 1) % n_lon
    c, d = a + n_lon, b + n_lon
    tris = np.concatenate([np.stack([a, c, b], -1), np.stack([b, c, d], -1)]).reshape(-1, 3)
    return normals * radius, normals, tris


def _sphere_wire(radius: float, n: int = 256) -> list[NDArray[np.float64]]:
    """Latitude and longitude circles of a sphere (local frame), as closed polylines."""
    s = np.linspace(0.0, 2 * np.pi, n + 1)
    lines = []
    for lat in np.radians([-60, -30, 0, 30, 60]):
        r, y = radius * np.cos(lat), radius * np.sin(lat)
        lines.append(np.stack([r * np.cos(s), np.full_like(s, y), r * np.sin(s)], -1))
    for lon in np.radians(np.arange(0, 180, 30)):
        lines.append(
            radius * np.stack([np.cos(s) * np.cos(lon), np.sin(s), np.cos(s) * np.sin(lon)], -1)
        )
    return lines


def _cube(size: float):
    """A cube of edge ``size`` centred at the origin: points, face normals, triangles."""
    h = size / 2
    faces = []
    for axis in range(3):
        for sign in (-1.0, 1.0):
            n = np.zeros(3)
            n[axis] = sign
            u = np.eye(3)[(axis + 1) % 3]
            v = np.cross(n, u)
            corners = [h * (n + su * u + sv * v) for su, sv in ((-1, -1), (1, -1), (1, 1), (-1, 1))]
            faces.append((np.array(corners), n))
    points = np.concatenate([f[0] for f in faces])
    normals = np.repeat(np.array([f[1] for f in faces]), 4, axis=0)
    base = np.arange(6)[:, None] * 4
    tris = np.concatenate([base + [0, 1, 2], base + [0, 2, 3]])
    return points, normals, tris


def _cube_wire(size: float, n: int = 64) -> list[NDArray[np.float64]]:
    """The 12 edges of a cube (local frame), each as a sampled polyline."""
    h = size / 2
    corners = np.array([[x, y, z] for x in (-h, h) for y in (-h, h) for z in (-h, h)])
    s = np.linspace(0.0, 1.0, n)[:, None]
    lines = []
    for i in range(8):
        for j in range(i + 1, 8):
            if np.count_nonzero(corners[i] != corners[j]) == 1:
                lines.append(corners[i] + s * (corners[j] - corners[i]))
    return lines


def collect_drawables(
    stage: Usd.Stage,
    time: float,
    hide: Iterable[str] = (),
    evaluator: StageEvaluator | None = None,
    vertex_colors: dict[str, NDArray[np.float64]] | None = None,
) -> list[Drawable]:
    """Evaluate every visible Mesh, Sphere and Cube on ``stage`` at ``time``.

    ``hide``: prim paths to leave out (with their descendants). ``vertex_colors``: per-mesh
    (N, 3) linear RGB overrides, e.g. a false-colour map.
    """
    evaluator = evaluator or StageEvaluator(stage)
    hidden = [str(p).rstrip("/") for p in hide]
    vertex_colors = vertex_colors or {}
    tc = time_code(time)
    out: list[Drawable] = []
    for prim in stage.Traverse():
        path = str(prim.GetPath())
        if any(path == h or path.startswith(h + "/") for h in hidden):
            continue
        if not prim.IsA(UsdGeom.Gprim):
            continue
        if UsdGeom.Imageable(prim).ComputeVisibility(tc) == UsdGeom.Tokens.invisible:
            continue
        is_collider = prim.HasAPI(UsdPhysics.CollisionAPI)
        if prim.IsA(UsdGeom.Mesh):
            mesh = UsdGeom.Mesh(prim)
            points = evaluator.mesh_points_world(prim, tc)
            tris, _ = triangulate(mesh, tc)
            normals = vertex_normals(points, tris, weld_map(points))
            colors = _gprim_colors(prim, len(points), SKIN_FALLBACK)
            wire: list[NDArray] = []
        elif prim.IsA(UsdGeom.Sphere) or prim.IsA(UsdGeom.Cube):
            to_world = evaluator.local_to_world(prim, tc)
            if prim.IsA(UsdGeom.Sphere):
                radius = UsdGeom.Sphere(prim).GetRadiusAttr().Get(tc)
                local_points, local_normals, tris = _uv_sphere(radius)
                local_wire = _sphere_wire(radius)
            else:
                size = UsdGeom.Cube(prim).GetSizeAttr().Get(tc)
                local_points, local_normals, tris = _cube(size)
                local_wire = _cube_wire(size)
            points = transform_points(local_points, to_world)
            normals = transform_directions(local_normals, to_world)
            colors = _gprim_colors(prim, len(points), (0.5, 0.6, 0.7))
            wire = [transform_points(line, to_world) for line in local_wire]
        else:
            continue  # capsules, cones, ...: not needed by the examples
        if path in vertex_colors:
            colors = np.asarray(vertex_colors[path], np.float64)
        out.append(Drawable(path, points, tris, normals, colors, is_collider, wire))
    return out


# --------------------------------------------------------------------------- rasteriser


@dataclass
class Buffers:
    """Per-pixel nearest triangle: view depth, triangle id (-1 = empty) and barycentrics."""

    depth: NDArray[np.float64]
    tri: NDArray[np.int64]
    bary: NDArray[np.float64]


def rasterize(
    xy: NDArray[np.float64],
    depth: NDArray[np.float64],
    tris: NDArray[np.int64],
    size: tuple[int, int],
    near: float = 1e-4,
    max_candidates: int = 3_000_000,
) -> Buffers:
    """Z-buffer ``tris`` given per-vertex pixel coordinates and view depths.

    Fully vectorised: each chunk of triangles expands to the pixels of its bounding
    boxes, keeps those inside (either winding), and the nearest sample per pixel wins.
    Barycentrics are perspective-correct.
    """
    w, h = size
    zbuf = np.full(h * w, np.inf)
    tbuf = np.full(h * w, -1, np.int64)
    bbuf = np.zeros((h * w, 3))
    keep = np.all(depth[tris] > near, axis=1)
    tri_ids = np.nonzero(keep)[0]
    p = xy[tris[tri_ids]]  # (T, 3, 2)
    x0 = np.clip(np.floor(p[..., 0].min(1) - 0.5), 0, w).astype(np.int64)
    x1 = np.clip(np.ceil(p[..., 0].max(1) + 0.5), 0, w).astype(np.int64)
    y0 = np.clip(np.floor(p[..., 1].min(1) - 0.5), 0, h).astype(np.int64)
    y1 = np.clip(np.ceil(p[..., 1].max(1) + 0.5), 0, h).astype(np.int64)
    bw, bh = x1 - x0, y1 - y0
    area = bw * bh
    ok = area > 0
    tri_ids, p, x0, y0, bw, area = tri_ids[ok], p[ok], x0[ok], y0[ok], bw[ok], area[ok]
    bounds = np.searchsorted(np.cumsum(area), np.arange(0, area.sum(), max_candidates))
    bounds = [*bounds.tolist(), len(tri_ids)]
    for start, stop in zip(bounds[:-1], bounds[1:], strict=True):
        if stop <= start:
            continue
        sl = slice(start, stop)
        n = area[sl]
        owner = np.repeat(np.arange(stop - start), n)
        local = np.arange(n.sum()) - np.repeat(np.cumsum(n) - n, n)
        px = x0[sl][owner] + local % bw[sl][owner]
        py = y0[sl][owner] + local // bw[sl][owner]
        cx, cy = px + 0.5, py + 0.5
        a, b, c = p[sl][owner, 0], p[sl][owner, 1], p[sl][owner, 2]
        # edge functions: l0 opposite a, etc.
        l0 = (b[:, 0] - cx) * (c[:, 1] - cy) - (c[:, 0] - cx) * (b[:, 1] - cy)
        l1 = (c[:, 0] - cx) * (a[:, 1] - cy) - (a[:, 0] - cx) * (c[:, 1] - cy)
        l2 = (a[:, 0] - cx) * (b[:, 1] - cy) - (b[:, 0] - cx) * (a[:, 1] - cy)
        total = l0 + l1 + l2
        inside = np.abs(total) > 1e-12
        inside &= ((l0 >= 0) & (l1 >= 0) & (l2 >= 0)) | ((l0 <= 0) & (l1 <= 0) & (l2 <= 0))
        if not inside.any():
            continue
        owner, px, py = owner[inside], px[inside], py[inside]
        lam = np.stack([l0[inside], l1[inside], l2[inside]], 1) / total[inside, None]
        gid = tri_ids[sl][owner]
        z = depth[tris[gid]]  # (M, 3)
        persp = lam / z
        inv_depth = persp.sum(1)
        zpix = 1.0 / inv_depth
        bary = persp / inv_depth[:, None]
        pix = py * w + px
        order = np.lexsort((zpix, pix))
        pix, zpix = pix[order], zpix[order]
        first = np.ones(len(pix), bool)
        first[1:] = pix[1:] != pix[:-1]
        sel = order[first]
        pix, zpix = pix[first], zpix[first]
        better = zpix < zbuf[pix]
        pix, sel = pix[better], sel[better]
        zbuf[pix] = zpix[better]
        tbuf[pix] = gid[sel]
        bbuf[pix] = bary[sel]
    return Buffers(zbuf.reshape(h, w), tbuf.reshape(h, w), bbuf.reshape(h, w, 3))


# --------------------------------------------------------------------------- shading


def _lights_view() -> list[tuple[NDArray[np.float64], float]]:
    """Directions toward the lights, in camera coordinates, with linear intensities."""
    raw = [((-0.55, 0.65, -0.55), 2.1), ((0.8, 0.1, -0.45), 0.55), ((0.2, 0.4, 0.9), 0.5)]
    return [(np.array(d) / np.linalg.norm(d), k) for d, k in raw]


def shade(
    normals_view: NDArray[np.float64],
    albedo: NDArray[np.float64],
    view_dirs: NDArray[np.float64],
    specular: float = 0.12,
    ambient: float = 0.22,
) -> NDArray[np.float64]:
    """Lambert (key, fill, rim) plus hemispherical ambient and a Blinn highlight; linear RGB.

    ``normals_view``/``view_dirs`` are unit vectors in camera space; view_dirs point from
    the eye to the surface. Normals facing away are flipped (two-sided lighting).
    """
    n = normals_view
    flip = np.sum(n * view_dirs, axis=-1, keepdims=True) > 0
    n = np.where(flip, -n, n)
    light = ambient * (0.75 + 0.25 * n[..., 1:2])
    spec = np.zeros_like(light)
    for direction, intensity in _lights_view():
        ndl = np.clip(n @ direction, 0.0, None)[..., None]
        light = light + intensity * ndl
        half = direction - view_dirs
        half /= np.linalg.norm(half, axis=-1, keepdims=True)
        spec += intensity * np.clip(np.sum(n * half, -1, keepdims=True), 0, None) ** 48 * (ndl > 0)
    return albedo * light / math.pi * 1.6 + specular * spec


def _resolve(
    buf: Buffers, tris: NDArray[np.int64], values: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Interpolate per-vertex ``values`` (N, k) at the covered pixels, (M, k)."""
    mask = buf.tri >= 0
    corners = tris[buf.tri[mask]]  # (M, 3)
    return np.einsum("mk,mkc->mc", buf.bary[mask], values[corners])


def _outline(depth: NDArray[np.float64], ids: NDArray[np.int64], rel: float) -> NDArray:
    """Pixels on a silhouette or crease: object change or a relative depth jump."""
    finite = np.isfinite(depth)
    d = np.where(finite, depth, 1e9)
    edge = np.zeros(depth.shape, bool)
    for axis in (0, 1):
        a = np.diff(d, axis=axis)
        jump = np.abs(a) > rel * np.minimum(
            np.delete(d, -1, axis=axis), np.delete(d, 0, axis=axis)
        )
        jump |= np.diff(ids, axis=axis) != 0
        pad = [(0, 0), (0, 0)]
        pad[axis] = (0, 1)
        edge |= np.pad(jump, pad)
        pad[axis] = (1, 0)
        edge |= np.pad(jump, pad)
    return edge


def _concat(drawables: Sequence[Drawable]):
    """Concatenate drawables into one vertex/triangle soup with an object id per triangle."""
    if not drawables:
        empty = np.zeros((0, 3))
        return empty, np.zeros((0, 3), np.int64), empty, empty, np.zeros(0, np.int64)
    offsets = np.cumsum([0] + [len(d.points) for d in drawables])
    points = np.concatenate([d.points for d in drawables])
    normals = np.concatenate([d.normals for d in drawables])
    colors = np.concatenate([d.colors for d in drawables])
    tris = np.concatenate([d.tris + o for d, o in zip(drawables, offsets, strict=False)])
    obj = np.concatenate([np.full(len(d.tris), i) for i, d in enumerate(drawables)])
    return points, tris, normals, colors, obj


def _render_layer(drawables: Sequence[Drawable], camera: Camera, scale: int):
    """Rasterise and shade drawables; returns (linear RGB (H, W, 3), buffers, object ids)."""
    w, h = camera.size[0] * scale, camera.size[1] * scale
    points, tris, normals, colors, obj = _concat(drawables)
    rgb = np.zeros((h, w, 3))
    if len(tris) == 0:
        buf = Buffers(np.full((h, w), np.inf), np.full((h, w), -1), np.zeros((h, w, 3)))
        return rgb, buf, np.full((h, w), -1)
    xy, depth = camera.project(points, scale)
    buf = rasterize(xy, depth, tris, (w, h))
    mask = buf.tri >= 0
    ids = np.full((h, w), -1)
    ids[mask] = obj[buf.tri[mask]]
    n_view = _resolve(buf, tris, normals @ camera.basis.T)
    n_view /= np.maximum(np.linalg.norm(n_view, axis=1, keepdims=True), 1e-12)
    albedo = _resolve(buf, tris, colors)
    view_pts = _resolve(buf, tris, camera.to_view(points))
    view_dirs = view_pts / np.linalg.norm(view_pts, axis=1, keepdims=True)
    rgb[mask] = shade(n_view, albedo, view_dirs)
    return rgb, buf, ids


def _background(w: int, h: int) -> NDArray[np.float64]:
    """A soft vertical gradient, linear RGB."""
    t = np.linspace(0.0, 1.0, h)[:, None, None]
    top = srgb_to_linear(np.array(BACKGROUND_TOP))
    bottom = srgb_to_linear(np.array(BACKGROUND_BOTTOM))
    return np.broadcast_to(top * (1 - t) + bottom * t, (h, w, 3)).copy()


def _draw_wire(
    image: Image.Image,
    drawables: Sequence[Drawable],
    camera: Camera,
    scale: int,
    occluder_depth: NDArray[np.float64],
    own_depth: NDArray[np.float64],
) -> Image.Image:
    """Depth-tested polylines: visible parts solid, hidden parts faint."""
    overlay = Image.new("RGBA", image.size, (0, 0, 0, 0))
    draw = ImageDraw.Draw(overlay)
    h, w = occluder_depth.shape
    width = max(1, round(1.3 * scale))
    for d in drawables:
        base = linear_to_srgb(d.colors.mean(0) * 0.55)
        rgb = tuple(int(round(255 * c)) for c in base)
        for line in d.wire:
            xy, depth = camera.project(line, scale)
            ix = np.clip(xy[:, 0].astype(int), 0, w - 1)
            iy = np.clip(xy[:, 1].astype(int), 0, h - 1)
            tol = 2e-3 * depth
            visible = (depth <= occluder_depth[iy, ix] + tol) & (depth <= own_depth[iy, ix] + tol)
            for k in range(len(line) - 1):
                alpha = 235 if (visible[k] and visible[k + 1]) else 60
                draw.line([tuple(xy[k]), tuple(xy[k + 1])], fill=(*rgb, alpha), width=width)
    return Image.alpha_composite(image.convert("RGBA"), overlay).convert("RGB")


def render_drawables(
    drawables: Sequence[Drawable],
    camera: Camera,
    collider_style: str = "solid",
    supersample: int = 3,
    outline: bool = True,
    ghost_opacity: float = 0.28,
) -> Image.Image:
    """Render evaluated drawables with ``camera``; see :func:`render_stage`."""
    if collider_style not in COLLIDER_STYLES:
        raise ValueError(f"collider_style must be one of {COLLIDER_STYLES}")
    s = supersample
    w, h = camera.size[0] * s, camera.size[1] * s
    solid = [d for d in drawables if not d.is_collider or collider_style == "solid"]
    props = [d for d in drawables if d.is_collider and collider_style in ("ghost", "wire")]
    rgb, buf, ids = _render_layer(solid, camera, s)
    mask = buf.tri >= 0
    out = _background(w, h)
    out[mask] = rgb[mask]
    if props:
        prop_rgb, prop_buf, prop_ids = _render_layer(props, camera, s)
        if collider_style == "ghost":
            front = (prop_buf.tri >= 0) & (prop_buf.depth < buf.depth)
            out[front] = (1 - ghost_opacity) * out[front] + ghost_opacity * prop_rgb[front]
            if outline:
                edge = _outline(prop_buf.depth, prop_ids, 0.05) & front
                edge_col = np.array([d.colors.mean(0) for d in props])[prop_ids[edge]] * 0.35
                out[edge] = edge_col
    if outline:
        edge = _outline(buf.depth, ids, 0.04)
        out[edge] *= 0.35
    image = Image.fromarray(np.round(linear_to_srgb(out) * 255).astype(np.uint8), "RGB")
    if props and collider_style == "wire":
        image = _draw_wire(image, props, camera, s, buf.depth, prop_buf.depth)
    return image.resize(camera.size, Image.Resampling.LANCZOS) if s > 1 else image


def render_stage(
    stage_path: str | Path | Usd.Stage,
    time_code: float,
    camera_eye: Sequence[float],
    camera_target: Sequence[float],
    up: Sequence[float] = (0.0, 1.0, 0.0),
    size: tuple[int, int] = (800, 600),
    fov: float = 30.0,
    hide: Iterable[str] = (),
    collider_style: str = "solid",
    vertex_colors: dict[str, NDArray[np.float64]] | None = None,
    supersample: int = 3,
    outline: bool = True,
) -> Image.Image:
    """Render a stage's meshes and Sphere/Cube Gprims at ``time_code``.

    ``camera_eye``/``camera_target``/``up`` are world-space; ``fov`` is the vertical field
    of view in degrees; ``size`` is (width, height) in pixels. ``hide`` lists prim paths
    to leave out. ``collider_style``: how PhysicsCollisionAPI prims are drawn (``solid``,
    ``ghost``, ``wire`` or ``hide``). ``vertex_colors`` overrides a mesh's colour per
    vertex (linear RGB, keyed by prim path). ``supersample``: anti-aliasing factor.
    """
    stage = stage_path if isinstance(stage_path, Usd.Stage) else Usd.Stage.Open(str(stage_path))
    if stage is None:
        raise FileNotFoundError(f"cannot open stage {stage_path}")
    drawables = collect_drawables(stage, time_code, hide, vertex_colors=vertex_colors)
    if collider_style == "hide":
        drawables = [d for d in drawables if not d.is_collider]
    camera = Camera(camera_eye, camera_target, up, fov, size)
    return render_drawables(drawables, camera, collider_style, supersample, outline)


def scene_bounds(drawables: Sequence[Drawable]) -> tuple[NDArray, NDArray]:
    """World-space bounding box of drawables."""
    points = np.concatenate([d.points for d in drawables])
    return points.min(0), points.max(0)


def main(argv: Sequence[str] | None = None) -> None:
    """Command line: render one frame of a stage to a PNG."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("stage", help="USD stage to render")
    parser.add_argument("out", help="output PNG")
    parser.add_argument("--frame", type=float, default=None, help="time code (default: start)")
    parser.add_argument("--eye", type=float, nargs=3, help="camera position (default: framed)")
    parser.add_argument("--target", type=float, nargs=3, help="look-at point (default: centre)")
    parser.add_argument("--up", type=float, nargs=3, default=(0.0, 1.0, 0.0))
    parser.add_argument(
        "--direction",
        type=float,
        nargs=3,
        default=(1.0, 0.25, 0.35),
        help="view direction (towards the camera) used when --eye is not given",
    )
    parser.add_argument("--size", type=int, nargs=2, default=(800, 600), metavar=("W", "H"))
    parser.add_argument("--fov", type=float, default=30.0, help="vertical field of view, deg")
    parser.add_argument("--hide", action="append", default=[], help="prim path to hide")
    parser.add_argument("--collider-style", choices=COLLIDER_STYLES, default="solid")
    parser.add_argument("--supersample", type=int, default=3)
    parser.add_argument("--no-outline", action="store_true", help="no silhouette lines")
    args = parser.parse_args(argv)

    stage = Usd.Stage.Open(args.stage)
    frame = stage.GetStartTimeCode() if args.frame is None else args.frame
    eye, target = args.eye, args.target
    if eye is None or target is None:
        drawables = collect_drawables(stage, frame, args.hide)
        lo, hi = scene_bounds(drawables)
        auto_eye, auto_target = frame_bounds(lo, hi, args.direction, args.up, args.fov)
        eye = auto_eye if eye is None else eye
        target = auto_target if target is None else target
    image = render_stage(
        stage,
        frame,
        eye,
        target,
        args.up,
        tuple(args.size),
        args.fov,
        args.hide,
        args.collider_style,
        supersample=args.supersample,
        outline=not args.no_outline,
    )
    image.save(args.out)
    print(f"wrote {args.out} (frame {frame:g}, eye {np.round(eye, 4).tolist()})")


if __name__ == "__main__":
    main()
