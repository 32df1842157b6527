//! Which side a contact pushes the skin to (issue 5; `contact.rs`, "Which side").
//!
//! On a closed surface the normal decides: behind the skin is the body. An open surface (a
//! single-sided sheet, a shell with a seam) can be touched from behind, and is then pushed away
//! from the collider, not through it; a dented vertex keeps its side, and a collider already
//! touching the mesh keeps pushing the way it did, so one contact patch has one side.

extern crate _engine as skintouch;

mod common;

use skintouch::math::{Affine, Point, Real, Vector};
use skintouch::ContactMode;
use skintouch::RelaxSettings;
use skintouch::Topology;
use skintouch::{Collider, ColliderShape};
use skintouch::{ElasticMesh, ElasticParams, MeshStep, Scene, SolverSettings};

const RADIUS: Real = 0.3;

fn params(region_radius_world: Real) -> ElasticParams {
    ElasticParams {
        region_radius_world,
        recovery_time_seconds: 0.25,
        contact_mode: ContactMode::Push,
        intersection_scale: 1.0,
    }
}

/// Every frame's step of `topology`/`points` (K = 1, region radius 0.2 or `region`) under a
/// ball of radius [`RADIUS`] whose centre is at `centres[f]` on frame `f`, at 24 fps.
fn run(
    topology: Topology,
    points: &[Point],
    centres: &[(Real, Real)],
    region: Option<Real>,
) -> Vec<MeshStep> {
    let mut scene = Scene::new(SolverSettings::default()).unwrap();
    let n = points.len();
    scene.add_mesh(
        ElasticMesh::new("/Skin", topology, vec![1.0; n], vec![0; n], params(region.unwrap_or(0.2))).unwrap(),
    );
    scene.add_collider(Collider::new("/Ball", ColliderShape::Sphere { radius_local: RADIUS }).unwrap());
    centres
        .iter()
        .map(|&(x, y)| {
            let pose = Affine::new_translation(&nalgebra::Vector3::new(x as f64, y as f64, 0.0));
            scene
                .step(1.0 / 24.0, std::slice::from_ref(&points.to_vec()), &[pose], &[None])
                .unwrap()
                .remove(0)
        })
        .collect()
}

fn sheet() -> (Topology, Vec<Point>) {
    common::sheet(21, 0.05)
}

#[test]
fn closed_and_open_surfaces_are_told_apart() {
    let (ball, ball_points) = common::ellipsoid(8, 16, Vector::repeat(1.0), Point::origin());
    assert!((0..ball_points.len()).all(|v| ball.on_closed_surface(v)), "a closed ellipsoid");
    let (flat, flat_points) = sheet();
    assert!((0..flat_points.len()).all(|v| !flat.on_closed_surface(v)), "a sheet has a boundary");
    // One face wound the other way opens the whole part; a second, closed part stays closed.
    let mut triangles = ball.triangles.clone();
    triangles[5].swap(1, 2);
    let offset = ball_points.len() as u32;
    triangles.extend(ball.triangles.iter().map(|t| t.map(|v| v + offset)));
    let both = Topology::from_triangles(2 * ball_points.len(), triangles);
    assert!((0..ball_points.len()).all(|v| !both.on_closed_surface(v)), "a flipped face");
    assert!((ball_points.len()..2 * ball_points.len()).all(|v| both.on_closed_surface(v)), "the other part");
}

/// A ball coming up from below touches the sheet (normals +Y) from behind by 0.05: the sheet
/// goes up by that much, not through the ball (0.55 along its inverse normal), and recovers.
#[test]
fn a_ball_touching_an_open_sheet_from_behind_pushes_it_away_and_lets_it_recover() {
    let (topology, points) = sheet();
    let below = -RADIUS - 0.05;
    let touch = -RADIUS + 0.05;
    let mut centres = vec![(0.0, below), (0.0, touch), (0.0, touch)];
    centres.extend(std::iter::repeat_n((0.0, below - 1.0), 8));
    let steps = run(topology, &points, &centres, None);
    let pressed = &steps[2];
    assert!(pressed.max_displacement_world > 0.045, "{}", pressed.max_displacement_world);
    for (f, s) in steps.iter().enumerate() {
        assert!(s.max_displacement_world <= 0.1 + 1e-5, "frame {f}: {}", s.max_displacement_world);
        assert!(s.displacement_world.iter().all(|d| d.y >= -1e-6), "frame {f}: pushed down, into the ball");
    }
    assert!(!steps[3 + 6].moved(), "recovered 0.25 s after the ball left");
}

/// A ball already deeper than its middle on the first frame (no motion to tell: the normal
/// decides, the press is from the front) then slides along the sheet: the skin it reaches is
/// nearer the ball's far side, but the collider keeps pushing the way it did, down. (With no
/// region, so that the skin ahead of the ball is not dented already.)
#[test]
fn a_deep_press_from_the_first_frame_keeps_its_side_as_it_slides() {
    let (topology, points) = sheet();
    let centres: Vec<(Real, Real)> = (0..6).map(|f| (0.04 * f as Real, -0.1)).collect();
    let steps = run(topology, &points, &centres, Some(0.0));
    for (f, s) in steps.iter().enumerate() {
        assert!(s.contact_vertex_count > 0);
        for (&v, d) in s.displaced_vertices.iter().zip(&s.displacement_world) {
            assert!(d.y <= 1e-6, "frame {f}: vertex {v} pushed up, across the ball: {d:?}");
        }
    }
}

/// On a closed pad, a ball rising through it from below enters the top skin from behind (from
/// inside the body): the normal decides there, so the top skin is dented down into the pad
/// (held by the thickness cap), never lifted off by the ball.
#[test]
fn a_ball_through_a_closed_pad_from_below_does_not_lift_its_top_skin() {
    let (topology, points) = common::ellipsoid(16, 48, Vector::new(1.0, 0.1, 1.0), Point::origin());
    let centres: Vec<(Real, Real)> = (0..8).map(|f| (0.0, -0.45 + 0.05 * f as Real)).collect();
    let steps = run(topology, &points, &centres, None);
    let mut top_dented = false;
    for (f, s) in steps.iter().enumerate() {
        for (&v, d) in s.displaced_vertices.iter().zip(&s.displacement_world) {
            if points[v as usize].y > 0.05 {
                assert!(d.y <= 1e-6, "frame {f}: top vertex {v} lifted by {d:?}");
                top_dented |= d.y < -1e-3;
            }
        }
    }
    assert!(top_dented, "the ball reaches the top skin");
}

/// Regression (`make bench`, the 100k skin with `draft`): a few sweeps of the spring solve
/// leave the region a hair off, leaning up at some vertices ahead of a sliding ball. The side
/// memory read that lean as a dent from behind, the ball arriving pushed those vertices up
/// through itself, its contacts then pushed up on average, and the whole patch followed: 1,600
/// vertices went over the top of the ball, 63 mm for an 8 mm press (here, on a strip of the
/// bench's skin, 49 mm by frame 4). The side a vertex keeps is now the side a contact dented
/// it to, not the one its region response leans to.
#[test]
fn a_ball_sliding_over_an_open_sheet_with_few_sweeps_keeps_the_skin_under_it() {
    // The bench's skin (3.16 mm spacing, normal +Z), cut to the strip its sliding ball crosses.
    let (cols, rows, h) = (64usize, 222usize, 1.0 / 316.0);
    let points: Vec<Point> = (0..cols * rows)
        .map(|k| Point::new(((k % cols) as Real - 31.5) * h, ((k / cols) as Real - 110.5) * h, 0.0))
        .collect();
    let mut triangles = Vec::new();
    for j in 0..rows - 1 {
        for i in 0..cols - 1 {
            let a = (j * cols + i) as u32;
            let (b, c, d) = (a + 1, a + cols as u32 + 1, a + cols as u32);
            triangles.extend([[a, b, c], [a, c, d]]);
        }
    }
    let n = points.len();
    let topology = Topology::from_triangles(n, triangles);
    // Few sweeps, loosely, and one substep per region radius: `draft` as it was when this was
    // found (8 iterations to 1e-2).
    let few = RelaxSettings { iterations: 8, tolerance: 1e-2 };
    let mut scene = Scene::new(SolverSettings {
        relax: few,
        substeps: 1,
        substep_length_fraction: 1.0,
        subdivision_levels: 0,
    })
    .unwrap();
    let params = ElasticParams { region_radius_world: 0.05, recovery_time_seconds: 0.5, ..params(0.0) };
    scene.add_mesh(ElasticMesh::new("/Skin", topology, vec![1.0; n], vec![0; n], params).unwrap());
    scene.add_collider(Collider::new("/Ball", ColliderShape::Sphere { radius_local: 0.03 }).unwrap());
    let depth = 0.008;
    let mut deepest: Real = 0.0;
    // Pressed from the first frame, then sliding 1.8 ball radii a frame (as the bench's ball).
    for f in 0..12 {
        let y = -0.3 + 0.6 * f as f64 / 11.0;
        let pose = Affine::new_translation(&nalgebra::Vector3::new(0.0, y, (0.03 - depth) as f64));
        let step = scene.step(1.0 / 24.0, std::slice::from_ref(&points), &[pose], &[None]).unwrap().remove(0);
        assert!(step.max_displacement_world < 2.0 * depth, "frame {f}: {}", step.max_displacement_world);
        for (&v, d) in step.displaced_vertices.iter().zip(&step.displacement_world) {
            assert!(d.z <= 0.05 * depth, "frame {f}: vertex {v} pushed up through the ball: {d:?}");
        }
        deepest = deepest.max(step.max_displacement_world);
    }
    assert!(deepest > 0.9 * depth, "the ball dents the strip: {deepest}");
}
