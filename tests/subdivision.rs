//! A subdivision surface in a scene: contact is solved on samples of the limit surface, and the
//! cage is displaced so that those samples (S applied to the dented cage) end on the collider.

extern crate _engine as skintouch;

use skintouch::math::{Affine, Point, Real};
use skintouch::{Boundary, Collider, ColliderShape, ContactMode, LimitStencils, Scheme, Tags};
use skintouch::{ElasticMesh, ElasticParams, RelaxSettings, Scene, SolverSettings};

const N: usize = 21;
const H: Real = 0.05;

/// An N x N quad sheet in the XZ plane, normal +Y.
fn quads() -> (Vec<i32>, Vec<i32>, Vec<Point>) {
    let offset = (N - 1) as Real * H / 2.0;
    let points = (0..N * N)
        .map(|k| Point::new((k % N) as Real * H - offset, 0.0, (k / N) as Real * H - offset))
        .collect();
    let (mut counts, mut indices) = (Vec::new(), Vec::new());
    for j in 0..N - 1 {
        for i in 0..N - 1 {
            let a = (j * N + i) as i32;
            counts.push(4);
            indices.extend([a, a + N as i32, a + N as i32 + 1, a + 1]);
        }
    }
    (counts, indices, points)
}

#[test]
fn the_limit_points_of_the_dented_cage_end_on_the_ball() {
    let (counts, indices, points) = quads();
    let params = ElasticParams {
        region_radius_world: 0.3,
        recovery_time_seconds: 0.5,
        contact_mode: ContactMode::Push,
        intersection_scale: 1.0,
    };
    let stencils = LimitStencils::new(
        "/Sheet",
        &counts,
        &indices,
        N * N,
        Scheme::CatmullClark,
        Boundary::EdgeAndCorner,
        &Tags::default(),
        1,
    )
    .unwrap();
    let mesh = ElasticMesh::subdivided(
        "/Sheet",
        stencils.clone(),
        None,
        &vec![1.0; N * N],
        &vec![0; N * N],
        params,
        false,
    )
    .unwrap();
    assert_eq!(mesh.num_points(), N * N);
    assert_eq!(mesh.num_vertices(), stencils.num_samples());
    let settings = SolverSettings {
        relax: RelaxSettings { iterations: 2000, tolerance: 1e-7 },
        substeps: 1,
        substep_length_fraction: 0.0,
        subdivision_levels: 0,
    };
    let mut scene = Scene::new(settings).unwrap();
    scene.add_mesh(mesh);
    let radius = 0.2;
    scene.add_collider(Collider::new("/Ball", ColliderShape::Sphere { radius_local: radius }).unwrap());
    let ball = Affine::new_translation(&nalgebra::Vector3::new(0.0, (radius - 0.03) as f64, 0.0));
    let step = scene.step(1.0 / 24.0, std::slice::from_ref(&points), &[ball], &[None]).unwrap().remove(0);
    let dented = step.points_world(&points);
    let limit = stencils.limit_points(&dented);
    let centre = Point::new(0.0, radius - 0.03, 0.0);
    // Within 2 % of the 3 cm press, at every sample of the limit surface.
    let inside = limit.iter().map(|p| radius - (p - centre).norm()).fold(Real::MIN, Real::max);
    assert!(inside < 0.02 * 0.03, "a sample of the limit surface is {inside} inside the ball");
    let touching = limit.iter().filter(|p| ((*p - centre).norm() - radius).abs() < 0.02 * 0.03).count();
    assert!(touching >= 4, "the dented limit surface rests on the ball ({touching} points on it)");
    // The cage goes deeper than its limit where the sheet is flat and pressed.
    let deepest_cage = dented.iter().map(|p| -p.y).fold(0.0, Real::max);
    let deepest_limit = limit.iter().map(|p| -p.y).fold(0.0, Real::max);
    assert!(deepest_cage > deepest_limit * 1.05, "cage {deepest_cage}, limit {deepest_limit}");
    // Far from the ball the cage is the input's.
    let far = (0..N * N).filter(|&v| (points[v] - centre).norm() > 0.7).collect::<Vec<_>>();
    assert!(!far.is_empty() && far.iter().all(|&v| dented[v] == points[v]));
}
