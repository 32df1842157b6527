"""Subdivision surfaces: a ``catmullClark`` mesh is touched on the limit surface a renderer
shows, not on its cage. The surface is measured here by refining the layer's cage with a
textbook Catmull-Clark step written in numpy (not the engine's stencils), three times, and
taking the refined points to their limit positions, then comparing it with the exact sphere
that presses it.

``draft`` and ``balanced`` solve contact at the cage points' own limit points: there the surface
meets the ball, and between them it sinks by about the sagitta of the ball over a face (8.4 % of
the contact's depth on a subdivided tube, 6.1 % on a coarse arm), as a polygon mesh's faces do
between its vertices. ``reference`` also samples each face and edge (the once-refined cage's
limit points): 0.4 % on the tube (the issue's bound is 2 %), 5.8 % on the coarse arm, whose
faces are as wide as the ball's contact, so that no cage can take the dent's shape. Solved on
the cage, the same surfaces sank 150 % and 1,290 % (docs/real_content.md).
"""

from __future__ import annotations

import numpy as np
import pytest
from pxr import Gf, Sdf, Usd, UsdGeom, UsdPhysics, Vt

import skintouch
from skintouch.stage import Shot
from test_simulate import composed

ELASTIC_API = "SkinTouchElasticAPI"
LEVELS = 3


def catmull_clark(points: np.ndarray, faces: list[list[int]]) -> tuple[np.ndarray, list]:
    """One Catmull-Clark step (interpolateBoundary edgeAndCorner, no creases): the refined
    points and quads."""
    n = len(points)
    face_points = np.array([points[f].mean(axis=0) for f in faces])
    edge_faces: dict[tuple[int, int], list[int]] = {}
    for fi, f in enumerate(faces):
        for a, b in zip(f, f[1:] + f[:1], strict=True):
            edge_faces.setdefault((min(a, b), max(a, b)), []).append(fi)
    edges = sorted(edge_faces)
    edge_index = {e: n + len(faces) + k for k, e in enumerate(edges)}
    edge_points = []
    for a, b in edges:
        around = edge_faces[(a, b)]
        if len(around) == 2:
            edge_points.append((points[a] + points[b] + face_points[around].sum(axis=0)) / 4)
        else:
            edge_points.append((points[a] + points[b]) / 2)
    vertex_faces: list[list[int]] = [[] for _ in range(n)]
    for fi, f in enumerate(faces):
        for v in f:
            vertex_faces[v].append(fi)
    vertex_edges: list[list[tuple[int, int]]] = [[] for _ in range(n)]
    for a, b in edges:
        vertex_edges[a].append((a, b))
        vertex_edges[b].append((a, b))
    new_points = points.copy()
    for v in range(n):
        boundary = [e for e in vertex_edges[v] if len(edge_faces[e]) == 1]
        if boundary:
            if len(vertex_faces[v]) == 1:
                continue  # a corner
            a, b = (e[0] if e[1] == v else e[1] for e in boundary)
            new_points[v] = (points[a] + 6 * points[v] + points[b]) / 8
            continue
        k = len(vertex_edges[v])
        q = face_points[vertex_faces[v]].mean(axis=0)
        r = np.mean([(points[a] + points[b]) / 2 for a, b in vertex_edges[v]], axis=0)
        new_points[v] = (q + 2 * r + (k - 3) * points[v]) / k
    refined = np.vstack([new_points, face_points, np.array(edge_points)])
    quads = []
    for fi, f in enumerate(faces):
        k = len(f)
        for i in range(k):
            prev, v, nxt = f[i - 1], f[i], f[(i + 1) % k]
            quads.append(
                [
                    v,
                    edge_index[(min(v, nxt), max(v, nxt))],
                    n + fi,
                    edge_index[(min(prev, v), max(prev, v))],
                ]
            )
    return refined, quads


def to_limit(points: np.ndarray, faces: list[list[int]]) -> np.ndarray:
    """The limit positions of an all-quad mesh's points: ``(n² v + 4 Σ e + Σ d) / (n (n + 5))``
    inside (e: edge neighbours, d: the quads' opposite corners), ``(a + 4 v + b) / 6`` on a
    boundary, corners kept."""
    n = len(points)
    edge_count: dict[tuple[int, int], int] = {}
    for f in faces:
        for a, b in zip(f, f[1:] + f[:1], strict=True):
            edge_count[(min(a, b), max(a, b))] = edge_count.get((min(a, b), max(a, b)), 0) + 1
    neighbours: list[set[int]] = [set() for _ in range(n)]
    opposite: list[list[int]] = [[] for _ in range(n)]
    valence_faces = np.zeros(n, int)
    for f in faces:
        for i, v in enumerate(f):
            neighbours[v].update((f[i - 1], f[(i + 1) % 4]))
            opposite[v].append(f[(i + 2) % 4])
            valence_faces[v] += 1
    limit = points.copy()
    for v in range(n):
        boundary = [u for u in neighbours[v] if edge_count[(min(u, v), max(u, v))] == 1]
        if boundary:
            if valence_faces[v] > 1:
                limit[v] = (points[boundary[0]] + 4 * points[v] + points[boundary[1]]) / 6
            continue
        k = len(neighbours[v])
        total = k * k * points[v] + 4 * points[list(neighbours[v])].sum(axis=0)
        limit[v] = (total + points[opposite[v]].sum(axis=0)) / (k * (k + 5))
    return limit


def limit_surface(points: np.ndarray, counts, indices) -> np.ndarray:
    """Points on the renderer's surface: the cage refined :data:`LEVELS` times, each point
    taken to its limit position."""
    faces, start = [], 0
    for c in counts:
        faces.append(list(indices[start : start + c]))
        start += c
    pts = np.asarray(points, np.float64)
    for _ in range(LEVELS):
        pts, faces = catmull_clark(pts, faces)
    return to_limit(pts, faces)


def tube(radius: float, length: float, around: int, along: int):
    """An open tube along X (quads, outward normals): points, counts, indices."""
    phi = 2 * np.pi * np.arange(around) / around
    xs = np.linspace(-length / 2, length / 2, along + 1)
    points = np.array([[x, radius * np.cos(p), radius * np.sin(p)] for x in xs for p in phi])
    counts, indices = [], []
    for j in range(along):
        for i in range(around):
            a, b = j * around + i, j * around + (i + 1) % around
            counts.append(4)
            indices += [a, a + around, b + around, b]
    return points, counts, indices


def _press(
    builder,
    scheme: str,
    around: int,
    along: int,
    ball_radius: float,
    depth: float,
    quality: str = "balanced",
):
    # The tube's faces are square-ish: as long as they are wide.
    """A tube with ``subdivisionScheme = scheme``, and a ball that sinks ``depth`` into its
    limit surface from +Y over frames 1-5; returns the shot, the layer, the tube's faces and
    the ball's centre and radius at the last frame."""
    stage = builder.new_stage()
    points, counts, indices = tube(1.0, along * 2 * np.pi / around, around, along)
    mesh = UsdGeom.Mesh.Define(stage, "/Tube")
    mesh.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(points.astype(np.float32)))
    mesh.CreateFaceVertexCountsAttr(counts)
    mesh.CreateFaceVertexIndicesAttr(indices)
    mesh.CreateSubdivisionSchemeAttr(scheme)
    prim = mesh.GetPrim()
    prim.SetMetadata("apiSchemas", Sdf.TokenListOp.Create(prependedItems=[ELASTIC_API]))
    prim.CreateAttribute("skintouch:regionRadius", Sdf.ValueTypeNames.Float).Set(1.0)
    top = limit_surface(points, counts, indices)[:, 1].max()  # the limit surface's top
    ball = UsdGeom.Sphere.Define(stage, "/Ball")
    ball.CreateRadiusAttr(ball_radius)
    UsdPhysics.CollisionAPI.Apply(ball.GetPrim())
    translate = ball.AddTranslateOp()
    for t in range(1, 6):
        sink = depth * (t - 1) / 4
        translate.Set(Gf.Vec3d(0.1, top + ball_radius - sink, 0.0), float(t))
    shot = builder.save(stage)
    layer = builder.folder / f"{scheme}_{quality}.usda"
    summary = skintouch.simulate(shot, layer, quality=quality, provenance=False)
    centre = np.array([0.1, top + ball_radius - depth, 0.0])
    return shot, layer, counts, indices, centre, summary


@pytest.mark.parametrize(
    ("around", "along", "ball_radius", "depth", "quality", "bound"),
    [
        # A subdivided cylinder, the cage close to its limit.
        (24, 40, 0.8, 0.15, "reference", 0.02),
        (24, 40, 0.8, 0.15, "balanced", 0.1),
        # A coarse arm, faces as wide as the contact.
        (6, 12, 1.5, 0.1, "reference", 0.06),
        (6, 12, 1.5, 0.1, "balanced", 0.1),
    ],
)
def test_the_limit_surface_meets_the_ball(
    builder, around, along, ball_radius, depth, quality, bound
):
    shot, layer, counts, indices, centre, summary = _press(
        builder, "catmullClark", around, along, ball_radius, depth, quality
    )
    assert "limit surface (catmullClark, edgeAndCorner)" in str(summary)
    stage = composed(layer, shot)
    cage = np.asarray(UsdGeom.Mesh(stage.GetPrimAtPath("/Tube")).GetPointsAttr().Get(5.0))
    surface = limit_surface(cage, counts, indices)
    gap = np.linalg.norm(surface - centre, axis=1) - ball_radius
    # Nothing sinks into the ball beyond the bound, and the surface touches it (the cage is
    # not pushed past the dent: its surface does not float above the contact).
    assert -gap.min() <= bound * depth, f"the surface sinks {-gap.min():.4g} into the ball"
    assert gap.min() <= 0.0, f"the surface floats {gap.min():.4g} above the ball"
    face_width = 2 * np.pi / around
    # Untouched cage points are the input's, bit for bit.
    input_stage = Usd.Stage.Open(str(shot))
    authored = np.asarray(UsdGeom.Mesh(input_stage.GetPrimAtPath("/Tube")).GetPointsAttr().Get())
    # Beyond the region (radius 1) and the rings of faces the cage solve reaches around it.
    far = np.linalg.norm(authored - centre, axis=1) > ball_radius + 1.0 + 4 * face_width
    assert far.any() and np.array_equal(cage[far], authored[far])


@pytest.mark.parametrize(("around", "along", "ball_radius", "depth"), [(6, 12, 1.5, 0.1)])
def test_solved_on_the_cage_the_coarse_arm_floats(builder, around, along, ball_radius, depth):
    """What the limit-surface solve fixes: the same coarse arm marked ``none`` is solved on
    its cage, so subdivided (as a renderer would if the asset said catmullClark) the surface
    stays far from the ball."""
    shot, layer, counts, indices, centre, summary = _press(
        builder, "none", around, along, ball_radius, depth
    )
    assert "on its cage" in str(summary)
    stage = composed(layer, shot)
    cage = np.asarray(UsdGeom.Mesh(stage.GetPrimAtPath("/Tube")).GetPointsAttr().Get(5.0))
    gap = np.linalg.norm(limit_surface(cage, counts, indices) - centre, axis=1) - ball_radius
    assert -gap.min() > 5 * depth, f"solved on the cage, the surface sinks {-gap.min():.3g}"


def test_the_shot_reads_its_subdivision(builder):
    stage = builder.new_stage()
    points, counts, indices = tube(1.0, 2.0, 8, 2)
    mesh = UsdGeom.Mesh.Define(stage, "/Tube")
    mesh.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(points.astype(np.float32)))
    mesh.CreateFaceVertexCountsAttr(counts)
    mesh.CreateFaceVertexIndicesAttr(indices)
    mesh.CreateCreaseIndicesAttr([0, 1, 2])
    mesh.CreateCreaseLengthsAttr([3])
    mesh.CreateCreaseSharpnessesAttr([2.5])
    mesh.GetPrim().SetMetadata("apiSchemas", Sdf.TokenListOp.Create(prependedItems=[ELASTIC_API]))
    shot = Shot(builder.save(stage))
    (elastic,) = shot.elastic_meshes
    # Unauthored, USD's fallbacks: catmullClark, edgeAndCorner.
    assert elastic.subdivision is not None
    assert elastic.subdivision.describe() == "limit surface (catmullClark, edgeAndCorner)"
    assert any("semi-sharp" in w for w in shot.warnings)
    mesh.CreateSubdivisionSchemeAttr("bilinear")
    assert Shot(builder.save(stage)).elastic_meshes[0].subdivision is None


def test_a_subdivided_mesh_collider_is_said_to_be_used_at_its_cage(builder):
    stage = builder.new_stage()
    builder.grid_mesh(stage, "/Skin")
    points, counts, indices = tube(0.2, 0.5, 8, 2)
    prop = UsdGeom.Mesh.Define(stage, "/Prop")
    prop.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(points.astype(np.float32)))
    prop.CreateFaceVertexCountsAttr(counts)
    prop.CreateFaceVertexIndicesAttr(indices)
    UsdPhysics.CollisionAPI.Apply(prop.GetPrim())
    (warning,) = (w for w in Shot(builder.save(stage)).warnings if "/Prop" in w)
    assert "used at its cage" in warning and "catmullClark" in warning
    prop.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
    assert not any("/Prop" in w for w in Shot(builder.save(stage)).warnings)
