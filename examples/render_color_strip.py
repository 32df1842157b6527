"""A strip of close-ups of skintouch's colour change: the pressed skin at a few frames.

``python examples/render_color_strip.py COMPOSED_STAGE OUT_PNG --frames 20 31 40 47
--labels contact hold fade surround``

``COMPOSED_STAGE`` is a shot with skintouch's override layer sublayered over it (e.g. the
``--root`` layer of ``skintouch simulate``). Each panel shows the touched skin at one
frame, shaded with its ``primvars:displayColor`` at that frame (the engine's baked blend
of the base, contact and surround textures; render.py), labelled with the frame, its
time in seconds from the first frame and, when ``--labels`` are given, the stage of the
colour change.

The camera is a close-up on the colour change, found from the layer itself: the skin
whose blend weights (``primvars:skintouch:blend``) ever leave the base texture (or, for a
layer without weights, whose display colour changes). Each panel's camera follows that
patch of skin as the hand moves, seen from outside at ``--elevation`` degrees from its
normal, so every panel frames the same skin the same way. Colliders are drawn as
outlines by default (their silhouette and the curve where they cut the skin), so the
skin under a prop stays visible, and only on frames where they touch the skin
(``--prop-always``: on every frame); ``--prop-style hide`` leaves them out.

Under the panels a timeline shows the frames of contact as the engine sees them (the
input animation's skin inside a Sphere or Cube collider: the composed stage with
skintouch's layer muted), the nominal hold, fade and return after the last of them from
the mesh's ``skintouch:holdTime``/``fadeTime``/``returnTime``, coloured with the three
textures' mean over the patch, and where each panel sits on it.

For the bundled example (``make demo``; times 0.3, 0.5 and 0.8 s)::

    python examples/render_color_strip.py out/demo/hand_press_touched.usda \
        docs/images/color_strip.png --frames 20 31 40 47 --labels contact hold fade surround
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray
from PIL import Image, ImageDraw
from pxr import Usd, UsdGeom, UsdPhysics

sys.path.insert(0, str(Path(__file__).resolve().parent))
from hand_scene import authored_collider_depth
from make_color_textures import sample_bilinear
from render import (
    COLLIDER_STYLES,
    GAP_COLOR,
    SUBTLE_COLOR,
    TEXT_COLOR,
    Camera,
    Drawable,
    collect_drawables,
    font,
    label,
    render_drawables,
    side_by_side,
)
from render_before_after import contact_lights, contact_view
from usd_eval import StageEvaluator, stage_time_codes, triangulate, vertex_normals, weld_map

BLEND = "primvars:skintouch:blend"
TEXTURES = ("base", "contact", "surround")
CONTACT_TOLERANCE_M = 5e-5  # skin within this of a collider's surface touches it
# The look: a key light GRAZE_DEG from the skin's normal (so a dent still reads, without
# shading the colour away), a mild cavity term in the dent, exposure.
GRAZE_DEG = 55.0
CAVITY_M, CAVITY_STRENGTH = 0.0025, 0.12
EXPOSURE = 0.95


# --------------------------------------------------------------------------- the patch


def _samples(attr: Usd.Attribute, frames: NDArray[np.float64]) -> list[NDArray[np.float64]]:
    """The attribute's values at its own time samples within [frames[0], frames[-1]]."""
    lo, hi = float(frames[0]), float(frames[-1])
    times = [t for t in attr.GetTimeSamples() if lo <= t <= hi] or [lo]
    return [np.asarray(attr.Get(t), np.float64) for t in times]


def color_change_weights(prim: Usd.Prim, frames: NDArray[np.float64]) -> NDArray[np.float64]:
    """Per point, the most the skin's colour ever leaves the base over ``frames``: one
    minus the base weight of ``primvars:skintouch:blend``, or without weights, how far
    the per-point display colour moves from its first value. Zeros when neither varies."""
    n = len(UsdGeom.Mesh(prim).GetPointsAttr().Get(Usd.TimeCode(float(frames[0]))))
    blend = prim.GetAttribute(BLEND)
    if blend and blend.HasAuthoredValue():
        values = [v for v in _samples(blend, frames) if v.shape == (n, 3)]
        if values:
            return np.max([1.0 - v[:, 0] for v in values], axis=0)
    primvar = UsdGeom.PrimvarsAPI(prim).GetPrimvar("displayColor")
    if primvar and primvar.GetInterpolation() in (UsdGeom.Tokens.vertex, UsdGeom.Tokens.varying):
        values = [v for v in _samples(primvar.GetAttr(), frames) if v.shape == (n, 3)]
        if len(values) > 1:
            return np.max([np.linalg.norm(v - values[0], axis=1) for v in values], axis=0)
    return np.zeros(n)


def patch_camera(
    skin: Drawable,
    weights: NDArray[np.float64],
    fov: float,
    size: tuple[int, int],
    elevation_deg: float,
    zoom: float,
) -> tuple[Camera, NDArray[np.float64]]:
    """A close-up on the patch of ``skin`` whose colour changes (``weights`` > 0): aimed
    at its core, from outside the skin, ``elevation_deg`` off its normal (towards the
    picture's upper right, as render_before_after.contact_view), the whole patch in view
    with the skin around it for context (``zoom`` > 1 moves closer)."""
    w = np.where(weights > 0.5 * weights.max(), weights, 0.0)
    target = (w[:, None] * skin.points).sum(0) / w.sum()
    normal = (w[:, None] * skin.normals).sum(0)
    normal /= np.linalg.norm(normal)
    patch = weights > 0.05 * weights.max()
    extent = np.linalg.norm(skin.points[patch] - target, axis=1).max()
    camera, _ = contact_view([skin], {skin.path: w}, fov, size, elevation_deg)
    direction = camera.eye - camera.target
    direction /= np.linalg.norm(direction)
    half_height = 2.2 * extent / zoom
    distance = half_height / math.tan(math.radians(fov) / 2)
    return Camera(target + distance * direction, target, camera.up, fov, size), normal


def skin_drawable(evaluator: StageEvaluator, prim: Usd.Prim, time: float) -> Drawable:
    """The mesh at ``time`` per point (world), for the camera: points and welded normals."""
    points = evaluator.mesh_points_world(prim, time)
    tris, _ = triangulate(UsdGeom.Mesh(prim), time)
    normals = vertex_normals(points, tris, weld_map(points))
    return Drawable(str(prim.GetPath()), points, tris, normals, np.zeros_like(points))


# --------------------------------------------------------------------------- the timeline


@dataclass
class Timeline:
    """Frames of contact and the nominal colour stages after it, in time codes."""

    start: float
    end: float
    fps: float
    contact: tuple[float, float] | None  # first and last frame the skin touches a collider
    stages: list[tuple[str, float, float]]  # (name, from, to) after the last contact frame
    colors: dict[str, tuple[int, int, int]]  # sRGB of each texture over the patch


def input_stage(composed: Usd.Stage, mesh_path: str) -> Usd.Stage | None:
    """The shot as skintouch read it: the composed stage with the layers that hold
    skintouch's result for ``mesh_path`` (they author ``primvars:skintouch:blend`` on
    it) muted. None when there is no such layer."""
    ours = [
        layer.identifier
        for layer in composed.GetLayerStack(includeSessionLayers=False)
        if (spec := layer.GetPrimAtPath(mesh_path)) and BLEND in spec.properties
    ]
    if not ours:
        return None
    stage = Usd.Stage.Open(composed.GetRootLayer())
    stage.MuteAndUnmuteLayers(ours, [])
    return stage


def contact_frames(stage: Usd.Stage, mesh_path: str, frames: Sequence[float]) -> list[float]:
    """Frames at which the skin is in contact with a Sphere or Cube collider, as the engine
    sees it: points of the input animation inside the collider (see :func:`input_stage`).
    Without skintouch's layer to mute, the composed skin touching the collider counts."""
    source = input_stage(stage, mesh_path)
    tolerance = -CONTACT_TOLERANCE_M / UsdGeom.GetStageMetersPerUnit(stage)
    if source is None:
        source = stage
    else:
        tolerance = 1e-6 / UsdGeom.GetStageMetersPerUnit(stage)  # inside, as contact_row
    colliders = [
        str(p.GetPath())
        for p in source.Traverse()
        if p.HasAPI(UsdPhysics.CollisionAPI) and (p.IsA(UsdGeom.Sphere) or p.IsA(UsdGeom.Cube))
    ]
    evaluator = StageEvaluator(source)
    prim = source.GetPrimAtPath(mesh_path)
    touching = []
    for f in frames:
        points = evaluator.mesh_points_world(prim, f)
        depth = [authored_collider_depth(source, c, points, f).max() for c in colliders]
        if depth and max(depth) > tolerance:
            touching.append(float(f))
    return touching


def texture_colors(prim: Usd.Prim, weights: NDArray[np.float64]) -> dict[str, tuple]:
    """The mean sRGB (0-255) of each colour texture over the patch (weighted by
    ``weights``), looked up bilinearly through the UV primvar; fixed colours where a
    texture is missing or the UVs are not per point."""
    fallback = {"base": (212, 162, 141), "contact": (240, 212, 181), "surround": (223, 140, 134)}
    uv_name = prim.GetAttribute("skintouch:uvPrimvar").Get() or "st"
    primvar = UsdGeom.PrimvarsAPI(prim).GetPrimvar(uv_name)
    uv = np.asarray(primvar.ComputeFlattened(), np.float64) if primvar else None
    out = {}
    for role in TEXTURES:
        asset = prim.GetAttribute(f"skintouch:{role}Texture").Get()
        path = asset.resolvedPath if asset is not None else ""
        if not path or uv is None or len(uv) != len(weights) or weights.sum() <= 0:
            out[role] = fallback[role]
            continue
        rgb = sample_bilinear(np.asarray(Image.open(path).convert("RGB"), np.float64), uv)
        mean = (weights[:, None] * rgb).sum(0) / weights.sum()
        out[role] = tuple(round(float(v)) for v in mean)
    return out


def timeline(
    stage: Usd.Stage,
    prim: Usd.Prim,
    frames: NDArray[np.float64],
    touching: Sequence[float],
    weights: NDArray[np.float64],
) -> Timeline:
    """The contact frames ``touching`` and the nominal hold, fade and return after the
    last of them, from the mesh's times."""
    fps = stage.GetTimeCodesPerSecond()
    stages: list[tuple[str, float, float]] = []
    contact = (touching[0], touching[-1]) if touching else None
    if contact is not None:
        t = contact[1]
        for name in ("hold", "fade", "return"):
            seconds = prim.GetAttribute(f"skintouch:{name}Time").Get()
            if seconds is None:
                break
            stages.append((name, t, t + float(seconds) * fps))
            t += float(seconds) * fps
    core = np.where(weights > 0.5 * weights.max(), weights, 0.0) if weights.max() > 0 else weights
    return Timeline(
        float(frames[0]), float(frames[-1]), fps, contact, stages, texture_colors(prim, core)
    )


def draw_timeline(
    line: Timeline, width: int, frames: Sequence[float], labels: Sequence[str]
) -> Image.Image:
    """The timeline band: frame axis, contact and colour stages, a marker per panel."""
    height = 118
    image = Image.new("RGB", (width, height), (246, 247, 249))
    draw = ImageDraw.Draw(image)
    small, tiny = font(15), font(13)
    x0, x1 = 70, width - 40
    bar_top, bar_h = 40, 22

    def x_of(frame: float) -> float:
        return x0 + (x1 - x0) * (frame - line.start) / max(line.end - line.start, 1e-9)

    draw.text((12, bar_top + 3), "colour", fill=SUBTLE_COLOR, font=tiny)
    base = line.colors["base"]
    draw.rectangle([x0, bar_top, x1, bar_top + bar_h], fill=base)
    spans: list[tuple[str, float, float, tuple, tuple]] = []
    c, s = line.colors["contact"], line.colors["surround"]
    if line.contact is not None:
        spans.append(("contact", line.contact[0], line.contact[1], c, c))
    looks = {"hold": (c, c), "fade": (c, s), "return": (s, base)}
    spans += [(name, a, b, *looks[name]) for name, a, b in line.stages]
    for name, a, b, left, right in spans:
        xa, xb = x_of(max(a, line.start)), x_of(min(b, line.end))
        if xb <= xa:
            continue
        for px in range(round(xa), round(xb) + 1):
            full = x_of(b) - x_of(a)
            f = 0.0 if full <= 0 else (px - x_of(a)) / full
            rgb = tuple(round(lv + (rv - lv) * f) for lv, rv in zip(left, right, strict=True))
            draw.line([px, bar_top, px, bar_top + bar_h], fill=rgb)
        text = name
        if draw.textlength(text, font=tiny) < xb - xa - 12:
            draw.text((xa + 6, bar_top + 4), text, fill=TEXT_COLOR, font=tiny)
    draw.rectangle([x0, bar_top, x1, bar_top + bar_h], outline=SUBTLE_COLOR)
    # frame axis
    axis_y = bar_top + bar_h + 6
    step = 5 if line.end - line.start <= 80 else 10
    first = math.ceil(line.start / step) * step
    for f in np.arange(first, line.end + 1e-9, step):
        x = x_of(f)
        draw.line([x, axis_y, x, axis_y + 4], fill=SUBTLE_COLOR)
        text = f"{f:g}"
        draw.text(
            (x - draw.textlength(text, font=tiny) / 2, axis_y + 5),
            text,
            fill=SUBTLE_COLOR,
            font=tiny,
        )
    draw.text((12, axis_y + 5), "frame", fill=SUBTLE_COLOR, font=tiny)
    # panel markers
    for i, f in enumerate(frames):
        x = x_of(f)
        draw.polygon(
            [(x - 6, bar_top - 9), (x + 6, bar_top - 9), (x, bar_top - 1)], fill=TEXT_COLOR
        )
        draw.line([x, bar_top, x, bar_top + bar_h], fill=TEXT_COLOR, width=2)
        text = labels[i] if i < len(labels) else f"{f:g}"
        draw.text((x - draw.textlength(text, font=small) / 2, 4), text, fill=TEXT_COLOR, font=small)
    caption = (
        f"{line.fps:g} fps; stages after the last contact frame from skintouch:holdTime, "
        "fadeTime and returnTime (nominal: each point starts its own timer when it leaves contact)"
    )
    beyond = [(name, b) for name, a, b in line.stages if a < line.end < b]
    if beyond:
        caption += f"; {beyond[0][0]} ends at frame {beyond[0][1]:.3g}, after the last frame"
    draw.text((x0, height - 20), caption, fill=SUBTLE_COLOR, font=tiny)
    return image


# --------------------------------------------------------------------------- the strip


def frame_range(stage: Usd.Stage, frames: Sequence[float]) -> NDArray[np.float64]:
    """Every integer frame of the stage's time range; without an authored range, of the
    span of the authored time samples of its meshes' points, colours and weights (and
    ``frames``)."""
    if stage.HasAuthoredTimeCodeRange():
        return stage_time_codes(stage)
    times = list(frames)
    for prim in stage.Traverse():
        if prim.IsA(UsdGeom.Mesh):
            for name in ("points", "primvars:displayColor", BLEND):
                attr = prim.GetAttribute(name)
                if attr:
                    times += attr.GetTimeSamples()
    return np.arange(math.floor(min(times)), math.ceil(max(times)) + 0.5, 1.0)


def find_mesh(stage: Usd.Stage, path: str | None, frames: NDArray[np.float64]) -> Usd.Prim:
    """The mesh to look at: ``path``, or the mesh whose colour changes the most."""
    if path:
        prim = stage.GetPrimAtPath(path)
        if not prim or not prim.IsA(UsdGeom.Mesh):
            raise SystemExit(f"{path}: no Mesh there")
        return prim
    meshes = [p for p in stage.Traverse() if p.IsA(UsdGeom.Mesh)]
    if not meshes:
        raise SystemExit("no Mesh on the stage")
    return max(meshes, key=lambda p: color_change_weights(p, frames).max())


def render_color_strip(
    composed_stage: str | Path,
    frames: Sequence[float],
    labels: Sequence[str] = (),
    mesh_path: str | None = None,
    panel_size: tuple[int, int] = (560, 560),
    prop_style: str = "outline",
    fov: float = 28.0,
    elevation_deg: float = 30.0,
    zoom: float = 1.0,
    supersample: int = 2,
    show_timeline: bool = True,
    prop_always: bool = False,
) -> tuple[Image.Image, Timeline | None]:
    """The strip as a PIL image (and the timeline it shows); see the module docstring."""
    stage = Usd.Stage.Open(str(composed_stage))
    if stage is None:
        raise FileNotFoundError(f"cannot open stage {composed_stage}")
    evaluator = StageEvaluator(stage)
    all_frames = frame_range(stage, frames)
    prim = find_mesh(stage, mesh_path, all_frames)
    path = str(prim.GetPath())
    weights = color_change_weights(prim, all_frames)
    if weights.max() <= 0:
        print(f"warning: the colour of {path} never changes; framing the nearest collider")
    fps = stage.GetTimeCodesPerSecond()
    meters_per_unit = UsdGeom.GetStageMetersPerUnit(stage)
    touching = contact_frames(stage, path, all_frames)
    panels = []
    for i, frame in enumerate(frames):
        skin = skin_drawable(evaluator, prim, frame)
        drawables = collect_drawables(stage, frame, evaluator=evaluator)
        props = [d for d in drawables if d.is_collider]
        if weights.max() > 0:
            camera, normal = patch_camera(skin, weights, fov, panel_size, elevation_deg, zoom)
        else:
            camera, normal = contact_view([skin, *props], {}, fov, panel_size, elevation_deg, zoom)
        show_props = prop_style != "hide" and (prop_always or frame in touching)
        keep = [d for d in drawables if show_props or not d.is_collider]
        look = {
            "collider_style": prop_style,
            "supersample": supersample,
            "lights": contact_lights(camera, normal, graze_deg=GRAZE_DEG),
            "exposure": EXPOSURE,
            "cavity_length": CAVITY_M / meters_per_unit,
            "cavity_strength": CAVITY_STRENGTH,
        }
        panel = render_drawables(keep, camera, **look)
        time_s = (frame - all_frames[0]) / fps
        title = labels[i] if i < len(labels) else f"frame {frame:g}"
        subtitle = f"frame {frame:g}, t = {time_s:.2f} s"
        label(panel, title, subtitle)
        panels.append(panel)
    sheet = side_by_side(panels)
    line = None
    if show_timeline:
        line = timeline(stage, prim, all_frames, touching, weights)
        band = draw_timeline(line, sheet.width, frames, labels)
        full = Image.new("RGB", (sheet.width, sheet.height + 6 + band.height), GAP_COLOR)
        full.paste(sheet, (0, 0))
        full.paste(band, (0, sheet.height + 6))
        sheet = full
    return sheet, line


def main(argv: Sequence[str] | None = None) -> None:
    """Command line entry point."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("composed_stage", help="the shot with the override layer composed")
    parser.add_argument("out_png", help="image to write")
    parser.add_argument("--frames", type=float, nargs="+", required=True, help="time codes")
    parser.add_argument("--labels", nargs="+", default=[], help="a stage label per frame")
    parser.add_argument("--mesh", help="mesh to look at (default: the one whose colour changes)")
    parser.add_argument(
        "--size", type=int, nargs=2, default=(560, 560), metavar=("W", "H"), help="panel size, px"
    )
    parser.add_argument(
        "--prop-style",
        choices=COLLIDER_STYLES,
        default="outline",
        help="how colliders are drawn (default: outline)",
    )
    parser.add_argument("--fov", type=float, default=28.0, help="vertical field of view, deg")
    parser.add_argument(
        "--elevation", type=float, default=30.0, help="degrees between the view and the normal"
    )
    parser.add_argument("--zoom", type=float, default=1.0, help="> 1 moves the camera closer")
    parser.add_argument("--supersample", type=int, default=2, help="anti-aliasing factor")
    parser.add_argument(
        "--prop-always",
        action="store_true",
        help="draw colliders in every panel (default: only while they touch the skin)",
    )
    parser.add_argument("--no-timeline", action="store_true", help="panels only")
    args = parser.parse_args(argv)
    if args.labels and len(args.labels) != len(args.frames):
        parser.error("give one --labels entry per frame")
    sheet, line = render_color_strip(
        args.composed_stage,
        args.frames,
        args.labels,
        args.mesh,
        tuple(args.size),
        args.prop_style,
        args.fov,
        args.elevation,
        args.zoom,
        args.supersample,
        not args.no_timeline,
        args.prop_always,
    )
    Path(args.out_png).parent.mkdir(parents=True, exist_ok=True)
    sheet.save(args.out_png, optimize=True)
    stages = ""
    if line is not None and line.contact is not None:
        parts = [f"contact {line.contact[0]:g}-{line.contact[1]:g}"]
        parts += [f"{name} {a:g}-{b:g}" for name, a, b in line.stages]
        stages = "; " + ", ".join(parts)
    print(f"wrote {args.out_png} ({sheet.width}x{sheet.height}{stages})")


if __name__ == "__main__":
    main()
