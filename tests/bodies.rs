//! Two elastic bodies (paper 3.1, Fig. 5b; issue 5): each mesh is touched by the other's
//! input surface, and a contact is shared by the elasticity on its two sides.

extern crate _engine as skintouch;

mod common;

use proptest::prelude::*;

use skintouch::math::{Affine, Point, Real, Vector};
use skintouch::ContactMode;
use skintouch::RelaxSettings;
use skintouch::{ElasticMesh, ElasticParams, MeshStep, Scene, SolverSettings};

fn converged() -> SolverSettings {
    SolverSettings {
        relax: RelaxSettings { iterations: 2000, tolerance: 1e-7 },
        substeps: 1,
        substep_length_fraction: 0.0,
        subdivision_levels: 0,
    }
}

fn params() -> ElasticParams {
    ElasticParams {
        region_radius_world: 0.5,
        recovery_time_seconds: 0.5,
        contact_mode: ContactMode::Push,
        intersection_scale: 1.0,
    }
}

/// Two unit spheres overlapping by `overlap` along X, elasticity `k` each, in the order
/// given; each is touched by the other's body collider. Returns the first frame's steps in
/// the same order and the input points.
fn press(bodies: &[(&str, Real, Real)], overlap: Real) -> (Vec<MeshStep>, Vec<Vec<Point>>) {
    let mut scene = Scene::new(converged()).unwrap();
    let mut inputs = Vec::new();
    for &(name, k, side) in bodies {
        let (topology, points) = common::ellipsoid(
            24,
            48,
            Vector::repeat(1.0),
            Point::new(side * (1.0 - overlap / 2.0), 0.0, 0.0),
        );
        let n = points.len();
        scene.add_mesh(ElasticMesh::new(name, topology, vec![k; n], vec![0; n], params()).unwrap());
        inputs.push(points);
    }
    let colliders: Vec<usize> = (0..bodies.len()).map(|m| scene.add_body_collider(m).unwrap()).collect();
    assert_eq!(scene.body_mesh(colliders[1]), Some(1));
    let poses = vec![Affine::identity(); colliders.len()];
    let points = vec![None; colliders.len()];
    let steps = scene.step(1.0 / 24.0, &inputs, &poses, &points).unwrap();
    (steps, inputs)
}

/// How far the point of `step` nearest the other body (along X towards it) ended up.
fn tip_x(step: &MeshStep, input: &[Point], towards: Real) -> Real {
    let dented = step.points_world(input);
    dented.iter().map(|p| p.x * towards).fold(Real::MIN, Real::max) * towards
}

#[test]
fn equal_bodies_meet_half_way() {
    let overlap = 0.2;
    let (steps, inputs) = press(&[("/A", 1.0, -1.0), ("/B", 1.0, 1.0)], overlap);
    for (m, towards) in [(0, 1.0), (1, -1.0)] {
        let d = steps[m].max_displacement_world;
        assert!((d - overlap / 2.0).abs() < 0.01, "mesh {m} moves {d}, half of {overlap}");
        let tip = tip_x(&steps[m], &inputs[m], towards);
        assert!(tip.abs() < 0.01, "mesh {m}'s tip is at x = {tip}, the middle");
        assert_eq!(steps[m].max_residual_penetration_world, 0.0, "nothing is pushed out of a body");
    }
    assert!((steps[0].max_displacement_world - steps[1].max_displacement_world).abs() < 1e-4);
}

#[test]
fn the_softer_body_takes_more_by_elasticity() {
    let overlap = 0.2;
    let (steps, _) = press(&[("/Soft", 1.0, -1.0), ("/Firm", 1.0 / 3.0, 1.0)], overlap);
    let (soft, firm) = (steps[0].max_displacement_world, steps[1].max_displacement_world);
    // K_i / (K_i + K_j): 3/4 and 1/4 of the overlap.
    assert!((soft - 0.75 * overlap).abs() < 0.01, "soft moves {soft}");
    assert!((firm - 0.25 * overlap).abs() < 0.01, "firm moves {firm}");
    // A rigid body (K = 0) takes nothing and the other all of it.
    let (steps, _) = press(&[("/Soft", 1.0, -1.0), ("/Rigid", 0.0, 1.0)], overlap);
    assert!((steps[0].max_displacement_world - overlap).abs() < 0.01);
    assert!(!steps[1].moved());
}

#[test]
fn which_body_comes_first_changes_nothing() {
    let (ab, _) = press(&[("/A", 1.0, -1.0), ("/B", 0.4, 1.0)], 0.3);
    let (ba, _) = press(&[("/B", 0.4, 1.0), ("/A", 1.0, -1.0)], 0.3);
    for (x, y) in [(&ab[0], &ba[1]), (&ab[1], &ba[0])] {
        assert!(x.moved(), "both bodies dent");
        assert_eq!(x.displaced_vertices, y.displaced_vertices);
        assert_eq!(x.displacement_world, y.displacement_world, "bit for bit");
    }
}

#[test]
fn a_body_collider_takes_no_points_of_its_own() {
    let mut scene = Scene::new(converged()).unwrap();
    let (topology, points) = common::ellipsoid(8, 16, Vector::repeat(1.0), Point::origin());
    let n = points.len();
    scene.add_mesh(ElasticMesh::new("/A", topology, vec![1.0; n], vec![0; n], params()).unwrap());
    let c = scene.add_body_collider(0).unwrap();
    let error = scene
        .step(1.0 / 24.0, std::slice::from_ref(&points), &[Affine::identity()], &[Some(points.clone())])
        .expect_err("points for a body collider are refused");
    assert!(error.to_string().contains("elastic body"), "{error}");
    assert!(scene.add_body_collider(c + 5).is_err());
}

fn elasticity() -> impl Strategy<Value = Real> {
    prop_oneof![Just(0.0 as Real), Just(1.0 as Real), 0.05 as Real..=1.0]
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: std::env::var("PROPTEST_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(6),
        ..ProptestConfig::default()
    })]

    /// Any two elasticities and overlaps: each body moves its share of the overlap, a rigid
    /// one (K = 0) nothing, and the order of the two changes nothing.
    #[test]
    fn two_bodies_share_any_overlap_by_elasticity(
        ka in elasticity(),
        kb in elasticity(),
        overlap in 0.02 as Real..0.4,
    ) {
        let (ab, _) = press(&[("/A", ka, -1.0), ("/B", kb, 1.0)], overlap);
        let (ba, _) = press(&[("/B", kb, 1.0), ("/A", ka, -1.0)], overlap);
        prop_assert_eq!(&ab[0].displacement_world, &ba[1].displacement_world);
        prop_assert_eq!(&ab[1].displacement_world, &ba[0].displacement_world);
        let total = ka + kb;
        for (step, k) in [(&ab[0], ka), (&ab[1], kb)] {
            prop_assert!(step.displacement_world.iter().all(|d| d.iter().all(|c| c.is_finite())));
            let share = if total > 0.0 { k / total } else { 0.0 };
            let moved = step.max_displacement_world;
            // The 24-ring spheres are faceted: their tips sit a little inside the true ones.
            prop_assert!((moved - share * overlap).abs() <= 0.02 * overlap + 2e-3,
                "K {} against {}: moved {} of {}", k, total - k, moved, overlap);
        }
    }
}
