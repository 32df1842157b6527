//! A collider's contacts between substeps (`peaks.rs`): a ball sliding over a sheet leaves the
//! dent a fine-stepped run leaves, though each substep sees it at one place.

extern crate _engine as skintouch;

mod common;

use skintouch::math::{Affine, Point, Real, Vector};
use skintouch::ContactMode;
use skintouch::RelaxSettings;
use skintouch::{Collider, ColliderShape};
use skintouch::{ElasticMesh, ElasticParams, Scene, SolverSettings};

const BALL_RADIUS: Real = 0.03;
const DEPTH: Real = 0.008;

fn translation(x: f64, y: f64, z: f64) -> Affine {
    Affine::new_translation(&nalgebra::Vector3::new(x, y, z))
}

/// Each vertex's displacement once a ball, pressed `DEPTH` into a sheet, has slid 0.4 units
/// over it in four frames, with substeps of `fraction` of the region radius; and where the
/// vertices are.
fn slide(fraction: Real) -> (Vec<Vector>, Vec<Point>, u32) {
    let (topology, points) = common::sheet(101, 0.004);
    let settings = SolverSettings {
        relax: RelaxSettings { iterations: 4000, tolerance: 1e-7 },
        substeps: 1,
        substep_length_fraction: fraction,
        subdivision_levels: 0,
    };
    let mut scene = Scene::new(settings).unwrap();
    let params = ElasticParams {
        region_radius_world: 0.05,
        recovery_time_seconds: 0.5,
        contact_mode: ContactMode::Push,
        intersection_scale: 1.0,
    };
    let n = points.len();
    scene.add_mesh(ElasticMesh::new("/Sheet", topology, vec![1.0; n], vec![0; n], params).unwrap());
    scene.add_collider(Collider::new("/Ball", ColliderShape::Sphere { radius_local: BALL_RADIUS }).unwrap());
    let y = (BALL_RADIUS - DEPTH) as f64;
    let mut last = None;
    let mut substeps = 0;
    for frame in 0..=6 {
        let x = -0.15 + 0.05 * frame as f64;
        let step = scene.step(1.0 / 24.0, std::slice::from_ref(&points), &[translation(x, y, 0.0)], &[None]);
        let step = step.unwrap().remove(0);
        substeps = substeps.max(step.substeps);
        last = Some(step);
    }
    let moved = last.unwrap().points_world(&points);
    (moved.iter().zip(&points).map(|(p, q)| p - q).collect(), points, substeps)
}

#[test]
fn a_sliding_ball_leaves_the_dent_of_fine_substeps() {
    let (coarse, points, coarse_substeps) = slide(0.25);
    let (fine, _, fine_substeps) = slide(0.02);
    assert!(coarse_substeps <= 6 && fine_substeps >= 50, "{coarse_substeps}, {fine_substeps}");
    let largest = fine.iter().map(|d| d.norm()).fold(0.0, Real::max);
    assert!(largest > 0.5 * DEPTH, "the sheet is dented: {largest}");
    // Along the track the ball has passed over: not where it started (x = -0.15) or is now
    // (0.15, and its response reaches 0.08).
    let mut worst: (Real, Point) = (0.0, Point::origin());
    let mut checked = 0;
    for ((c, f), p) in coarse.iter().zip(&fine).zip(&points) {
        if p.x.abs() < 0.07 && p.z.abs() < 0.04 {
            let error = (c - f).norm() / largest;
            if error > worst.0 {
                worst = (error, *p);
            }
            checked += 1;
        }
    }
    assert!(checked > 100, "{checked}");
    // 4.8 % (at the contact's edge, where the springs' response between substeps is not
    // sampled); 10.5 % on the track's middle without the peaks (PEAK_SAMPLES = 1).
    assert!(worst.0 < 0.06, "{:.2} % of the dent at {:?}", 100.0 * worst.0, worst.1);
}
