//! Property tests of the engine on degenerate geometry (issue 5, "Stability"): random sheets
//! mutated with zero-area triangles (three collinear points, or a repeated index), zero-length
//! edges, duplicate points (isolated, or splitting the sheet along a crack), non-manifold fins,
//! faces wound the other way (some of them, or the whole mesh as `leftHanded`), a collider
//! exactly tangent to the skin, and closed mesh colliders with their own defects (a triangle
//! soup of duplicate points, degenerate or missing triangles, inconsistent or inverted winding,
//! a fin, collapsed points).
//!
//! Invariants: a step is `Ok` (or, for a mesh collider with no area left, a one-line
//! [`Error::Geometry`] naming it), never a panic; every number it returns is finite; K = 0
//! never moves; no vertex jumps further in a frame than (a measured share of) the collider's
//! motion plus twice the deepest press, whichever way the skin faces the collider and whatever
//! the collider's defects; the relaxation runs at most its iterations per substep, and the
//! substeps stay within their bounds; once the collider is clear of the skin, every vertex
//! recovers monotonically, without turning back, and is back on the input after `recoveryTime`.
//! 1 and 2 threads give the same bits on a defective sheet big enough for every parallel loop
//! to split (`..._where_every_parallel_loop_splits`; the random sheets are far too small for
//! that).
//!
//! Below the property: regressions for the bugs it found, all fixed: two in the colliders, and
//! four where skin was pushed across a collider (a touch from behind, and points put on a
//! collider's surface).
//!
//! A bounded profile runs in `cargo test` (128 cases); `PROPTEST_CASES=20000 cargo test
//! --release --test degenerate` is the long one.

extern crate _engine as skintouch;

mod common;

use proptest::prelude::*;

use skintouch::math::{Affine, Point, Real, Vector};
use skintouch::ContactMode;
use skintouch::Error;
use skintouch::RelaxSettings;
use skintouch::Topology;
use skintouch::MAX_CONTACT_ROUNDS;
use skintouch::{Axis, Collider, ColliderShape};
use skintouch::{ElasticMesh, ElasticParams, MeshStep, Scene, SolverSettings, MAX_SUBSTEPS};

/// The sheet is 1 x 1 (in XZ, normal +Y, centred on the origin).
const SIZE: Real = 1.0;

/// The most points the defects add to the sheet.
const MAX_DEFECTS: usize = 5;

/// One change to the random sheet; `face` picks one of its triangles (modulo their number
/// then).
#[derive(Debug, Clone)]
enum Defect {
    /// A zero-area triangle on three collinear points: the ends of an edge and a new point at
    /// its midpoint (which then has no normal), or three existing points along a grid row.
    Collinear { face: usize, corner: usize, on_row: bool },
    /// A triangle with two equal indices, added beside the face or replacing it (a hole).
    RepeatedIndex { face: usize, replace: bool },
    /// A zero-length edge: the second corner of the face moved onto the first.
    Collapse { face: usize },
    /// A new point at the same position as the face's first corner: unused (an isolated
    /// point), or taking that corner over (a crack through the sheet).
    Duplicate { face: usize, rewire: bool },
    /// A non-manifold edge: a third triangle on the face's first edge, its tip above or below
    /// the sheet.
    Fin { face: usize, height: Real },
    /// The face wound the other way (its normal flipped).
    Flip { face: usize },
}

/// How the sheet's winding reaches `Topology::from_polygons`.
#[derive(Debug, Clone, Copy)]
enum Orientation {
    /// Right-handed, normals +Y.
    Right,
    /// `leftHanded` with every face reversed: the same normals, through the other path.
    LeftReversed,
    /// `leftHanded` with the right-handed faces: the whole mesh flipped (normals -Y).
    LeftFlipped,
}

/// A closed box mesh collider's defect.
#[derive(Debug, Clone, Copy)]
enum MeshDefect {
    None,
    /// Every triangle with its own three points (duplicates that parry merges).
    Soup,
    /// A repeated-index and a zero-area (collinear) triangle added.
    DegenerateTriangles,
    /// One triangle missing (an open mesh).
    Open(usize),
    /// One triangle wound the other way.
    FlipOne(usize),
    /// Every triangle wound the other way (inside out).
    Inverted,
    /// A third triangle on an edge.
    Fin,
    /// Two corners at the same position (zero-length edges).
    ZeroLengthEdge,
    /// Every point at the same position: no area left, a typed error.
    Collapsed,
}

#[derive(Debug, Clone, Copy)]
enum Shape {
    Sphere,
    /// A box mesh of half size `size` with a defect.
    Box(MeshDefect),
    /// A capsule along X, a tenth of `size` thick and longer than the sheet: thinner than
    /// the faces, it is seen at edges (edge_contact.rs).
    String,
}

#[derive(Debug, Clone)]
struct Case {
    n: usize,
    defects: Vec<Defect>,
    orientation: Orientation,
    elasticity: Vec<Real>,
    radius_fraction: Real,
    recovery_seconds: Real,
    shape: Shape,
    /// The sphere's radius or the box's half size, a fraction of the sheet.
    size_fraction: Real,
    /// How deep it presses; 0 is exactly tangent to the sheet.
    depth_fraction: Real,
    /// Where its centre is (x, z) at the first frame.
    start: (Real, Real),
    speed_fraction: Real,
    fps: Real,
    frames: usize,
    slide: bool,
    substeps: u32,
    iterations: u32,
}

fn defect() -> impl Strategy<Value = Defect> {
    prop_oneof![
        (any::<usize>(), 0usize..3, any::<bool>()).prop_map(|(face, corner, on_row)| Defect::Collinear {
            face,
            corner,
            on_row
        }),
        (any::<usize>(), any::<bool>()).prop_map(|(face, replace)| Defect::RepeatedIndex { face, replace }),
        any::<usize>().prop_map(|face| Defect::Collapse { face }),
        (any::<usize>(), any::<bool>()).prop_map(|(face, rewire)| Defect::Duplicate { face, rewire }),
        (any::<usize>(), prop_oneof![Just(0.0 as Real), -0.3 as Real..0.3])
            .prop_map(|(face, height)| Defect::Fin { face, height }),
        any::<usize>().prop_map(|face| Defect::Flip { face }),
    ]
}

fn mesh_defect() -> impl Strategy<Value = MeshDefect> {
    prop_oneof![
        Just(MeshDefect::None),
        Just(MeshDefect::Soup),
        Just(MeshDefect::DegenerateTriangles),
        (0usize..12).prop_map(MeshDefect::Open),
        (0usize..12).prop_map(MeshDefect::FlipOne),
        Just(MeshDefect::Inverted),
        Just(MeshDefect::Fin),
        Just(MeshDefect::ZeroLengthEdge),
        Just(MeshDefect::Collapsed),
    ]
}

fn elasticity() -> impl Strategy<Value = Real> {
    prop_oneof![Just(0.0 as Real), Just(1.0 as Real), 0.0 as Real..=1.0]
}

prop_compose! {
    fn case()(n in 3usize..8)(
        n in Just(n),
        defects in proptest::collection::vec(defect(), 1..=MAX_DEFECTS),
        orientation in prop_oneof![
            2 => Just(Orientation::Right), 1 => Just(Orientation::LeftReversed), 1 => Just(Orientation::LeftFlipped)
        ],
        elasticity in proptest::collection::vec(elasticity(), n * n + MAX_DEFECTS),
        radius_fraction in prop_oneof![Just(0.0 as Real), 0.01 as Real..1.0, Just(10.0 as Real)],
        recovery_seconds in prop_oneof![Just(0.0 as Real), 0.001 as Real..0.5],
        shape in prop_oneof![
            2 => Just(Shape::Sphere), 1 => mesh_defect().prop_map(Shape::Box), 1 => Just(Shape::String)
        ],
        size_fraction in 0.05 as Real..1.0,
        depth_fraction in prop_oneof![2 => Just(0.0 as Real), 1 => Just(1e-9 as Real), 2 => 1e-6 as Real..0.3],
        start in prop_oneof![
            Just((0.0 as Real, 0.0 as Real)),
            (-0.5 as Real..0.5, -0.5 as Real..0.5),
        ],
        speed_fraction in prop_oneof![Just(0.0 as Real), 0.0 as Real..0.1],
        fps in prop_oneof![Just(1.0 as Real), 12.0 as Real..60.0, Just(1000.0 as Real)],
        frames in 3usize..8,
        slide in any::<bool>(),
        substeps in 1u32..3,
        iterations in prop_oneof![Just(1u32), Just(8u32), Just(64u32)],
    ) -> Case {
        Case {
            n, defects, orientation, elasticity, radius_fraction, recovery_seconds, shape, size_fraction,
            depth_fraction, start, speed_fraction, fps, frames, slide, substeps, iterations,
        }
    }
}

/// The sheet with the case's defects: its points and (right-handed) triangles.
fn defective_sheet(case: &Case) -> (Vec<Point>, Vec<[u32; 3]>) {
    let n = case.n;
    let (topology, mut points) = common::sheet(n, SIZE / (n - 1) as Real);
    let mut triangles = topology.triangles.clone();
    for defect in &case.defects {
        let pick = |face: &usize, triangles: &[[u32; 3]]| face % triangles.len();
        match defect {
            Defect::Collinear { face, corner, on_row } => {
                let f = pick(face, &triangles);
                if *on_row {
                    // Three consecutive points of the row of the face's first corner.
                    let v = triangles[f][0] as usize % (n * n);
                    let start = (v / n * n + (v % n).min(n - 3)) as u32;
                    triangles.push([start, start + 1, start + 2]);
                } else {
                    let (a, b) = (triangles[f][*corner], triangles[f][(corner + 1) % 3]);
                    let m = points.len() as u32;
                    points.push(Point::from((points[a as usize].coords + points[b as usize].coords) / 2.0));
                    triangles.push([a, m, b]);
                }
            }
            Defect::RepeatedIndex { face, replace } => {
                let f = pick(face, &triangles);
                let [a, b, _] = triangles[f];
                if *replace {
                    triangles[f] = [a, a, b];
                } else {
                    triangles.push([a, b, b]);
                }
            }
            Defect::Collapse { face } => {
                let [a, b, _] = triangles[pick(face, &triangles)];
                points[b as usize] = points[a as usize];
            }
            Defect::Duplicate { face, rewire } => {
                let f = pick(face, &triangles);
                let a = triangles[f][0];
                points.push(points[a as usize]);
                if *rewire {
                    triangles[f][0] = points.len() as u32 - 1;
                }
            }
            Defect::Fin { face, height } => {
                let [a, b, _] = triangles[pick(face, &triangles)];
                let middle = (points[a as usize].coords + points[b as usize].coords) / 2.0;
                points.push(Point::from(middle + Vector::new(0.0, *height, 0.0)));
                triangles.push([a, b, points.len() as u32 - 1]);
            }
            Defect::Flip { face } => {
                let f = pick(face, &triangles);
                triangles[f].swap(1, 2);
            }
        }
    }
    (points, triangles)
}

/// The sheet's topology, through USD's path (`faceVertexCounts`/`faceVertexIndices` and the
/// orientation).
fn topology(case: &Case, num_points: usize, triangles: &[[u32; 3]]) -> Topology {
    let counts = vec![3; triangles.len()];
    let (indices, left_handed): (Vec<i32>, bool) = match case.orientation {
        Orientation::Right => (triangles.iter().flatten().map(|&v| v as i32).collect(), false),
        Orientation::LeftReversed => {
            (triangles.iter().flat_map(|t| [t[0], t[2], t[1]]).map(|v| v as i32).collect(), true)
        }
        Orientation::LeftFlipped => (triangles.iter().flatten().map(|&v| v as i32).collect(), true),
    };
    Topology::from_polygons("/Sheet", &counts, &indices, num_points, left_handed)
        .expect("a sheet with degenerate faces is still a valid topology")
}

/// A closed, outward-facing box mesh of half size `half` with `defect`.
fn box_mesh(half: Real, defect: MeshDefect) -> (Vec<Point>, Vec<[u32; 3]>) {
    let mut points: Vec<Point> = (0..8)
        .map(|k| {
            let s = |bit: u32| if k & bit == 0 { -half } else { half };
            Point::new(s(1), s(2), s(4))
        })
        .collect();
    let quads = [[0, 2, 3, 1], [4, 5, 7, 6], [0, 1, 5, 4], [2, 6, 7, 3], [0, 4, 6, 2], [1, 3, 7, 5]];
    let mut triangles: Vec<[u32; 3]> =
        quads.iter().flat_map(|q| [[q[0], q[1], q[2]], [q[0], q[2], q[3]]]).collect();
    match defect {
        MeshDefect::None => {}
        MeshDefect::Soup => {
            let soup: Vec<Point> = triangles.iter().flatten().map(|&v| points[v as usize]).collect();
            triangles = (0..triangles.len() as u32).map(|t| [3 * t, 3 * t + 1, 3 * t + 2]).collect();
            points = soup;
        }
        MeshDefect::DegenerateTriangles => {
            points.push(Point::from((points[0].coords + points[1].coords) / 2.0));
            triangles.push([0, 0, 1]);
            triangles.push([0, 8, 1]);
        }
        MeshDefect::Open(t) => {
            triangles.remove(t);
        }
        MeshDefect::FlipOne(t) => triangles[t].swap(1, 2),
        MeshDefect::Inverted => triangles.iter_mut().for_each(|t| t.swap(1, 2)),
        MeshDefect::Fin => {
            points.push(Point::new(0.0, -2.0 * half, -half));
            triangles.push([0, 1, 8]);
        }
        MeshDefect::ZeroLengthEdge => points[1] = points[0],
        MeshDefect::Collapsed => points.iter_mut().for_each(|p| *p = Point::origin()),
    }
    (points, triangles)
}

/// The first frame at which the collider is lifted (it presses in the first half).
fn lift_frame(case: &Case) -> usize {
    case.frames.div_ceil(2)
}

/// The collider's centre at frame `f`: `depth` into the sheet (tangent at 0), sliding; then
/// lifted away, up and to the side, where it rests. (Straight up, a collider behind a flipped
/// face would carry the skin with it: `a_collider_withdrawing_behind_the_skin_...`.)
fn centre(case: &Case, f: usize) -> Point {
    let size = half_height(case);
    let (x, z) = case.start;
    // It slides while it presses, then rests.
    let x = x + case.speed_fraction * SIZE * f.min(lift_frame(case)) as Real;
    if f < lift_frame(case) {
        Point::new(x, size - case.depth_fraction * SIZE, z)
    } else {
        Point::new(x + 4.0 * size + 3.0 * SIZE, 3.0 * size + 3.0 * SIZE, z)
    }
}

fn pose(case: &Case, f: usize) -> Affine {
    let c = centre(case, f);
    Affine::new_translation(&nalgebra::Vector3::new(c.x as f64, c.y as f64, c.z as f64))
}

/// How far the collider reaches below its centre.
fn half_height(case: &Case) -> Real {
    let size = case.size_fraction * SIZE;
    match case.shape {
        Shape::String => STRING_THICKNESS * size,
        _ => size,
    }
}

/// A string's radius, a fraction of the case's size.
const STRING_THICKNESS: Real = 0.1;

/// The case's collider, and its points if it is a mesh.
fn collider(case: &Case) -> (Collider, Option<Vec<Point>>) {
    let size = case.size_fraction * SIZE;
    match case.shape {
        Shape::Sphere => {
            (Collider::new("/Ball", ColliderShape::Sphere { radius_local: size }).unwrap(), None)
        }
        Shape::String => {
            let string = ColliderShape::Capsule {
                radius_local: STRING_THICKNESS * size,
                half_height_local: SIZE,
                axis: Axis::X,
            };
            (Collider::new("/String", string).unwrap(), None)
        }
        Shape::Box(defect) => {
            let (points, triangles) = box_mesh(size, defect);
            let shape = ColliderShape::Mesh { num_points: points.len(), triangles };
            (Collider::new("/Box", shape).unwrap(), Some(points))
        }
    }
}

fn settings(case: &Case) -> SolverSettings {
    SolverSettings {
        relax: RelaxSettings { iterations: case.iterations, ..RelaxSettings::default() },
        substeps: case.substeps,
        ..SolverSettings::default()
    }
}

/// Run a case on a pool of `threads`: every frame's step, up to the first error.
fn run(case: &Case, threads: usize) -> (Vec<MeshStep>, Option<Error>) {
    run_with(case, &settings(case), threads, &|f| pose(case, f))
}

/// [`run`] with other solver settings and the collider's pose at frame `f` from `pose_at`.
/// The scene is built on the pool too.
fn run_with(
    case: &Case,
    settings: &SolverSettings,
    threads: usize,
    pose_at: &(dyn Fn(usize) -> Affine + Sync),
) -> (Vec<MeshStep>, Option<Error>) {
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
    pool.install(|| {
        let (points, triangles) = defective_sheet(case);
        let topology = topology(case, points.len(), &triangles);
        let mut scene = Scene::new(*settings).unwrap();
        let params = ElasticParams {
            region_radius_world: case.radius_fraction * SIZE,
            recovery_time_seconds: case.recovery_seconds,
            contact_mode: if case.slide { ContactMode::Slide } else { ContactMode::Push },
            intersection_scale: 1.0,
        };
        let elasticity = case.elasticity[..points.len()].to_vec();
        let labels = vec![0; points.len()];
        scene.add_mesh(ElasticMesh::new("/Sheet", topology, elasticity, labels, params).unwrap());
        let (collider, collider_points) = collider(case);
        scene.add_collider(collider);
        let mut steps = Vec::new();
        for f in 0..case.frames {
            let collider_points = std::slice::from_ref(&collider_points);
            match scene.step(1.0 / case.fps, std::slice::from_ref(&points), &[pose_at(f)], collider_points) {
                Ok(mut step) => steps.push(step.remove(0)),
                Err(e) => return (steps, Some(e)),
            }
        }
        (steps, None)
    })
}

/// Whether the collider, where it rests after the lift, is clear of the skin recovering from
/// `step`: no segment from a dented point back to its input point meets its bounding box (so
/// nothing can push the skin out of it).
fn clear_of_skin(case: &Case, points: &[Point], triangles: &[[u32; 3]], step: &MeshStep) -> bool {
    let (mut collider, collider_points) = collider(case);
    collider.set_pose(&pose(case, lift_frame(case)), collider_points.as_deref()).unwrap();
    let (lo, hi) = collider.aabb_world(1e-5);
    let apart = |a: Point, b: Point| (0..3).any(|k| a[k] > hi[k] || b[k] < lo[k]);
    let shown_at = |v: u32| points[v as usize] + shown(step, v);
    // The displaced vertices' paths, and the edges at them as the skin shows them: a collider
    // thinner than the faces (a string) can still lie across such an edge (edge_contact.rs).
    step.displaced_vertices.iter().zip(&step.displacement_world).all(|(&v, d)| {
        let (p, q) = (points[v as usize], points[v as usize] + d);
        apart(p.inf(&q), p.sup(&q))
    }) && triangles.iter().all(|t| {
        (0..3).all(|k| {
            let (a, b) = (t[k], t[(k + 1) % 3]);
            if shown(step, a) == Vector::zeros() && shown(step, b) == Vector::zeros() {
                return true;
            }
            let (p, q) = (shown_at(a), shown_at(b));
            apart(p.inf(&q), p.sup(&q))
        })
    })
}

/// The displacement of `v` in a step (zero where it is not listed).
fn shown(step: &MeshStep, v: u32) -> Vector {
    step.displaced_vertices.binary_search(&v).map_or_else(|_| Vector::zeros(), |k| step.displacement_world[k])
}

/// The most a vertex's displacement grows in a frame, as a share of the collider's motion plus
/// twice the deepest press. Measured over 22,000 cases (`PROPTEST_CASES=20000 cargo test
/// --release`, and 2,000): 0.859 of it (a box with a fin, sliding off); margin 15 %. (The bound
/// was that plus the region radius, up to 10 x the sheet.)
const JUMP_SHARE: Real = 0.859 * 1.15;

/// The invariants of the degenerate suite, for one case.
fn check(case: &Case) -> Result<(), TestCaseError> {
    let (steps, error) = run(case, 2);
    let (points, triangles) = defective_sheet(case);
    if let Some(e) = &error {
        // Only a mesh collider with no area left may stop a run, with a typed one-liner.
        prop_assert!(matches!(case.shape, Shape::Box(MeshDefect::Collapsed)), "unexpected error: {e}");
        prop_assert!(matches!(e, Error::Geometry { .. }), "{e:?}");
        let message = e.to_string();
        prop_assert!(message.starts_with("/Box: ") && !message.contains('\n'), "{message}");
        prop_assert!(steps.is_empty(), "the collider is collapsed from the first frame");
    } else {
        prop_assert!(
            !matches!(case.shape, Shape::Box(MeshDefect::Collapsed)),
            "a collapsed mesh collider is an error"
        );
        prop_assert_eq!(steps.len(), case.frames);
    }
    let limits = settings(case);
    let mut previous_centre = centre(case, 0);
    for (f, s) in steps.iter().enumerate() {
        let now = centre(case, f);
        let motion = (now - previous_centre).norm();
        previous_centre = now;
        prop_assert!(
            s.substeps >= case.substeps && s.substeps <= MAX_SUBSTEPS,
            "frame {f}: {} substeps",
            s.substeps
        );
        prop_assert!(
            s.iterations <= limits.relax.iterations * MAX_CONTACT_ROUNDS * s.substeps,
            "frame {f}: {} iterations for {} substeps of at most {} rounds of {}",
            s.iterations,
            s.substeps,
            MAX_CONTACT_ROUNDS,
            limits.relax.iterations
        );
        for value in [s.max_depth_world, s.max_residual_penetration_world, s.max_displacement_world] {
            prop_assert!(value.is_finite() && value >= 0.0, "frame {f}: {value}");
        }
        prop_assert!(s
            .normals_world
            .iter()
            .chain(&s.input_normals_world)
            .all(|n| n.iter().all(|c| c.is_finite())));
        for (&v, d) in s.displaced_vertices.iter().zip(&s.displacement_world) {
            prop_assert!(d.iter().all(|c| c.is_finite()), "frame {f}: vertex {v} {d:?}");
            prop_assert!(case.elasticity[v as usize] > 0.0, "frame {f}: rigid vertex {v} moved by {d:?}");
            // As in the extremes suite: a share of the collider's motion and the press (a
            // sideways push is at most the depth, then on to the surface); the region only
            // spreads what the contacts push.
            let before = if f == 0 { 0.0 } else { shown(&steps[f - 1], v).norm() };
            let bound = (motion + 2.0 * s.max_depth_world) * JUMP_SHARE + 1e-5;
            prop_assert!(
                d.norm() - before <= bound,
                "frame {f}: vertex {v} jumps {before} -> {}, more than {bound}",
                d.norm()
            );
        }
    }
    // Once the collider is clear of the skin (on a static input), every vertex recovers:
    // its displacement never grows, never turns back, and is gone after the recovery time.
    let lifted = lift_frame(case);
    let recovering = lifted..steps.len().saturating_sub(1);
    if recovering.clone().all(|g| clear_of_skin(case, &points, &triangles, &steps[g])) {
        for g in recovering {
            let (a, b) = (&steps[g], &steps[g + 1]);
            for (&v, d) in b.displaced_vertices.iter().zip(&b.displacement_world) {
                let before = shown(a, v);
                prop_assert!(
                    d.norm() <= before.norm() * (1.0 + 1e-5) + 1e-9,
                    "frame {}: vertex {v} grew while recovering: {before:?} -> {d:?}",
                    g + 1
                );
                prop_assert!(
                    d.dot(&before) >= 0.0,
                    "frame {}: vertex {v} turned back: {before:?} -> {d:?}",
                    g + 1
                );
            }
            // Every contact ended by the end of the lift frame.
            let since_lift = (g + 1 - lifted) as f64 / case.fps as f64;
            if since_lift >= case.recovery_seconds as f64 * 1.001 {
                prop_assert!(!b.moved(), "frame {}: still dented {since_lift} s after the lift", g + 1);
            }
        }
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: std::env::var("PROPTEST_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(128),
        ..ProptestConfig::default()
    })]

    #[test]
    fn degenerate_geometry_stays_finite_bounded_and_recovering(case in case()) {
        check(&case)?;
    }
}

/// Regression: parry's containment test takes points far outside a closed mesh for inside it
/// when the mesh has a zero-area triangle (three distinct, collinear points), so a mesh
/// collider with a sliver dented skin it did not touch. `Collider::set_pose` now leaves such
/// triangles out (they add no surface).
#[test]
fn a_mesh_collider_with_a_zero_area_triangle_does_not_dent_skin_it_does_not_touch() {
    // Two boxes in one mesh, one above the sheet and one below it, so that the sheet is
    // inside the collider's bounding box but outside both boxes; a sliver on the upper box.
    let (upper, mut triangles) = box_mesh(0.2, MeshDefect::DegenerateTriangles);
    let (lower, lower_triangles) = box_mesh(0.05, MeshDefect::None);
    let mut points: Vec<Point> = upper.iter().map(|p| p + Vector::new(0.0, 0.5, 0.0)).collect();
    let offset = points.len() as u32;
    points.extend(lower.iter().map(|p| p + Vector::new(0.0, -0.5, 0.0)));
    triangles.extend(lower_triangles.iter().map(|t| t.map(|v| v + offset)));
    let (topology, sheet) = common::sheet(11, 0.1);
    let k = vec![1.0; sheet.len()];
    let params = ElasticParams {
        region_radius_world: 0.2,
        recovery_time_seconds: 0.5,
        contact_mode: ContactMode::Push,
        intersection_scale: 1.0,
    };
    let mut scene = Scene::new(SolverSettings::default()).unwrap();
    scene.add_mesh(ElasticMesh::new("/Sheet", topology, k, vec![0; sheet.len()], params).unwrap());
    let shape = ColliderShape::Mesh { num_points: points.len(), triangles };
    scene.add_collider(Collider::new("/Prop", shape).unwrap());
    let step = scene
        .step(1.0 / 24.0, std::slice::from_ref(&sheet), &[Affine::identity()], &[Some(points)])
        .unwrap()
        .remove(0);
    assert_eq!(step.contact_vertex_count, 0, "the sheet is outside both boxes");
    assert!(!step.moved(), "max displacement {}", step.max_displacement_world);
}

/// A 9 x 9 sheet (K = 1, region 0.3, recovery 0.25 s, 24 fps) pressed by a collider of size
/// 0.3 (a string 0.03 thick) at `depth` over frames 0 and 1, which then rises straight up by 4 in one frame and rests
/// there until frame 15; every frame's step. With `approach`, the collider comes down on to
/// the sheet over a frame before frame 0, from 0.05 clear of it (that frame is not returned).
fn pressed_then_lifted(orientation: Orientation, shape: Shape, depth: Real, approach: bool) -> Vec<MeshStep> {
    let case = Case {
        n: 9,
        defects: vec![],
        orientation,
        elasticity: vec![1.0; 81 + MAX_DEFECTS],
        radius_fraction: 0.3,
        recovery_seconds: 0.25,
        shape,
        size_fraction: 0.3,
        depth_fraction: depth,
        start: (0.0, 0.0),
        speed_fraction: 0.0,
        fps: 24.0,
        frames: 16,
        slide: false,
        substeps: 1,
        iterations: 64,
    };
    let (points, triangles) = defective_sheet(&case);
    let mut scene = Scene::new(settings(&case)).unwrap();
    let params = ElasticParams {
        region_radius_world: 0.3,
        recovery_time_seconds: 0.25,
        contact_mode: ContactMode::Push,
        intersection_scale: 1.0,
    };
    let k = vec![1.0; points.len()];
    let topology = topology(&case, points.len(), &triangles);
    scene.add_mesh(ElasticMesh::new("/Sheet", topology, k, vec![0; points.len()], params).unwrap());
    let (collider, collider_points) = collider(&case);
    scene.add_collider(collider);
    let first = if approach { -1 } else { 0 };
    let half = half_height(&case) as f64;
    (first..case.frames as i32)
        .map(|f| {
            let y = match f {
                -1 => half + 0.05,
                0 | 1 => half - depth as f64,
                _ => 4.3,
            };
            let pose = Affine::new_translation(&nalgebra::Vector3::new(0.0, y, 0.0));
            let collider_points = std::slice::from_ref(&collider_points);
            scene.step(1.0 / 24.0, std::slice::from_ref(&points), &[pose], collider_points).unwrap().remove(0)
        })
        .skip(usize::from(approach))
        .collect()
}

/// The same press from the front moves no vertex more than twice the depth, and recovers.
#[test]
fn a_touch_in_front_of_the_skin_dents_it_by_the_depth_and_recovers() {
    for shape in [Shape::Sphere, Shape::Box(MeshDefect::None), Shape::String] {
        let steps = pressed_then_lifted(Orientation::Right, shape, 0.01, false);
        assert!(steps[0].max_displacement_world > 0.009, "{shape:?}");
        for (f, s) in steps.iter().enumerate() {
            assert!(
                s.max_displacement_world <= 2.0 * 0.01 + 1e-5,
                "{shape:?} frame {f}: {}",
                s.max_displacement_world
            );
        }
        assert!(!steps[2 + 6].moved(), "{shape:?}: recovered 0.25 s after the lift");
    }
}

/// Regression (issue 5, found by the degenerate properties): where the skin's inverse normal
/// points into the collider (faces wound the other way, `leftHanded` authored by mistake, a
/// single-sided sheet touched from behind), the contact cast along it through the collider,
/// and so did the push-out: a 0.01 touch moved the skin to the far side of a 0.3 ball, 0.59.
/// A new contact now takes the side the collider came from (`contact::contact_side`).
#[test]
fn a_touch_behind_the_skin_does_not_push_it_through_the_collider() {
    for shape in [Shape::Sphere, Shape::Box(MeshDefect::None), Shape::String] {
        let steps = pressed_then_lifted(Orientation::LeftFlipped, shape, 0.01, true);
        let worst = steps[0].max_displacement_world;
        assert!(worst > 0.009, "{shape:?}: the touch dents the skin ({worst})");
        for (f, s) in steps.iter().enumerate() {
            let worst = s.max_displacement_world;
            assert!(
                worst <= 2.0 * 0.01 + 1e-5,
                "{shape:?} frame {f}: a 0.01 touch moves the skin by {worst}"
            );
        }
        assert!(!steps[2 + 6].moved(), "{shape:?}: recovered 0.25 s after the lift");
    }
}

/// Regression, the same cause: the skin pushed to the far side of a collider behind it rode on
/// it as it withdrew (every substep it was inside again and pushed out along its inverse
/// normal, the way the collider goes), and did not recover while the collider rested there:
/// the ball rose by 4 and carried the skin 4.6 with it.
#[test]
fn a_collider_withdrawing_behind_the_skin_does_not_drag_it_along() {
    let steps = pressed_then_lifted(Orientation::LeftFlipped, Shape::Sphere, 0.1, true);
    let pressed = steps[1].max_displacement_world;
    let lifted = steps[2].max_displacement_world;
    assert!(pressed <= 2.0 * 0.1 + 1e-5, "a 0.1 press moves the skin by {pressed}");
    assert!(lifted <= pressed * (1.0 + 1e-5), "the lift carries the skin from {pressed} to {lifted}");
    assert!(!steps[2 + 6].moved(), "recovered 0.25 s after the lift: {}", steps[8].max_displacement_world);
}

/// With nothing to tell which side a collider came from (it is already inside on the first
/// frame), the normal decides, as in the paper: a 0.01 touch from behind then looks exactly
/// like a press from the front 0.59 deep, and is treated as one. The same touch arriving a
/// frame later is not (above). Kept so that the choice is deliberate.
#[test]
fn a_collider_inside_on_the_first_frame_is_taken_to_have_come_from_the_front() {
    let steps = pressed_then_lifted(Orientation::LeftFlipped, Shape::Sphere, 0.01, false);
    let worst = steps[0].max_displacement_world;
    assert!((worst - 0.59).abs() < 0.01, "{worst}");
    let front = pressed_then_lifted(Orientation::Right, Shape::Sphere, 0.01, false);
    assert!(front[0].max_displacement_world < 0.0101, "{}", front[0].max_displacement_world);
}

/// Regression (found by the degenerate properties): a fin's tip inside a box mesh collider,
/// its inverse normal along the diagonal of the box, so that the ray leaves exactly through
/// one of the box's vertical edges. parry's ray cast misses that exit, so the contact falls back
/// to the nearest surface point, 0.07 away (`contact.rs`, `contact_with`, `None =>
/// projected()`); but that point, on the surface, still tests as inside, and the push-out
/// casts along the inverse normal again from there (`push_out.rs`), right across the
/// box: 1.11 for a contact of depth 0.07. A point within `collider::ON_SURFACE` of the surface
/// is now on it, and is not pushed on.
#[test]
fn a_contact_on_the_nearest_surface_point_is_not_pushed_across_the_collider() {
    let mut elasticity = vec![0.0; 25 + MAX_DEFECTS];
    elasticity[25] = 1.0; // the fin's tip, at (-0.375, 0.28, -0.375)
    let case = Case {
        n: 5,
        defects: vec![Defect::Fin { face: 1, height: 0.28252295 }],
        orientation: Orientation::Right,
        elasticity,
        radius_fraction: 0.0,
        recovery_seconds: 0.0,
        shape: Shape::Box(MeshDefect::None),
        size_fraction: 0.44502974,
        depth_fraction: 0.0,
        start: (0.0, 0.0),
        speed_fraction: 0.0,
        fps: 1.0,
        frames: 1,
        slide: false,
        substeps: 1,
        iterations: 1,
    };
    let (steps, error) = run(&case, 1);
    assert!(error.is_none());
    let s = &steps[0];
    assert!(
        s.max_displacement_world <= 2.0 * s.max_depth_world + 1e-5,
        "{} for a depth of {}",
        s.max_displacement_world,
        s.max_depth_world
    );
}

/// Regression: a ray cast into a collider from a point on its surface (a contact exactly
/// tangent to the skin, seen from behind) stopped where it started for a triangle mesh (the
/// face under the point, at 0) and a few 1e-5 in for a capsule (parry's cast), so the skin
/// was left on (or just inside) the surface with a contact of depth 0, and pushed across the
/// collider one substep later. The exit is now where the ray leaves the solid, for every
/// shape, as for the sphere and the box.
#[test]
fn an_exit_cast_from_the_surface_into_a_collider_goes_to_its_far_side() {
    use skintouch::Axis;
    let (box_points, box_triangles) = box_mesh(0.5, MeshDefect::None);
    let shapes = [
        ColliderShape::Sphere { radius_local: 0.5 },
        ColliderShape::Cuboid { half_extents_local: Vector::new(0.5, 0.5, 0.5) },
        ColliderShape::Capsule { radius_local: 0.5, half_height_local: 0.5, axis: Axis::X },
        ColliderShape::Cylinder { radius_local: 0.5, half_height_local: 0.5, axis: Axis::Y },
        ColliderShape::Mesh { num_points: 8, triangles: box_triangles },
    ];
    for shape in shapes {
        let name = format!("{shape:?}");
        let mut collider = Collider::new("/C", shape).unwrap();
        let points = collider.is_mesh().then(|| box_points.clone());
        collider
            .set_pose(&Affine::new_translation(&nalgebra::Vector3::new(0.0, 0.5, 0.0)), points.as_deref())
            .unwrap();
        for inside in [0.0, 1e-7, 1e-5] {
            let p = Point::new(0.0, inside, 0.0);
            assert!(collider.contains_world(&p), "{name}: {p:?} is in it");
            let exit = collider.exit_distance_world(&p, &Vector::y());
            assert!(
                exit.is_some_and(|t| (t - (1.0 - inside)).abs() < 1e-4),
                "{name}: from {inside} in: {exit:?}"
            );
        }
    }
}

/// Regression (found by the degenerate properties; the same before the collider fixes): a
/// contact puts a vertex on the collider's surface, where f32 rounding can leave it a hair
/// outside though the containment test still says inside. The cast "on along the inverse
/// normal to the surface" (`contact.rs`, `contact_with`, `rest`) and the push-out (`elastic_mesh.rs`,
/// `push_out`) then start outside: they miss the face the vertex is on and hit whatever part
/// of the collider is further along the ray (here a fin below a box; in a real shot another
/// part of a non-convex prop), and move the vertex there: 0.71 for a press of 0.033. Neither
/// casts from a point on the surface now, and a push that leaves the collider first ends there.
#[test]
fn a_vertex_on_the_surface_is_not_pushed_on_to_another_part_of_the_collider() {
    let mut elasticity = vec![0.0; 36 + MAX_DEFECTS];
    elasticity[5] = 1.0; // the corner (0.5, 0, -0.5), its normal tilted by a fin below the sheet
    let case = Case {
        n: 6,
        defects: vec![Defect::Fin { face: 9, height: -0.19679435 }],
        orientation: Orientation::Right,
        elasticity,
        radius_fraction: 0.0,
        recovery_seconds: 0.0,
        shape: Shape::Box(MeshDefect::Fin),
        size_fraction: 0.7861425,
        depth_fraction: 0.033132378,
        start: (0.0, 0.0),
        speed_fraction: 0.0,
        fps: 1.0,
        frames: 1,
        slide: false,
        substeps: 1,
        iterations: 1,
    };
    let (steps, error) = run(&case, 1);
    assert!(error.is_none());
    let s = &steps[0];
    assert!(
        s.max_displacement_world <= 2.0 * s.max_depth_world + 1e-5,
        "{} for a depth of {}",
        s.max_displacement_world,
        s.max_depth_world
    );
}

/// Regression: an edge contact (edge_contact.rs) first gave each end its own shown dent plus
/// the push. At an edge whose other end is rigid, pinned against a tangent box, the push came
/// again every substep and the elastic end ran away (1.8 to 190 in one frame). Both ends now
/// take the displacement from the input at the contact point (the dent shown there plus the
/// push), which each substep shrinks by the rigid end's share, and never more than the
/// collider is deep below the input there.
#[test]
fn an_edge_pinned_by_a_rigid_end_against_a_tangent_box_does_not_run_away() {
    let mut elasticity = vec![0.0; 14];
    elasticity[5] = 1.0;
    let case = Case {
        n: 3,
        defects: vec![Defect::Collinear { face: 0, corner: 0, on_row: false }],
        orientation: Orientation::LeftFlipped,
        elasticity,
        radius_fraction: 0.01,
        recovery_seconds: 0.26371488,
        shape: Shape::Box(MeshDefect::None),
        size_fraction: 0.89576316,
        depth_fraction: 0.0,
        start: (0.0, 0.0),
        speed_fraction: 0.0,
        fps: 12.0,
        frames: 3,
        slide: false,
        substeps: 1,
        iterations: 1,
    };
    check(&case).unwrap();
}

/// Regression (the degenerate properties, 20,000 cases): a box tangent to a sheet with a fin
/// slides along it; at the second frame its velocity jumps from none to its slide, and the
/// one elastic vertex was pushed right through the box (1.47).
#[test]
fn a_tangent_box_that_starts_to_slide_over_a_fin_does_not_push_through() {
    let mut elasticity = vec![0.0; 21];
    elasticity[9] = 1.0;
    let case = Case {
        n: 4,
        defects: vec![Defect::Fin { face: 6610712227162965242, height: 0.18301894 }],
        orientation: Orientation::Right,
        elasticity,
        radius_fraction: 0.0,
        recovery_seconds: 0.0,
        shape: Shape::Box(MeshDefect::None),
        size_fraction: 0.7359018,
        depth_fraction: 0.0,
        start: (0.4291454, -0.04542495),
        speed_fraction: 0.07711241,
        fps: 27.5222,
        frames: 3,
        slide: false,
        substeps: 1,
        iterations: 1,
    };
    check(&case).unwrap();
}

/// 1 and 2 threads give the same bits on a defective sheet big enough that every parallel
/// loop of a step is split (the property's sheets are far too small for any of them): 129 x
/// 129 points (1 x 1, `leftHanded` with its faces reversed), a zero-area triangle on a new
/// midpoint, a hole, a crack, a fin and a flipped face under a box mesh collider given as a
/// triangle soup (0.1 half size), pressed 0.03 and sliding 0.02, then lifted just clear; K =
/// 0.5 at every seventh point and 0 at every eleventh, region 0.45.
#[test]
fn one_and_two_threads_give_the_same_bits_where_every_parallel_loop_splits() {
    let n = 129;
    let face = |i: usize, j: usize| 2 * (j * (n - 1) + i); // the cell's first triangle
    let case = Case {
        n,
        defects: vec![
            Defect::Collinear { face: face(64, 64), corner: 0, on_row: false },
            Defect::RepeatedIndex { face: face(60, 66) + 1, replace: true },
            Defect::Duplicate { face: face(62, 62), rewire: true },
            Defect::Fin { face: face(68, 64), height: -0.05 },
            Defect::Flip { face: face(65, 63) },
        ],
        orientation: Orientation::LeftReversed,
        elasticity: (0..n * n + MAX_DEFECTS)
            .map(|v| {
                if v % 11 == 0 {
                    0.0
                } else if v % 7 == 0 {
                    0.5
                } else {
                    1.0
                }
            })
            .collect(),
        radius_fraction: 0.45,
        recovery_seconds: 0.1,
        shape: Shape::Box(MeshDefect::Soup),
        size_fraction: 0.1,
        depth_fraction: 0.03,
        start: (0.0, 0.0),
        speed_fraction: 0.02,
        fps: 24.0,
        frames: 3,
        slide: false,
        substeps: 1,
        iterations: 8,
    };
    let settings = SolverSettings {
        relax: RelaxSettings { iterations: case.iterations, ..RelaxSettings::default() },
        substeps: 1,
        substep_length_fraction: 1.0,
        subdivision_levels: 0,
    };
    // Pressed at frames 0 and 1, then lifted just clear of the sheet (few substeps).
    let pose_at = |f: usize| {
        let c = centre(&case, f.min(1));
        let y = if f < 2 { c.y } else { c.y + 0.05 };
        Affine::new_translation(&nalgebra::Vector3::new(c.x as f64, y as f64, c.z as f64))
    };
    let (one, error) = run_with(&case, &settings, 1, &pose_at);
    assert!(error.is_none(), "{error:?}");
    let (two, error) = run_with(&case, &settings, 2, &pose_at);
    assert!(error.is_none(), "{error:?}");
    common::par::assert_same_bits(&one, &two);
    use common::par::{assert_splits, SPLIT_MEMBERS, SPLIT_POINTS, SPLIT_SPARSE};
    assert_splits("the sheet's points", defective_sheet(&case).0.len(), SPLIT_POINTS);
    for (f, s) in two.iter().enumerate() {
        assert_splits(&format!("frame {f}: displaced vertices"), s.displaced_vertices.len(), SPLIT_SPARSE);
        assert_splits(&format!("frame {f}: candidates"), s.candidate_count, SPLIT_SPARSE);
    }
    // On the first frame nothing recovers: every displaced vertex is a soft region vertex,
    // and those not in contact are members of the spring system.
    let first = &two[0];
    assert_splits(
        "spring members",
        first.displaced_vertices.len() - first.contact_vertex_count,
        SPLIT_MEMBERS,
    );
}
