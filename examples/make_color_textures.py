"""Generate the generic hand's three colour textures for ``SkinTouchColorAPI`` (paper Fig. 11).

* ``hand_base.png``: the skin at rest. A light skin tone; the palm side and the finger
  pads a little lighter and pinker, the knuckles a touch redder, the nails a pinkish nail
  colour (the K = 0 region of ``hand_elasticity.png``), and a very low-amplitude
  mottling.
* ``hand_contact.png``: the same skin pressed white (blanched: blood pushed out of the
  capillaries): lighter, desaturated, with a yellow cast.
* ``hand_surround.png``: the same skin flushed (reactive hyperaemia): darker, redder and
  more saturated, slightly blotchy.

All three are 8-bit RGB, 1024 x 1024, laid out on the UV layout of
``assets/generic_hand/left_curl.usda`` (``primvars:st``, vertex interpolation, (0, 0) =
image bottom-left) and aligned: the contact and surround textures are per-texel
transforms of the base, in CIELAB, so every feature stays where it is. The regions are
found on the hand itself, not painted on the UV layout, so nothing changes across a UV
seam: each texel is mapped back to the rest-pose surface (barycentrics of its UV
triangle); the palm side is where the surface faces away from the skin joints' dorsal +Y
axis (OpenXR), the knuckles are near the joints on the dorsal side, and the noise is a
seeded 3-D value noise of the rest position. Texels outside the UV islands are filled
from the islands (push-pull), so bilinear lookups at island edges never see black.

The output is deterministic: re-running the script gives identical bytes. As a check it
samples the three images back at every vertex (bilinear, the engine's convention) and
prints their mean colours.

Usage::

    python examples/make_color_textures.py                 # writes the committed PNGs
    python examples/make_color_textures.py --preview colors.png   # plus a render
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
from numpy.typing import NDArray
from PIL import Image
from pxr import Usd, UsdGeom, UsdSkel

sys.path.insert(0, str(Path(__file__).resolve().parent))
from hand_scene import (
    ASSET_DIR,
    COLOR_TEXTURES,
    ELASTICITY_TEXTURE,
    FINGERS,
    HAND_ASSET,
    MESH_PATH,
    SkinnedHand,
)
from render import rasterize

SEED = 20050101  # value-noise lattice; fixed so the images never change

# Target skin colours (sRGB in [0, 1]); the texture blends them in CIELAB.
DORSAL = (0.80, 0.615, 0.515)  # back of the hand, the asset's own display colour family
PALM = (0.865, 0.665, 0.585)  # palm side: lighter, pinker (less melanin, more blood)
PAD = (0.865, 0.625, 0.565)  # finger pads: pinker still
KNUCKLE = (0.775, 0.560, 0.490)  # over the joints on the back: a touch redder
NAIL = (0.885, 0.695, 0.685)  # nail plate over the pink nail bed

# Per-texel transforms of the base (CIELAB): (L offset, a scale, a offset, b scale, b offset).
CONTACT = (13.0, 0.25, 1.0, 0.75, 6.0)  # blanched: lighter, much less red, yellow cast
SURROUND = (-7.0, 1.50, 7.0, 0.92, 0.0)  # flushed: darker, redder, more saturated
SURROUND_MOTTLE = 0.35  # relative variation of the flush's extra redness


# ------------------------------------------------------------------------- colour space

_M_RGB_TO_XYZ = np.array(
    [
        [0.4124564, 0.3575761, 0.1804375],
        [0.2126729, 0.7151522, 0.0721750],
        [0.0193339, 0.1191920, 0.9503041],
    ]
)
_WHITE = _M_RGB_TO_XYZ.sum(1)  # D65


def srgb_to_lab(rgb: NDArray[np.float64]) -> NDArray[np.float64]:
    """sRGB in [0, 1] (..., 3) to CIELAB (D65)."""
    c = np.clip(np.asarray(rgb, np.float64), 0.0, 1.0)
    lin = np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)
    t = (lin @ _M_RGB_TO_XYZ.T) / _WHITE
    d = 6 / 29
    f = np.where(t > d**3, np.cbrt(t), t / (3 * d * d) + 4 / 29)
    return np.stack(
        [116 * f[..., 1] - 16, 500 * (f[..., 0] - f[..., 1]), 200 * (f[..., 1] - f[..., 2])], -1
    )


def lab_to_srgb(lab: NDArray[np.float64]) -> NDArray[np.float64]:
    """CIELAB (D65) (..., 3) to sRGB in [0, 1] (clipped)."""
    fy = (lab[..., 0] + 16) / 116
    f = np.stack([fy + lab[..., 1] / 500, fy, fy - lab[..., 2] / 200], -1)
    d = 6 / 29
    t = np.where(f > d, f**3, 3 * d * d * (f - 4 / 29))
    lin = np.clip((t * _WHITE) @ np.linalg.inv(_M_RGB_TO_XYZ).T, 0.0, 1.0)
    return np.where(lin <= 0.0031308, 12.92 * lin, 1.055 * lin ** (1 / 2.4) - 0.055)


def transform(lab: NDArray[np.float64], params, mottle=None) -> NDArray[np.float64]:
    """One of :data:`CONTACT` / :data:`SURROUND` applied to base CIELAB colours."""
    dl, a_scale, a_off, b_scale, b_off = params
    out = np.array(lab, np.float64)
    extra_a = a_off if mottle is None else a_off * (1.0 + SURROUND_MOTTLE * mottle)
    out[..., 0] += dl
    out[..., 1] = lab[..., 1] * a_scale + extra_a
    out[..., 2] = lab[..., 2] * b_scale + b_off
    return out


# ------------------------------------------------------------------------- surface features


def smoothstep(lo: float, hi: float, x: NDArray[np.float64]) -> NDArray[np.float64]:
    t = np.clip((x - lo) / (hi - lo), 0.0, 1.0)
    return t * t * (3 - 2 * t)


class ValueNoise:
    """Seeded 3-D value noise in [-1, 1] with C1 (smoothstep) trilinear interpolation."""

    def __init__(self, lo: NDArray, hi: NDArray, cell: float, rng: np.random.Generator):
        self.origin = np.asarray(lo, np.float64) - 2 * cell
        self.cell = cell
        dims = np.ceil((np.asarray(hi) - self.origin) / cell).astype(int) + 3
        self.lattice = rng.uniform(-1.0, 1.0, tuple(dims))

    def __call__(self, p: NDArray[np.float64]) -> NDArray[np.float64]:
        g = (p - self.origin) / self.cell
        i = np.floor(g).astype(int)
        f = g - i
        f = f * f * (3 - 2 * f)
        out = np.zeros(len(p))
        for dx in (0, 1):
            for dy in (0, 1):
                for dz in (0, 1):
                    w = (
                        (f[:, 0] if dx else 1 - f[:, 0])
                        * (f[:, 1] if dy else 1 - f[:, 1])
                        * (f[:, 2] if dz else 1 - f[:, 2])
                    )
                    out += w * self.lattice[i[:, 0] + dx, i[:, 1] + dy, i[:, 2] + dz]
        return out


def dorsal_axes(hand: SkinnedHand) -> NDArray[np.float64]:
    """Per vertex, the skin-weighted joints' +Y axis (dorsal in OpenXR), unit."""
    binding = UsdSkel.BindingAPI(hand.prim)
    size = binding.GetJointIndicesPrimvar().GetElementSize()
    idx = np.asarray(binding.GetJointIndicesPrimvar().Get(), np.int64).reshape(-1, size)
    wts = np.asarray(binding.GetJointWeightsPrimvar().Get(), np.float64).reshape(-1, size)
    axes = (wts[..., None] * hand.bind_transforms[idx, 1, :3]).sum(1)
    return axes / np.linalg.norm(axes, axis=1, keepdims=True)


def joint_frames(hand: SkinnedHand) -> tuple[NDArray, NDArray, NDArray]:
    """Knuckle joints (position, scale in m) and finger-pad centres (position)."""
    knuckles, sizes, pads = [], [], []
    for finger in FINGERS:
        joints = [n for n in hand.joint_names if n.startswith(finger)]
        for name in joints:
            if name.endswith("_phalanx_proximal") and finger != "thumb":
                knuckles.append(hand.joint_position(name))  # MCP: the big knuckles
                sizes.append(0.0085)
            elif name.endswith(("_phalanx_intermediate", "_phalanx_distal")) or (
                finger == "thumb" and name.endswith("_phalanx_proximal")
            ):
                knuckles.append(hand.joint_position(name))  # PIP, DIP, thumb MCP/IP
                sizes.append(0.0060)
        distal = hand.joint_position(f"{finger}_phalanx_distal")
        tip = hand.joint_position(f"{finger}_tip")
        pads.append(distal + 0.55 * (tip - distal))
    return np.array(knuckles), np.array(sizes), np.array(pads)


def base_lab(
    hand: SkinnedHand,
    points: NDArray[np.float64],
    normals: NDArray[np.float64],
    dorsal: NDArray[np.float64],
    nail: NDArray[np.float64],
    noise: tuple[ValueNoise, ValueNoise],
) -> NDArray[np.float64]:
    """Base CIELAB colour at rest-pose surface samples (positions, unit normals, dorsal
    axes, nail coverage in [0, 1])."""
    facing = -np.einsum("ij,ij->i", normals, dorsal)  # +1 palm side, -1 back
    palm = smoothstep(-0.35, 0.45, facing)
    knuckles, sizes, pads = joint_frames(hand)
    d2 = ((points[:, None, :] - knuckles[None]) ** 2).sum(-1)
    knuckle = np.exp(-0.5 * d2 / sizes[None] ** 2).max(1) * (1 - palm)
    pad_d2 = ((points[:, None, :] - pads[None]) ** 2).sum(-1)
    pad = np.exp(-0.5 * pad_d2 / 0.007**2).max(1) * palm
    lab = srgb_to_lab(np.array([DORSAL, PALM, PAD, KNUCKLE, NAIL]))
    out = lab[0] + palm[:, None] * (lab[1] - lab[0])
    out += pad[:, None] * (lab[2] - lab[1])
    out += 0.8 * knuckle[:, None] * (lab[3] - lab[0])
    coarse, fine = noise[0](points), noise[1](points)
    out[:, 0] += 1.1 * coarse + 0.5 * fine  # a gentle lightness mottle
    out[:, 1] += 0.9 * coarse - 0.4 * fine  # and redness
    out[:, 2] += 0.5 * fine
    return out + nail[:, None] * (lab[4] - out)


# ------------------------------------------------------------------------- texels


def uv_to_pixels(uv: NDArray[np.float64], size: int) -> NDArray[np.float64]:
    """USD ``st`` ((0, 0) bottom-left) to image pixel coordinates (y down), continuous."""
    return np.stack([uv[:, 0] * size, (1.0 - uv[:, 1]) * size], axis=1)


def upsample2(a: NDArray[np.float64], shape: tuple[int, int]) -> NDArray[np.float64]:
    """Bilinear 2x upsampling of (h, w, k) texel values to ``shape`` (texel centres
    aligned, edges clamped), so the filled background has no blocks."""
    out = a
    for axis, n in enumerate(shape):
        m = out.shape[axis]
        centres = (np.arange(n) + 0.5) * m / n - 0.5
        i0 = np.clip(np.floor(centres).astype(int), 0, m - 1)
        i1 = np.clip(i0 + 1, 0, m - 1)
        f = np.clip(centres - i0, 0.0, 1.0)
        f = f.reshape((-1,) + (1,) * (out.ndim - 1 - axis))
        out = np.take(out, i0, axis=axis) * (1 - f) + np.take(out, i1, axis=axis) * f
    return out


def push_pull(values: NDArray[np.float64], covered: NDArray[np.bool_]) -> NDArray[np.float64]:
    """Fill uncovered texels from the covered ones (push-pull: coverage-weighted 2x2
    averages down a pyramid, then filled back up), leaving covered texels unchanged."""
    levels = [(values * covered[..., None], covered.astype(np.float64))]
    while levels[-1][1].shape[0] > 1:
        v, w = levels[-1]
        h, wd = v.shape[0] // 2, v.shape[1] // 2
        v = v[: 2 * h, : 2 * wd].reshape(h, 2, wd, 2, -1).sum((1, 3))
        w = w[: 2 * h, : 2 * wd].reshape(h, 2, wd, 2).sum((1, 3))
        levels.append((v, w))
    v, w = levels[-1]
    filled = v / np.maximum(w, 1e-12)[..., None]
    for v, w in reversed(levels[:-1]):
        up = upsample2(filled, v.shape[:2])
        own = v / np.maximum(w, 1e-12)[..., None]
        alpha = np.clip(w, 0.0, 1.0)[..., None]  # a full texel keeps its own value
        filled = alpha * own + (1 - alpha) * up
    return np.where(covered[..., None], values, filled)


def sample_bilinear(data: NDArray[np.float64], uv: NDArray[np.float64]) -> NDArray[np.float64]:
    """(H, W, k) image values at each ``st`` (texel centres at half-integers, clamped)."""
    h, w = data.shape[:2]
    x = np.clip(uv[:, 0] * w - 0.5, 0, w - 1)
    y = np.clip((1.0 - uv[:, 1]) * h - 0.5, 0, h - 1)
    x0, y0 = np.floor(x).astype(int), np.floor(y).astype(int)
    x1, y1 = np.minimum(x0 + 1, w - 1), np.minimum(y0 + 1, h - 1)
    fx, fy = (x - x0)[:, None], (y - y0)[:, None]
    top = data[y0, x0] * (1 - fx) + data[y0, x1] * fx
    bottom = data[y1, x0] * (1 - fx) + data[y1, x1] * fx
    return top * (1 - fy) + bottom * fy


def make_textures(hand: SkinnedHand, uv: NDArray[np.float64], size: int) -> dict[str, NDArray]:
    """The three textures as (size, size, 3) uint8 arrays, keyed base/contact/surround."""
    rest_time = hand.stage.GetStartTimeCode()  # frame 1 is the bind pose in this asset
    points, normals = hand.points(rest_time), hand.normals(rest_time)
    dorsal = dorsal_axes(hand)
    rng = np.random.default_rng(SEED)
    lo, hi = points.min(0), points.max(0)
    noise = (ValueNoise(lo, hi, 0.007, rng), ValueNoise(lo, hi, 0.0025, rng))
    mottle_noise = ValueNoise(lo, hi, 0.004, rng)

    buf = rasterize(uv_to_pixels(uv, size), np.ones(len(uv)), hand.tris, (size, size))
    covered = buf.tri >= 0
    corners = hand.tris[buf.tri[covered]]
    bary = buf.bary[covered].astype(np.float64)[..., None]

    def lerp(values: NDArray[np.float64]) -> NDArray[np.float64]:
        return (bary * values[corners]).sum(1)

    p, n, d = lerp(points), lerp(normals), lerp(dorsal)
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    k_image = Image.open(ELASTICITY_TEXTURE).convert("L").resize((size, size), Image.BILINEAR)
    nail = 1.0 - np.asarray(k_image, np.float64)[covered] / 255.0
    base = base_lab(hand, p, n, d, nail, noise)
    mottle = mottle_noise(p)
    stack = np.zeros((size, size, 9))
    stack[covered, 0:3] = lab_to_srgb(base)
    stack[covered, 3:6] = lab_to_srgb(transform(base, CONTACT))
    stack[covered, 6:9] = lab_to_srgb(transform(base, SURROUND, mottle))
    stack = push_pull(stack, covered)
    as_bytes = np.round(np.clip(stack, 0.0, 1.0) * 255).astype(np.uint8)
    return {
        "base": as_bytes[..., 0:3],
        "contact": as_bytes[..., 3:6],
        "surround": as_bytes[..., 6:9],
    }


def report(hand: SkinnedHand, uv: NDArray[np.float64], paths: dict[str, Path]) -> None:
    """Mean sRGB of each written texture over the hand's vertices (bilinear), by region."""
    k_image = np.asarray(Image.open(ELASTICITY_TEXTURE).convert("L"), np.float64) / 255
    k = sample_bilinear(k_image[..., None], uv)[:, 0]
    normals = hand.normals(hand.stage.GetStartTimeCode())
    facing = -np.einsum("ij,ij->i", normals, dorsal_axes(hand))
    regions = {
        "all": np.ones(len(uv), bool),
        "palm side": (facing > 0.3) & (k > 0),
        "back": (facing < -0.3) & (k > 0),
        "nails": k == 0,
    }
    heads = [f"{name} ({int(mask.sum())})" for name, mask in regions.items()]
    print("mean sRGB at the vertices (vertex count)")
    print(f"{'':<18}" + "".join(f"{h:>18}" for h in heads))
    for path in paths.values():
        rgb = sample_bilinear(np.asarray(Image.open(path).convert("RGB"), np.float64), uv)
        cells = [
            "({:3.0f}, {:3.0f}, {:3.0f})".format(*rgb[mask].mean(0)) for mask in regions.values()
        ]
        print(f"{path.name:<18}" + "".join(f"{c:>18}" for c in cells))


def render_preview(hand: SkinnedHand, uv: NDArray[np.float64], paths: dict[str, Path], out: Path):
    """A sheet: the palm and the back of the hand with each vertex coloured by each texture
    (bilinear, as the engine samples them), one column per texture."""
    from render import Camera, collect_drawables, label, render_drawables, srgb_to_linear

    time = hand.stage.GetStartTimeCode()
    size = (520, 520)
    views = (
        ("palm", (0.44, -0.03, -0.03), (-0.005, -0.03, 0.005)),
        ("back", (-0.46, -0.03, 0.06), (-0.02, -0.03, 0.0)),
    )
    rows = []
    for view, eye, target in views:
        panels = []
        for name, path in paths.items():
            rgb = sample_bilinear(np.asarray(Image.open(path).convert("RGB"), np.float64), uv)
            colors = {MESH_PATH: srgb_to_linear(rgb / 255.0)}
            drawables = collect_drawables(hand.stage, time, vertex_colors=colors)
            panel = render_drawables(drawables, Camera(eye, target, (0, 1, 0), 30.0, size))
            label(panel, path.name, f"{name}, {view}")
            panels.append(panel)
        rows.append(panels)
    gap = 6
    sheet = Image.new("RGB", (3 * size[0] + 2 * gap, 2 * size[1] + gap), (160, 163, 170))
    for r, panels in enumerate(rows):
        for c, panel in enumerate(panels):
            sheet.paste(panel, (c * (size[0] + gap), r * (size[1] + gap)))
    sheet.save(out, optimize=True)
    print(f"wrote {out}")


def main(argv: list[str] | None = None) -> int:
    """Command line entry point; returns a process exit code."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--hand", type=Path, default=HAND_ASSET, help="the UsdSkel hand asset")
    parser.add_argument("--out-dir", type=Path, default=ASSET_DIR, help="folder for the PNGs")
    parser.add_argument("--size", type=int, default=1024, help="texture width = height, px")
    parser.add_argument("--preview", type=Path, help="also render the textures on the hand")
    args = parser.parse_args(argv)

    stage = Usd.Stage.Open(str(args.hand))
    hand = SkinnedHand(stage)
    primvar = UsdGeom.PrimvarsAPI(hand.prim).GetPrimvar("st")
    if primvar.GetInterpolation() != UsdGeom.Tokens.vertex:
        raise SystemExit(f"{MESH_PATH}: expected vertex-interpolated primvars:st")
    uv = np.asarray(primvar.Get(), np.float64)

    images = make_textures(hand, uv, args.size)
    args.out_dir.mkdir(parents=True, exist_ok=True)
    paths = {}
    for name, data in images.items():
        path = args.out_dir / COLOR_TEXTURES[name].name
        Image.fromarray(data, "RGB").save(path, format="PNG", optimize=True)
        paths[name] = path
        print(f"wrote {path} ({args.size}x{args.size}, 8-bit RGB)")
    report(hand, uv, paths)
    if args.preview:
        render_preview(hand, uv, paths, args.preview)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
