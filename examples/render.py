"""A small, dependency-light renderer for the example scenes (numpy + Pillow).

It draws a USD stage's geometry exactly as usd-core evaluates it at a time code: every
Mesh in world space (skinned through UsdSkel while it is still bound, otherwise its
``points`` times its local-to-world transform) and Sphere / Cube Gprims as shaded
primitives, coloured by ``primvars:displayColor`` at that time code (per point or per
face-vertex, e.g. skintouch's baked colour change, interpolated across each triangle).
It is a picture-making tool for the examples and docs, not a production renderer: a
vectorised z-buffer triangle rasteriser with perspective-correct smooth normals, a
three-light Lambert model with a faint specular term, supersampled anti-aliasing and
optional silhouette outlines.

Colliders (prims with ``PhysicsCollisionAPI``) can be drawn ``solid``, as a translucent
``ghost``, as a depth-tested ``wire`` frame, as an ``outline`` (silhouette plus the curve
where the collider cuts the skin), or hidden, so a dent under a prop stays visible.

Library use::

    from render import render_stage
    image = render_stage("hand_press.usda", 18, camera_eye=(0.25, 0, 0),
                         camera_target=(0, -0.03, 0.02), up=(0, 1, 0))
    image.save("frame18.png")

Command line::

    python examples/render.py OUT/hand_press.usda frame18.png --frame 18 \\
        --eye 0.25 0 0 --target 0 -0.03 0.02 --collider-style ghost
    python examples/render.py OUT/hand_press.usda strip.png --frame 1 10 18 30 40  # a strip
"""

from __future__ import annotations

import argparse
import itertools
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray
from PIL import Image, ImageDraw, ImageFont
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
COLLIDER_STYLES = ("solid", "ghost", "wire", "outline", "hide")
BACKGROUND_TOP = (0.93, 0.94, 0.96)
BACKGROUND_BOTTOM = (0.78, 0.80, 0.84)
TEXT_COLOR = (32, 36, 44)
SUBTLE_COLOR = (92, 98, 110)
GAP_COLOR = (160, 163, 170)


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
    """Triangles in world space with per-vertex normals and colours (linear RGB).

    A mesh with per-face or face-varying colours has one vertex per triangle corner."""

    path: str
    points: NDArray[np.float64]
    tris: NDArray[np.int64]
    normals: NDArray[np.float64]
    colors: NDArray[np.float64]
    is_collider: bool = False
    wire: list[NDArray[np.float64]] = field(default_factory=list)  # world polylines
    double_sided: bool = False  # USD doubleSided; single-sided back faces are culled


def srgb_to_linear(c: NDArray) -> NDArray:
    """sRGB-encoded values in [0, 1] to linear light."""
    c = np.clip(c, 0.0, 1.0)
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def linear_to_srgb(c: NDArray) -> NDArray:
    """Linear light to sRGB-encoded values in [0, 1]."""
    c = np.clip(c, 0.0, 1.0)
    return np.where(c <= 0.0031308, c * 12.92, 1.055 * c ** (1 / 2.4) - 0.055)


def _gprim_colors(
    prim: Usd.Prim, count: int, default, time: Usd.TimeCode | None = None
) -> NDArray[np.float64]:
    """``primvars:displayColor`` per vertex (constant or vertex interpolation), linear RGB.

    Authored display colours are linear (USD's ``lin_rec709`` default, as usdview reads
    them); ``default`` is an sRGB-encoded colour. ``time``: when to read a time-sampled
    colour (default: the default time code).
    """
    primvar = UsdGeom.PrimvarsAPI(prim).GetPrimvar("displayColor")
    tc = Usd.TimeCode.Default() if time is None else time
    values = primvar.ComputeFlattened(tc) if primvar and primvar.HasValue() else None
    if values is None or len(values) == 0:
        return srgb_to_linear(np.tile(np.asarray(default, np.float64), (count, 1)))
    values = np.asarray(values, np.float64)
    return values if len(values) == count else np.tile(values[0], (count, 1))


def _triangle_face_vertices(mesh: UsdGeom.Mesh, time: Usd.TimeCode) -> NDArray[np.int64]:
    """For each triangle of :func:`usd_eval.triangulate`, (T, 3) indices of its corners in
    the face-vertex list (what faceVarying primvars are indexed by), same order."""
    counts = np.asarray(mesh.GetFaceVertexCountsAttr().Get(time), np.int64)
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    n_tris = np.maximum(counts - 2, 0)
    face = np.repeat(np.arange(len(counts)), n_tris)
    k = np.arange(n_tris.sum()) - np.repeat(np.cumsum(n_tris) - n_tris, n_tris)
    base = starts[face]
    corners = np.stack([base, base + k + 1, base + k + 2], axis=1)
    if mesh.GetOrientationAttr().Get() == UsdGeom.Tokens.leftHanded:
        corners = corners[:, ::-1]
    return corners


def _mesh_colors(
    mesh: UsdGeom.Mesh,
    time: Usd.TimeCode,
    points: NDArray[np.float64],
    tris: NDArray[np.int64],
    faces: NDArray[np.int64],
    normals: NDArray[np.float64],
    default,
):
    """A Mesh's ``primvars:displayColor`` at ``time``, linear RGB, with the geometry to
    draw it on: (points, tris, normals, colours).

    Constant, vertex and varying colours are per point, on the mesh as it is. Uniform (per
    face) and faceVarying (per face-vertex) colours are drawn per triangle corner: every
    triangle gets its own copies of its three points (with the mesh's smooth normals), so
    colours interpolate across each triangle with its barycentrics and may differ across
    an edge. Without a colour the mesh is ``default``; a constant colour, or one whose
    length does not match its interpolation, colours the whole mesh with its first value.
    """
    primvar = UsdGeom.PrimvarsAPI(mesh).GetPrimvar("displayColor")
    values = primvar.ComputeFlattened(time) if primvar and primvar.HasValue() else None
    n = len(points)
    if values is None or len(values) == 0:
        return points, tris, normals, srgb_to_linear(np.tile(np.asarray(default), (n, 1)))
    values = np.asarray(values, np.float64)  # authored display colours are linear
    interpolation = primvar.GetInterpolation()
    if interpolation in (UsdGeom.Tokens.vertex, UsdGeom.Tokens.varying) and len(values) == n:
        return points, tris, normals, values
    corners = None
    if interpolation == UsdGeom.Tokens.faceVarying:
        corners = _triangle_face_vertices(mesh, time)
    elif interpolation == UsdGeom.Tokens.uniform:
        corners = np.repeat(faces[:, None], 3, axis=1)
    if corners is not None and len(tris) and corners.max() < len(values):
        split = np.arange(3 * len(tris)).reshape(-1, 3)
        flat = tris.reshape(-1)
        return points[flat], split, normals[flat], values[corners.reshape(-1)]
    return points, tris, normals, np.tile(values[0], (n, 1))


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
    tris = np.concatenate([np.stack([a, b, c], -1), np.stack([b, d, c], -1)]).reshape(-1, 3)
    return normals * radius, normals, tris  # counter-clockwise seen from outside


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
    tris = np.concatenate([base + np.array([0, 1, 2]), base + np.array([0, 2, 3])])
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


def _is_elastic(prim: Usd.Prim) -> bool:
    """Whether SkinTouchElasticAPI is applied (the skintouch plugin need not be loaded)."""
    list_op = prim.GetMetadata("apiSchemas")
    return "SkinTouchElasticAPI" in prim.GetAppliedSchemas() or (
        list_op is not None and "SkinTouchElasticAPI" in list_op.ApplyOperations([])
    )


def collect_drawables(
    stage: Usd.Stage,
    time: float,
    hide: Iterable[str] = (),
    evaluator: StageEvaluator | None = None,
    vertex_colors: dict[str, NDArray[np.float64]] | None = None,
) -> list[Drawable]:
    """Evaluate every visible Mesh, Sphere and Cube on ``stage`` at ``time``.

    Meshes are coloured by their ``primvars:displayColor`` at ``time`` (constant, uniform,
    vertex, varying or faceVarying; see :func:`_mesh_colors`), Spheres and Cubes by the
    first value of theirs. ``hide``: prim paths to leave out (with their descendants).
    ``vertex_colors``: per-mesh (N, 3) linear RGB overrides per point, e.g. a false-colour
    map.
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
        # An elastic body (SkinTouchElasticAPI too) is skin, drawn shaded like any skin.
        is_collider = prim.HasAPI(UsdPhysics.CollisionAPI) and not _is_elastic(prim)
        if prim.IsA(UsdGeom.Mesh):
            mesh = UsdGeom.Mesh(prim)
            points = evaluator.mesh_points_world(prim, tc)
            tris, faces = triangulate(mesh, tc)
            normals = vertex_normals(points, tris, weld_map(points))
            wire: list[NDArray] = []
            if path in vertex_colors:  # an override per point: the mesh as it is
                colors = np.asarray(vertex_colors[path], np.float64)
            else:
                points, tris, normals, colors = _mesh_colors(
                    mesh, tc, points, tris, faces, normals, SKIN_FALLBACK
                )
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
            colors = _gprim_colors(prim, len(points), (0.5, 0.6, 0.7), tc)
            wire = [transform_points(line, to_world) for line in local_wire]
        else:
            continue  # capsules, cones, ...: not needed by the examples
        if path in vertex_colors:
            colors = np.asarray(vertex_colors[path], np.float64)
        double_sided = bool(UsdGeom.Gprim(prim).GetDoubleSidedAttr().Get())
        out.append(Drawable(path, points, tris, normals, colors, is_collider, wire, double_sided))
    return out


# --------------------------------------------------------------------------- rasteriser


@dataclass
class Buffers:
    """Per-pixel nearest triangle: view depth, triangle id (-1 = empty) and barycentrics."""

    depth: NDArray[np.float64]
    tri: NDArray[np.int64]
    bary: NDArray[np.float64]


def _spans(p: NDArray[np.float64], w: int, h: int):
    """Scanline spans of screen triangles ``p`` (T, 3, 2).

    Returns, per (triangle, pixel row) pair with pixels inside: the triangle index, the
    row, and the first and one-past-last pixel column whose centre is inside.
    """
    y0 = np.clip(np.ceil(p[..., 1].min(1) - 0.5), 0, h).astype(np.int64)
    y1 = np.clip(np.floor(p[..., 1].max(1) - 0.5) + 1, 0, h).astype(np.int64)
    rows = np.maximum(y1 - y0, 0)
    owner = np.repeat(np.arange(len(p)), rows)
    row = y0[owner] + np.arange(rows.sum()) - np.repeat(np.cumsum(rows) - rows, rows)
    yc = row + 0.5
    q = p[owner]
    xl = np.full(len(row), np.inf)
    xr = np.full(len(row), -np.inf)
    for i, j in ((0, 1), (1, 2), (2, 0)):
        ya, yb, xa, xb = q[:, i, 1], q[:, j, 1], q[:, i, 0], q[:, j, 0]
        dy = yb - ya
        crosses = (yc >= np.minimum(ya, yb)) & (yc <= np.maximum(ya, yb)) & (dy != 0)
        x = xa + (yc - ya) / np.where(dy != 0, dy, 1.0) * (xb - xa)
        xl = np.where(crosses, np.minimum(xl, x), xl)
        xr = np.where(crosses, np.maximum(xr, x), xr)
    first = np.clip(np.ceil(xl - 0.5), 0, w).astype(np.int64)
    stop = np.clip(np.floor(xr - 0.5) + 1, 0, w).astype(np.int64)
    ok = stop > first
    return owner[ok], row[ok], first[ok], stop[ok]


def rasterize(
    xy: NDArray[np.float64],
    depth: NDArray[np.float64],
    tris: NDArray[np.int64],
    size: tuple[int, int],
    near: float = 1e-4,
    max_candidates: int = 2_000_000,
) -> Buffers:
    """Z-buffer ``tris`` given per-vertex pixel coordinates and view depths.

    Fully vectorised scanline conversion: triangles become (row, column span) runs, the
    runs expand to the pixels whose centres they cover, and the nearest sample per pixel
    wins. Barycentrics are perspective-correct. Triangles crossing the near plane are
    dropped (the example cameras never need clipping).
    """
    w, h = size
    zbuf = np.full(h * w, np.inf)
    tbuf = np.full(h * w, -1, np.int64)
    bbuf = np.zeros((h * w, 3), np.float32)
    tri_ids = np.nonzero(np.all(depth[tris] > near, axis=1))[0]
    p = xy[tris[tri_ids]]  # (T, 3, 2)
    z = depth[tris[tri_ids]]  # (T, 3)
    # edge function k (opposite corner k) is A x + B y + C; divided by the doubled area it
    # is barycentric k, and barycentric / depth is affine in screen space too
    x, y = p[..., 0], p[..., 1]
    j, k = [1, 2, 0], [2, 0, 1]
    coef_a = y[:, j] - y[:, k]
    coef_b = x[:, k] - x[:, j]
    coef_c = x[:, j] * y[:, k] - x[:, k] * y[:, j]
    total = coef_c.sum(1, keepdims=True)
    good = np.abs(total[:, 0]) > 1e-12
    scale = np.where(good[:, None], 1.0 / np.where(good[:, None], total, 1.0), 0.0) / z
    coef_a, coef_b, coef_c = coef_a * scale, coef_b * scale, coef_c * scale
    owner, row, first, stop = _spans(p[good], w, h)
    owner = np.nonzero(good)[0][owner]
    n = stop - first
    if len(n) == 0:
        return Buffers(zbuf.reshape(h, w), tbuf.reshape(h, w), bbuf.reshape(h, w, 3))
    # per run (one triangle, one row): value at the first pixel and step per pixel
    base = coef_a[owner] * (first + 0.5)[:, None] + coef_b[owner] * (row + 0.5)[:, None]
    base += coef_c[owner]
    step = coef_a[owner]
    start_pix = row * w + first
    cum = np.cumsum(n)
    bounds = np.searchsorted(cum, np.arange(0, cum[-1], max_candidates), side="right")
    bounds = np.unique([0, *bounds.tolist(), len(n)])
    for lo, hi in itertools.pairwise(bounds):
        cnt = n[lo:hi]
        run = np.repeat(np.arange(lo, hi), cnt)
        offset = np.arange(cnt.sum()) - np.repeat(np.cumsum(cnt) - cnt, cnt)
        persp = base[run] + step[run] * offset[:, None]
        np.clip(persp, 0.0, None, out=persp)
        inv_depth = persp.sum(1)
        zpix = 1.0 / inv_depth
        pix = start_pix[run] + offset
        np.minimum.at(zbuf, pix, zpix)
        win = zpix <= zbuf[pix]
        pix = pix[win]
        tbuf[pix] = tri_ids[owner[run[win]]]
        bbuf[pix] = persp[win] / inv_depth[win, None]
    return Buffers(zbuf.reshape(h, w), tbuf.reshape(h, w), bbuf.reshape(h, w, 3))


# --------------------------------------------------------------------------- shading


# (direction towards the light in camera coordinates: x right, y up, -z towards the
# viewer; linear intensity; specular weight). A fairly grazing key from the upper left
# makes small surface relief (a dent) read; fill from the right, rim from behind.
LIGHTS = (
    ((-0.62, 0.62, -0.48), 2.3, 1.0),
    ((0.75, -0.05, -0.66), 0.55, 0.0),
    ((0.25, 0.45, 0.86), 0.6, 0.0),
)


def shade(
    normals_view: NDArray[np.float32],
    albedo: NDArray[np.float32],
    lights: Sequence[tuple[Sequence[float], float, float]] = LIGHTS,
    specular: float = 0.10,
    shininess: float = 40.0,
    ambient: float = 0.30,
) -> NDArray[np.float32]:
    """Lambert lights (key, fill, rim), hemispherical ambient, faint Blinn highlight.

    Inputs are float32 (M, 3) arrays; normals are unit, in camera space, and already
    turned towards the viewer. ``lights``: (direction towards the light in camera space,
    intensity, specular weight), see :data:`LIGHTS`. The highlight uses a
    distant-viewer half vector. Returns linear RGB.
    """
    n = normals_view
    light = np.float32(ambient) * (np.float32(0.75) + np.float32(0.25) * n[:, 1])
    spec = np.zeros(len(n), np.float32)
    view = np.array([0.0, 0.0, -1.0])
    for direction, intensity, spec_weight in lights:
        d = np.asarray(direction) / np.linalg.norm(direction)
        ndl = np.maximum(n @ d.astype(np.float32), 0.0)
        light += np.float32(intensity) * ndl
        if spec_weight:
            half = (d + view) / np.linalg.norm(d + view)
            ndh = np.maximum(n @ half.astype(np.float32), 0.0)
            spec += np.float32(intensity * spec_weight) * ndh**shininess * (ndl > 0)
    out = albedo * (light * np.float32(1.6 / math.pi))[:, None]
    out += np.float32(specular) * spec[:, None]
    return out


def _resolve(
    buf: Buffers, tris: NDArray[np.int64], values: NDArray[np.float64]
) -> NDArray[np.float32]:
    """Interpolate per-vertex ``values`` (N, k) at the covered pixels, (M, k) float32."""
    mask = buf.tri >= 0
    corners = tris[buf.tri[mask]]  # (M, 3)
    vals = values.astype(np.float32)[corners]  # (M, 3, k)
    bary = buf.bary[mask]
    return bary[:, 0:1] * vals[:, 0] + bary[:, 1:2] * vals[:, 1] + bary[:, 2:3] * vals[:, 2]


def _box_blur(a: NDArray[np.float64], radius: int, axis: int) -> NDArray[np.float64]:
    """Running mean of width 2 * radius + 1 along ``axis`` (edges clamped)."""
    pad = [(0, 0)] * a.ndim
    pad[axis] = (radius + 1, radius)
    c = np.cumsum(np.pad(a, pad, mode="edge"), axis=axis)
    n = a.shape[axis]
    hi = np.take(c, np.arange(2 * radius + 1, 2 * radius + 1 + n), axis=axis)
    lo = np.take(c, np.arange(0, n), axis=axis)
    return (hi - lo) / (2 * radius + 1)


def _gaussian_blur(a: NDArray[np.float64], sigma: float) -> NDArray[np.float64]:
    """Approximate Gaussian blur: three box passes per axis."""
    radius = max(1, round((math.sqrt(4 * sigma * sigma + 1) - 1) / 2))
    for axis in (0, 1):
        for _ in range(3):
            a = _box_blur(a, radius, axis)
    return a


def cavity(
    depth: NDArray[np.float64], mask: NDArray[np.bool_], sigma_px: float, length: float
) -> NDArray[np.float64]:
    """Screen-space cavity term in [0, 1] ("depth darkening", Luft et al. 2006).

    Where a pixel lies behind the blurred depth of its surroundings it sits in a hollow;
    ``length`` (stage units) is how far behind counts as fully hollow. Only covered
    pixels contribute to the blur, so silhouettes do not darken.
    """
    weight = mask.astype(np.float64)
    blurred = _gaussian_blur(np.where(mask, depth, 0.0), sigma_px)
    norm = _gaussian_blur(weight, sigma_px)
    around = blurred / np.maximum(norm, 1e-9)
    return np.where(mask, np.clip((depth - around) / length, 0.0, 1.0), 0.0)


def _outline(depth: NDArray[np.float64], ids: NDArray[np.int64], rel: float) -> NDArray:
    """Pixels on a silhouette or crease: object change or a relative depth jump."""
    finite = np.isfinite(depth)
    d = np.where(finite, depth, 1e9)
    edge = np.zeros(depth.shape, bool)
    for axis in (0, 1):
        a = np.diff(d, axis=axis)
        jump = np.abs(a) > rel * np.minimum(np.delete(d, -1, axis=axis), np.delete(d, 0, axis=axis))
        jump |= np.diff(ids, axis=axis) != 0
        pad = [(0, 0), (0, 0)]
        pad[axis] = (0, 1)
        edge |= np.pad(jump, pad)
        pad[axis] = (1, 0)
        edge |= np.pad(jump, pad)
    return edge


def _concat(drawables: Sequence[Drawable]):
    """One vertex/triangle soup: points, tris, normals, colours, object id and
    double-sidedness per triangle."""
    if not drawables:
        empty = np.zeros((0, 3))
        none = np.zeros(0, np.int64)
        return empty, np.zeros((0, 3), np.int64), empty, empty, none, none.astype(bool)
    offsets = np.cumsum([0] + [len(d.points) for d in drawables])
    points = np.concatenate([d.points for d in drawables])
    normals = np.concatenate([d.normals for d in drawables])
    colors = np.concatenate([d.colors for d in drawables])
    tris = np.concatenate([d.tris + o for d, o in zip(drawables, offsets, strict=False)])
    obj = np.concatenate([np.full(len(d.tris), i) for i, d in enumerate(drawables)])
    two = np.concatenate([np.full(len(d.tris), d.double_sided) for d in drawables])
    return points, tris, normals, colors, obj, two


def _render_layer(drawables: Sequence[Drawable], camera: Camera, scale: int, lights=LIGHTS):
    """Rasterise and shade drawables; returns (linear RGB (H, W, 3), buffers, object ids)."""
    w, h = camera.size[0] * scale, camera.size[1] * scale
    points, tris, normals, colors, obj, double_sided = _concat(drawables)
    rgb = np.zeros((h, w, 3), np.float32)
    # single-sided back faces cannot be seen; dropping them halves the work
    a = points[tris[:, 0]]
    face = np.cross(points[tris[:, 1]] - a, points[tris[:, 2]] - a)
    front = np.einsum("ij,ij->i", face, camera.eye - a) > 0
    keep = front | double_sided
    tris, obj, front = tris[keep], obj[keep], front[keep]
    if len(tris) == 0:
        buf = Buffers(np.full((h, w), np.inf), np.full((h, w), -1), np.zeros((h, w, 3)))
        return rgb, buf, np.full((h, w), -1)
    xy, depth = camera.project(points, scale)
    buf = rasterize(xy, depth, tris, (w, h))
    mask = buf.tri >= 0
    ids = np.full((h, w), -1)
    ids[mask] = obj[buf.tri[mask]]
    attrs = _resolve(buf, tris, np.concatenate([normals @ camera.basis.T, colors], axis=1))
    n_view = attrs[:, 0:3] / np.maximum(np.linalg.norm(attrs[:, 0:3], axis=1, keepdims=True), 1e-12)
    n_view[~front[buf.tri[mask]]] *= -1.0  # the back of a double-sided surface
    rgb[mask] = shade(n_view, attrs[:, 3:6], lights)
    return rgb, buf, ids


def _background(w: int, h: int) -> NDArray[np.float64]:
    """A soft vertical gradient, linear RGB."""
    t = np.linspace(0.0, 1.0, h)[:, None, None]
    top = srgb_to_linear(np.array(BACKGROUND_TOP))
    bottom = srgb_to_linear(np.array(BACKGROUND_BOTTOM))
    return np.broadcast_to(top * (1 - t) + bottom * t, (h, w, 3)).copy()


def _shift_any(mask: NDArray[np.bool_], steps: int) -> NDArray[np.bool_]:
    """Dilate a mask by ``steps`` pixels (4-neighbourhood)."""
    out = mask.copy()
    for _ in range(steps):
        grown = out.copy()
        grown[1:] |= out[:-1]
        grown[:-1] |= out[1:]
        grown[:, 1:] |= out[:, :-1]
        grown[:, :-1] |= out[:, 1:]
        out = grown
    return out


def _draw_contours(
    out: NDArray[np.float64],
    props: Sequence[Drawable],
    scene: Buffers,
    prop: Buffers,
    prop_ids: NDArray[np.int64],
    width: int,
) -> None:
    """Draw colliders as contours, in place: the silhouette (solid where it is in front
    of the scene, faint where hidden) and the curve where the collider cuts the scene."""
    covered = prop.tri >= 0
    inner = ~_shift_any(~covered, width)
    ring = covered & ~inner
    in_front = prop.depth <= scene.depth
    # where the collider surface passes through the scene surface
    sign = in_front & covered
    cut = np.zeros_like(sign)
    cut[1:] |= sign[1:] != sign[:-1]
    cut[:, 1:] |= sign[:, 1:] != sign[:, :-1]
    cut &= covered & (scene.tri >= 0) & inner
    cut = _shift_any(cut, max(0, width // 2))
    colors = np.array([d.colors.mean(0) for d in props]) * 0.45
    ids = np.clip(prop_ids, 0, None)
    for pixels, alpha in ((ring & ~in_front, 0.3), (ring & in_front, 0.95), (cut, 0.95)):
        col = colors[ids[pixels]]
        out[pixels] = (1 - alpha) * out[pixels] + alpha * col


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
        rgb = tuple(round(255 * c) for c in base)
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
    supersample: int = 2,
    outline: bool = True,
    ghost_opacity: float = 0.28,
    lights: Sequence[tuple[Sequence[float], float, float]] = LIGHTS,
    cavity_length: float = 0.0,
    cavity_strength: float = 0.45,
    exposure: float = 1.0,
) -> Image.Image:
    """Render evaluated drawables with ``camera``; see :func:`render_stage`.

    ``lights``: camera-space lights for :func:`shade`. ``cavity_length`` > 0 darkens
    hollows by up to ``cavity_strength`` (see :func:`cavity`; stage units).
    """
    if collider_style not in COLLIDER_STYLES:
        raise ValueError(f"collider_style must be one of {COLLIDER_STYLES}")
    s = supersample
    w, h = camera.size[0] * s, camera.size[1] * s
    solid = [d for d in drawables if not d.is_collider or collider_style == "solid"]
    props = [
        d for d in drawables if d.is_collider and collider_style in ("ghost", "wire", "outline")
    ]
    rgb, buf, ids = _render_layer(solid, camera, s, lights)
    mask = buf.tri >= 0
    rgb *= np.float32(exposure)
    if cavity_length > 0:
        hollow = cavity(buf.depth, mask, sigma_px=0.06 * h, length=cavity_length)
        rgb *= (1.0 - cavity_strength * hollow)[..., None].astype(np.float32)
    out = _background(w, h)
    out[mask] = rgb[mask]
    if props:
        prop_rgb, prop_buf, prop_ids = _render_layer(props, camera, s, lights)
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
    if props and collider_style == "outline":
        _draw_contours(out, props, buf, prop_buf, prop_ids, width=max(1, round(1.4 * s)))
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
    supersample: int = 2,
    outline: bool = True,
) -> Image.Image:
    """Render a stage's meshes and Sphere/Cube Gprims at ``time_code``.

    ``camera_eye``/``camera_target``/``up`` are world-space; ``fov`` is the vertical field
    of view in degrees; ``size`` is (width, height) in pixels. ``hide`` lists prim paths
    to leave out. ``collider_style``: how PhysicsCollisionAPI prims are drawn (``solid``,
    ``ghost``, ``wire``, ``outline`` or ``hide``). ``vertex_colors`` overrides a mesh's colour per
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


def font(size: int) -> ImageFont.FreeTypeFont | ImageFont.ImageFont:
    """Pillow's bundled scalable font (DejaVu Sans if it is missing)."""
    try:
        return ImageFont.load_default(size=size)
    except (TypeError, OSError):
        try:
            return ImageFont.truetype("DejaVuSans.ttf", size)
        except OSError:
            return ImageFont.load_default()


def label(image: Image.Image, title: str, subtitle: str = "") -> None:
    """Draw a title (and subtitle) in the top-left corner, on a translucent card."""
    draw = ImageDraw.Draw(image, "RGBA")
    big, small = font(max(14, image.height // 26)), font(max(11, image.height // 40))
    x, y = image.width // 40, image.height // 40
    w = max(draw.textlength(title, font=big), draw.textlength(subtitle, font=small))
    h = big.size + (small.size + 6 if subtitle else 0)
    draw.rounded_rectangle(
        [x - 8, y - 6, x + w + 10, y + h + 10], radius=6, fill=(255, 255, 255, 170)
    )
    draw.text((x, y), title, fill=TEXT_COLOR, font=big)
    if subtitle:
        draw.text((x, y + big.size + 6), subtitle, fill=SUBTLE_COLOR, font=small)


def side_by_side(panels: Sequence[Image.Image], gap: int = 6) -> Image.Image:
    """Panels of equal height in a row, separated by a thin dark gap."""
    width = sum(p.width for p in panels) + gap * (len(panels) - 1)
    sheet = Image.new("RGB", (width, max(p.height for p in panels)), GAP_COLOR)
    x = 0
    for panel in panels:
        sheet.paste(panel, (x, 0))
        x += panel.width + gap
    return sheet


def main(argv: Sequence[str] | None = None) -> None:
    """Command line: render frames of a stage to a PNG (several frames: a labelled strip)."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("stage", help="USD stage to render")
    parser.add_argument("out", help="output PNG")
    parser.add_argument(
        "--frame",
        type=float,
        nargs="+",
        default=None,
        help="time code(s); several give a strip with one labelled panel each (default: start)",
    )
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
    parser.add_argument("--zoom", type=float, default=1.0, help="> 1 frames tighter (no --eye)")
    parser.add_argument("--size", type=int, nargs=2, default=(800, 600), metavar=("W", "H"))
    parser.add_argument("--fov", type=float, default=30.0, help="vertical field of view, deg")
    parser.add_argument("--hide", action="append", default=[], help="prim path to hide")
    parser.add_argument("--collider-style", choices=COLLIDER_STYLES, default="solid")
    parser.add_argument("--supersample", type=int, default=2, help="anti-aliasing factor")
    parser.add_argument("--no-outline", action="store_true", help="no silhouette lines")
    args = parser.parse_args(argv)

    stage = Usd.Stage.Open(args.stage)
    if stage is None:
        raise SystemExit(f"cannot open stage {args.stage}")
    frames = args.frame or [stage.GetStartTimeCode()]
    evaluator = StageEvaluator(stage)
    scenes = [collect_drawables(stage, f, args.hide, evaluator) for f in frames]
    eye, target = args.eye, args.target
    if eye is None or target is None:
        lo, hi = zip(*(scene_bounds(s) for s in scenes), strict=True)
        auto_eye, auto_target = frame_bounds(
            np.min(lo, axis=0), np.max(hi, axis=0), args.direction, args.up, args.fov
        )
        auto_eye = auto_target + (auto_eye - auto_target) / args.zoom
        eye = auto_eye if eye is None else eye
        target = auto_target if target is None else target
    camera = Camera(eye, target, args.up, args.fov, tuple(args.size))
    panels = []
    for frame, drawables in zip(frames, scenes, strict=True):
        if args.collider_style == "hide":
            drawables = [d for d in drawables if not d.is_collider]
        panel = render_drawables(
            drawables, camera, args.collider_style, args.supersample, not args.no_outline
        )
        if len(frames) > 1:
            label(panel, f"frame {frame:g}")
        panels.append(panel)
    side_by_side(panels).save(args.out, optimize=True)
    print(
        f"wrote {args.out} (frames {', '.join(f'{f:g}' for f in frames)}, "
        f"eye {np.round(eye, 4).tolist()}, target {np.round(target, 4).tolist()})"
    )


if __name__ == "__main__":
    main()
