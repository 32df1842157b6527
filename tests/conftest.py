"""Shared fixtures: small real usd-core stages, built in ``tmp_path``.

- ``builder``: a :class:`StageBuilder` for custom stages (one new stage per test, saved to disk
  so that :class:`skintouch.stage.Shot` opens it like any shot).
- ``scene_path``: the standard scene, every piece the builders make (see :func:`scene_path`).

Geometry is in stage units; the skinned grid is 2 units long along +X, so with the default
``meters_per_unit = 1`` lengths read as metres. Time codes run from 1 to 5 at 24 per second.
Add new builders as ``StageBuilder`` methods (one thing each, defaults that just work).
"""

from __future__ import annotations

import os
import sys
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from pxr import Gf, Sdf, Usd, UsdGeom, UsdPhysics, UsdSkel, Vt

import skintouch  # noqa: F401  (registers the schemas before any stage is opened)

ELASTIC_API = "SkinTouchElasticAPI"
START, END = 1.0, 5.0

Translations = Mapping[float, tuple[float, float, float]]
"""Time code -> translate, for animated ``xformOp:translate``."""


@dataclass(frozen=True)
class SkinnedRig:
    """What :meth:`StageBuilder.skinned_grid` made."""

    root: UsdSkel.Root
    skeleton: UsdSkel.Skeleton
    animation: UsdSkel.Animation
    mesh: UsdGeom.Mesh


def grid_topology(cols: int, rows: int) -> tuple[list[int], list[int]]:
    """faceVertexCounts and faceVertexIndices of a (cols x rows)-quad grid, right-handed."""
    counts, indices = [], []
    for r in range(rows):
        for c in range(cols):
            a = r * (cols + 1) + c
            counts.append(4)
            indices += [a, a + 1, a + cols + 2, a + cols + 1]
    return counts, indices


class StageBuilder:
    """Builds small stages in one folder. Methods return the schema objects they define."""

    def __init__(self, folder: Path) -> None:
        self.folder = folder

    def new_stage(
        self,
        name: str = "shot.usda",
        *,
        meters_per_unit: float = 1.0,
        up_axis: str = "Y",
        time_codes_per_second: float = 24.0,
        start: float = START,
        end: float = END,
    ) -> Usd.Stage:
        """A new stage file in the folder, with its timing and UsdGeom metadata authored."""
        stage = Usd.Stage.CreateNew(str(self.folder / name))
        stage.SetTimeCodesPerSecond(time_codes_per_second)
        stage.SetFramesPerSecond(time_codes_per_second)
        stage.SetStartTimeCode(start)
        stage.SetEndTimeCode(end)
        UsdGeom.SetStageMetersPerUnit(stage, meters_per_unit)
        UsdGeom.SetStageUpAxis(stage, up_axis)
        return stage

    @staticmethod
    def save(stage: Usd.Stage) -> Path:
        """Save the stage's root layer; returns its file path."""
        stage.GetRootLayer().Save()
        return Path(stage.GetRootLayer().realPath)

    @staticmethod
    def apply_elastic(prim: Usd.Prim, *, raw_list_op: bool = False) -> None:
        """Apply SkinTouchElasticAPI, via the schema registry or as raw apiSchemas metadata
        (how a stage authored without our plugin looks)."""
        if raw_list_op:
            prim.SetMetadata("apiSchemas", Sdf.TokenListOp.Create(prependedItems=[ELASTIC_API]))
        else:
            assert prim.ApplyAPI(ELASTIC_API), "the skintouch plugin is not registered"

    def grid_mesh(
        self,
        stage: Usd.Stage,
        path: str,
        *,
        cols: int = 8,
        rows: int = 2,
        length: float = 2.0,
        width: float = 0.5,
        elastic: bool = True,
        normals: str | None = None,
    ) -> UsdGeom.Mesh:
        """A flat quad grid in z = 0: x in [0, length], y in [-width/2, width/2].

        ``primvars:st`` is vertex-interpolated, ``(x / length, y / width + 0.5)``.
        ``normals``: None, ``"normals"`` or ``"primvars:normals"`` (vertex, all +Z).
        """
        xs, ys = np.meshgrid(
            np.linspace(0, length, cols + 1), np.linspace(-width / 2, width / 2, rows + 1)
        )
        points = np.stack([xs.ravel(), ys.ravel(), np.zeros(xs.size)], axis=1)
        counts, indices = grid_topology(cols, rows)
        mesh = UsdGeom.Mesh.Define(stage, path)
        mesh.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(points.astype(np.float32)))
        mesh.CreateFaceVertexCountsAttr(counts)
        mesh.CreateFaceVertexIndicesAttr(indices)
        mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
        mesh.CreateExtentAttr([tuple(points.min(axis=0)), tuple(points.max(axis=0))])
        st = np.stack([points[:, 0] / length, points[:, 1] / width + 0.5], axis=1)
        UsdGeom.PrimvarsAPI(mesh).CreatePrimvar(
            "st", Sdf.ValueTypeNames.TexCoord2fArray, UsdGeom.Tokens.vertex
        ).Set(Vt.Vec2fArray.FromNumpy(st.astype(np.float32)))
        up = Vt.Vec3fArray.FromNumpy(np.tile(np.float32([0, 0, 1]), (len(points), 1)))
        if normals == "normals":
            mesh.CreateNormalsAttr(up)
            mesh.SetNormalsInterpolation(UsdGeom.Tokens.vertex)
        elif normals == "primvars:normals":
            UsdGeom.PrimvarsAPI(mesh).CreatePrimvar(
                "normals", Sdf.ValueTypeNames.Normal3fArray, UsdGeom.Tokens.vertex
            ).Set(up)
        if elastic:
            self.apply_elastic(mesh.GetPrim())
        return mesh

    def skinned_grid(
        self,
        stage: Usd.Stage,
        root_path: str = "/Rig",
        *,
        mesh_name: str = "Skin",
        bend_degrees: float = 60.0,
        elastic: bool = True,
        bind_on_root: bool = False,
    ) -> SkinnedRig:
        """A SkelRoot with a 2-joint Skeleton and a SkelAnimation bending the second joint.

        Joint ``root`` sits at the origin, ``root/tip`` at x = 1. Over START..END the root
        rises 0.1 per frame and the tip turns about +Z up to ``bend_degrees``. The SkelRoot and
        the Skeleton are translated, the mesh has its own (ignored while skinned) translate and
        a geomBindTransform, so every space in the chain matters. ``bind_on_root`` authors
        ``skel:skeleton`` on the SkelRoot (inherited) instead of on the mesh.
        """
        root = UsdSkel.Root.Define(stage, root_path)
        root.AddTranslateOp().Set(Gf.Vec3d(0.5, 0.0, 0.0))
        skeleton = UsdSkel.Skeleton.Define(stage, f"{root_path}/Skel")
        skeleton.AddTranslateOp().Set(Gf.Vec3d(0.0, 0.0, 0.25))
        joints = ["root", "root/tip"]
        skeleton.CreateJointsAttr(joints)
        tip = Gf.Matrix4d().SetTranslate(Gf.Vec3d(1, 0, 0))
        skeleton.CreateBindTransformsAttr(Vt.Matrix4dArray([Gf.Matrix4d(1), tip]))
        skeleton.CreateRestTransformsAttr(Vt.Matrix4dArray([Gf.Matrix4d(1), tip]))
        animation = UsdSkel.Animation.Define(stage, f"{root_path}/Skel/Bend")
        animation.CreateJointsAttr(joints)
        animation.CreateScalesAttr(Vt.Vec3hArray([Gf.Vec3h(1, 1, 1)] * 2))
        translations, rotations = (
            animation.CreateTranslationsAttr(),
            animation.CreateRotationsAttr(),
        )
        for t in (START + k for k in range(int(END - START) + 1)):
            phase = (t - START) / (END - START)
            translations.Set(
                Vt.Vec3fArray([Gf.Vec3f(0, 0.1 * (t - START), 0), Gf.Vec3f(1, 0, 0)]), t
            )
            bend = Gf.Quatf(Gf.Rotation(Gf.Vec3d(0, 0, 1), bend_degrees * phase).GetQuat())
            rotations.Set(Vt.QuatfArray([Gf.Quatf(1), bend]), t)
        UsdSkel.BindingAPI.Apply(skeleton.GetPrim()).CreateAnimationSourceRel().SetTargets(
            [animation.GetPath()]
        )
        if bind_on_root:
            UsdSkel.BindingAPI.Apply(root.GetPrim()).CreateSkeletonRel().SetTargets(
                [skeleton.GetPath()]
            )
        mesh = self.bind_grid(
            stage,
            skeleton,
            f"{root_path}/{mesh_name}",
            elastic=elastic,
            bind_skeleton=not bind_on_root,
        )
        return SkinnedRig(root, skeleton, animation, mesh)

    def bind_grid(
        self,
        stage: Usd.Stage,
        skeleton: UsdSkel.Skeleton,
        path: str,
        *,
        elastic: bool = False,
        bind_skeleton: bool = True,
    ) -> UsdGeom.Mesh:
        """A grid mesh at ``path`` (under the skeleton's SkelRoot) skinned to both joints.

        Two influences per point: the tip's weight ramps from 0 at x = 0.75 to 1 at x = 1.25.
        """
        mesh = self.grid_mesh(stage, path, elastic=elastic)
        mesh.AddTranslateOp().Set(Gf.Vec3d(0.0, 1.0, 0.0))
        x = np.asarray(mesh.GetPointsAttr().Get())[:, 0]
        tip = np.clip((x - 0.75) / 0.5, 0.0, 1.0)
        binding = UsdSkel.BindingAPI.Apply(mesh.GetPrim())
        binding.CreateJointIndicesPrimvar(False, 2).Set(Vt.IntArray([0, 1] * len(x)))
        weights = np.stack([1.0 - tip, tip], axis=1).ravel()
        binding.CreateJointWeightsPrimvar(False, 2).Set(
            Vt.FloatArray.FromNumpy(weights.astype(np.float32))
        )
        binding.CreateGeomBindTransformAttr(Gf.Matrix4d().SetTranslate(Gf.Vec3d(0.0, 0.0, 0.1)))
        if bind_skeleton:
            binding.CreateSkeletonRel().SetTargets([skeleton.GetPath()])
        return mesh

    def sphere_mesh(
        self,
        stage: Usd.Stage,
        path: str,
        *,
        radius: float = 0.2,
        rings: int = 16,
        segments: int = 32,
        elastic: bool = True,
        collision: bool = False,
    ) -> UsdGeom.Mesh:
        """A closed, outward-facing UV sphere mesh about the origin (a pole on +Y and -Y,
        quads between the rings); ``collision`` applies PhysicsCollisionAPI (with
        ``elastic``: an elastic body)."""
        theta = np.pi * np.arange(1, rings) / rings
        phi = 2 * np.pi * np.arange(segments) / segments
        t, p = np.meshgrid(theta, phi, indexing="ij")
        ring_points = np.stack([np.sin(t) * np.cos(p), np.cos(t), np.sin(t) * np.sin(p)], -1)
        points = np.vstack([[0, 1, 0], ring_points.reshape(-1, 3), [0, -1, 0]]) * radius
        bottom = len(points) - 1

        def ring(r: int, s: int) -> int:
            return 1 + (r - 1) * segments + s % segments

        counts, indices = [], []
        for s in range(segments):
            counts += [3, 3]
            indices += [0, ring(1, s + 1), ring(1, s), bottom, ring(rings - 1, s)]
            indices += [ring(rings - 1, s + 1)]
            for r in range(1, rings - 1):
                counts.append(4)
                indices += [ring(r, s), ring(r, s + 1), ring(r + 1, s + 1), ring(r + 1, s)]
        mesh = UsdGeom.Mesh.Define(stage, path)
        mesh.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(points.astype(np.float32)))
        mesh.CreateFaceVertexCountsAttr(counts)
        mesh.CreateFaceVertexIndicesAttr(indices)
        mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
        mesh.CreateExtentAttr([(-radius,) * 3, (radius,) * 3])
        if elastic:
            self.apply_elastic(mesh.GetPrim())
        if collision:
            UsdPhysics.CollisionAPI.Apply(mesh.GetPrim())
        return mesh

    @staticmethod
    def animate_translate(xformable: UsdGeom.Xformable, translations: Translations) -> None:
        """Author time samples of ``xformOp:translate``."""
        op = xformable.AddTranslateOp()
        for t, value in translations.items():
            op.Set(Gf.Vec3d(*value), t)

    def collider(
        self,
        stage: Usd.Stage,
        path: str,
        kind: str,
        *,
        translations: Translations | None = None,
    ) -> UsdGeom.Gprim:
        """A collider of ``kind`` (``sphere`` | ``cube`` | ``capsule`` | ``cylinder`` | ``cone``
        | ``mesh`` | ``plane``) with PhysicsCollisionAPI and an animated translate (by default
        from 0.5 above the origin at START to the origin at END).

        Sizes: sphere r 0.2; cube size 0.3; capsule r 0.1, h 0.4, X; cylinder r 0.1, h 0.3, Y;
        cone r 0.15, h 0.3, Z; mesh a closed box of half size 0.1.
        """
        prim = _collider_gprim(stage, path, kind).GetPrim()
        UsdPhysics.CollisionAPI.Apply(prim)
        if translations is None:
            translations = {START: (0.0, 0.5, 0.0), END: (0.0, 0.0, 0.0)}
        self.animate_translate(UsdGeom.Xformable(prim), translations)
        return UsdGeom.Gprim(prim)

    def grey_png(self, name: str, grey: np.ndarray) -> Path:
        """Write a grey-scale 8-bit PNG from values in [0, 1] (row 0 is the image's top)."""
        from PIL import Image

        path = self.folder / name
        Image.fromarray(np.round(np.clip(grey, 0, 1) * 255).astype(np.uint8), mode="L").save(path)
        return path


def _collider_gprim(stage: Usd.Stage, path: str, kind: str) -> UsdGeom.Gprim:
    """Define the Gprim of a collider kind with the sizes :meth:`StageBuilder.collider` lists."""
    if kind == "sphere":
        sphere = UsdGeom.Sphere.Define(stage, path)
        sphere.CreateRadiusAttr(0.2)
        return sphere
    if kind == "cube":
        cube = UsdGeom.Cube.Define(stage, path)
        cube.CreateSizeAttr(0.3)
        return cube
    if kind == "mesh":
        return _box_mesh(stage, path, 0.1)
    if kind == "plane":
        return UsdGeom.Plane.Define(stage, path)
    schema, radius, height, axis = {
        "capsule": (UsdGeom.Capsule, 0.1, 0.4, "X"),
        "cylinder": (UsdGeom.Cylinder, 0.1, 0.3, "Y"),
        "cone": (UsdGeom.Cone, 0.15, 0.3, "Z"),
    }[kind]
    gprim = schema.Define(stage, path)
    gprim.CreateRadiusAttr(radius)
    gprim.CreateHeightAttr(height)
    gprim.CreateAxisAttr(axis)
    return gprim


def _box_mesh(stage: Usd.Stage, path: str, half: float) -> UsdGeom.Mesh:
    """A closed, outward-facing (right-handed) box mesh centred on the origin."""
    corners = np.array([[x, y, z] for z in (-1, 1) for y in (-1, 1) for x in (-1, 1)]) * half
    mesh = UsdGeom.Mesh.Define(stage, path)
    mesh.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(corners.astype(np.float32)))
    mesh.CreateFaceVertexCountsAttr([4] * 6)
    mesh.CreateFaceVertexIndicesAttr(
        [0, 2, 3, 1, 4, 5, 7, 6, 0, 1, 5, 4, 2, 6, 7, 3, 0, 4, 6, 2, 1, 3, 7, 5]
    )
    mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)  # a polygon box, drawn as one
    return mesh


def validation_errors(stage: Usd.Stage) -> set[tuple[str, str, tuple[str, ...]]]:
    """UsdValidation's errors on ``stage`` (every registered validator, skintouch's too), as
    (validator, error name, paths of the error sites): comparable between an input and the
    stage composed over it (messages name the root layer, so they are left out)."""
    from pxr import UsdValidation

    from skintouch.validate import register

    register()  # skintouch's validators run with the standard ones

    def where(site: UsdValidation.ValidationErrorSite) -> str:
        if site.IsProperty():
            return str(site.GetProperty().GetPath())
        return str(site.GetPrim().GetPath()) if site.IsPrim() else ""

    registry = UsdValidation.ValidationRegistry()
    context = UsdValidation.ValidationContext(registry.GetOrLoadAllValidators())
    return {
        (
            e.GetValidator().GetMetadata().name,
            e.GetName(),
            tuple(sorted(where(site) for site in e.GetSites())),
        )
        for e in context.Validate(stage)
    }


@pytest.fixture
def builder(tmp_path: Path) -> StageBuilder:
    """A StageBuilder writing into this test's ``tmp_path``."""
    return StageBuilder(tmp_path)


COLLIDER_KINDS = ("sphere", "cube", "capsule", "cylinder", "cone", "mesh")


@pytest.fixture
def scene_path(builder: StageBuilder) -> Path:
    """The standard scene, saved as ``shot.usda`` (defaultPrim ``/Rig``):

    - ``/Rig``: SkelRoot; ``/Rig/Skin`` skinned elastic grid; ``/Rig/Other`` skinned, not
      elastic, same skeleton; ``/Rig/Skel`` with the ``/Rig/Skel/Bend`` animation.
    - ``/World/Plate``: non-skinned elastic grid with an animated translate and authored
      ``normals``.
    - ``/World/Colliders/<Kind>``: one collider per kind in COLLIDER_KINDS (capitalised),
      each with an animated translate.
    """
    stage = builder.new_stage()
    rig = builder.skinned_grid(stage)
    builder.bind_grid(stage, rig.skeleton, "/Rig/Other")
    plate = builder.grid_mesh(stage, "/World/Plate", normals="normals")
    builder.animate_translate(plate, {START: (0.0, -1.0, 0.0), END: (0.5, -1.0, 0.2)})
    for kind in COLLIDER_KINDS:
        builder.collider(stage, f"/World/Colliders/{kind.capitalize()}", kind)
    stage.SetDefaultPrim(rig.root.GetPrim())
    return builder.save(stage)


@pytest.fixture(autouse=True)
def _fingerprint_layers(request: pytest.FixtureRequest):
    """With ``SKINTOUCH_FINGERPRINT=FILE``, append a fingerprint of every layer a test leaves in
    its ``tmp_path`` (``benches/fingerprint.py``), so that two runs of the suite, before and
    after a refactor, show that no test scene's result changed."""
    target = os.environ.get("SKINTOUCH_FINGERPRINT")
    if not target or "tmp_path" not in request.fixturenames:
        yield
        return
    folder: Path = request.getfixturevalue("tmp_path")
    yield
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benches"))
    from fingerprint import layer_fingerprint

    lines = []
    for path in sorted(folder.rglob("*")):
        if path.suffix in (".usda", ".usdc", ".usd") and path.is_file():
            try:
                digest = layer_fingerprint(path)
            except Exception as error:  # a test may leave a deliberately broken file
                digest = f"unreadable ({type(error).__name__})"
            lines.append(f"{digest}  {request.node.nodeid} {path.relative_to(folder)}\n")
    with open(target, "a") as file:
        file.writelines(lines)
