//! A collider thinner than the faces (issue 5; `edge_contact.rs`): a string pressed into a
//! coarse sheet between its vertices, and deeper than it is thick, still dents it.

extern crate _engine as skintouch;

mod common;

use skintouch::math::{Affine, Real, Vector};
use skintouch::ColorParams;
use skintouch::ContactMode;
use skintouch::RelaxSettings;
use skintouch::{Axis, Collider, ColliderShape};
use skintouch::{ElasticMesh, ElasticParams, MeshStep, Scene, SolverSettings};

/// The sheet: 11 x 11 points 0.1 apart in the XZ plane, normal +Y.
const SPACING: Real = 0.1;
/// The string: a capsule along X, this thick, lying between the rows z = 0 and z = 0.1.
const RADIUS: Real = 0.01;
const STRING_Z: Real = 0.05;

/// Every frame's step of the sheet (K = 1, region radius `region`) under the string, whose
/// axis is at height `heights[f]` on frame `f` (24 fps).
fn run(heights: &[Real], region: Real) -> Vec<MeshStep> {
    run_at(heights, region, STRING_Z)
}

/// [`run`] with the string's axis at `z`.
fn run_at(heights: &[Real], region: Real, z: Real) -> Vec<MeshStep> {
    let (topology, points) = common::sheet(11, SPACING);
    let n = points.len();
    let params = ElasticParams {
        region_radius_world: region,
        recovery_time_seconds: 0.25,
        contact_mode: ContactMode::Push,
        intersection_scale: 1.0,
    };
    let mut scene = Scene::new(SolverSettings::default()).unwrap();
    scene.add_mesh(ElasticMesh::new("/Skin", topology, vec![1.0; n], vec![0; n], params).unwrap());
    let string = ColliderShape::Capsule { radius_local: RADIUS, half_height_local: 0.3, axis: Axis::X };
    scene.add_collider(Collider::new("/String", string).unwrap());
    heights
        .iter()
        .map(|&y| {
            let pose = Affine::new_translation(&nalgebra::Vector3::new(0.0, y as f64, z as f64));
            scene.step(1.0 / 24.0, std::slice::from_ref(&points), &[pose], &[None]).unwrap().remove(0)
        })
        .collect()
}

/// The displacement of the point at grid (i, j) (x = (i - 5)·0.1, z = (j - 5)·0.1).
fn at(step: &MeshStep, i: usize, j: usize) -> Vector {
    let v = (j * 11 + i) as u32;
    step.displaced_vertices.binary_search(&v).map_or_else(|_| Vector::zeros(), |k| step.displacement_world[k])
}

/// Heights of the string's axis: from a hair above the sheet down to `deepest` over 8
/// frames, held 4, then lifted clear in one frame and left for 12.
fn press(deepest: Real) -> Vec<Real> {
    let mut heights: Vec<Real> =
        (0..=8).map(|f| RADIUS + 0.001 + (deepest - RADIUS - 0.001) * f as Real / 8.0).collect();
    heights.extend([deepest; 4]);
    heights.extend([0.5; 12]);
    heights
}

#[test]
fn a_string_between_vertices_dents_the_rows_beside_it_to_its_far_side() {
    // The string's axis goes to 0.005 below the sheet: it never reaches a vertex.
    let steps = run(&press(-0.005), 0.15);
    let held = &steps[12];
    assert!(held.contact_vertex_count > 0, "the string is seen");
    // Both rows beside it (z = 0 and z = 0.1) go down to the string's underside, -0.015.
    for j in [5, 6] {
        let d = at(held, 5, j);
        assert!((d.y + 0.015).abs() < 1e-3, "row {j}: {d:?}");
        assert!(d.x.abs() < 1e-3 && d.z.abs() < 1e-3, "pushed straight down: {d:?}");
    }
    // The region spreads it, less further away.
    let beside = at(held, 5, 7).y;
    assert!(beside < -1e-4 && beside > -0.015, "{beside}");
    // Lifted, it recovers to the input.
    assert!(!steps.last().unwrap().moved());
}

#[test]
fn a_string_deeper_than_it_is_thick_stays_wrapped_in_the_skin() {
    // Its axis goes to 0.05 below the sheet, 2.5 times its thickness: below the input surface
    // altogether, where no vertex or input edge is inside it.
    let steps = run(&press(-0.05), 0.15);
    for (f, step) in steps.iter().enumerate().take(13).skip(4) {
        let deepest = steps_height(f, -0.05) - RADIUS;
        let d = at(step, 5, 5).y.min(at(step, 5, 6).y);
        assert!(d < 0.0 && (d - deepest).abs() < 0.003, "frame {f}: {d} against the string at {deepest}");
        assert!(step.contact_vertex_count > 0, "frame {f}: contact held, the colour timers run");
    }
    let held = &steps[12];
    // No dented edge is crossed by the string: the skin passes under it.
    for i in 0..11 {
        let (a, b) = (at(held, i, 5).y, at(held, i, 6).y);
        let mid = 0.5 * (a + b);
        let x = (i as Real - 5.0) * SPACING;
        if x.abs() < 0.3 {
            assert!(mid <= -0.05 - RADIUS + 1e-3, "column {i}: the edge is at {mid}");
        }
    }
    assert!(!steps.last().unwrap().moved(), "it recovers");
}

#[test]
fn a_string_along_a_row_of_vertices_deeper_than_it_is_thick_stays_wrapped_too() {
    // Over the row z = 0: vertex contacts while it is shallower than it is thick, then the
    // dented edges beside them.
    let steps = run_at(&press(-0.05), 0.15, 0.0);
    for (f, step) in steps.iter().enumerate().take(13).skip(2) {
        let deepest = steps_height(f, -0.05) - RADIUS;
        let d = at(step, 5, 5).y;
        assert!((d - deepest).abs() < 0.003, "frame {f}: {d} against the string at {deepest}");
        assert!(step.contact_vertex_count > 0, "frame {f}");
    }
    assert!(!steps.last().unwrap().moved(), "it recovers");
}

/// The string's height on frame `f` of [`press`]`(deepest)`.
fn steps_height(f: usize, deepest: Real) -> Real {
    press(deepest)[f]
}

/// A 129 x 129 sheet (1 x 1, K = 1, region 0.3, with colour) under a string thinner than its
/// faces (0.006 across, faces 1/128 = 0.0078) along X across the whole sheet, between two
/// rows, its axis 0.002, 0.004 and 0.006 below the sheet on frames 0 to 2: run on a pool of
/// `threads`, the number of points and every frame's step. Big enough that every parallel
/// loop of a step is split, the edge contacts' included.
fn split_string(threads: usize) -> (usize, Vec<MeshStep>) {
    let n = 129;
    let h = 1.0 / (n - 1) as Real;
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
    pool.install(|| {
        let (topology, points) = common::sheet(n, h);
        let params = ElasticParams {
            region_radius_world: 0.3,
            recovery_time_seconds: 0.25,
            contact_mode: ContactMode::Push,
            intersection_scale: 1.0,
        };
        let settings = SolverSettings {
            relax: RelaxSettings { iterations: 8, tolerance: 1e-5 },
            substeps: 1,
            substep_length_fraction: 1.0,
            subdivision_levels: 0,
        };
        let mut scene = Scene::new(settings).unwrap();
        let mut mesh = ElasticMesh::new("/Skin", topology, vec![1.0; n * n], vec![0; n * n], params).unwrap();
        mesh.set_color(ColorParams {
            contact_radius_world: 0.02,
            surround_radius_world: 0.1,
            peak_depth_world: 0.005,
            hold_seconds: 0.1,
            fade_seconds: 0.1,
            return_seconds: 0.1,
        })
        .unwrap();
        scene.add_mesh(mesh);
        let string = ColliderShape::Capsule { radius_local: 0.003, half_height_local: 0.6, axis: Axis::X };
        scene.add_collider(Collider::new("/String", string).unwrap());
        let steps = (0..3)
            .map(|f| {
                let y = -0.002 * (f + 1) as f64;
                let pose = Affine::new_translation(&nalgebra::Vector3::new(0.0, y, h as f64 / 2.0));
                scene.step(1.0 / 24.0, std::slice::from_ref(&points), &[pose], &[None]).unwrap().remove(0)
            })
            .collect();
        (points.len(), steps)
    })
}

#[test]
fn edge_contacts_are_the_same_with_one_and_two_threads() {
    let (points, one) = split_string(1);
    let (_, two) = split_string(2);
    common::par::assert_same_bits(&one, &two);
    use common::par::{assert_splits, SPLIT_MEMBERS, SPLIT_POINTS, SPLIT_SPARSE};
    assert_splits("the sheet's points", points, SPLIT_POINTS);
    for (f, s) in two.iter().enumerate() {
        // The edge contacts (and the vertex contacts and peaks) run over the candidates.
        assert_splits(&format!("frame {f}: candidates"), s.candidate_count, SPLIT_SPARSE);
        assert_splits(&format!("frame {f}: displaced vertices"), s.displaced_vertices.len(), SPLIT_SPARSE);
        assert!(s.contact_vertex_count > 0 && s.colored(), "frame {f}: the string is seen");
    }
    let first = &two[0];
    assert_splits(
        "spring members",
        first.displaced_vertices.len() - first.contact_vertex_count,
        SPLIT_MEMBERS,
    );
}
