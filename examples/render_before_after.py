"""Side-by-side picture of a skintouch result: the input shot next to the composed result.

``python examples/render_before_after.py INPUT_STAGE COMPOSED_STAGE OUT_PNG --frame F``

``INPUT_STAGE`` is the shot as given (e.g. ``hand_press.usda``); ``COMPOSED_STAGE`` is a
stage with skintouch's override layer sublayered over it. Both are evaluated at frame F
exactly as usd-core composes them (render.py). The camera is a close-up on the contact,
found from the displacement between the two stages (largest moved skin region, seen
obliquely from its outside so the dent reads in the shading); ``--eye``/``--target``
override it. Colliders are drawn as outlines by default (their silhouette, faint where
hidden, and the curve where they cut the skin), so the skin under the prop stays
visible: in the input the prop cuts into the skin, in the result the skin makes room.

A 4 mm dent can be subtle in plain shading, so ``--false-color`` adds a third panel
coloured by displacement magnitude between the two stages, with a legend in mm.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from numpy.typing import NDArray
from PIL import Image, ImageDraw
from pxr import Usd, UsdGeom

sys.path.insert(0, str(Path(__file__).resolve().parent))
from render import (
    COLLIDER_STYLES,
    SUBTLE_COLOR,
    TEXT_COLOR,
    Camera,
    Drawable,
    collect_drawables,
    font,
    label,
    render_drawables,
    side_by_side,
    srgb_to_linear,
)
from usd_eval import StageEvaluator

# light neutral -> yellow -> orange -> red -> deep red (sRGB anchors, like ColorBrewer YlOrRd)
COLORMAP = np.array(
    [
        (0.93, 0.92, 0.90),
        (1.00, 0.93, 0.63),
        (0.99, 0.75, 0.35),
        (0.98, 0.49, 0.22),
        (0.89, 0.19, 0.15),
        (0.60, 0.02, 0.15),
    ]
)


def colormap(x: NDArray[np.float64]) -> NDArray[np.float64]:
    """Values in [0, 1] to sRGB colours, piecewise linear through :data:`COLORMAP`."""
    x = np.clip(np.asarray(x, np.float64), 0.0, 1.0) * (len(COLORMAP) - 1)
    i = np.minimum(np.floor(x).astype(int), len(COLORMAP) - 2)
    f = (x - i)[..., None]
    return COLORMAP[i] * (1 - f) + COLORMAP[i + 1] * f


def displacements(
    before: Sequence[Drawable], after: Sequence[Drawable]
) -> dict[str, NDArray[np.float64]]:
    """Per-vertex |after - before| for every mesh present in both with equal point counts."""
    after_by_path = {d.path: d for d in after if not d.is_collider}
    out = {}
    for d in before:
        other = after_by_path.get(d.path)
        if other is not None and len(other.points) == len(d.points) and len(d.points):
            out[d.path] = np.linalg.norm(other.points - d.points, axis=1)
    return out


def contact_view(
    before: Sequence[Drawable],
    moved: dict[str, NDArray[np.float64]],
    fov: float,
    size: tuple[int, int],
    elevation_deg: float = 35.0,
    zoom: float = 1.0,
) -> tuple[Camera, NDArray[np.float64]]:
    """A close-up camera on the moved skin, and the skin's outward normal there.

    The camera looks at the displacement-weighted centre of the moved skin from outside
    the surface, ``elevation_deg`` away from face-on (obliquely, so relief reads), framed
    to show the moved region with context. With no displacement (e.g. the engine found
    no contact) it aims at the skin point nearest to the first collider instead.
    """
    meshes = {d.path: d for d in before if d.path in moved}
    path = max(moved, key=lambda p: moved[p].max()) if moved else None
    if path is not None and moved[path].max() > 1e-7:
        d, w = meshes[path], moved[path]
        w = np.where(w > 0.05 * w.max(), w, 0.0)
        target = (w[:, None] * d.points).sum(0) / w.sum()
        normal = (w[:, None] * d.normals).sum(0)
        core = w > 0.25 * w.max()
        extent = np.linalg.norm(d.points[core] - target, axis=1).max()
        radius = float(np.clip(2.6 * extent, 0.03, 0.1))
    else:
        skins = [d for d in before if not d.is_collider]
        props = [d for d in before if d.is_collider]
        if not skins:
            raise ValueError("nothing to look at: no meshes on the stage")
        d = skins[0]
        centre = props[0].points.mean(0) if props else d.points.mean(0)
        i = int(np.argmin(np.linalg.norm(d.points - centre, axis=1)))
        target, normal, radius = d.points[i], d.normals[i], 0.04
    normal = normal / np.linalg.norm(normal)
    up = np.array([0.0, 1.0, 0.0])
    side = np.cross(normal, up)
    if np.linalg.norm(side) < 1e-3:
        side = np.cross(normal, [1.0, 0.0, 0.0])
    side /= np.linalg.norm(side)
    tilt = np.cross(side, normal)
    e = math.radians(elevation_deg)
    direction = math.cos(e) * normal + math.sin(e) * (0.55 * tilt + 0.83 * side)
    direction /= np.linalg.norm(direction)
    distance = radius / math.tan(math.radians(fov) / 2) / zoom
    return Camera(target + direction * distance, target, up, fov, size), normal


def contact_lights(camera: Camera, normal: NDArray[np.float64], graze_deg: float = 62.0):
    """Camera-space lights for a dent: a key raking across the surface from the upper
    left of the picture (so the hollow's near wall shades and its far wall catches
    light), a soft fill from the camera's right and a rim from behind."""
    right, up = camera.basis[0], camera.basis[1]
    across = 0.8 * up - 0.6 * right
    across -= normal * (across @ normal)
    across /= np.linalg.norm(across)
    g = math.radians(graze_deg)
    key = math.cos(g) * normal + math.sin(g) * across
    fill = (0.75, -0.05, -0.66)
    rim = (0.25, 0.45, 0.86)
    return ((tuple(camera.basis @ key), 2.4, 1.0), (fill, 0.5, 0.0), (rim, 0.5, 0.0))


def legend(image: Image.Image, vmax_mm: float) -> None:
    """A horizontal colour bar with ticks in mm at the bottom of the panel."""
    draw = ImageDraw.Draw(image, "RGBA")
    w, h = image.size
    bar_w, bar_h = int(w * 0.55), max(10, h // 45)
    x0, y0 = (w - bar_w) // 2, h - h // 9
    small = font(max(11, h // 42))
    draw.rounded_rectangle(
        [x0 - 18, y0 - small.size - 16, x0 + bar_w + 18, y0 + bar_h + small.size + 14],
        radius=6,
        fill=(255, 255, 255, 190),
    )
    ramp = colormap(np.linspace(0, 1, bar_w))
    strip = np.broadcast_to(ramp[None], (bar_h, bar_w, 3))
    image.paste(Image.fromarray(np.round(strip * 255).astype(np.uint8), "RGB"), (x0, y0))
    draw.rectangle([x0, y0, x0 + bar_w, y0 + bar_h], outline=SUBTLE_COLOR)
    ticks = nice_ticks(vmax_mm)
    for v in ticks:
        tx = x0 + bar_w * v / vmax_mm
        draw.line([tx, y0 + bar_h, tx, y0 + bar_h + 4], fill=SUBTLE_COLOR, width=1)
        text = f"{v:g}"
        draw.text(
            (tx - draw.textlength(text, font=small) / 2, y0 + bar_h + 5),
            text,
            fill=TEXT_COLOR,
            font=small,
        )
    caption = "displacement |result - input| (mm)"
    draw.text(
        (x0 + (bar_w - draw.textlength(caption, font=small)) / 2, y0 - small.size - 8),
        caption,
        fill=TEXT_COLOR,
        font=small,
    )


def nice_ticks(vmax: float) -> list[float]:
    """About five round tick values from 0 to ``vmax``."""
    raw = vmax / 5
    mag = 10 ** math.floor(math.log10(raw))
    step = next(s * mag for s in (1, 2, 2.5, 5, 10) if s * mag >= raw)
    return [round(k * step, 6) for k in range(int(vmax / step + 1e-9) + 1)]


def nice_ceiling(x: float) -> float:
    """The smallest of 1, 1.5, 2, 2.5, 3, 4, 5, 6, 8 x 10^k that is >= x."""
    mag = 10 ** math.floor(math.log10(x))
    return next(s * mag for s in (1, 1.5, 2, 2.5, 3, 4, 5, 6, 8, 10) if s * mag >= x * 0.999)


def render_before_after(
    input_stage: str | Path,
    composed_stage: str | Path,
    frame: float,
    panel_size: tuple[int, int] = (720, 720),
    prop_style: str = "outline",
    false_color: bool = False,
    vmax_mm: float | None = None,
    fov: float = 28.0,
    eye: Sequence[float] | None = None,
    target: Sequence[float] | None = None,
    elevation_deg: float = 35.0,
    zoom: float = 1.0,
    supersample: int = 2,
) -> Image.Image:
    """The before/after sheet as a PIL image; see the module docstring."""
    stages = [Usd.Stage.Open(str(p)) for p in (input_stage, composed_stage)]
    for stage, path in zip(stages, (input_stage, composed_stage), strict=True):
        if stage is None:
            raise FileNotFoundError(f"cannot open stage {path}")
    before, after = (collect_drawables(s, frame, evaluator=StageEvaluator(s)) for s in stages)
    moved = displacements(before, after)
    camera, normal = contact_view(before, moved, fov, panel_size, elevation_deg, zoom)
    if eye is not None and target is not None:
        camera = Camera(eye, target, (0.0, 1.0, 0.0), fov, panel_size)
    lights = contact_lights(camera, normal)
    keep = [d for d in before if not (d.is_collider and prop_style == "hide")]
    keep_after = [d for d in after if not (d.is_collider and prop_style == "hide")]
    meters_per_unit = UsdGeom.GetStageMetersPerUnit(stages[1])
    max_move = max((m.max() for m in moved.values()), default=0.0)  # stage units
    max_mm = max_move * 1e3 * meters_per_unit
    look = {
        "collider_style": prop_style,
        "supersample": supersample,
        "lights": lights,
        "cavity_length": 0.5 * max_move if max_move > 0 else 0.002 / meters_per_unit,
        "exposure": 1.1,
    }
    panels = [render_drawables(keep, camera, **look), render_drawables(keep_after, camera, **look)]
    label(panels[0], "Input", f"{Path(input_stage).name}, frame {frame:g}")
    label(panels[1], "skintouch result", f"max displacement {max_mm:.2f} mm")
    if false_color:
        vmax = vmax_mm or nice_ceiling(max(max_mm, 1e-3))
        colored = []
        for d in keep_after:
            if d.path in moved:
                mm = moved[d.path] * 1e3 * meters_per_unit
                colors = srgb_to_linear(colormap(mm / vmax))
                d = dataclasses.replace(d, colors=colors)
            colored.append(d)
        panel = render_drawables(colored, camera, **look)
        label(panel, "Displacement", f"per vertex, result vs input, frame {frame:g}")
        legend(panel, vmax)
        panels.append(panel)

    return side_by_side(panels)


def main(argv: Sequence[str] | None = None) -> None:
    """Command line entry point."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("input_stage", help="the shot as given")
    parser.add_argument("composed_stage", help="the shot with the override layer composed")
    parser.add_argument("out_png", help="image to write")
    parser.add_argument("--frame", type=float, required=True, help="time code to compare")
    parser.add_argument(
        "--size",
        type=int,
        nargs=2,
        default=(720, 720),
        metavar=("W", "H"),
        help="size of each panel, px",
    )
    parser.add_argument(
        "--prop-style",
        choices=COLLIDER_STYLES,
        default="outline",
        help="how colliders are drawn (default: outline)",
    )
    parser.add_argument(
        "--false-color",
        action="store_true",
        help="add a panel coloured by displacement magnitude (mm)",
    )
    parser.add_argument("--vmax", type=float, help="top of the colour scale, mm")
    parser.add_argument("--fov", type=float, default=28.0, help="vertical field of view, deg")
    parser.add_argument("--eye", type=float, nargs=3, help="camera position (with --target)")
    parser.add_argument("--target", type=float, nargs=3, help="camera look-at point")
    parser.add_argument(
        "--elevation",
        type=float,
        default=35.0,
        help="degrees between the view and the dent's normal",
    )
    parser.add_argument("--zoom", type=float, default=1.0, help="> 1 moves the camera closer")
    parser.add_argument("--supersample", type=int, default=2, help="anti-aliasing factor")
    args = parser.parse_args(argv)
    sheet = render_before_after(
        args.input_stage,
        args.composed_stage,
        args.frame,
        tuple(args.size),
        args.prop_style,
        args.false_color,
        args.vmax,
        args.fov,
        args.eye,
        args.target,
        args.elevation,
        args.zoom,
        args.supersample,
    )
    Path(args.out_png).parent.mkdir(parents=True, exist_ok=True)
    sheet.save(args.out_png, optimize=True)
    print(f"wrote {args.out_png} ({sheet.width}x{sheet.height})")


if __name__ == "__main__":
    main()
