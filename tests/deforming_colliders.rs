//! Deforming mesh colliders (`src/deforming_mesh.rs`): a mesh whose points move is refitted,
//! not rebuilt, and answers as parry's `TriMesh` with `TriMeshFlags::ORIENTED` does, and a
//! refit answers bit for bit as a fresh build from the same points.
//!
//! The meshes: a box split along its edges (duplicate points), a geodesic sphere, a torus with
//! a seam (concave, duplicate points). Random points and rays are seeded.

extern crate _engine as skintouch;

#[path = "common/closed_meshes.rs"]
mod closed_meshes;
mod common;

use parry3d::query::{PointQuery, Ray, RayCast};
use parry3d::shape::TriMesh;
use proptest::prelude::*;

use closed_meshes::ClosedMesh;
use skintouch::math::{Affine, Point, Real, Vector};
use skintouch::ContactMode;
use skintouch::RelaxSettings;
use skintouch::{Collider, ColliderShape, MeshUpdates};
use skintouch::{DeformingMesh, Update};
use skintouch::{ElasticMesh, ElasticParams, MeshStep, Scene, SolverSettings};

/// splitmix64: the seeded random numbers of the samples.
struct Random(u64);

impl Random {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in [lo, hi).
    fn uniform(&mut self, lo: Real, hi: Real) -> Real {
        lo + (hi - lo) * ((self.next_u64() >> 40) as Real / (1u64 << 24) as Real)
    }
    fn point_in(&mut self, lo: &Point, hi: &Point) -> Point {
        Point::new(self.uniform(lo.x, hi.x), self.uniform(lo.y, hi.y), self.uniform(lo.z, hi.z))
    }
    fn unit(&mut self) -> Vector {
        loop {
            let v = Vector::new(self.uniform(-1.0, 1.0), self.uniform(-1.0, 1.0), self.uniform(-1.0, 1.0));
            if (0.01..=1.0).contains(&v.norm_squared()) {
                return v.normalize();
            }
        }
    }
}

fn meshes() -> Vec<(&'static str, ClosedMesh)> {
    vec![
        ("box", closed_meshes::seamed_box(Vector::new(1.0, 0.5, 0.75))),
        ("sphere", closed_meshes::geodesic_sphere(6, 1.0)),
        ("torus", closed_meshes::seamed_torus(1.0, 0.35, 24, 12)),
    ]
}

/// The signed volume the triangles enclose (positive: they face out).
fn signed_volume(points: &[Point], triangles: &[[u32; 3]]) -> Real {
    triangles
        .iter()
        .map(|t| {
            let [a, b, c] = t.map(|i| points[i as usize].coords);
            a.dot(&b.cross(&c)) / 6.0
        })
        .sum()
}

/// Scale, twist about Y and bend (a parabola in Y along X), in that order, of every point:
/// exact duplicates stay exact duplicates.
#[derive(Debug, Clone, Copy)]
struct Deformation {
    scale: Vector,
    twist_radians: Real,
    bend: Real,
}

impl Deformation {
    /// This deformation `s` of the way (0: none, 1: all of it).
    fn part(&self, s: Real) -> Self {
        Self {
            scale: Vector::repeat(1.0) + (self.scale - Vector::repeat(1.0)) * s,
            twist_radians: self.twist_radians * s,
            bend: self.bend * s,
        }
    }
    fn apply(&self, points: &[Point]) -> Vec<Point> {
        points
            .iter()
            .map(|p| {
                let q = p.coords.component_mul(&self.scale);
                let (sin, cos) = (self.twist_radians * q.y).sin_cos();
                let (x, z) = (cos * q.x - sin * q.z, sin * q.x + cos * q.z);
                Point::new(x, q.y + self.bend * x * x, z)
            })
            .collect()
    }
}

fn deformation() -> impl Strategy<Value = Deformation> {
    (0.5f32..2.0, 0.5f32..2.0, 0.5f32..2.0, -1.0f32..1.0, -0.4f32..0.4).prop_map(
        |(sx, sy, sz, twist, bend)| Deformation {
            scale: Vector::new(sx, sy, sz),
            twist_radians: twist,
            bend,
        },
    )
}

/// Random points in the mesh's box grown by half its size or in the box itself, and rays
/// from them: every other one towards a random point of the box (most of those hit), the
/// others any way.
fn samples(mesh: &DeformingMesh, seed: u64, count: usize) -> Vec<(Point, Vector)> {
    let aabb = mesh.local_aabb();
    let grow = aabb.half_extents();
    let (lo, hi) = (aabb.mins - grow, aabb.maxs + grow);
    let mut random = Random(seed);
    (0..count)
        .map(|k| {
            // Every other point in the mesh's own box (inside it, often: a thin bent torus
            // fills a tenth of its box, and a quarter of the points left it 5 inside).
            let p =
                if k % 2 == 1 { random.point_in(&aabb.mins, &aabb.maxs) } else { random.point_in(&lo, &hi) };
            let towards = random.point_in(&aabb.mins, &aabb.maxs) - p;
            let dir = if k % 2 == 0 && towards.norm() > 1e-3 { towards.normalize() } else { random.unit() };
            (p, dir)
        })
        .collect()
}

/// The new structure against parry's on the same points: containment outside a shell of
/// 1e-4 of the mesh's size about the surface (there f32 rounding can decide either way), the
/// distance to the surface, the ray's first hit and whether it leaves the solid there (a
/// back face; not compared for hits within 1e-3 of grazing, where the two trees can meet
/// different faces of the same edge).
fn agree_with_parry(
    mesh: &DeformingMesh,
    points: &[Point],
    triangles: &[[u32; 3]],
    seed: u64,
) -> Result<(), TestCaseError> {
    let reference = closed_meshes::parry_oriented_trimesh(points, triangles);
    prop_assert_eq!(mesh.num_triangles(), reference.indices().len());
    let size = (mesh.local_aabb().maxs - mesh.local_aabb().mins).norm();
    let (shell, tolerance) = (1e-4 * size, 2e-6 * size);
    let (mut compared_inside, mut compared_outside, mut hits) = (0, 0, 0);
    for (p, dir) in samples(mesh, seed, 800) {
        let expected = reference.project_local_point(&p, false);
        let distance_expected = (expected.point - p).norm();
        let got = mesh.project_local_point(&p);
        let distance_got = (got.point_local - p).norm();
        prop_assert!(
            (distance_got - distance_expected).abs() <= tolerance,
            "{p:?}: distance {distance_got} against parry's {distance_expected}"
        );
        if distance_expected > shell {
            let mut inside = reference.contains_local_point(&p);
            if mesh.contains_local_point(&p) != inside {
                // parry's own test can be wrong (a deformed seamed box, 1.7 from its surface,
                // taken for inside: PROPTEST_CASES=20000 found it): the crossings decide.
                inside = inside_by_crossings(&reference, &p);
            }
            prop_assert_eq!(mesh.contains_local_point(&p), inside, "{:?} at {}", p, distance_expected);
            if inside {
                compared_inside += 1;
            } else {
                compared_outside += 1;
            }
        }
        let ray = Ray::new(p, dir);
        let expected = reference.cast_local_ray_and_get_normal(&ray, Real::MAX, false);
        let got = mesh.cast_local_ray(&ray, Real::MAX);
        match (got, expected) {
            (None, None) => {}
            (Some(got), Some(expected)) => {
                hits += 1;
                prop_assert!(
                    (got.time_of_impact - expected.time_of_impact).abs() <= tolerance,
                    "{:?}: hit at {} against parry's {}",
                    ray,
                    got.time_of_impact,
                    expected.time_of_impact
                );
                if got.normal_local.dot(&dir).abs() > 1e-3 {
                    prop_assert_eq!(got.is_backface, reference.is_backface(expected.feature), "{:?}", ray);
                }
            }
            (got, expected) => prop_assert!(false, "{ray:?}: {got:?} against parry's {expected:?}"),
        }
    }
    // Enough of each kind for the comparison to mean something.
    prop_assert!(
        compared_inside >= 10 && compared_outside >= 200 && hits >= 150,
        "{compared_inside} inside, {compared_outside} outside, {hits} hits"
    );
    Ok(())
}

/// Whether `p` is inside the closed `mesh` by the parity of the faces rays from it cross, the
/// majority of five directions (a ray through an edge or a vertex can count a face twice).
fn inside_by_crossings(mesh: &TriMesh, p: &Point) -> bool {
    let directions = [
        Vector::new(0.31, 0.52, 0.79),
        Vector::new(-0.83, 0.11, 0.54),
        Vector::new(0.17, -0.94, 0.29),
        Vector::new(0.62, 0.41, -0.67),
        Vector::new(-0.45, -0.38, -0.81),
    ];
    let odd = directions
        .iter()
        .filter(|d| {
            let dir = d.normalize();
            let (mut start, mut crossings) = (*p, 0);
            while let Some(hit) = mesh.cast_local_ray(&Ray::new(start, dir), Real::MAX, false) {
                crossings += 1;
                start += dir * (hit + 1e-5);
                if crossings > 1000 {
                    break;
                }
            }
            crossings % 2 == 1
        })
        .count();
    odd >= 3
}

/// Whether two triangles on one edge (by position: seams share edges) face nearly opposite
/// ways, the surface folded back there (PROPTEST_CASES=2000 found a bent, twisted box folded
/// so, with a point 2.2 outside it that both sides' pseudo-normals took for inside).
fn folds(points: &[Point], triangles: &[[u32; 3]]) -> bool {
    let key = |p: &Point| [p.x, p.y, p.z].map(|c| (c + 0.0).to_bits());
    let mut normals: std::collections::HashMap<([u32; 3], [u32; 3]), Vec<Vector>> =
        std::collections::HashMap::new();
    for t in triangles {
        let [a, b, c] = t.map(|v| points[v as usize]);
        let Some(normal) = (b - a).cross(&(c - a)).try_normalize(0.0) else { continue };
        for (p, q) in [(a, b), (b, c), (c, a)] {
            let (kp, kq) = (key(&p), key(&q));
            normals.entry(if kp < kq { (kp, kq) } else { (kq, kp) }).or_default().push(normal);
        }
    }
    normals.values().any(|n| n.len() == 2 && n[0].dot(&n[1]) < -0.9)
}

/// Every query of `refit` gives the same bits as on `fresh`.
fn same_answers(refit: &DeformingMesh, fresh: &DeformingMesh, seed: u64) -> Result<(), TestCaseError> {
    prop_assert_eq!(refit.num_triangles(), fresh.num_triangles());
    prop_assert_eq!(refit.local_aabb(), fresh.local_aabb());
    for (p, dir) in samples(fresh, seed, 400) {
        prop_assert_eq!(refit.project_local_point(&p), fresh.project_local_point(&p), "{:?}", p);
        prop_assert_eq!(refit.contains_local_point(&p), fresh.contains_local_point(&p));
        let ray = Ray::new(p, dir);
        prop_assert_eq!(refit.cast_local_ray(&ray, Real::MAX), fresh.cast_local_ray(&ray, Real::MAX));
        prop_assert_eq!(refit.cast_local_ray(&ray, 0.5), fresh.cast_local_ray(&ray, 0.5));
    }
    Ok(())
}

fn cases() -> u32 {
    std::env::var("PROPTEST_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(8)
}

#[test]
fn the_test_meshes_are_closed_and_face_out() {
    for (name, mesh) in meshes() {
        assert!(signed_volume(&mesh.points, &mesh.triangles) > 0.1, "{name}");
        let deforming = DeformingMesh::new(name, &mesh.points, &mesh.triangles).unwrap();
        assert_eq!(deforming.num_triangles(), mesh.triangles.len(), "{name}: every triangle has an area");
        // Inside: the centre of the box and the sphere, the middle of the torus's tube.
        let inside = if name == "torus" { Point::new(1.0, 0.0, 0.0) } else { Point::origin() };
        assert!(deforming.contains_local_point(&inside), "{name}");
        assert!(!deforming.contains_local_point(&Point::new(0.0, 0.0, 3.0)), "{name}");
    }
    // The torus is concave: its hole is outside.
    let torus = closed_meshes::seamed_torus(1.0, 0.35, 24, 12);
    let deforming = DeformingMesh::new("torus", &torus.points, &torus.triangles).unwrap();
    assert!(!deforming.contains_local_point(&Point::origin()));
}

proptest! {
    #![proptest_config(ProptestConfig { cases: cases(), ..ProptestConfig::default() })]

    /// Built, and refitted after a deformation, the mesh answers as parry's oriented TriMesh
    /// built from the same points.
    #[test]
    fn agrees_with_parrys_oriented_trimesh(deformation in deformation(), seed in any::<u64>()) {
        for (name, closed) in meshes() {
            let mut mesh = DeformingMesh::new(name, &closed.points, &closed.triangles).unwrap();
            agree_with_parry(&mesh, &closed.points, &closed.triangles, seed)?;
            let deformed = deformation.apply(&closed.points);
            prop_assert_eq!(mesh.update_points(name, &deformed).unwrap(), Update::Refit);
            // A deformation that folds the surface back on itself leaves no inside to agree
            // on (the pseudo-normal of a folded edge points into the solid).
            if !folds(&deformed, &closed.triangles) {
                agree_with_parry(&mesh, &deformed, &closed.triangles, seed ^ 1)?;
            }
        }
    }

    /// Refitted pose after pose (scale, twist, bend), the mesh gives the same bits as one built
    /// afresh from each pose's points.
    #[test]
    fn a_refit_answers_as_a_fresh_build(deformation in deformation(), seed in any::<u64>()) {
        for (name, closed) in meshes() {
            let mut mesh = DeformingMesh::new(name, &closed.points, &closed.triangles).unwrap();
            for step in 1..=4 {
                let deformed = deformation.part(step as Real / 4.0).apply(&closed.points);
                prop_assert_eq!(mesh.update_points(name, &deformed).unwrap(), Update::Refit);
                let fresh = DeformingMesh::new(name, &deformed, &closed.triangles).unwrap();
                same_answers(&mesh, &fresh, seed.wrapping_add(step))?;
            }
        }
    }
}

/// Where a pose breaks the first pose's topology, the mesh is rebuilt, and answers as a fresh
/// build and as parry do.
#[test]
fn poses_that_break_the_topology_are_rebuilt() {
    let check = |mesh: &DeformingMesh, points: &[Point], triangles: &[[u32; 3]], seed: u64| {
        let fresh = DeformingMesh::new("fresh", points, triangles).unwrap();
        same_answers(mesh, &fresh, seed).unwrap();
        agree_with_parry(mesh, points, triangles, seed).unwrap();
    };

    // The box's corner copies come apart: a crack along two edges.
    let closed = closed_meshes::seamed_box(Vector::new(1.0, 0.5, 0.75));
    let mut mesh = DeformingMesh::new("box", &closed.points, &closed.triangles).unwrap();
    let mut points = closed.points.clone();
    points[0] += Vector::new(-0.05, -0.02, 0.0);
    assert_eq!(mesh.update_points("box", &points).unwrap(), Update::Rebuilt);
    check(&mesh, &points, &closed.triangles, 1);
    // Moved on, the pose keeps the rebuilt topology: a refit.
    let points: Vec<Point> = points.iter().map(|p| p * 1.25).collect();
    assert_eq!(mesh.update_points("box", &points).unwrap(), Update::Refit);
    check(&mesh, &points, &closed.triangles, 2);

    // A sphere's point moves on to its neighbour: the two triangles between them collapse.
    let closed = closed_meshes::geodesic_sphere(4, 1.0);
    let [v, w, x] = closed.triangles[7];
    let mut mesh = DeformingMesh::new("sphere", &closed.points, &closed.triangles).unwrap();
    let mut collapsed = closed.points.clone();
    collapsed[v as usize] = collapsed[w as usize];
    assert_eq!(mesh.update_points("sphere", &collapsed).unwrap(), Update::Rebuilt);
    assert_eq!(mesh.num_triangles(), closed.triangles.len() - 2, "the two triangles on the edge");
    check(&mesh, &collapsed, &closed.triangles, 3);
    // And back: the merged points come apart again.
    assert_eq!(mesh.update_points("sphere", &closed.points).unwrap(), Update::Rebuilt);
    assert_eq!(mesh.num_triangles(), closed.triangles.len());
    check(&mesh, &closed.points, &closed.triangles, 4);

    // A point on the middle of the opposite edge: a triangle with no area at the first pose,
    // left out; it gains one at the next pose.
    let mut flat = closed.points.clone();
    flat[v as usize] = Point::from((flat[w as usize].coords + flat[x as usize].coords) / 2.0);
    let mut mesh = DeformingMesh::new("sphere", &flat, &closed.triangles).unwrap();
    assert!(mesh.num_triangles() < closed.triangles.len(), "the flat triangle is left out");
    check(&mesh, &flat, &closed.triangles, 5);
    assert_eq!(mesh.update_points("sphere", &closed.points).unwrap(), Update::Rebuilt);
    assert_eq!(mesh.num_triangles(), closed.triangles.len());
    check(&mesh, &closed.points, &closed.triangles, 6);
}

/// A pose with no area left is the collider's error; the mesh still answers afterwards (it
/// does not panic) and answers as a fresh build at a later good pose.
#[test]
fn a_pose_with_no_area_is_an_error_and_the_mesh_recovers() {
    let closed = closed_meshes::geodesic_sphere(3, 1.0);
    let mut mesh = DeformingMesh::new("/Ball", &closed.points, &closed.triangles).unwrap();
    let collapsed = vec![Point::new(0.5, 0.5, 0.5); closed.points.len()];
    let error = mesh.update_points("/Ball", &collapsed).unwrap_err().to_string();
    assert_eq!(error, "/Ball: has no triangle with an area at this pose; it must be a closed mesh");
    let _ = mesh.project_local_point(&Point::origin());
    let _ = mesh.cast_local_ray(&Ray::new(Point::origin(), Vector::x()), Real::MAX);
    // It kept its topology, refitted to the collapsed pose: the good pose refits it.
    assert_eq!(mesh.update_points("/Ball", &closed.points).unwrap(), Update::Refit);
    let fresh = DeformingMesh::new("/Ball", &closed.points, &closed.triangles).unwrap();
    same_answers(&mesh, &fresh, 7).unwrap();
    assert!(DeformingMesh::new("/Ball", &collapsed, &closed.triangles).is_err());
    let error = DeformingMesh::new("/Ball", &closed.points, &[[0, 1, 9999]]).err().unwrap().to_string();
    assert!(error.starts_with("/Ball: uses point index 9999"), "{error}");
}

/// The deforming mesh as a collider: posed through a deformation, a refitted collider and one
/// rebuilt at every pose give the same bits for every query the engine makes.
#[test]
fn a_refitted_collider_answers_as_a_rebuilt_one() {
    let closed = closed_meshes::seamed_torus(1.0, 0.35, 32, 16);
    let shape =
        || ColliderShape::Mesh { num_points: closed.points.len(), triangles: closed.triangles.clone() };
    let elasticity: Vec<Real> = (0..closed.points.len()).map(|i| (i % 7) as Real / 6.0).collect::<Vec<_>>();
    let mut refit = Collider::new("/Torus", shape()).unwrap();
    let mut rebuilt = Collider::new("/Torus", shape()).unwrap();
    rebuilt.set_mesh_updates(MeshUpdates::Rebuild);
    for c in [&mut refit, &mut rebuilt] {
        c.set_body_elasticity(elasticity.clone()).unwrap();
    }
    let deformation = Deformation { scale: Vector::new(1.3, 0.8, 1.1), twist_radians: 0.7, bend: 0.3 };
    let mut random = Random(11);
    for step in 0..6 {
        let points = deformation.part(step as Real / 5.0).apply(&closed.points);
        let mut pose = Affine::new_translation(&nalgebra::Vector3::new(0.1 * step as f64, 2.0, -0.5));
        pose[(0, 0)] = 1.5;
        for c in [&mut refit, &mut rebuilt] {
            c.set_pose(&pose, Some(&points)).unwrap();
        }
        assert_eq!(refit.aabb_world(0.0), rebuilt.aabb_world(0.0));
        assert_eq!(refit.width_bound_world(), rebuilt.width_bound_world());
        let (lo, hi) = refit.aabb_world(0.5);
        for _ in 0..300 {
            let p = random.point_in(&lo, &hi);
            let q = random.point_in(&lo, &hi);
            let d = random.unit();
            assert_eq!(refit.contains_world(&p), rebuilt.contains_world(&p));
            assert_eq!(refit.project_to_surface_world(&p), rebuilt.project_to_surface_world(&p));
            assert_eq!(refit.exit_distance_world(&p, &d), rebuilt.exit_distance_world(&p, &d));
            assert_eq!(refit.elasticity_at_world(&p), rebuilt.elasticity_at_world(&p));
            assert_eq!(refit.segment_inside_world(&p, &q), rebuilt.segment_inside_world(&p, &q));
            assert_eq!(refit.penetration_world(&p), rebuilt.penetration_world(&p));
        }
    }
}

fn settings() -> SolverSettings {
    SolverSettings {
        relax: RelaxSettings { iterations: 200, tolerance: 1e-6 },
        substeps: 3,
        substep_length_fraction: 0.0,
        subdivision_levels: 0,
    }
}

/// A 21 x 21 sheet at y = 0 (spacing 0.1) pressed, over 12 frames, by a deforming ball mesh collider (its
/// points grow, squash, twist and bend) and by an elastic ball body whose input surface grows
/// and comes down (by its points); every frame's steps, with the colliders refitted or
/// rebuilt at every (sub)step.
fn deforming_press(updates: MeshUpdates) -> Vec<Vec<MeshStep>> {
    let params = ElasticParams {
        region_radius_world: 0.4,
        recovery_time_seconds: 0.3,
        contact_mode: ContactMode::Push,
        intersection_scale: 1.0,
    };
    let mut scene = Scene::new(settings()).unwrap();
    let (sheet_topology, sheet_points) = common::sheet(21, 0.1);
    let count = sheet_points.len();
    scene.add_mesh(
        ElasticMesh::new("/Sheet", sheet_topology, vec![1.0; count], vec![0; count], params.clone()).unwrap(),
    );
    let ball = closed_meshes::geodesic_sphere(8, 0.4);
    let ball_topology = skintouch::Topology::from_triangles(ball.points.len(), ball.triangles.clone());
    let ball_count = ball.points.len();
    scene.add_mesh(
        ElasticMesh::new("/Body", ball_topology, vec![0.5; ball_count], vec![0; ball_count], params).unwrap(),
    );
    let prop = closed_meshes::geodesic_sphere(8, 0.3);
    let shape = ColliderShape::Mesh { num_points: prop.points.len(), triangles: prop.triangles.clone() };
    scene.add_collider(Collider::new("/Prop", shape).unwrap());
    scene.add_body_collider(1).unwrap();
    scene.exclude_pair(1, 0).unwrap();
    scene.set_mesh_updates(updates);
    let mut steps = Vec::new();
    for f in 0..12 {
        let s = f as Real / 11.0;
        let prop_points = Deformation {
            scale: Vector::new(1.0 + 0.3 * s, 1.0 - 0.3 * s, 1.0),
            twist_radians: s,
            bend: 0.2 * s,
        }
        .apply(&prop.points);
        let body_points: Vec<Point> =
            ball.points.iter().map(|p| p * (1.0 + 0.1 * s) + Vector::new(0.5, 0.45 - 0.1 * s, 0.0)).collect();
        let prop_pose = Affine::new_translation(&nalgebra::Vector3::new(
            -0.3 + 0.04 * f as f64,
            0.28 - 0.01 * f as f64,
            0.0,
        ));
        let meshes = vec![sheet_points.clone(), body_points];
        let step = scene
            .step(1.0 / 24.0, &meshes, &[prop_pose, Affine::identity()], &[Some(prop_points), None])
            .unwrap();
        steps.push(step);
    }
    steps
}

/// The engine with deforming colliders gives the same bits refitted as rebuilt at every pose,
/// and the press is real (both colliders dent the sheet).
#[test]
fn a_scene_with_deforming_colliders_is_the_same_refitted_as_rebuilt() {
    let refit = deforming_press(MeshUpdates::Refit);
    let rebuilt = deforming_press(MeshUpdates::Rebuild);
    let mut dented_frames = 0;
    for (f, (a, b)) in refit.iter().zip(&rebuilt).enumerate() {
        for (m, (a, b)) in a.iter().zip(b).enumerate() {
            assert_eq!(a.displaced_vertices, b.displaced_vertices, "frame {f} mesh {m}");
            assert_eq!(a.displacement_world, b.displacement_world, "frame {f} mesh {m}");
            assert_eq!(a.normals_world, b.normals_world, "frame {f} mesh {m}");
            assert_eq!(a.contact_vertex_count, b.contact_vertex_count, "frame {f} mesh {m}");
            assert_eq!(a.max_depth_world.to_bits(), b.max_depth_world.to_bits(), "frame {f} mesh {m}");
        }
        // The sheet's points are 0.1 apart from -1 to 1 in X: the prop is left of x = 0.2,
        // the body right of it.
        let sheet = &a[0];
        let x_of = |v: u32| -1.0 + 0.1 * (v % 21) as Real;
        let dented = |left: bool| {
            sheet
                .displaced_vertices
                .iter()
                .zip(&sheet.displacement_world)
                .any(|(v, d)| d.norm() > 1e-3 && (x_of(*v) < 0.2) == left)
        };
        if dented(true) && dented(false) {
            dented_frames += 1;
        }
    }
    assert!(dented_frames >= 3, "{dented_frames} frames dented by both colliders");
}
