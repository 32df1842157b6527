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

// ---------------------------------------------------------------------------------------------
// Deep presses (issue 20, item 9): two palm-sized bodies pressed into each other.

use skintouch::{Collider, ColliderShape, Topology};

/// A palm-sized flattened ellipsoid: 30 mm thick along X, 90 x 80 mm across, in metres.
const PALM: [Real; 3] = [0.015, 0.045, 0.040];

/// One body of a deep press: its topology, rest points (about the origin), elasticity and
/// which way it is pressed (+1: moves to +X).
struct Body {
    topology: Topology,
    rest: Vec<Point>,
    k: Real,
    towards: Real,
}

fn body(rings: usize, segments: usize, radii: [Real; 3], k: Real, towards: Real) -> Body {
    let (topology, rest) =
        common::ellipsoid(rings, segments, Vector::new(radii[0], radii[1], radii[2]), Point::origin());
    Body { topology, rest, k, towards }
}

fn deep_params() -> ElasticParams {
    ElasticParams {
        region_radius_world: 0.012,
        recovery_time_seconds: 0.5,
        contact_mode: ContactMode::Push,
        intersection_scale: 1.0,
    }
}

/// What a deep press leaves: each body's last step, its input and dented points.
struct Pressed {
    steps: Vec<MeshStep>,
    inputs: Vec<Vec<Point>>,
    dented: Vec<Vec<Point>>,
}

/// Press `bodies[0]` (its +X side) into `bodies[1]` (its -X side) so that their X extremes
/// overlap by `overlap` at the last of `frames` frames, both moving towards each other by half
/// of it, from just touching at frame 0.
fn press_deep(bodies: &[Body; 2], overlap: Real, frames: usize, settings: SolverSettings) -> Pressed {
    let mut scene = Scene::new(settings).unwrap();
    for (m, b) in bodies.iter().enumerate() {
        let n = b.rest.len();
        let name = ["/A", "/B"][m];
        let mesh =
            ElasticMesh::new(name, b.topology.clone(), vec![b.k; n], vec![0; n], deep_params()).unwrap();
        scene.add_mesh(mesh);
    }
    for m in 0..2 {
        scene.add_body_collider(m).unwrap();
    }
    let extreme = |b: &Body| b.rest.iter().map(|p| p.x * b.towards).fold(Real::MIN, Real::max);
    let mut steps = Vec::new();
    let mut inputs = Vec::new();
    for f in 0..=frames {
        let now = overlap * f as Real / frames as Real;
        inputs = bodies
            .iter()
            .map(|b| {
                // The extreme towards the other body at x = towards * now / 2.
                let shift = b.towards * (now / 2.0 - extreme(b));
                b.rest.iter().map(|p| p + Vector::new(shift, 0.0, 0.0)).collect::<Vec<_>>()
            })
            .collect();
        steps = scene.step(1.0 / 24.0, &inputs, &[Affine::identity(); 2], &[None, None]).unwrap();
    }
    let dented = steps.iter().zip(&inputs).map(|(s, i)| s.points_world(i)).collect();
    Pressed { steps, inputs, dented }
}

/// A solid from a closed mesh's points, to measure against.
fn solid(topology: &Topology, points: &[Point]) -> Collider {
    let shape = ColliderShape::Mesh { num_points: points.len(), triangles: topology.triangles.clone() };
    let mut c = Collider::new("/measure", shape).unwrap();
    c.set_pose(&Affine::identity(), Some(points)).unwrap();
    c
}

/// Signed distance of `p` to the surface of `solid`: negative inside.
fn signed_distance(solid: &Collider, p: &Point) -> Real {
    let d = (solid.project_to_surface_world(p) - p).norm();
    if solid.contains_world(p) {
        -d
    } else {
        d
    }
}

/// How two dented bodies meet: for each vertex of either whose input is inside the other's
/// input (the contact), the signed distance of its dented point to the other's dented surface.
/// Returns (median of those, the most negative, count).
fn meeting(bodies: &[Body; 2], pressed: &Pressed) -> (Real, Real, usize) {
    let mut gaps = Vec::new();
    for (a, b) in [(0, 1), (1, 0)] {
        let input_b = solid(&bodies[b].topology, &pressed.inputs[b]);
        let dented_b = solid(&bodies[b].topology, &pressed.dented[b]);
        for (p, q) in pressed.inputs[a].iter().zip(&pressed.dented[a]) {
            if input_b.contains_world(p) {
                gaps.push(signed_distance(&dented_b, q));
            }
        }
    }
    gaps.sort_by(|x, y| x.total_cmp(y));
    let median = if gaps.is_empty() { Real::NAN } else { gaps[gaps.len() / 2] };
    (median, gaps.first().copied().unwrap_or(0.0), gaps.len())
}

/// The deepest a vertex of either dented body is inside the other's dented surface.
fn deepest_inside(bodies: &[Body; 2], pressed: &Pressed) -> Real {
    let mut worst: Real = 0.0;
    for (a, b) in [(0, 1), (1, 0)] {
        let dented_b = solid(&bodies[b].topology, &pressed.dented[b]);
        for q in &pressed.dented[a] {
            worst = worst.max(dented_b.penetration_world(q));
        }
    }
    worst
}

/// How far each body's surface moved along the press at the axis (the dent there): its
/// displaced extreme towards the other versus its input's.
fn axis_dent(b: &Body, input: &[Point], dented: &[Point]) -> Real {
    let extreme = |pts: &[Point]| pts.iter().map(|p| p.x * b.towards).fold(Real::MIN, Real::max);
    extreme(input) - extreme(dented)
}

fn print_figures(label: &str, bodies: &[Body; 2], pressed: &Pressed, overlap: Real) {
    let (median, most_inside, count) = meeting(bodies, pressed);
    println!(
        "{label}: overlap {:.2} mm | dents {:.2} / {:.2} mm (axis {:.2} / {:.2}) | reported depth {:.2} / {:.2} mm | \
         gap median {:.2} mm, most inside {:.2} mm over {count} contact vertices | deepest inside {:.2} mm",
        overlap * 1e3,
        pressed.steps[0].max_displacement_world * 1e3,
        pressed.steps[1].max_displacement_world * 1e3,
        axis_dent(&bodies[0], &pressed.inputs[0], &pressed.dented[0]) * 1e3,
        axis_dent(&bodies[1], &pressed.inputs[1], &pressed.dented[1]) * 1e3,
        pressed.steps[0].max_depth_world * 1e3,
        pressed.steps[1].max_depth_world * 1e3,
        median * 1e3,
        most_inside * 1e3,
        deepest_inside(bodies, pressed) * 1e3,
    );
}

/// The pairs of the deep presses: two palms alike but for their tessellation, and two unlike
/// (the second thinner, narrower and longer).
fn palms(k: [Real; 2]) -> [Body; 2] {
    [body(24, 48, PALM, k[0], 1.0), body(20, 40, PALM, k[1], -1.0)]
}

fn unlike_palms(k: [Real; 2]) -> [Body; 2] {
    [body(24, 48, PALM, k[0], 1.0), body(20, 40, [0.012, 0.03, 0.05], k[1], -1.0)]
}

/// How far the faces of one of these meshes stray from a curved surface their vertices lie
/// on: the sagitta `h² / 8R` of their 6 mm edges where the contact surface curves most
/// (R about 30 mm). Vertices of one body on the surface where the two meet can be that far
/// inside the other's faces.
const FACETS_WORLD: Real = 0.15e-3;

/// What every deep press must show: the dents split by `K_i / (K_i + K_j)` of the overlap,
/// the dented surfaces on each other (median signed gap under 5 % of the larger dent, no
/// vertex of one inside the other by more than [`FACETS_WORLD`] and 1 % of the overlap), and the reported depth the
/// overlap of the two input bodies (here the overlap of their X extremes: the deepest line
/// through the overlap, which is along X, on the axis).
fn check_deep(label: &str, bodies: &[Body; 2], overlap: Real) -> std::result::Result<(), String> {
    let pressed = press_deep(bodies, overlap, 8, converged());
    let total = bodies[0].k + bodies[1].k;
    let dents: Vec<Real> = pressed.steps.iter().map(|s| s.max_displacement_world).collect();
    for m in 0..2 {
        let share = bodies[m].k / total;
        if (dents[m] - share * overlap).abs() > 0.02 * overlap {
            return Err(format!("{label}: body {m} dents {dents:?}, {share} of {overlap}"));
        }
        let depth = pressed.steps[m].max_depth_world;
        if (depth - overlap).abs() > 0.01 * overlap {
            return Err(format!("{label}: body {m} reports depth {depth}, the overlap is {overlap}"));
        }
    }
    let (median, _, count) = meeting(bodies, &pressed);
    let largest = dents[0].max(dents[1]);
    if count == 0 || median.abs() > 0.05 * largest {
        return Err(format!("{label}: median gap {median} over {count} contact vertices, dents {dents:?}"));
    }
    let inside = deepest_inside(bodies, &pressed);
    if inside > FACETS_WORLD + 0.01 * overlap {
        return Err(format!("{label}: a vertex is left {inside} inside the other body (overlap {overlap})"));
    }
    Ok(())
}

#[test]
fn equal_elasticities_dent_equally_at_any_overlap() {
    for overlap in [0.002, 0.008, 0.012, 0.016] {
        for (label, bodies) in [("alike", palms([1.0, 1.0])), ("unlike", unlike_palms([1.0, 1.0]))] {
            let pressed = press_deep(&bodies, overlap, 8, converged());
            let (a, b) = (pressed.steps[0].max_displacement_world, pressed.steps[1].max_displacement_world);
            assert!((a - b).abs() <= 0.02 * overlap, "{label} at {overlap}: dents {a} and {b}");
            assert!((a - overlap / 2.0).abs() <= 0.02 * overlap, "{label} at {overlap}: dent {a}");
            if label == "alike" {
                // Where they meet, on the axis: each surface moved half the overlap there.
                let axis: Vec<Real> =
                    (0..2).map(|m| axis_dent(&bodies[m], &pressed.inputs[m], &pressed.dented[m])).collect();
                assert!(
                    axis.iter().all(|d| (d - overlap / 2.0).abs() <= 0.02 * overlap),
                    "{label} at {overlap}: the surfaces moved {axis:?} on the axis"
                );
            }
        }
    }
}

#[test]
fn deep_bodies_end_on_each_other_and_report_the_overlap() {
    for overlap in [0.008, 0.016] {
        check_deep("alike, K 1/1", &palms([1.0, 1.0]), overlap).unwrap();
        check_deep("unlike, K 1/1", &unlike_palms([1.0, 1.0]), overlap).unwrap();
        check_deep("alike, K 1/(1/3)", &palms([1.0, 1.0 / 3.0]), overlap).unwrap();
        check_deep("alike, K (1/4)/1", &palms([0.25, 1.0]), overlap).unwrap();
    }
}

/// The figures of the deep presses (issue 20, item 9):
/// `cargo test --test bodies -- --ignored --nocapture deep_press_figures`.
#[test]
#[ignore]
fn deep_press_figures() {
    for overlap in [0.002, 0.008, 0.016] {
        let pairs = [
            ("alike palms, K 1/1", palms([1.0, 1.0])),
            ("unlike palms, K 1/1", unlike_palms([1.0, 1.0])),
            ("alike palms, K 1/(1/3)", palms([1.0, 1.0 / 3.0])),
        ];
        for (label, bodies) in pairs {
            let pressed = press_deep(&bodies, overlap, 8, converged());
            print_figures(label, &bodies, &pressed, overlap);
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: std::env::var("PROPTEST_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(6),
        ..ProptestConfig::default()
    })]

    /// Any two elasticities and any overlap up to 16 mm of two palm-sized bodies: the dents
    /// split by elasticity, the surfaces meet, the depth reported is the overlap.
    #[test]
    fn deep_presses_share_meet_and_report_the_overlap(
        ka in 0.2 as Real..=1.0,
        kb in 0.2 as Real..=1.0,
        overlap in 0.001 as Real..0.016,
    ) {
        let result = check_deep("palms", &palms([ka, kb]), overlap);
        prop_assert!(result.is_ok(), "K {} and {}: {}", ka, kb, result.unwrap_err());
    }
}
