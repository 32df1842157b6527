"""Cross-section picture of a skintouch result: where the skin is, in one plane, before and after.

``python examples/render_section.py INPUT_STAGE COMPOSED_STAGE OUT_PNG --mesh /Pad
--frames 12 16 22 --plane-z 0``

For each frame, one panel: the section of every Mesh with the plane ``z = PLANE_Z`` (world),
the input's in grey and the composed result's in red, with the outline of every Sphere
collider the plane cuts. It shows what no outside view can: in a deep press, whether the dented
skin stays on its side of the part (``build_deep_press.py``).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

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


def mesh_section(
    evaluator: StageEvaluator, prim: Usd.Prim, time: float, plane_z: float
) -> NDArray[np.float64]:
    """Segments (S, 2, 2) in (x, y) where the mesh's faces cross the plane z = plane_z."""
    mesh = UsdGeom.Mesh(prim)
    points = evaluator.mesh_points_world(prim, Usd.TimeCode(time))
    counts = np.asarray(mesh.GetFaceVertexCountsAttr().Get())
    indices = np.asarray(mesh.GetFaceVertexIndicesAttr().Get())
    segments = []
    start = 0
    for count in counts:
        face = points[indices[start : start + count]]
        start += count
        crossings = []
        for a, b in zip(face, np.roll(face, -1, axis=0), strict=True):
            da, db = a[2] - plane_z, b[2] - plane_z
            if (da < 0) != (db < 0):
                t = da / (da - db)
                crossings.append((a + t * (b - a))[:2])
        if len(crossings) >= 2:
            segments.append(crossings[:2])
    return np.array(segments, np.float64).reshape(-1, 2, 2)


def sphere_sections(stage: Usd.Stage, time: float, plane_z: float) -> list[tuple[NDArray, float]]:
    """(centre (x, y), radius) of every Sphere's circle in the plane, uniform scale."""
    out = []
    for prim in stage.Traverse():
        if not prim.IsA(UsdGeom.Sphere):
            continue
        m = np.array(UsdGeom.Xformable(prim).ComputeLocalToWorldTransform(time)).reshape(4, 4)
        radius = UsdGeom.Sphere(prim).GetRadiusAttr().Get(time) * np.linalg.norm(m[0, :3])
        centre = m[3, :3]
        d = abs(centre[2] - plane_z)
        if d < radius:
            out.append((centre[:2], float(np.sqrt(radius * radius - d * d))))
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
) -> Image.Image:
    """The sheet of panels, one per frame."""
    stages = [Usd.Stage.Open(str(p)) for p in (input_stage, composed_stage)]
    evaluators = [StageEvaluator(s) for s in stages]
    prims = [s.GetPrimAtPath(mesh_path) for s in stages]
    if not all(p and p.IsA(UsdGeom.Mesh) for p in prims):
        raise ValueError(f"{mesh_path}: not a Mesh on both stages")
    per_frame = []
    for frame in frames:
        before, after = (
            mesh_section(e, p, frame, plane_z) for e, p in zip(evaluators, prims, strict=True)
        )
        per_frame.append((before, after, sphere_sections(stages[0], frame, plane_z)))
    everything = np.concatenate([b.reshape(-1, 2) for b, _, _ in per_frame])
    lo, hi = everything.min(0), everything.max(0)
    pad = 0.15 * (hi - lo).max()
    bounds = (lo - pad, hi + pad)
    meters_per_unit = UsdGeom.GetStageMetersPerUnit(stages[0])
    panels = []
    for frame, (before, after, circles) in zip(frames, per_frame, strict=True):
        image = panel(
            [(before, INPUT_COLOR), (after, RESULT_COLOR)],
            circles,
            bounds,
            panel_size,
            meters_per_unit,
        )
        label(image, f"frame {frame:g}", f"section z = {plane_z:g}: input grey, result red")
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
    args = parser.parse_args(argv)
    sheet = render_section(
        args.input_stage, args.composed_stage, args.mesh, args.frames, args.plane_z
    )
    Path(args.out_png).parent.mkdir(parents=True, exist_ok=True)
    sheet.save(args.out_png, optimize=True)
    print(f"wrote {args.out_png} ({sheet.width}x{sheet.height})")


if __name__ == "__main__":
    main()
