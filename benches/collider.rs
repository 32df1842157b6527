//! Deforming mesh colliders (criterion): what a pose costs when the points move, refitted
//! against rebuilt, and what queries cost on a refitted tree against a freshly built one.
//! `cargo bench --bench collider`; `make bench` runs it too. It ends with a table of the
//! medians and their ratios, from criterion's own estimates of this run.
//!
//! The mesh: a geodesic sphere of radius 1 with 9,680 or 100,820 triangles.
//! - `pose`: `Collider::set_pose` with points that move a little at every pose (each point
//!   in and out by up to 0.2 %, 16 poses in a loop), with `MeshUpdates::Refit` (the default)
//!   and `MeshUpdates::Rebuild`; and, for reference, what a pose cost before refits (merge the
//!   duplicates, build parry's `TriMesh` with `TriMeshFlags::ORIENTED`).
//! - `query`: `contains_local_point` and `project_local_point` of 10,000 points in the mesh's box
//!   grown by 10 %, at a strongly deformed pose (scaled 1.5 x 0.6 x 1, twisted 1 radian over its
//!   height, bent), on the tree built at the undeformed pose and refitted there, on a tree
//!   built at that pose, and on parry's `TriMesh` at that pose.

use std::hint::black_box;
use std::path::PathBuf;
use std::time::{Duration, SystemTime};

use criterion::Criterion;
use parry3d::query::PointQuery;

use _engine::math::{Affine, Point, Real, Vector};
use _engine::{Collider, ColliderShape, MeshUpdates};
use _engine::{DeformingMesh, Update};

#[path = "../tests/common/closed_meshes.rs"]
mod closed_meshes;

/// The sizes: (name, geodesic frequency); 20·frequency² triangles.
const SIZES: [(&str, usize); 2] = [("10k", 22), ("100k", 71)];
const POSES: usize = 16;
const QUERY_POINTS: usize = 10_000;

/// The points of pose `k` of the loop: each point in and out along its radius by up to 0.2 %.
fn wobbled(points: &[Point], k: usize) -> Vec<Point> {
    points
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let phase = i as Real * 0.618 + std::f32::consts::TAU * k as Real / POSES as Real;
            p * (1.0 + 0.002 * phase.sin())
        })
        .collect()
}

/// Scaled 1.5 x 0.6 x 1, twisted 1 radian per unit of height, bent (y += 0.2 x²).
fn deformed(points: &[Point]) -> Vec<Point> {
    points
        .iter()
        .map(|p| {
            let q = p.coords.component_mul(&Vector::new(1.5, 0.6, 1.0));
            let (sin, cos) = q.y.sin_cos();
            let (x, z) = (cos * q.x - sin * q.z, sin * q.x + cos * q.z);
            Point::new(x, q.y + 0.2 * x * x, z)
        })
        .collect()
}

/// 10,000 points in the box of `points` grown by 10 % of its size (seeded).
fn query_points(points: &[Point]) -> Vec<Point> {
    let (lo, hi) = points.iter().fold((points[0], points[0]), |(lo, hi), p| (lo.inf(p), hi.sup(p)));
    let grow = (hi - lo) * 0.1;
    let (lo, hi) = (lo - grow, hi + grow);
    let mut state: u64 = 0x5EED;
    let mut uniform = || {
        state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (state >> 40) as Real / (1u64 << 24) as Real
    };
    (0..QUERY_POINTS)
        .map(|_| {
            Point::new(
                lo.x + (hi.x - lo.x) * uniform(),
                lo.y + (hi.y - lo.y) * uniform(),
                lo.z + (hi.z - lo.z) * uniform(),
            )
        })
        .collect()
}

fn bench_pose(c: &mut Criterion) {
    for (size, frequency) in SIZES {
        let sphere = closed_meshes::geodesic_sphere(frequency, 1.0);
        let poses: Vec<Vec<Point>> = (0..POSES).map(|k| wobbled(&sphere.points, k)).collect();
        let mut group = c.benchmark_group(format!("collider_pose/{size}"));
        group.sample_size(10).warm_up_time(Duration::from_secs(1)).measurement_time(Duration::from_secs(4));
        for (name, updates) in [("refit", MeshUpdates::Refit), ("rebuild", MeshUpdates::Rebuild)] {
            let shape =
                ColliderShape::Mesh { num_points: sphere.points.len(), triangles: sphere.triangles.clone() };
            let mut collider = Collider::new("/Bench", shape).expect("a collider");
            collider.set_mesh_updates(updates);
            collider.set_pose(&Affine::identity(), Some(&poses[0])).expect("a pose");
            let mut k = 0;
            group.bench_function(name, |b| {
                b.iter(|| {
                    k = (k + 1) % POSES;
                    collider.set_pose(&Affine::identity(), Some(&poses[k])).expect("a pose");
                })
            });
        }
        let mut k = 0;
        group.bench_function("parry_trimesh_before", |b| {
            b.iter(|| {
                k = (k + 1) % POSES;
                black_box(closed_meshes::parry_oriented_trimesh(&poses[k], &sphere.triangles))
            })
        });
        group.finish();
    }
}

fn bench_query(c: &mut Criterion) {
    for (size, frequency) in SIZES {
        let sphere = closed_meshes::geodesic_sphere(frequency, 1.0);
        let target = deformed(&sphere.points);
        let mut refitted = DeformingMesh::new("/Bench", &sphere.points, &sphere.triangles).expect("a mesh");
        // Refitted in 16 steps, as a collider following an animation would be.
        for step in 1..=16 {
            let s = step as Real / 16.0;
            let points: Vec<Point> =
                sphere.points.iter().zip(&target).map(|(p, q)| p + (q - p) * s).collect();
            assert_eq!(refitted.update_points("/Bench", &points).expect("a pose"), Update::Refit);
        }
        let fresh = DeformingMesh::new("/Bench", &target, &sphere.triangles).expect("a mesh");
        let parry = closed_meshes::parry_oriented_trimesh(&target, &sphere.triangles);
        let points = query_points(&target);
        let mut group = c.benchmark_group(format!("collider_query/{size}"));
        group.sample_size(10).warm_up_time(Duration::from_secs(1)).measurement_time(Duration::from_secs(4));
        for (name, mesh) in [("refitted_tree", &refitted), ("fresh_tree", &fresh)] {
            group.bench_function(name, |b| {
                b.iter(|| {
                    let mut inside = 0usize;
                    let mut distance = 0.0;
                    for p in &points {
                        inside += mesh.contains_local_point(p) as usize;
                        distance += (mesh.project_local_point(p).point_local - p).norm();
                    }
                    black_box((inside, distance))
                })
            });
        }
        group.bench_function("parry_trimesh", |b| {
            b.iter(|| {
                let mut inside = 0usize;
                let mut distance = 0.0;
                for p in &points {
                    inside += parry.contains_local_point(p) as usize;
                    distance += (parry.project_local_point(p, false).point - p).norm();
                }
                black_box((inside, distance))
            })
        });
        group.finish();
    }
}

/// Where criterion keeps its estimates: `$CRITERION_HOME`, `$CARGO_TARGET_DIR/criterion`, or
/// `target/criterion` (cargo runs benches from the package root).
fn criterion_dir() -> PathBuf {
    std::env::var_os("CRITERION_HOME").map(PathBuf::from).unwrap_or_else(|| {
        std::env::var_os("CARGO_TARGET_DIR")
            .map_or_else(|| PathBuf::from("target"), PathBuf::from)
            .join("criterion")
    })
}

/// The median (ns) criterion estimated for `group/function` in this run (written since
/// `started`), from its `new/estimates.json`.
fn median_ns(group: &str, function: &str, started: SystemTime) -> Option<f64> {
    let path = criterion_dir().join(group.replace('/', "_")).join(function).join("new/estimates.json");
    if std::fs::metadata(&path).and_then(|m| m.modified()).ok()? < started {
        return None;
    }
    let text = std::fs::read_to_string(path).ok()?;
    let after = &text[text.find("\"median\"")?..];
    let value = &after[after.find("\"point_estimate\":")? + "\"point_estimate\":".len()..];
    value[..value.find([',', '}'])?].trim().parse().ok()
}

fn print_medians(started: SystemTime) {
    println!("\nmedians of this run (criterion's estimates):");
    for (size, _) in SIZES {
        let pose = format!("collider_pose/{size}");
        let query = format!("collider_query/{size}");
        let ms = |group: &str, f: &str| median_ns(group, f, started).map(|ns| ns / 1e6);
        if let (Some(refit), Some(rebuild), Some(before)) =
            (ms(&pose, "refit"), ms(&pose, "rebuild"), ms(&pose, "parry_trimesh_before"))
        {
            println!(
                "  pose {size:>4}:  refit {refit:8.3} ms   rebuild {rebuild:8.3} ms   refit/rebuild {:.3}   (parry TriMesh build, before: {before:.3} ms, refit/that {:.3})",
                refit / rebuild,
                refit / before
            );
        }
        if let (Some(refitted), Some(fresh), Some(parry)) =
            (ms(&query, "refitted_tree"), ms(&query, "fresh_tree"), ms(&query, "parry_trimesh"))
        {
            println!(
                "  query {size:>4}: refitted tree {refitted:8.3} ms   fresh tree {fresh:8.3} ms   refitted/fresh {:.3}   (parry TriMesh {parry:.3} ms)",
                refitted / fresh
            );
        }
    }
}

fn main() {
    let started = SystemTime::now();
    let mut c = Criterion::default().configure_from_args();
    bench_pose(&mut c);
    bench_query(&mut c);
    c.final_summary();
    print_medians(started);
}
