//! Property tests of the engine at the extremes (issue 5): random sheets, elasticities (0 and 1
//! included), region radii (0, tiny, larger than the mesh), press depths (1e-9 to beyond the
//! mesh), collider speeds up to 100× the mesh per frame and frame rates from 1 to 1000.
//! These sheets are far too small for the engine's parallel loops to split, so 1 and 2 threads
//! are compared on a scene big enough for every one of them (`..._where_every_parallel_loop_splits`).
//!
//! A bounded profile runs in `cargo test` (64 cases); `PROPTEST_CASES=20000 cargo test
//! --release --test properties` is the long one.

extern crate _engine as skintouch;

mod common;

use proptest::prelude::*;

use skintouch::math::{Affine, Point, Real, Vector};
use skintouch::ColorParams;
use skintouch::ContactMode;
use skintouch::RelaxSettings;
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
fn run(case: &Case) -> Vec<MeshStep> {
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
    (0..case.frames)
        .map(|f| {
            let c = ball_centre(case, f);
            let pose = Affine::new_translation(&nalgebra::Vector3::new(c.x as f64, c.y as f64, 0.0));
            scene.step(1.0 / case.fps, std::slice::from_ref(&points), &[pose], &[None]).unwrap().remove(0)
        })
        .collect()
}

/// The most a vertex's displacement grows in a frame, as a share of the collider's motion plus
/// twice the deepest press (the press, and a sideways push of at most the depth, then on to
/// the surface). Measured over 40,000 cases (`PROPTEST_CASES=20000 cargo test --release`,
/// twice): 0.717 of it; margin 25 %. (The bound was that plus the region radius, up to 10 x
/// the sheet.)
const JUMP_SHARE: Real = 0.717 * 1.25;

/// Whether the ball, over frame `f` (from where it was at frame `f - 1`), stays clear of the
/// skin as `before` (frame `f - 1`) shows it: its swept box meets no edge of the sheet, each
/// taken with both its ends' paths back to the input (where a recovering vertex goes).
fn clear_of_skin(case: &Case, f: usize, before: &MeshStep) -> bool {
    let (topology, points) = common::sheet(case.n, 1.0 / (case.n - 1) as Real);
    let reach = Vector::repeat(case.ball_fraction * (1.0 + 1e-5));
    let (a, b) = (ball_centre(case, f - 1), ball_centre(case, f));
    let (lo, hi) = (a.inf(&b) - reach, a.sup(&b) + reach);
    let shown = |v: u32| {
        let d = before
            .displaced_vertices
            .binary_search(&v)
            .map_or_else(|_| Vector::zeros(), |k| before.displacement_world[k]);
        points[v as usize] + d
    };
    topology.triangles.iter().all(|t| {
        (0..3).all(|k| {
            let ends = [t[k], t[(k + 1) % 3]];
            let corners = ends.iter().flat_map(|&v| [points[v as usize], shown(v)]);
            let (p, q) = corners.fold(
                (Point::from(Vector::repeat(Real::MAX)), Point::from(Vector::repeat(Real::MIN))),
                |(p, q), c| (p.inf(&c), q.sup(&c)),
            );
            (0..3).any(|i| q[i] < lo[i] || p[i] > hi[i])
        })
    })
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: std::env::var("PROPTEST_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(64),
        ..ProptestConfig::default()
    })]

    #[test]
    fn extremes_stay_finite_bounded_and_recover_monotonically(case in case()) {
        let steps = run(&case);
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
                // (a sideways push is at most the depth, then on to the surface): the region
                // only spreads what the contacts push. (Displacements shrink only by
                // recovering, checked below.)
                let before = if f == 0 { 0.0 } else { shown(&steps[f - 1], v) };
                let bound = (motion + 2.0 * s.max_depth_world) * JUMP_SHARE + 1e-5;
                prop_assert!(
                    d.norm() - before <= bound,
                    "frame {f}: vertex {v} jumps {} -> {}, more than {bound}",
                    before,
                    d.norm()
                );
            }
            prop_assert!(s.max_residual_penetration_world.is_finite());
        }
        // Once the ball is clear of the skin, recovery never grows a displacement (monotone,
        // no overshoot) nor turns it back (no oscillation: the input is static). Not while
        // it is not clear: a ball whose centre starts under the open sheet pushes it up from
        // behind as it lifts, and the skin then rests on the ball (README, known limits).
        let lifted = case.frames.div_ceil(2);
        for (g, pair) in steps.windows(2).enumerate().skip(lifted) {
            if !clear_of_skin(&case, g + 1, &pair[0]) {
                continue;
            }
            for (&v, d) in pair[1].displaced_vertices.iter().zip(&pair[1].displacement_world) {
                let before = pair[0]
                    .displaced_vertices
                    .binary_search(&v)
                    .map_or_else(|_| nalgebra::Vector3::zeros(), |k| pair[0].displacement_world[k]);
                prop_assert!(d.norm() <= before.norm() * (1.0 + 1e-5) + 1e-9, "vertex {v} grew while recovering");
                prop_assert!(d.dot(&before) >= 0.0, "vertex {v} turned back while recovering: {before:?} -> {d:?}");
            }
        }
    }
}

/// A scene big enough that every parallel loop of a step is split across two threads (the
/// cases above are far too small for any of them): a 129 x 129 sheet (1 x 1), with colour, K
/// = 0.6 on every fifth row and a rigid column at x = 0.35, pressed 0.03 by a ball (radius
/// 0.15) that slides 0.02 and is lifted clear at frame 2, while a small ball presses
/// beyond the column; the region (0.45) reaches across the column, which parts its spring
/// systems in two. Run on a pool of `threads`: the number of points and every frame's step.
fn split_press(threads: usize) -> (usize, Vec<MeshStep>) {
    let n = 129;
    let column = 109; // x = 109 / 128 - 0.5 = 0.35
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
    pool.install(|| {
        // Built on the pool too: the topology's blocks are split as well.
        let (topology, points) = common::sheet(n, 1.0 / (n - 1) as Real);
        let elasticity: Vec<Real> = (0..n * n)
            .map(|v| match (v % n, v / n) {
                (i, _) if i == column => 0.0,
                (_, j) if j % 5 == 0 => 0.6,
                _ => 1.0,
            })
            .collect();
        let settings = SolverSettings {
            relax: RelaxSettings { iterations: 8, tolerance: 1e-5 },
            substeps: 1,
            substep_length_fraction: 1.0,
            subdivision_levels: 0,
        };
        let mut scene = Scene::new(settings).unwrap();
        let params = ElasticParams {
            region_radius_world: 0.45,
            recovery_time_seconds: 0.1,
            contact_mode: ContactMode::Push,
            intersection_scale: 1.0,
        };
        let mut mesh = ElasticMesh::new("/Sheet", topology, elasticity, vec![0; n * n], params).unwrap();
        mesh.set_color(ColorParams {
            contact_radius_world: 0.05,
            surround_radius_world: 0.2,
            peak_depth_world: 0.03,
            hold_seconds: 0.05,
            fade_seconds: 0.05,
            return_seconds: 0.05,
        })
        .unwrap();
        scene.add_mesh(mesh);
        scene.add_collider(Collider::new("/Ball", ColliderShape::Sphere { radius_local: 0.15 }).unwrap());
        scene.add_collider(Collider::new("/Small", ColliderShape::Sphere { radius_local: 0.05 }).unwrap());
        let translation = |x: f64, y: f64| Affine::new_translation(&nalgebra::Vector3::new(x, y, 0.0));
        let steps = (0..4)
            .map(|f| {
                let pressed = f < 2;
                // Lifted just clear of the sheet (the dents are below it): few substeps.
                let ball = translation(0.02 * f.min(1) as f64, if pressed { 0.12 } else { 0.16 });
                let small = translation(0.43, if pressed { 0.04 } else { 0.06 });
                scene
                    .step(1.0 / 24.0, std::slice::from_ref(&points), &[ball, small], &[None, None])
                    .unwrap()
                    .remove(0)
            })
            .collect();
        (points.len(), steps)
    })
}

#[test]
fn one_and_two_threads_give_the_same_bits_where_every_parallel_loop_splits() {
    let (points, one) = split_press(1);
    let (_, two) = split_press(2);
    common::par::assert_same_bits(&one, &two);
    use common::par::{assert_splits, SPLIT_MEMBERS, SPLIT_POINTS, SPLIT_SPARSE};
    assert_splits("the sheet's points", points, SPLIT_POINTS);
    let x_of = |v: u32| (v % 129) as Real / 128.0 - 0.5;
    for (f, s) in two.iter().enumerate() {
        // The recovering vertices are at least the displaced ones, the changed normals too.
        assert_splits(&format!("frame {f}: displaced vertices"), s.displaced_vertices.len(), SPLIT_SPARSE);
        assert!(s.displaced_vertices.iter().all(|&v| v % 129 != 109), "frame {f}: the rigid column moved");
        if f < 2 {
            // Contacts, edge contacts (the balls are narrower than the region) and, once
            // the ball moves, the peaks between substeps: over the candidates.
            assert_splits(&format!("frame {f}: candidates"), s.candidate_count, SPLIT_SPARSE);
            assert!(s.colored(), "frame {f}");
        }
    }
    // The spring systems: on the first frame nothing recovers, so every displaced vertex is a
    // soft region vertex, and those not in contact are members of a system. The big ball's
    // side of the column has enough of them for the conjugate gradients to run in parallel,
    // and the small ball dents the other side: the systems of the two sides, in parallel too.
    let first = &two[0];
    let left = first.displaced_vertices.iter().filter(|&&v| x_of(v) < 0.35).count();
    assert_splits("members left of the column", left - first.contact_vertex_count, SPLIT_MEMBERS);
    assert!(first.displaced_vertices.iter().any(|&v| x_of(v) > 0.35), "the small ball dents the right side");
}
