//! Seams: a sheet split along a UV seam (its middle column of points duplicated, each half
//! using its own copies) is one surface to the engine once welded (weld.rs): the dent
//! spreads across the seam, the copies stay together, and the result is the unsplit sheet's.

extern crate _engine as skintouch;

mod common;

use skintouch::math::{Affine, Point, Real};
use skintouch::{coincident_points, Collider, ColliderShape, ContactMode, Weld};
use skintouch::{ElasticMesh, ElasticParams, MeshStep, RelaxSettings, Scene, SolverSettings, Topology};

const N: usize = 21;
const H: Real = 0.05;
const SEAM: usize = N / 2;

fn params() -> ElasticParams {
    ElasticParams {
        region_radius_world: 0.3,
        recovery_time_seconds: 0.5,
        contact_mode: ContactMode::Push,
        intersection_scale: 1.0,
    }
}

fn settings() -> SolverSettings {
    SolverSettings {
        relax: RelaxSettings { iterations: 2000, tolerance: 1e-7 },
        substeps: 1,
        substep_length_fraction: 0.0,
        subdivision_levels: 0,
    }
}

/// The sheet of `common::sheet(N, H)` as quads, with the points of column `SEAM` duplicated
/// (appended after the others) and used by the quads right of the seam: (counts, indices,
/// points, for each point its point in the unsplit sheet).
fn split_sheet() -> (Vec<i32>, Vec<i32>, Vec<Point>, Vec<usize>) {
    let (_, mut points) = common::sheet(N, H);
    let mut original: Vec<usize> = (0..points.len()).collect();
    let mut copy_of_seam = [0usize; N];
    for (j, copy) in copy_of_seam.iter_mut().enumerate() {
        *copy = points.len();
        points.push(points[j * N + SEAM]);
        original.push(j * N + SEAM);
    }
    let index = |i: usize, j: usize, right: bool| -> i32 {
        if right && i == SEAM {
            copy_of_seam[j] as i32
        } else {
            (j * N + i) as i32
        }
    };
    let (mut counts, mut indices) = (Vec::new(), Vec::new());
    for j in 0..N - 1 {
        for i in 0..N - 1 {
            let right = i >= SEAM;
            counts.push(4);
            // Wound so that the normal is +Y, as common::sheet's triangles.
            indices.extend([
                index(i, j, right),
                index(i, j + 1, right),
                index(i + 1, j + 1, right),
                index(i + 1, j, right),
            ]);
        }
    }
    (counts, indices, points, original)
}

fn run(mesh: ElasticMesh, points: &[Point]) -> MeshStep {
    let mut scene = Scene::new(settings()).unwrap();
    scene.add_mesh(mesh);
    scene.add_collider(Collider::new("/Ball", ColliderShape::Sphere { radius_local: 0.2 }).unwrap());
    // 2 cm deep, its contact mostly left of the seam and across it.
    let ball = Affine::new_translation(&nalgebra::Vector3::new(-0.06, 0.18, 0.0));
    scene.step(1.0 / 24.0, std::slice::from_ref(&points.to_vec()), &[ball], &[None]).unwrap().remove(0)
}

#[test]
fn a_welded_seam_dents_as_one_surface() {
    let (counts, indices, points, original) = split_sheet();
    let first = coincident_points("/Split", &points, None).unwrap();
    let weld = Weld::from_first_copies("/Split", &first).unwrap().expect("the seam copies coincide");
    assert_eq!(weld.num_vertices(), N * N);
    let (welded_counts, welded_indices) = weld.weld_faces(&counts, &indices);
    let topology = Topology::from_polygons("/Split", &welded_counts, &welded_indices, N * N, false).unwrap();
    let n = points.len();
    let mesh = ElasticMesh::welded("/Split", topology, weld, &vec![1.0; n], &vec![0; n], params()).unwrap();
    let step = run(mesh, &points);
    let dented = step.points_world(&points);

    // The unsplit sheet (the same quads on the first copies), solved on its own.
    let sheet_points = points[..N * N].to_vec();
    let sheet_indices: Vec<i32> = indices.iter().map(|&i| original[i as usize] as i32).collect();
    let sheet = Topology::from_polygons("/Sheet", &counts, &sheet_indices, N * N, false).unwrap();
    let reference_mesh =
        ElasticMesh::new("/Sheet", sheet, vec![1.0; N * N], vec![0; N * N], params()).unwrap();
    let reference = run(reference_mesh, &sheet_points).points_world(&sheet_points);

    let dent = reference.iter().zip(&sheet_points).map(|(p, q)| (p - q).norm()).fold(0.0, Real::max);
    assert!(dent > 0.01, "the ball dents the sheet ({dent})");
    for (i, p) in dented.iter().enumerate() {
        let expected = reference[original[i]];
        assert!((p - expected).norm() <= 1e-4 * dent, "point {i} is {p:?}, the unsplit sheet's {expected:?}");
    }
    // The copies on the seam are within 1e-6 of the sheet's size of each other.
    let size = H * (N - 1) as Real;
    for (i, &o) in original.iter().enumerate().skip(N * N) {
        let gap = (dented[i] - dented[o]).norm();
        assert!(gap <= 1e-6 * size, "seam copy {i} is {gap} from point {o}");
    }
    assert!(step.displaced_vertices.windows(2).all(|w| w[0] < w[1]), "displaced points ascend");
    assert!(step.displaced_vertices.iter().any(|&i| i as usize >= N * N), "the copies are listed");
}

#[test]
fn an_unwelded_seam_cracks() {
    // What the weld prevents: solved point by point, the two halves dent apart at the seam.
    let (counts, indices, points, original) = split_sheet();
    let topology = Topology::from_polygons("/Split", &counts, &indices, points.len(), false).unwrap();
    let n = points.len();
    let mesh = ElasticMesh::new("/Split", topology, vec![1.0; n], vec![0; n], params()).unwrap();
    let step = run(mesh, &points);
    let dented = step.points_world(&points);
    let dent = dented.iter().zip(&points).map(|(p, q)| (p - q).norm()).fold(0.0, Real::max);
    let crack = (N * N..n).map(|i| (dented[i] - dented[original[i]]).norm()).fold(0.0, Real::max);
    assert!(crack > 0.2 * dent, "the split sheet cracks by {crack} (dent {dent})");
}

#[test]
fn a_bad_copy_point_is_reported_by_its_own_index() {
    let (counts, indices, mut points, _) = split_sheet();
    let first = coincident_points("/Split", &points, None).unwrap();
    let weld = Weld::from_first_copies("/Split", &first).unwrap().unwrap();
    let (welded_counts, welded_indices) = weld.weld_faces(&counts, &indices);
    let topology = Topology::from_polygons("/Split", &welded_counts, &welded_indices, N * N, false).unwrap();
    let n = points.len();
    let mesh = ElasticMesh::welded("/Split", topology, weld, &vec![1.0; n], &vec![0; n], params()).unwrap();
    let mut scene = Scene::new(settings()).unwrap();
    scene.add_mesh(mesh);
    let bad = n - 1; // a copy the engine does not read
    points[bad].x = Real::NAN;
    let error = scene.step(1.0 / 24.0, std::slice::from_ref(&points), &[], &[]).unwrap_err().to_string();
    assert!(error.contains(&format!("point {bad} ")), "{error}");
}
