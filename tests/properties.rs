//! Property tests of the engine at the extremes (issue 5): random sheets, elasticities (0 and 1
//! included), region radii (0, tiny, larger than the mesh), press depths (1e-9 to beyond the
//! mesh), collider speeds up to 100× the mesh per frame and frame rates from 1 to 1000.
//!
//! A bounded profile runs in `cargo test` (64 cases); `PROPTEST_CASES=20000 cargo test
//! --release --test properties` is the long one.

extern crate _engine as skintouch;

mod common;

use proptest::prelude::*;

use skintouch::math::{Affine, Point, Real};
use skintouch::ContactMode;
use skintouch::{Collider, ColliderShape};
use skintouch::{ElasticMesh, ElasticParams, MeshStep, Scene, SolverSettings};

#[derive(Debug, Clone)]
struct Case {
    n: usize,
    elasticity: Vec<Real>,
    radius_fraction: Real,
    ball_fraction: Real,
    depth_fraction: Real,
    speed_fraction: Real,
    fps: Real,
    frames: usize,
    slide: bool,
    substeps: u32,
}

fn elasticity() -> impl Strategy<Value = Real> {
    prop_oneof![Just(0.0 as Real), Just(1.0 as Real), 0.0 as Real..=1.0]
}

prop_compose! {
    fn case()(n in 3usize..10)(
        n in Just(n),
        elasticity in proptest::collection::vec(elasticity(), n * n),
        radius_fraction in prop_oneof![Just(0.0 as Real), Just(1e-6 as Real), 0.01 as Real..1.0, Just(10.0 as Real)],
        ball_fraction in 0.05 as Real..2.0,
        depth_fraction in prop_oneof![Just(1e-9 as Real), 1e-6 as Real..0.5, Just(3.0 as Real)],
        speed_fraction in prop_oneof![Just(0.0 as Real), 0.0 as Real..1.0, Just(100.0 as Real)],
        fps in prop_oneof![Just(1.0 as Real), 12.0 as Real..60.0, Just(1000.0 as Real)],
        frames in 2usize..6,
        slide in any::<bool>(),
        substeps in 1u32..4,
    ) -> Case {
        Case {
            n, elasticity, radius_fraction, ball_fraction, depth_fraction, speed_fraction, fps, frames, slide,
            substeps,
        }
    }
}

/// Where the ball is at frame `f`: pressed for the first half of the frames, sliding at the
/// case's speed, then lifted clear (the second half recovers).
fn ball_centre(case: &Case, f: usize) -> Point {
    let rho = case.ball_fraction;
    let pressed = f < case.frames.div_ceil(2);
    let y = if pressed { rho - case.depth_fraction } else { rho + 2.0 };
    Point::new(case.speed_fraction * f as Real, y, 0.0)
}

/// Run a case: a ball pressing the sheet at a depth, sliding at a speed; every frame's step.
fn run(case: &Case, threads: Option<usize>) -> Vec<MeshStep> {
    let size: Real = 1.0;
    let h = size / (case.n - 1) as Real;
    let (topology, points) = common::sheet(case.n, h);
    let settings = SolverSettings { substeps: case.substeps, ..SolverSettings::default() };
    let mut scene = Scene::new(settings).unwrap();
    let params = ElasticParams {
        region_radius_world: case.radius_fraction * size,
        recovery_time_seconds: 0.25,
        contact_mode: if case.slide { ContactMode::Slide } else { ContactMode::Push },
        intersection_scale: 1.0,
    };
    let labels = vec![0; points.len()];
    scene.add_mesh(ElasticMesh::new("/Sheet", topology, case.elasticity.clone(), labels, params).unwrap());
    let rho = case.ball_fraction * size;
    scene.add_collider(Collider::new("/Ball", ColliderShape::Sphere { radius_local: rho }).unwrap());
    let step_all = |scene: &mut Scene| {
        (0..case.frames)
            .map(|f| {
                let c = ball_centre(case, f);
                let pose = Affine::new_translation(&nalgebra::Vector3::new(c.x as f64, c.y as f64, 0.0));
                scene.step(1.0 / case.fps, std::slice::from_ref(&points), &[pose], &[None]).unwrap().remove(0)
            })
            .collect::<Vec<_>>()
    };
    match threads {
        None => step_all(&mut scene),
        Some(t) => {
            rayon::ThreadPoolBuilder::new().num_threads(t).build().unwrap().install(|| step_all(&mut scene))
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: std::env::var("PROPTEST_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(64),
        ..ProptestConfig::default()
    })]

    #[test]
    fn extremes_stay_finite_bounded_and_deterministic(case in case()) {
        let steps = run(&case, None);
        let region = case.radius_fraction;
        let shown = |s: &MeshStep, v: u32| {
            s.displaced_vertices.binary_search(&v).map_or(Real::default(), |k| s.displacement_world[k].norm())
        };
        let mut ball = Point::origin();
        for (f, s) in steps.iter().enumerate() {
            let now = ball_centre(&case, f);
            let motion = if f == 0 { 0.0 } else { (now - ball).norm() };
            ball = now;
            for (&v, d) in s.displaced_vertices.iter().zip(&s.displacement_world) {
                prop_assert!(d.iter().all(|c| c.is_finite()), "frame {f}: vertex {v} {d:?}");
                prop_assert!(case.elasticity[v as usize] > 0.0, "frame {f}: rigid vertex {v} moved");
                // No vertex is pushed further in a frame than the collider moved, plus the press
                // (a sideways push is at most the depth, then on to the surface) and the region.
                // (Displacements shrink only by recovering, checked below.)
                let before = if f == 0 { 0.0 } else { shown(&steps[f - 1], v) };
                let bound = motion + 2.0 * s.max_depth_world + region + 1e-5;
                prop_assert!(
                    d.norm() - before <= bound,
                    "frame {f}: vertex {v} jumps {} -> {}, more than {bound}",
                    before,
                    d.norm()
                );
            }
            prop_assert!(s.max_residual_penetration_world.is_finite());
        }
        // Once the ball is clear, recovery never grows a displacement (monotone, no overshoot)
        // nor turns it back (no oscillation: the input is static). Not where the ball starts
        // right behind the open sheet (deeper than it is across, so it never touches it while
        // "pressed"): its lift is a press from behind, which pushes the skin up, and the skin
        // then rests on the ball (degenerate.rs, `a_ball_rising_through_an_open_sheet_...`).
        let lifted = case.frames.div_ceil(2);
        let from_behind = case.depth_fraction >= 2.0 * case.ball_fraction;
        for pair in steps[lifted..].windows(2).filter(|_| !from_behind) {
            for (&v, d) in pair[1].displaced_vertices.iter().zip(&pair[1].displacement_world) {
                let before = pair[0]
                    .displaced_vertices
                    .binary_search(&v)
                    .map_or_else(|_| nalgebra::Vector3::zeros(), |k| pair[0].displacement_world[k]);
                prop_assert!(d.norm() <= before.norm() * (1.0 + 1e-5) + 1e-9, "vertex {v} grew while recovering");
                prop_assert!(d.dot(&before) >= 0.0, "vertex {v} turned back while recovering: {before:?} -> {d:?}");
            }
        }
        // The same on one thread, bit for bit.
        let again = run(&case, Some(1));
        for (a, b) in steps.iter().zip(&again) {
            prop_assert_eq!(&a.displaced_vertices, &b.displaced_vertices);
            prop_assert_eq!(&a.displacement_world, &b.displacement_world);
        }
    }
}
