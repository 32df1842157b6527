//! Engine behaviour on small analytic scenes (no Python, no USD).

extern crate _engine as skintouch;

mod common;

use skintouch::math::{Affine, Point, Real, Vector};
use skintouch::ContactMode;
use skintouch::RelaxSettings;
use skintouch::Topology;
use skintouch::{Collider, ColliderShape};
use skintouch::{ElasticMesh, ElasticParams, MeshStep, Scene, SolverSettings};

fn params(radius: Real, recovery: Real, mode: ContactMode) -> ElasticParams {
    ElasticParams {
        region_radius_world: radius,
        recovery_time_seconds: recovery,
        contact_mode: mode,
        intersection_scale: 1.0,
    }
}

fn converged() -> SolverSettings {
    // One substep a frame: these tests teleport colliders on purpose.
    SolverSettings {
        relax: RelaxSettings { iterations: 2000, tolerance: 1e-7 },
        substeps: 1,
        substep_length_fraction: 0.0,
        subdivision_levels: 0,
    }
}

fn translation(x: f64, y: f64, z: f64) -> Affine {
    Affine::new_translation(&nalgebra::Vector3::new(x, y, z))
}

struct SheetScene {
    scene: Scene,
    points: Vec<Point>,
}

impl SheetScene {
    fn new(n: usize, h: Real, elasticity: Option<Vec<Real>>, p: ElasticParams, ball_radius: Real) -> Self {
        let (topology, points) = common::sheet(n, h);
        let k = elasticity.unwrap_or_else(|| vec![1.0; points.len()]);
        let labels = vec![0; points.len()];
        let mut scene = Scene::new(converged()).unwrap();
        scene.add_mesh(ElasticMesh::new("/Sheet", topology, k, labels, p).unwrap());
        scene.add_collider(
            Collider::new("/Ball", ColliderShape::Sphere { radius_local: ball_radius }).unwrap(),
        );
        Self { scene, points }
    }

    fn step(&mut self, dt: Real, ball: Affine) -> MeshStep {
        self.scene.step(dt, std::slice::from_ref(&self.points), &[ball], &[None]).unwrap().remove(0)
    }
}

fn displacement(step: &MeshStep, rest: &[Point]) -> Vec<Vector> {
    step.points_world(rest).iter().zip(rest).map(|(p, q)| p - q).collect()
}

#[test]
fn depth_pushed_out_against_a_sphere_is_exact() {
    let (rho, depth) = (0.3, 0.05);
    let mut s = SheetScene::new(41, 0.05, None, params(0.4, 0.5, ContactMode::Push), rho);
    let centre = Point::new(0.0, rho - depth, 0.0);
    let step = s.step(1.0 / 24.0, translation(0.0, centre.y as f64, 0.0));
    let d = displacement(&step, &s.points);
    let middle = 20 * 41 + 20;
    assert!((d[middle] - Vector::new(0.0, -depth, 0.0)).norm() < 1e-6, "{:?}", d[middle]);
    assert!((step.max_depth_world - depth).abs() < 1e-6);
    // Every vertex that started inside ends on the sphere's underside or below it: a contact
    // the springs already hold deeper is let go (response.rs, "Contacts only push"), which
    // on this coarse sheet is the rim of the contact; the inner half of the contact radius
    // is held on the sphere. None is left inside.
    let contact_radius = (rho * rho - (rho - depth) * (rho - depth)).sqrt();
    let (mut inside, mut on) = (0, 0);
    for (p, x) in s.points.iter().zip(&step.points_world(&s.points)) {
        if (p - centre).norm() < rho {
            inside += 1;
            let (dx, dz) = (p.x - centre.x, p.z - centre.z);
            let underside = centre.y - (rho * rho - dx * dx - dz * dz).sqrt();
            assert!(x.y <= underside + 1e-5, "{x:?} is at or below the sphere's underside {underside}");
            let on_sphere = ((x - centre).norm() - rho).abs() < 1e-5;
            on += usize::from(on_sphere);
            if (dx * dx + dz * dz).sqrt() < 0.5 * contact_radius {
                assert!(on_sphere, "{x:?} is on the sphere");
            }
        }
        assert!((x - centre).norm() > rho - 1e-5 * 2.0);
    }
    assert!(inside == 37 && on < inside, "{on} of {inside} on the sphere: the rim is let go");
    assert!(step.max_residual_penetration_world <= 1e-4 * 2.0);
}

/// A contact only pushes (response.rs, "Contacts only push"): as a ball presses slowly into a
/// sheet with no recovery to hide anything, each vertex's dent deepens without a drop. Held at
/// the collider's surface, a vertex the springs had already pulled deeper jumped back up the
/// step it came inside the ball (by 0.013 here, a fifth of the press).
#[test]
fn a_vertex_dents_without_a_drop_as_a_ball_presses_in() {
    let (rho, frames) = (0.3, 48);
    let mut s = SheetScene::new(41, 0.05, None, params(0.4, 0.0, ContactMode::Push), rho);
    let mut previous: Option<Vec<Vector>> = None;
    let mut worst: Real = 0.0;
    for f in 0..=frames {
        let depth = 0.06 * f as Real / frames as Real;
        let step = s.step(1.0 / 24.0, translation(0.0, (rho + 0.001 - depth) as f64, 0.0));
        let d = displacement(&step, &s.points);
        if let Some(before) = &previous {
            for (now, then) in d.iter().zip(before) {
                worst = worst.max(then.norm() - now.norm());
            }
        }
        previous = Some(d);
    }
    assert!(worst < 1e-4, "a dent dropped by {worst} while the ball pressed in");
}

#[test]
fn rigid_vertices_never_move() {
    let n = 31;
    let mut k = vec![1.0; n * n];
    let rigid: Vec<usize> = (0..n * n).filter(|v| (v % n) % 3 == 0).collect();
    for &v in &rigid {
        k[v] = 0.0;
    }
    let mut s = SheetScene::new(n, 0.05, Some(k), params(0.5, 0.5, ContactMode::Push), 0.3);
    let mut soft_moved = 0;
    for frame in 0..10 {
        let y = 0.3 - 0.01 * frame as f64;
        let step = s.step(1.0 / 24.0, translation(0.02 * frame as f64, y, 0.0));
        let dented = step.points_world(&s.points);
        for &v in &rigid {
            assert_eq!(dented[v], s.points[v], "rigid vertex {v} moved at frame {frame}");
        }
        soft_moved = soft_moved.max(step.displaced_vertices.len());
    }
    assert!(soft_moved > 50, "the press dents the soft vertices around them ({soft_moved})");
}

#[test]
fn attenuation_makes_the_response_continuous_at_the_region_boundary() {
    let (n, h, radius) = (61, 0.02, 0.3);
    let mut s = SheetScene::new(n, h, None, params(radius, 0.5, ContactMode::Push), 0.1);
    let step = s.step(1.0 / 24.0, translation(0.0, 0.1 - 0.02, 0.0));
    let d = displacement(&step, &s.points);
    let max = d.iter().map(|v| v.norm()).fold(0.0, Real::max);
    assert!(max > 0.019);
    // On a flat sheet the geodesic distance from the contact patch is close to the planar one.
    let patch = (0.1f32 * 0.1 - 0.08 * 0.08).sqrt();
    for (p, v) in s.points.iter().zip(&d) {
        let r = Vector::new(p.x, 0.0, p.z).norm() - patch;
        if r > radius + 2.0 * h {
            assert_eq!(v.norm(), 0.0, "outside the region nothing moves ({p:?})");
        } else if r > radius - 2.0 * h {
            assert!(v.norm() < 0.02 * max, "near the boundary the response is small: {} at {p:?}", v.norm());
        }
    }
}

#[test]
fn recovery_returns_to_the_input_over_recovery_time() {
    let (fps, recovery): (Real, Real) = (24.0, 0.5);
    let mut s = SheetScene::new(31, 0.05, None, params(0.4, recovery, ContactMode::Push), 0.3);
    let down = translation(0.0, 0.3 - 0.04, 0.0);
    let away = translation(0.0, 5.0, 0.0);
    for _ in 0..3 {
        s.step(1.0 / fps, down);
    }
    let mut previous = Real::MAX;
    let frames_to_recover = (recovery * fps).round() as usize;
    for frame in 1..=frames_to_recover + 2 {
        let step = s.step(1.0 / fps, away);
        let m = step.max_displacement_world;
        assert!(m <= previous, "recovery is monotone (frame {frame}: {m} after {previous})");
        if frame < frames_to_recover {
            assert!(m > 0.0, "still recovering at frame {frame}");
        } else {
            assert_eq!(m, 0.0, "recovered by frame {frame}");
        }
        previous = m;
    }
}

#[test]
fn push_follows_the_collider_and_slide_stays_closer_to_the_normal() {
    let run = |mode| {
        let mut s = SheetScene::new(41, 0.025, None, params(0.3, 0.5, mode), 0.3);
        s.step(1.0 / 24.0, translation(0.0, 0.3 - 0.03, 0.0));
        let step = s.step(1.0 / 24.0, translation(0.05, 0.3 - 0.03, 0.0));
        let d = displacement(&step, &s.points);
        let middle = 20 * 41 + 20 + 2; // under the ball's new centre
        d[middle]
    };
    let push = run(ContactMode::Push);
    let slide = run(ContactMode::Slide);
    assert!(push.x > 0.0, "push moves the skin with the collider: {push:?}");
    let angle = |v: Vector| (v.x / v.norm()).atan2(-v.y / v.norm());
    assert!(angle(push) > angle(slide), "slide is closer to the inverse normal: {push:?} vs {slide:?}");
    assert!(slide.y < 0.0);
}

#[test]
fn region_is_measured_along_the_surface_not_through_space() {
    // A U: two parallel strips 0.1 apart (along x), joined by a bend far away at x = 2.
    let (n_along, h) = (41, 0.05);
    let mut points = Vec::new();
    let mut triangles = Vec::new();
    let path: Vec<(Real, Real)> = (0..n_along)
        .map(|i| (i as Real * h, 0.0))
        .chain(
            (0..3).map(|k| (2.0 + 0.05 * (k as Real + 1.0).min(1.0), 0.05 * (k as Real + 1.0) / 2.0 * 0.8)),
        )
        .chain((0..n_along).rev().map(|i| (i as Real * h, 0.1)))
        .collect();
    for &(x, y) in &path {
        points.push(Point::new(x, y, -0.1));
        points.push(Point::new(x, y, 0.1));
    }
    for i in 0..path.len() as u32 - 1 {
        let (a, b, c, d) = (2 * i, 2 * i + 1, 2 * i + 2, 2 * i + 3);
        triangles.push([a, b, c]);
        triangles.push([c, b, d]);
    }
    let topology = Topology::from_triangles(points.len(), triangles);
    let labels = vec![0; points.len()];
    let mut scene = Scene::new(converged()).unwrap();
    let k = vec![1.0; points.len()];
    scene.add_mesh(ElasticMesh::new("/U", topology, k, labels, params(0.5, 0.5, ContactMode::Push)).unwrap());
    scene.add_collider(Collider::new("/Ball", ColliderShape::Sphere { radius_local: 0.06 }).unwrap());
    // The ball presses the lower arm (y = 0) from inside the U, at x = 0.5, without touching the upper.
    let step = scene
        .step(1.0 / 24.0, std::slice::from_ref(&points), &[translation(0.5, 0.03, 0.1)], &[None])
        .unwrap()
        .remove(0);
    let moved: Vec<bool> = step.points_world(&points).iter().zip(&points).map(|(x, p)| x != p).collect();
    let lower_moved =
        points.iter().zip(&moved).filter(|(p, &m)| p.y == 0.0 && m && (p.x - 0.5).abs() > 0.1).count();
    assert!(lower_moved > 0, "the dent spreads along the touched arm");
    for (p, &m) in points.iter().zip(&moved) {
        if p.y == 0.1 {
            assert!(!m, "the other arm is within the radius in space but not along the surface: {p:?}");
        }
    }
}

/// Regression: a box sliding off a fingertip dragged skin through it (13.7 mm for a 2.2 mm
/// press): the sideways part of a push is now bounded by the depth.
#[test]
fn a_sideways_push_is_never_longer_than_the_depth() {
    let (n, h, depth) = (41, 0.025, 0.02);
    let (topology, points) = common::sheet(n, h);
    let mut scene = Scene::new(converged()).unwrap();
    let k = vec![1.0; points.len()];
    let labels = vec![0; points.len()];
    let p = params(0.2, 0.5, ContactMode::Push);
    scene.add_mesh(ElasticMesh::new("/Sheet", topology, k, labels, p).unwrap());
    let half = Vector::new(0.15, 0.15, 0.15);
    scene.add_collider(Collider::new("/Box", ColliderShape::Cuboid { half_extents_local: half }).unwrap());
    let y = 0.15 - depth as f64;
    for x in [0.0, 0.1, 0.2, 0.3] {
        let step = scene
            .step(1.0 / 24.0, std::slice::from_ref(&points), &[translation(x, y, 0.0)], &[None])
            .unwrap();
        let worst = step[0].max_displacement_world;
        assert!(worst <= 2.0 * depth + 1e-6, "displacement {worst} for a {depth} press at x = {x}");
        assert!(step[0].max_residual_penetration_world <= 1e-6);
    }
}

/// A ball that passes right through the sheet between two frames is still felt: substeps are
/// added for it (and without them it is missed: it crosses between the peak samples, at
/// 0.75, 0.25 and -0.25 units).
#[test]
fn a_collider_crossing_the_skin_between_frames_gets_substeps() {
    let run = |fraction: Real| {
        let (topology, points) = common::sheet(21, 0.05);
        let mut settings = converged();
        settings.substep_length_fraction = fraction;
        let mut scene = Scene::new(settings).unwrap();
        let k = vec![1.0; points.len()];
        let labels = vec![0; points.len()];
        scene.add_mesh(
            ElasticMesh::new("/Sheet", topology, k, labels, params(0.2, 0.5, ContactMode::Push)).unwrap(),
        );
        scene.add_collider(Collider::new("/Ball", ColliderShape::Sphere { radius_local: 0.1 }).unwrap());
        scene
            .step(1.0 / 24.0, std::slice::from_ref(&points), &[translation(0.0, 1.25, 0.0)], &[None])
            .unwrap();
        scene
            .step(1.0 / 24.0, std::slice::from_ref(&points), &[translation(0.0, -0.75, 0.0)], &[None])
            .unwrap()
            .remove(0)
    };
    let missed = run(0.0);
    assert_eq!(missed.substeps, 1);
    assert_eq!(missed.max_displacement_world, 0.0);
    let felt = run(0.5);
    assert_eq!(felt.substeps, 20, "2 units of motion over 0.5 x 0.2 per substep");
    assert!(felt.max_displacement_world > 0.0, "the tap dents the sheet, which then recovers");
    assert!(felt.contact_vertex_count > 0, "the frame is in contact, though its last substep is not");
}

/// `skintouch:maxDepth`: a press deeper than the cap dents the skin by the cap and no more;
/// the rest is reported as residual penetration.
#[test]
fn max_depth_caps_the_dent_and_reports_the_rest_as_residual() {
    let (rho, depth, cap) = (0.3, 0.08, 0.03);
    let mut s = SheetScene::new(41, 0.05, None, params(0.4, 0.5, ContactMode::Push), rho);
    s.scene.set_max_depth(0, Some(cap)).unwrap();
    let step = s.step(1.0 / 24.0, translation(0.0, (rho - depth) as f64, 0.0));
    assert!(step.max_displacement_world <= cap * (1.0 + 1e-5), "{}", step.max_displacement_world);
    assert!(step.max_displacement_world > 0.9 * cap);
    let residual = step.max_residual_penetration_world;
    assert!((residual - (depth - cap)).abs() < 0.01, "residual {residual} for {depth} - {cap}");
    assert!(s.scene.set_max_depth(0, Some(-1.0)).is_err());
}

/// A ball pressed into the sheet on the first frame that then slides off at speed drags the
/// skin it presses along from the moment it moves. With the first substep a substep along its
/// path, a coarse step missed that moment: one substep a frame and 64 differed by 65 % of the
/// dent. The frame now starts with a substep of no length at the new velocity
/// (`ONSET_SHARE`), and they differ by 25 %, the first-order error of the step itself.
#[test]
fn a_collider_that_starts_to_slide_drags_the_skin_from_the_moment_it_moves() {
    let run = |fraction: Real| {
        let (topology, points) = common::sheet(41, 0.05);
        let settings = SolverSettings { substep_length_fraction: fraction, ..converged() };
        let mut scene = Scene::new(settings).unwrap();
        let k = vec![1.0; points.len()];
        let labels = vec![0; points.len()];
        scene.add_mesh(
            ElasticMesh::new("/Sheet", topology, k, labels, params(0.2, 0.5, ContactMode::Push)).unwrap(),
        );
        scene.add_collider(Collider::new("/Ball", ColliderShape::Sphere { radius_local: 0.3 }).unwrap());
        (0..3)
            .map(|f| {
                let pose = translation(-0.3 + 0.2 * f as f64, 0.3 - 0.08, 0.0);
                scene.step(1.0 / 24.0, std::slice::from_ref(&points), &[pose], &[None]).unwrap().remove(0)
            })
            .collect::<Vec<_>>()
    };
    let (coarse, fine) = (run(1.0), run(1.0 / 64.0));
    assert!(coarse[1].substeps <= 3 && fine[1].substeps > 64, "{} {}", coarse[1].substeps, fine[1].substeps);
    let shown = |s: &MeshStep, v: u32| {
        s.displaced_vertices.binary_search(&v).map_or_else(|_| Vector::zeros(), |k| s.displacement_world[k])
    };
    for f in 1..3 {
        let largest = fine[f].max_displacement_world;
        let worst =
            (0..41 * 41).map(|v| (shown(&coarse[f], v) - shown(&fine[f], v)).norm()).fold(0.0, Real::max);
        // `cargo test --release --test engine starts_to_slide -- --nocapture` shows the figure.
        println!("frame {f}: one substep and 64 differ by {:.0} % of the dent", 100.0 * worst / largest);
        assert!(worst < 0.35 * largest, "frame {f}: {worst} of {largest}");
    }
}
