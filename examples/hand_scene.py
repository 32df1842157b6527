"""What the generic-hand example scenes share: the asset, its skinning, placement helpers.

* :class:`SkinnedMesh` evaluates a skinned mesh of any stage per frame through usd-core's
  UsdSkel, with the mesh's triangles, welded vertex normals, and each vertex's dominant
  joint; :class:`SkinnedHand` is that for ``assets/generic_hand/left_curl.usda`` (or a
  scene built on it), with the hand's joint layout.
* :func:`new_scene` starts a scene layer that sublayers the asset by a relative path,
  copies its stage metadata and makes ``/Hand/Geom`` elastic (``SkinTouchElasticAPI``
  with the committed nail texture); :func:`add_color_change` adds the colour change
  (``SkinTouchColorAPI`` with the committed base, contact and surround textures).
* Collider helpers: signed penetration of vertices into a sphere or box, a ray cast
  against the skin, a monotone-cubic depth profile, and a bisection that places a
  collider so that the deepest skin vertex is exactly at the intended depth.

Lengths are in metres (the asset has ``metersPerUnit = 1``).
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
from numpy.typing import NDArray
from pxr import Gf, Sdf, Usd, UsdGeom, UsdPhysics, UsdSkel

from usd_eval import StageEvaluator, triangulate, vertex_normals, weld_map

HERE = Path(__file__).resolve().parent
ASSET_DIR = HERE / "assets" / "generic_hand"
HAND_ASSET = ASSET_DIR / "left_curl.usda"
ELASTICITY_TEXTURE = ASSET_DIR / "hand_elasticity.png"
# SkinTouchColorAPI's three textures (paper Fig. 11), made by make_color_textures.py
COLOR_TEXTURES = {
    "base": ASSET_DIR / "hand_base.png",
    "contact": ASSET_DIR / "hand_contact.png",
    "surround": ASSET_DIR / "hand_surround.png",
}
ROOT_PATH = "/Hand"
MESH_PATH = "/Hand/Geom"
SKELETON_PATH = "/Hand/Skel"
FINGERS = ("thumb", "index_finger", "middle_finger", "ring_finger", "pinky_finger")
PALM_JOINTS = ("wrist", *(f"{f}_metacarpal" for f in FINGERS))
STAGE_METADATA = (
    "metersPerUnit",
    "upAxis",
    "timeCodesPerSecond",
    "framesPerSecond",
    "startTimeCode",
    "endTimeCode",
)


def dominant_joints(mesh_prim: Usd.Prim) -> NDArray[np.int64]:
    """Index (in the skeleton's joint order) of each vertex's largest skin weight."""
    binding = UsdSkel.BindingAPI(mesh_prim)
    indices = np.asarray(binding.GetJointIndicesPrimvar().Get(), np.int64)
    weights = np.asarray(binding.GetJointWeightsPrimvar().Get(), np.float64)
    size = binding.GetJointIndicesPrimvar().GetElementSize()
    indices, weights = indices.reshape(-1, size), weights.reshape(-1, size)
    return indices[np.arange(len(indices)), weights.argmax(1)]


class SkinnedMesh:
    """A skinned mesh of a stage, evaluated per frame in world space (any asset).

    ``points`` goes through usd-core's UsdSkel skinning; ``normals`` are area-weighted
    and shared by the points that coincide in the rest pose (UV seams split them);
    ``dominant`` is each vertex's largest-weight joint, an index into ``joint_names``.
    """

    def __init__(self, stage: Usd.Stage, mesh_path: str, skeleton_path: str) -> None:
        self.stage = stage
        self.prim = stage.GetPrimAtPath(mesh_path)
        self.mesh = UsdGeom.Mesh(self.prim)
        self.evaluator = StageEvaluator(stage)
        self.skeleton = UsdSkel.Skeleton(stage.GetPrimAtPath(skeleton_path))
        self.joint_names = [str(n) for n in self.skeleton.GetJointsAttr().Get()]
        self.tris, _ = triangulate(self.mesh)
        rest = np.asarray(self.mesh.GetPointsAttr().Get(), np.float64)
        self.weld = weld_map(rest)
        self.dominant = dominant_joints(self.prim)
        self._cache: dict[float, NDArray[np.float64]] = {}

    def points(self, time: float) -> NDArray[np.float64]:
        """Skinned world-space points at ``time`` (cached)."""
        if time not in self._cache:
            self._cache[time] = self.evaluator.mesh_points_world(self.prim, time)
        return self._cache[time]

    def normals(self, time: float) -> NDArray[np.float64]:
        """Unit vertex normals of the skinned points (shared across UV seams)."""
        return vertex_normals(self.points(time), self.tris, self.weld)

    def vertices_of(self, joints: Sequence[str]) -> NDArray[np.bool_]:
        """Mask of vertices whose dominant joint is one of ``joints``."""
        ids = [self.joint_names.index(j) for j in joints]
        return np.isin(self.dominant, ids)


class SkinnedHand(SkinnedMesh):
    """The hand mesh of a stage, evaluated per frame in world space."""

    def __init__(self, stage: Usd.Stage) -> None:
        super().__init__(stage, MESH_PATH, SKELETON_PATH)
        binds = np.asarray(self.skeleton.GetBindTransformsAttr().Get(), np.float64)
        self.bind_transforms = binds.reshape(-1, 4, 4)  # joint world rest matrices

    def joint_position(self, name: str) -> NDArray[np.float64]:
        """A joint's rest position (world)."""
        return self.bind_transforms[self.joint_names.index(name), 3, :3]

    def palm_centre_rest(self) -> NDArray[np.float64]:
        """OpenXR's palm joint, which this skeleton lacks: the middle of the middle
        finger's metacarpal bone (between its metacarpal and proximal joints)."""
        return 0.5 * (
            self.joint_position("middle_finger_metacarpal")
            + self.joint_position("middle_finger_phalanx_proximal")
        )

    def palm_normal_rest(self) -> NDArray[np.float64]:
        """Unit palm (volar) normal of the rest pose, from the joint layout alone.

        The wrist and the four finger metacarpals span the palm plane; of its two
        normals the palm's is the one on the thumb tip's side (the thumb rests in
        front of the palm). The OpenXR joint frames agree: their +Y is dorsal.
        """
        base = np.array([self.joint_position(j) for j in PALM_JOINTS if j != "thumb_metacarpal"])
        centre = base.mean(0)
        normal = np.linalg.svd(base - centre)[2][2]
        if (self.joint_position("thumb_tip") - centre) @ normal < 0:
            normal = -normal
        return normal


def ray_cast(
    points: NDArray[np.float64],
    tris: NDArray[np.int64],
    origin: NDArray[np.float64],
    direction: NDArray[np.float64],
) -> tuple[float, int, NDArray[np.float64]] | None:
    """Nearest hit along ``direction`` (unit): (distance, triangle, barycentrics), or None.

    Vectorised Moller-Trumbore over all triangles; barycentrics weight the triangle's
    three corners.
    """
    a, b, c = points[tris[:, 0]], points[tris[:, 1]], points[tris[:, 2]]
    e1, e2 = b - a, c - a
    p = np.cross(direction, e2)
    det = np.einsum("ij,ij->i", e1, p)
    ok = np.abs(det) > 1e-18
    inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
    s = origin - a
    u = np.einsum("ij,ij->i", s, p) * inv
    q = np.cross(s, e1)
    v = (q @ direction) * inv
    t = np.einsum("ij,ij->i", e2, q) * inv
    hit = ok & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > 0)
    if not hit.any():
        return None
    best = np.nonzero(hit)[0][np.argmin(t[hit])]
    return float(t[best]), int(best), np.array([1 - u[best] - v[best], u[best], v[best]])


def sphere_penetration(
    points: NDArray[np.float64], centre: NDArray[np.float64], radius: float
) -> NDArray[np.float64]:
    """Signed depth of each point inside a sphere (> 0 inside, < 0 = clearance)."""
    return radius - np.linalg.norm(points - centre, axis=1)


def box_penetration(
    points: NDArray[np.float64],
    centre: NDArray[np.float64],
    axes: NDArray[np.float64],
    half_size: float,
) -> NDArray[np.float64]:
    """Signed depth inside a cube (> 0 inside: distance to the nearest face).

    ``axes`` rows are the cube's unit local axes in world space. Outside, the value is
    minus the distance to the cube.
    """
    local = (points - centre) @ axes.T
    q = np.abs(local) - half_size
    outside = np.linalg.norm(np.maximum(q, 0.0), axis=1)
    inside = np.minimum(q.max(axis=1), 0.0)
    return -(outside + inside)


def authored_collider_depth(
    stage: Usd.Stage, path: str, points: NDArray[np.float64], time: float
) -> NDArray[np.float64]:
    """Signed depth of ``points`` into the Sphere or Cube at ``path`` as authored.

    Reads the prim's size and local-to-world transform back from the stage (rigid,
    uniformly scaled transforms), so a report built on it checks what was written.
    """
    prim = stage.GetPrimAtPath(path)
    to_world = UsdGeom.Xformable(prim).ComputeLocalToWorldTransform(Usd.TimeCode(float(time)))
    m = np.array(to_world, np.float64).reshape(4, 4)
    scale = np.linalg.norm(m[:3, :3], axis=1)
    centre, axes = m[3, :3], m[:3, :3] / scale[:, None]
    if prim.IsA(UsdGeom.Sphere):
        radius = UsdGeom.Sphere(prim).GetRadiusAttr().Get(time) * scale.mean()
        return sphere_penetration(points, centre, radius)
    if prim.IsA(UsdGeom.Cube):
        half = 0.5 * UsdGeom.Cube(prim).GetSizeAttr().Get(time) * scale.mean()
        return box_penetration(points, centre, axes, half)
    raise TypeError(f"{path}: only Sphere and Cube colliders are measured here")


def monotone_cubic(
    keys_x: Sequence[float], keys_y: Sequence[float], x: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Fritsch-Carlson monotone cubic (PCHIP) through the keys; no overshoot."""
    xk, yk = np.asarray(keys_x, np.float64), np.asarray(keys_y, np.float64)
    h = np.diff(xk)
    delta = np.diff(yk) / h
    m = np.zeros_like(yk)
    same_sign = delta[:-1] * delta[1:] > 0
    w1, w2 = 2 * h[1:] + h[:-1], h[1:] + 2 * h[:-1]
    with np.errstate(divide="ignore", invalid="ignore"):
        harmonic = (w1 + w2) / (w1 / delta[1:] + w2 / delta[:-1])
    m[1:-1] = np.where(same_sign, harmonic, 0.0)
    x = np.clip(np.asarray(x, np.float64), xk[0], xk[-1])
    i = np.clip(np.searchsorted(xk, x, side="right") - 1, 0, len(h) - 1)
    t = (x - xk[i]) / h[i]
    t2, t3 = t * t, t * t * t
    return (
        (2 * t3 - 3 * t2 + 1) * yk[i]
        + (t3 - 2 * t2 + t) * h[i] * m[i]
        + (-2 * t3 + 3 * t2) * yk[i + 1]
        + (t3 - t2) * h[i] * m[i + 1]
    )


def solve_offset(
    depth_at: Callable[[float], float], target: float, lo: float, hi: float, tol: float = 1e-9
) -> float:
    """Bisect ``h`` in [lo, hi] so that ``depth_at(h) == target``; depth falls as h grows."""
    if not depth_at(lo) >= target >= depth_at(hi):
        raise ValueError("target depth is not bracketed; widen [lo, hi]")
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        if depth_at(mid) > target:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


class SkinTracker:
    """A point on the skin and the local outward normal, followed through the animation.

    At ``rest_time`` a ray from ``origin`` along ``direction`` finds the skin; the hit
    triangle and barycentrics then give the same skin point on every frame's skinned
    points. The normal is the mean vertex normal of the skin within ``patch_radius`` of
    that point whose rest normal is within acos(``min_dot``) of ``direction``.
    """

    def __init__(
        self,
        hand: SkinnedMesh,
        origin: NDArray[np.float64],
        direction: NDArray[np.float64],
        rest_time: float,
        patch_radius: float,
        min_dot: float = 0.5,
    ) -> None:
        self.hand = hand
        rest = hand.points(rest_time)
        hit = ray_cast(rest, hand.tris, origin, direction)
        if hit is None:
            raise RuntimeError(f"no skin along {direction} from {origin}")
        _, tri, bary = hit
        self.corners, self.bary = hand.tris[tri], bary
        near = np.linalg.norm(rest - self.point(rest_time), axis=1) < patch_radius
        facing = hand.normals(rest_time) @ direction > min_dot
        self.patch = np.nonzero(near & facing)[0]
        if len(self.patch) == 0:
            raise RuntimeError("no skin vertices around the tracked point face that way")

    def point(self, time: float) -> NDArray[np.float64]:
        """The tracked skin point at ``time`` (world)."""
        return self.bary @ self.hand.points(time)[self.corners]

    def normal(self, time: float) -> NDArray[np.float64]:
        """The skin's unit outward normal around the tracked point at ``time``."""
        n = self.hand.normals(time)[self.patch].sum(0)
        return n / np.linalg.norm(n)


def press_depths(keys: Sequence[tuple[float, float]], frames: NDArray) -> NDArray[np.float64]:
    """Intended penetration per frame in metres from (frame, mm) keys (monotone cubic)."""
    return monotone_cubic([k[0] for k in keys], [k[1] for k in keys], frames) * 1e-3


def contact_row(
    hand: SkinnedMesh,
    frame: float,
    target: float,
    depth: NDArray[np.float64],
    allowed: NDArray[np.bool_],
) -> dict:
    """One line of a contact report: signed vertex depths ``depth`` into a collider,
    checked against the vertices ``allowed`` to be touched. Vertices closer than a
    micrometre to the surface count as touching, not inside."""
    inside = depth > 1e-6
    return {
        "frame": float(frame),
        "target_mm": target * 1e3,
        "max_depth_mm": depth.max() * 1e3,
        "inside": int(inside.sum()),
        "only_allowed": bool(np.all(allowed[inside])),
        "clearance_mm": -depth[~allowed].max() * 1e3,
        "joints": sorted({hand.joint_names[j] for j in hand.dominant[inside]}),
    }


def measure_press(
    stage: Usd.Stage,
    hand: SkinnedMesh,
    prop_path: str,
    frames: NDArray,
    targets: NDArray[np.float64],
    allowed: NDArray[np.bool_],
) -> list[dict]:
    """Per-frame contact report of the authored prop against the skinned hand."""
    return [
        contact_row(
            hand,
            frame,
            target,
            authored_collider_depth(stage, prop_path, hand.points(frame), frame),
            allowed,
        )
        for frame, target in zip(frames, targets, strict=True)
    ]


def print_report(rows: Sequence[dict], allowed_name: str, other_name: str) -> None:
    """The per-frame contact table of :func:`contact_row` rows."""
    print(
        f"frame  target mm  max depth mm  inside  only {allowed_name}  "
        f"{other_name} clearance mm  joints inside"
    )
    width = len(f"only {allowed_name}")
    other = len(f"{other_name} clearance mm")
    for r in rows:
        print(
            f"{r['frame']:5.0f}  {r['target_mm']:9.2f}  {r['max_depth_mm']:12.3f}  "
            f"{r['inside']:6d}  {('yes' if r['only_allowed'] else 'NO'):>{width}}  "
            f"{r['clearance_mm']:{other}.1f}  {', '.join(r['joints'])}"
        )


def summary_line(out_path: Path, rows: Sequence[dict], allowed_name: str) -> str:
    """One line: where the scene went, the contact frames and the deepest press."""
    pressed = [r for r in rows if r["inside"]]
    frames = f"{pressed[0]['frame']:g}-{pressed[-1]['frame']:g}" if pressed else "none"
    return (
        f"wrote {out_path}: vertices inside on frames {frames}, "
        f"max depth {max(r['max_depth_mm'] for r in rows):.2f} mm, "
        f"only {allowed_name} vertices inside: {all(r['only_allowed'] for r in rows)}"
    )


def relative_asset_path(target: Path, layer_dir: Path) -> str:
    """``target`` relative to the directory of the layer that will reference it (posix)."""
    return Path(os.path.relpath(target.resolve(), layer_dir.resolve())).as_posix()


def new_scene(
    out_path: Path,
    region_radius: float = 0.02,
    recovery_time: float = 0.3,
    comment: str = "",
) -> Usd.Stage:
    """A new stage at ``out_path`` over the hand asset, with the hand made elastic.

    The asset is sublayered (relative path, so the scene stays portable) and its stage
    metadata copied, since a stage takes metersPerUnit, upAxis and the time range from
    its root layer. Requires skintouch's schemas to be registered.
    """
    out_path = Path(out_path)
    out_path.parent.mkdir(parents=True, exist_ok=True)
    layer_dir = out_path.parent
    asset = Sdf.Layer.FindOrOpen(str(HAND_ASSET))
    stage = Usd.Stage.CreateNew(str(out_path))
    root = stage.GetRootLayer()
    root.subLayerPaths.append(relative_asset_path(HAND_ASSET, layer_dir))
    for key in STAGE_METADATA:
        if asset.pseudoRoot.HasInfo(key):
            root.pseudoRoot.SetInfo(key, asset.pseudoRoot.GetInfo(key))
    root.defaultPrim = asset.defaultPrim
    if comment:
        root.comment = comment

    prim = stage.GetPrimAtPath(MESH_PATH)
    if not prim.ApplyAPI("SkinTouchElasticAPI"):
        raise RuntimeError("SkinTouchElasticAPI is not registered; import skintouch first")
    texture = relative_asset_path(ELASTICITY_TEXTURE, layer_dir)
    prim.CreateAttribute("skintouch:elasticityTexture", Sdf.ValueTypeNames.Asset).Set(
        Sdf.AssetPath(texture)
    )
    prim.CreateAttribute("skintouch:regionRadius", Sdf.ValueTypeNames.Float).Set(region_radius)
    prim.CreateAttribute("skintouch:recoveryTime", Sdf.ValueTypeNames.Float).Set(recovery_time)
    return stage


def add_color_change(
    stage: Usd.Stage,
    contact_radius: float,
    surround_radius: float,
    hold_time: float,
    fade_time: float,
    return_time: float,
    peak_depth: float,
) -> Usd.Prim:
    """Give ``/Hand/Geom`` the colour change: ``SkinTouchColorAPI`` with the three textures
    of :data:`COLOR_TEXTURES` (relative asset paths) and the given lengths (stage units)
    and times (seconds).

    The attributes are always authored explicitly, so the scene reads the same whether or
    not the schema is registered; without it the API is not applied (``ApplyAPI`` would
    fail) and they are still created, as custom attributes of the same names and types.
    """
    prim = stage.GetPrimAtPath(MESH_PATH)
    if Usd.SchemaRegistry().FindAppliedAPIPrimDefinition("SkinTouchColorAPI") is not None:
        prim.ApplyAPI("SkinTouchColorAPI")
    layer_dir = Path(stage.GetRootLayer().realPath).parent
    for role, path in COLOR_TEXTURES.items():
        prim.CreateAttribute(f"skintouch:{role}Texture", Sdf.ValueTypeNames.Asset).Set(
            Sdf.AssetPath(relative_asset_path(path, layer_dir))
        )
    values = {
        "contactRadius": contact_radius,
        "surroundRadius": surround_radius,
        "holdTime": hold_time,
        "fadeTime": fade_time,
        "returnTime": return_time,
        "peakDepth": peak_depth,
    }
    for name, value in values.items():
        prim.CreateAttribute(f"skintouch:{name}", Sdf.ValueTypeNames.Float).Set(value)
    return prim


def add_sphere_prop(
    stage: Usd.Stage,
    path: str,
    radius: float,
    color: tuple[float, float, float],
    frames: NDArray,
    centres: NDArray[np.float64],
) -> UsdGeom.Sphere:
    """A Sphere collider (``PhysicsCollisionAPI``) at ``path``, its centre translated to
    ``centres`` at ``frames`` (double-precision translate samples)."""
    sphere = UsdGeom.Sphere.Define(stage, path)
    sphere.CreateRadiusAttr(radius)
    sphere.CreateExtentAttr([Gf.Vec3f(-radius), Gf.Vec3f(radius)])
    sphere.CreateDisplayColorAttr([Gf.Vec3f(*color)])
    UsdPhysics.CollisionAPI.Apply(sphere.GetPrim())
    translate = sphere.AddTranslateOp(UsdGeom.XformOp.PrecisionDouble)
    for frame, centre in zip(frames, centres, strict=True):
        translate.Set(Gf.Vec3d(*centre.tolist()), Usd.TimeCode(float(frame)))
    return sphere
