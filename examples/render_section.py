"""Cross-section picture of a skintouch result: where the skin is, in one plane, before and after.

``python examples/render_section.py INPUT_STAGE COMPOSED_STAGE OUT_PNG --mesh /Pad
--frames 12 16 22 --plane-z 0`` (or ``--across /String``)

For each frame, one panel: the section of the Mesh with a plane, the input's in grey and the
composed result's in red, with the outline of every collider the plane cuts square (a Sphere;
a Capsule or Cylinder along the plane's normal). The plane is ``z = PLANE_Z`` (world), or,
with ``--across PRIM``, the plane through that prim's origin square to its local Z axis on
each frame, drawn in its own x (right) and y (up) axes. It shows what no outside view can: in
a deep press, whether the dented skin stays on its side of the part (``build_deep_press.py``);
for a string thinner than the faces, that the skin wraps under it (``build_string_press.py``).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray
from PIL import Image, ImageDraw
from pxr import Usd, UsdGeom

sys.path.insert(0, str(Path(__file__).resolve().parent))
from render import font, label, side_by_side
from usd_eval import StageEvaluator

INPUT_COLOR = (120, 120, 120)
RESULT_COLOR = (200, 40, 40)
COLLIDER_COLOR = (190, 150, 70)
BACKGROUND = (246, 246, 248)


class Plane(NamedTuple):
    """A plane through ``origin`` with unit ``normal``, drawn in its unit axes ``u`` and ``v``."""

    origin: NDArray[np.float64]
    normal: NDArray[np.float64]
    u: NDArray[np.float64]
    v: NDArray[np.float64]

    @staticmethod
    def z(z: float) -> Plane:
        """The world plane z = ``z``, drawn in world x and y."""
        return Plane(np.array([0.0, 0.0, z]), *np.eye(3)[[2, 0, 1]])

    @staticmethod
    def across(prim: Usd.Prim, time: float) -> Plane:
        """Through ``prim``'s origin at ``time``, square to its local Z, in its local x, y."""
        m = np.array(UsdGeom.Xformable(prim).ComputeLocalToWorldTransform(time)).reshape(4, 4)
        x, y, z = (m[k, :3] / np.linalg.norm(m[k, :3]) for k in range(3))
        return Plane(m[3, :3], z, x, y)

    def to_2d(self, p: NDArray[np.float64]) -> NDArray[np.float64]:
        """World points (..., 3) in the plane's (u, v)."""
        d = p - self.origin
        return np.stack([d @ self.u, d @ self.v], axis=-1)


def mesh_section(
    evaluator: StageEvaluator, prim: Usd.Prim, time: float, plane: Plane | float
) -> NDArray[np.float64]:
    """Segments (S, 2, 2) in the plane's (u, v) where the mesh's faces cross it (a number:
    the plane z = that number)."""
    if not isinstance(plane, Plane):
        plane = Plane.z(float(plane))
    mesh = UsdGeom.Mesh(prim)
    points = evaluator.mesh_points_world(prim, Usd.TimeCode(time))
    height = (points - plane.origin) @ plane.normal
    flat = plane.to_2d(points)
    counts = np.asarray(mesh.GetFaceVertexCountsAttr().Get())
    indices = np.asarray(mesh.GetFaceVertexIndicesAttr().Get())
    segments = []
    start = 0
    for count in counts:
        face = indices[start : start + count]
        start += count
        crossings = []
        for a, b in zip(face, np.roll(face, -1), strict=True):
            da, db = height[a], height[b]
            if (da < 0) != (db < 0):
                t = da / (da - db)
                crossings.append(flat[a] + t * (flat[b] - flat[a]))
        if len(crossings) >= 2:
            segments.append(crossings[:2])
    return np.array(segments, np.float64).reshape(-1, 2, 2)


def collider_sections(stage: Usd.Stage, time: float, plane: Plane) -> list[tuple[NDArray, float]]:
    """(centre (u, v), radius) of the circle of every Sphere the plane cuts, and of every
    Capsule or Cylinder whose axis is square to it (uniform scale)."""
    out = []
    for prim in stage.Traverse():
        m = np.array(UsdGeom.Xformable(prim).ComputeLocalToWorldTransform(time)).reshape(4, 4)
        scale = np.linalg.norm(m[0, :3])
        centre = m[3, :3]
        if prim.IsA(UsdGeom.Sphere):
            radius = UsdGeom.Sphere(prim).GetRadiusAttr().Get(time) * scale
            d = abs((centre - plane.origin) @ plane.normal)
            if d < radius:
                out.append((plane.to_2d(centre), float(np.sqrt(radius * radius - d * d))))
        elif prim.IsA(UsdGeom.Capsule) or prim.IsA(UsdGeom.Cylinder):
            gprim = UsdGeom.Capsule(prim) if prim.IsA(UsdGeom.Capsule) else UsdGeom.Cylinder(prim)
            axis = m["XYZ".index(gprim.GetAxisAttr().Get(time)), :3] / scale
            if abs(axis @ plane.normal) > 1 - 1e-6:
                along = ((plane.origin - centre) @ axis) * axis
                radius = gprim.GetRadiusAttr().Get(time) * scale
                out.append((plane.to_2d(centre + along), float(radius)))
    return out


def panel(
    sections: Sequence[tuple[NDArray, tuple[int, int, int]]],
    circles: Sequence[tuple[NDArray, float]],
    bounds: tuple[NDArray, NDArray],
    size: tuple[int, int],
    meters_per_unit: float,
) -> Image.Image:
    """One panel: the segments in their colours and the circles, fitted to ``bounds``."""
    image = Image.new("RGB", size, BACKGROUND)
    draw = ImageDraw.Draw(image)
    lo, hi = bounds
    scale = 0.9 * min(size[0] / (hi[0] - lo[0]), size[1] / (hi[1] - lo[1]))
    centre = (lo + hi) / 2

    def to_px(p: NDArray) -> tuple[float, float]:
        return (size[0] / 2 + (p[0] - centre[0]) * scale, size[1] / 2 - (p[1] - centre[1]) * scale)

    for c, r in circles:
        x, y = to_px(c)
        draw.ellipse(
            [x - r * scale, y - r * scale, x + r * scale, y + r * scale],
            outline=COLLIDER_COLOR,
            width=2,
        )
    for segments, color in sections:
        for a, b in segments:
            draw.line([to_px(a), to_px(b)], fill=color, width=3)
    # A 5 mm scale bar.
    bar = 0.005 / meters_per_unit * scale
    y = size[1] - 30
    draw.line([(20, y), (20 + bar, y)], fill=(60, 60, 60), width=3)
    draw.text((20, y - 22), "5 mm", fill=(60, 60, 60), font=font(16))
    return image


def render_section(
    input_stage: str | Path,
    composed_stage: str | Path,
    mesh_path: str,
    frames: Sequence[float],
    plane_z: float = 0.0,
    panel_size: tuple[int, int] = (560, 360),
    across: str | None = None,
    span: float | None = None,
) -> Image.Image:
    """The sheet of panels, one per frame (cut by z = ``plane_z``, or ``across`` a prim),
    fitted to the sections or showing ``span`` across about the plane's origin."""
    stages = [Usd.Stage.Open(str(p)) for p in (input_stage, composed_stage)]
    evaluators = [StageEvaluator(s) for s in stages]
    prims = [s.GetPrimAtPath(mesh_path) for s in stages]
    if not all(p and p.IsA(UsdGeom.Mesh) for p in prims):
        raise ValueError(f"{mesh_path}: not a Mesh on both stages")
    per_frame = []
    for frame in frames:
        if across is None:
            plane, caption = Plane.z(plane_z), f"section z = {plane_z:g}"
        else:
            plane, caption = (
                Plane.across(stages[0].GetPrimAtPath(across), frame),
                f"across {across}",
            )
        before, after = (
            mesh_section(e, p, frame, plane) for e, p in zip(evaluators, prims, strict=True)
        )
        per_frame.append((before, after, collider_sections(stages[0], frame, plane), caption))
    everything = np.concatenate([b.reshape(-1, 2) for b, *_ in per_frame])
    lo, hi = everything.min(0), everything.max(0)
    pad = 0.15 * (hi - lo).max()
    bounds = (lo - pad, hi + pad)
    if span is not None:
        aspect = panel_size[1] / panel_size[0]
        half = np.array([span / 2, span * aspect / 2])
        bounds = (-half / 0.9, half / 0.9)
    meters_per_unit = UsdGeom.GetStageMetersPerUnit(stages[0])
    panels = []
    for frame, (before, after, circles, caption) in zip(frames, per_frame, strict=True):
        image = panel(
            [(before, INPUT_COLOR), (after, RESULT_COLOR)],
            circles,
            bounds,
            panel_size,
            meters_per_unit,
        )
        label(image, f"frame {frame:g}", f"{caption}: input grey, result red")
        panels.append(image)
    return side_by_side(panels)


def main(argv: Sequence[str] | None = None) -> None:
    """Command line entry point."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("input_stage", help="the shot as given")
    parser.add_argument("composed_stage", help="the shot with the override layer composed")
    parser.add_argument("out_png", help="image to write")
    parser.add_argument("--mesh", required=True, help="path of the Mesh to cut")
    parser.add_argument("--frames", type=float, nargs="+", required=True, help="time codes")
    parser.add_argument("--plane-z", type=float, default=0.0, help="the plane z = Z (world)")
    parser.add_argument("--across", help="cut square to this prim's local Z axis instead")
    parser.add_argument("--size", type=int, nargs=2, default=(560, 360), help="panel pixels")
    parser.add_argument("--span", type=float, help="show this much (stage units) across")
    args = parser.parse_args(argv)
    sheet = render_section(
        args.input_stage,
        args.composed_stage,
        args.mesh,
        args.frames,
        args.plane_z,
        tuple(args.size),
        args.across,
        args.span,
    )
    Path(args.out_png).parent.mkdir(parents=True, exist_ok=True)
    sheet.save(args.out_png, optimize=True)
    print(f"wrote {args.out_png} ({sheet.width}x{sheet.height})")


if __name__ == "__main__":
    main()
