"""Generate the generic hand's elasticity texture: soft skin (white, K = 1), rigid nails (black).

skintouch reads ``skintouch:elasticityTexture`` through the mesh's ``primvars:st``
(vertex interpolation; (0, 0) is the bottom-left of the image) and takes brightness as
the elasticity K of each vertex, 0 meaning rigid. This script finds the five fingernails
geometrically on the rest pose of ``assets/generic_hand/left_curl.usda``:

* the finger's last bone: vertices whose strongest skin weight is the finger's
  ``*_phalanx_distal`` joint (the ``*_tip`` joints carry no weight in this asset);
* the outer part of that segment: from 40 % to 96 % of its length from the distal joint
  along the bone axis (distal joint -> ``*_tip``);
* the dorsal side: the OpenXR joint frame's +Y axis (the back of the hand). The script
  checks that this agrees with the geometry: the palm normal (the side the thumb sits on)
  points the other way. A vertex is on the nail when its offset from the bone axis is
  within ~55 degrees of dorsal and its normal faces dorsal, so the nail does not wrap
  over the fingertip.

It rasterises those vertices' UV triangles black (antialiased, with a soft edge that
grows outward so every nail vertex itself samples exactly 0), stamps a small disc at each
nail vertex, and writes an 8-bit grey PNG. The output is deterministic: re-running it
gives identical bytes. As a check it samples the image back at every vertex (bilinear,
the engine's convention) and prints the number of K = 0 vertices per finger.

Usage::

    python examples/make_elasticity_texture.py                # writes the committed PNG
    python examples/make_elasticity_texture.py --preview nails.png   # plus a render
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
from numpy.typing import NDArray
from PIL import Image, ImageDraw, ImageFilter
from pxr import Usd, UsdGeom

sys.path.insert(0, str(Path(__file__).resolve().parent))
from hand_scene import ELASTICITY_TEXTURE, FINGERS, HAND_ASSET, MESH_PATH, SkinnedHand

NAIL_START = 0.40  # fraction of the distal segment, from the distal joint
NAIL_END = 0.96
NAIL_MAX_ANGLE_DEG = 55.0  # around the dorsal direction, seen down the bone
NAIL_MIN_NORMAL_DOT = 0.30  # vertex normal . dorsal


def find_nails(hand: SkinnedHand) -> dict[str, NDArray[np.int64]]:
    """Vertex indices of each finger's nail on the rest (bind) pose."""
    points = hand.points(hand.stage.GetStartTimeCode())  # the bind pose in this asset
    normals = hand.normals(hand.stage.GetStartTimeCode())
    palm = hand.palm_normal_rest()
    cos_max = np.cos(np.radians(NAIL_MAX_ANGLE_DEG))
    nails: dict[str, NDArray[np.int64]] = {}
    for finger in FINGERS:
        distal = hand.joint_names.index(f"{finger}_phalanx_distal")
        origin = hand.joint_position(f"{finger}_phalanx_distal")
        axis = hand.joint_position(f"{finger}_tip") - origin
        axis /= np.linalg.norm(axis)
        joint_y = hand.bind_transforms[distal, 1, :3]  # OpenXR: +Y is dorsal
        dorsal = joint_y - axis * (joint_y @ axis)
        dorsal /= np.linalg.norm(dorsal)
        if finger != "thumb" and dorsal @ palm > -0.5:
            raise RuntimeError(f"{finger}: joint +Y is not opposite the palm normal")
        segment = np.nonzero(hand.dominant == distal)[0]
        rel = points[segment] - origin
        along = rel @ axis
        radial = rel - np.outer(along, axis)
        cos_dorsal = (radial @ dorsal) / np.maximum(np.linalg.norm(radial, axis=1), 1e-12)
        length = along.max()
        keep = (
            (along >= NAIL_START * length)
            & (along <= NAIL_END * length)
            & (cos_dorsal >= cos_max)
            & (normals[segment] @ dorsal >= NAIL_MIN_NORMAL_DOT)
        )
        nails[finger] = segment[keep]
    return nails


def uv_to_pixels(uv: NDArray[np.float64], size: int, scale: int = 1) -> NDArray[np.float64]:
    """USD ``st`` ((0, 0) bottom-left) to image pixel coordinates (y down), continuous."""
    return np.stack([uv[:, 0] * size * scale, (1.0 - uv[:, 1]) * size * scale], axis=1)


def render_mask(
    uv: NDArray[np.float64],
    tris: NDArray[np.int64],
    nail_vertices: NDArray[np.int64],
    size: int,
    soft_px: float = 2.0,
    supersample: int = 4,
) -> Image.Image:
    """The K texture: 255 everywhere, 0 on the UV triangles (and vertices) of the nails."""
    is_nail = np.zeros(len(uv), bool)
    is_nail[nail_vertices] = True
    nail_tris = tris[is_nail[tris].all(axis=1)]
    big = Image.new("L", (size * supersample,) * 2, 0)
    draw = ImageDraw.Draw(big)
    px = uv_to_pixels(uv, size, supersample)
    for tri in nail_tris:  # a few dozen triangles
        draw.polygon([tuple(px[i]) for i in tri], fill=255)
    radius = 1.5 * supersample
    for x, y in px[nail_vertices]:
        draw.ellipse([x - radius, y - radius, x + radius, y + radius], fill=255)
    coverage = big.resize((size, size), Image.Resampling.BOX)  # antialiased nail coverage
    # Every texel the nail touches, and its neighbours, is fully black, so that a bilinear
    # lookup at a nail vertex gives exactly K = 0 (the engine's rigid test is K == 0).
    coverage = coverage.point(lambda v: 255 if v > 0 else 0).filter(ImageFilter.MaxFilter(3))
    # soft edge outward only: dilate by soft_px, blur, and keep the hard nail at full
    grow = 2 * round(soft_px) + 1
    soft = coverage.filter(ImageFilter.MaxFilter(grow)).filter(
        ImageFilter.GaussianBlur(soft_px / 2)
    )
    nail = np.maximum(np.asarray(coverage), np.asarray(soft))
    return Image.fromarray((255 - nail).astype(np.uint8), "L")


def sample_bilinear(image: Image.Image, uv: NDArray[np.float64]) -> NDArray[np.float64]:
    """Brightness in [0, 1] at each ``st`` (pixel centres at half-integers, edge-clamped)."""
    data = np.asarray(image.convert("L"), np.float64) / 255.0
    h, w = data.shape
    x = np.clip(uv[:, 0] * w - 0.5, 0, w - 1)
    y = np.clip((1.0 - uv[:, 1]) * h - 0.5, 0, h - 1)
    x0, y0 = np.floor(x).astype(int), np.floor(y).astype(int)
    x1, y1 = np.minimum(x0 + 1, w - 1), np.minimum(y0 + 1, h - 1)
    fx, fy = x - x0, y - y0
    top = data[y0, x0] * (1 - fx) + data[y0, x1] * fx
    bottom = data[y1, x0] * (1 - fx) + data[y1, x1] * fx
    return top * (1 - fy) + bottom * fy


def report(nails: dict[str, NDArray[np.int64]], k: NDArray[np.float64], hand: SkinnedHand) -> bool:
    """Print the per-finger K = 0 counts; True when exactly the nail vertices are rigid."""
    is_nail = np.zeros(len(k), bool)
    for v in nails.values():
        is_nail[v] = True
    ok = True
    print(f"{'finger':<14} {'nail verts':>10} {'K=0 verts':>10} {'0<K<1 verts':>12}")
    for finger in FINGERS:
        on_finger = hand.vertices_of([n for n in hand.joint_names if n.startswith(finger)])
        rigid = int(np.count_nonzero(on_finger & (k == 0.0)))
        partial = int(np.count_nonzero(on_finger & (k > 1e-3) & (k < 1 - 1e-3)))
        print(f"{finger:<14} {len(nails[finger]):>10} {rigid:>10} {partial:>12}")
        ok &= rigid == len(nails[finger])
    stray = np.count_nonzero(~is_nail & (k < 0.95))  # the soft edge may graze a neighbour
    missed = np.count_nonzero(is_nail & (k > 0.0))
    print(
        f"total: {int(is_nail.sum())} nail vertices of {len(k)}; "
        f"non-nail vertices with K<0.95: {stray}; nail vertices with K>0: {missed}"
    )
    return ok and stray == 0 and missed == 0


def render_preview(
    hand: SkinnedHand, uv: NDArray[np.float64], k: NDArray[np.float64], out: Path
) -> None:
    """A sheet: the back of the hand and the fingertips with each vertex coloured by its
    sampled K (nails dark), and the texture itself over the UV layout."""
    from render import (
        Camera,
        collect_drawables,
        label,
        render_drawables,
        side_by_side,
        srgb_to_linear,
    )

    skin = srgb_to_linear(np.array([0.8, 0.62, 0.52]))
    nail = srgb_to_linear(np.array([0.13, 0.16, 0.45]))
    colors = k[:, None] * skin + (1 - k[:, None]) * nail
    time = hand.stage.GetStartTimeCode()
    drawables = collect_drawables(hand.stage, time, vertex_colors={MESH_PATH: colors})
    size = (600, 600)
    views = [
        (
            "Back of the hand",
            "K sampled per vertex: dark = 0",
            (-0.46, -0.03, 0.06),
            (-0.02, -0.045, 0.0),
        ),
        ("Fingertips", "nails rigid, pads soft", (-0.15, -0.2, -0.06), (-0.02, -0.1, 0.01)),
    ]
    panels = []
    for title, subtitle, eye, target in views:
        panel = render_drawables(drawables, Camera(eye, target, (0, 1, 0), 26.0, size))
        label(panel, title, subtitle)
        panels.append(panel)
    texture = Image.open(ELASTICITY_TEXTURE).convert("RGB").resize(size, Image.Resampling.LANCZOS)
    draw = ImageDraw.Draw(texture)
    px = uv_to_pixels(uv, size[0])
    for tri in hand.tris:  # the UV layout, faint
        draw.polygon([tuple(px[i]) for i in tri], outline=(200, 200, 206))
    label(texture, ELASTICITY_TEXTURE.name, "white K = 1, black K = 0, over the UV layout")
    panels.append(texture)
    side_by_side(panels).save(out, optimize=True)
    print(f"wrote {out}")


def main(argv: list[str] | None = None) -> int:
    """Command line entry point; returns a process exit code."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--hand", type=Path, default=HAND_ASSET, help="the UsdSkel hand asset")
    parser.add_argument("--out", type=Path, default=ELASTICITY_TEXTURE, help="PNG to write")
    parser.add_argument("--size", type=int, default=1024, help="texture width = height, px")
    parser.add_argument("--soft", type=float, default=2.0, help="soft edge width, px")
    parser.add_argument("--preview", type=Path, help="also render the K map on the hand")
    args = parser.parse_args(argv)

    stage = Usd.Stage.Open(str(args.hand))
    hand = SkinnedHand(stage)
    primvar = UsdGeom.PrimvarsAPI(hand.prim).GetPrimvar("st")
    if primvar.GetInterpolation() != UsdGeom.Tokens.vertex:
        raise SystemExit("expected vertex-interpolated primvars:st")
    uv = np.asarray(primvar.Get(), np.float64)

    nails = find_nails(hand)
    all_nails = np.unique(np.concatenate(list(nails.values())))
    image = render_mask(uv, hand.tris, all_nails, args.size, args.soft)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    image.save(args.out, format="PNG", optimize=True)
    print(f"wrote {args.out} ({args.size}x{args.size}, 8-bit grey)")

    k = sample_bilinear(Image.open(args.out), uv)
    ok = report(nails, k, hand)
    if args.preview:
        render_preview(hand, uv, k, args.preview)
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
