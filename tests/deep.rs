//! Deep intersections (issue 5): a collider that sinks deeper than a thin part is thick
//! dents it by at most half its thickness from each side, never through the far side, and
//! the rest is reported as residual penetration.

extern crate _engine as skintouch;

mod common;

use skintouch::math::{Affine, Point, Real, Vector};
use skintouch::ContactMode;
use skintouch::RelaxSettings;
use skintouch::THICKNESS_SHARE;
use skintouch::{Collider, ColliderShape};
use skintouch::{ElasticMesh, ElasticParams, MeshStep, Scene, SolverSettings};

const PAD_THICKNESS: Real = 0.2; // a flattened ellipsoid, 2 wide, 0.2 thick at its centre
const BALL_RADIUS: Real = 0.4;

/// The pad (its points and topology) in a scene with a ball of radius [`BALL_RADIUS`], solved
/// tightly with one substep a frame and none added.
fn pad_scene(max_depth: Option<Real>) -> (Scene, Vec<Point>, skintouch::Topology) {
    let (topology, points) =
        common::ellipsoid(24, 64, Vector::new(1.0, PAD_THICKNESS / 2.0, 1.0), Point::origin());
    let n = points.len();
    let settings = SolverSettings {
        relax: RelaxSettings { iterations: 2000, tolerance: 1e-7 },
        substeps: 1,
        substep_length_fraction: 0.0,
        subdivision_levels: 0,
    };
    let mut scene = Scene::new(settings).unwrap();
    let params = ElasticParams {
        region_radius_world: 0.3,
        recovery_time_seconds: 0.5,
        contact_mode: ContactMode::Push,
        intersection_scale: 1.0,
    };
    let mut mesh = ElasticMesh::new("/Pad", topology.clone(), vec![1.0; n], vec![0; n], params).unwrap();
    mesh.set_max_depth(max_depth).unwrap();
    scene.add_mesh(mesh);
    scene.add_collider(Collider::new("/Ball", ColliderShape::Sphere { radius_local: BALL_RADIUS }).unwrap());
    (scene, points, topology)
}

/// The ball's pose with its centre at height `y`.
fn ball_at(y: Real) -> Affine {
    Affine::new_translation(&nalgebra::Vector3::new(0.0, f64::from(y), 0.0))
}

fn press(ball_bottom_y: Real, max_depth: Option<Real>) -> (MeshStep, Vec<Point>, skintouch::Topology) {
    let (mut scene, points, topology) = pad_scene(max_depth);
    let pose = ball_at(ball_bottom_y + BALL_RADIUS);
    let step = scene.step(1.0 / 24.0, std::slice::from_ref(&points), &[pose], &[None]).unwrap().remove(0);
    (step, points, topology)
}

/// The pad's half thickness at (x, z), from its surface equation.
fn half_thickness(p: &Point) -> Real {
    (PAD_THICKNESS / 2.0) * (1.0 - p.x * p.x - p.z * p.z).max(0.0).sqrt()
}

#[test]
fn a_ball_sinking_through_the_pad_never_pushes_skin_out_of_the_far_side() {
    // The ball's bottom is 0.1 below the pad: it goes right through it.
    let (step, input, topology) = press(-PAD_THICKNESS, None);
    assert!(step.thickness_capped_count > 0, "the cap is what holds the dent");
    let dented = step.points_world(&input);
    for (v, (p, q)) in input.iter().zip(&dented).enumerate() {
        // Each side moves at most half the thickness: top skin stays above the middle,
        // bottom skin below it, so nothing crosses.
        let most = THICKNESS_SHARE * 2.0 * half_thickness(p);
        assert!((q - p).norm() <= most * 1.05 + 1e-4, "vertex {v} at {p:?} went to {q:?}");
        if p.y > 0.0 {
            assert!(q.y >= -1e-4, "top vertex {v} at {p:?} crossed the middle to {q:?}");
        } else if p.y < 0.0 {
            assert!(q.y <= 1e-4, "bottom vertex {v} at {p:?} crossed the middle to {q:?}");
        }
    }
    // No dent folds over itself: every face keeps its orientation.
    for t in &topology.triangles {
        let [a, b, c] = t.map(|v| v as usize);
        let before = (input[b] - input[a]).cross(&(input[c] - input[a]));
        let after = (dented[b] - dented[a]).cross(&(dented[c] - dented[a]));
        assert!(after.dot(&before) > 0.0, "face {t:?} flipped");
    }
    assert!(step.max_residual_penetration_world > 0.05, "the rest is reported");
}

#[test]
fn a_press_shallower_than_the_pad_is_not_capped() {
    let (step, _, _) = press(0.05, None);
    assert_eq!(step.thickness_capped_count, 0, "a dent of a quarter of the thickness is not capped");
    assert!((step.max_displacement_world - 0.05).abs() < 2e-3, "{}", step.max_displacement_world);
    assert!(step.max_residual_penetration_world < 1e-5);
}

#[test]
fn max_depth_and_the_thickness_cap_combine() {
    let (step, _, _) = press(-PAD_THICKNESS, Some(0.02));
    assert!(step.max_displacement_world <= 0.02 * (1.0 + 1e-5));
    // The cap, not the thickness (0.45 of 0.2 at the middle), holds the deepest vertex.
    assert!(step.max_displacement_world > 0.02 * 0.99, "{}", step.max_displacement_world);
}

#[test]
fn a_ball_through_the_pad_between_two_frames_is_capped_and_reported() {
    // Frame 0 the ball is clear above the pad, frame 1 clear below it, substeps off: it
    // crosses the pad between the two samples, and only the peaks in between see it.
    let (mut scene, points, _) = pad_scene(None);
    let clear = PAD_THICKNESS + BALL_RADIUS;
    let dt = 1.0 / 24.0;
    let above = scene.step(dt, std::slice::from_ref(&points), &[ball_at(clear)], &[None]).unwrap().remove(0);
    assert_eq!(above.contact_vertex_count, 0);
    let below = scene.step(dt, std::slice::from_ref(&points), &[ball_at(-clear)], &[None]).unwrap().remove(0);
    assert!(below.contact_vertex_count > 0, "the crossing is a contact between the samples");
    assert!(below.thickness_capped_count > 0, "the dents held in between were capped, and counted");
    let dented = below.points_world(&points);
    for (v, (p, q)) in points.iter().zip(&dented).enumerate() {
        let most = THICKNESS_SHARE * 2.0 * half_thickness(p);
        assert!((q - p).norm() <= most * 1.05 + 1e-4, "vertex {v} at {p:?} went to {q:?}");
    }
}
