//! Closed, outward-facing triangle meshes for the deforming-collider tests and the collider
//! benchmark (`tests/deforming_colliders.rs`, `benches/collider.rs`): points and triangles
//! (point indices), local space, in the units of the arguments.

#![allow(dead_code)]

use std::collections::HashMap;

use _engine::math::{flush_tiny, Point, Real, Vector};
use parry3d::shape::{TriMesh, TriMeshFlags};

/// A closed mesh: its points and its triangles (counter-clockwise seen from outside).
pub struct ClosedMesh {
    pub points: Vec<Point>,
    pub triangles: Vec<[u32; 3]>,
}

/// A box of half sizes `half` about the origin, each face with its own four points (24 points,
/// split along its edges as a UV-mapped box is: the copies are exact duplicates).
pub fn seamed_box(half: Vector) -> ClosedMesh {
    let mut points = Vec::new();
    let mut triangles = Vec::new();
    for axis in 0..3 {
        for sign in [-1.0 as Real, 1.0] {
            // (u, v, n) right-handed with n the outward normal.
            let n = axis;
            let (u, v) =
                if sign > 0.0 { ((axis + 1) % 3, (axis + 2) % 3) } else { ((axis + 2) % 3, (axis + 1) % 3) };
            let base = points.len() as u32;
            for (a, b) in [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)] {
                let mut p = Point::origin();
                p[n] = sign * half[n];
                p[u] = a * half[u];
                p[v] = b * half[v];
                points.push(p);
            }
            triangles.push([base, base + 1, base + 2]);
            triangles.push([base, base + 2, base + 3]);
        }
    }
    ClosedMesh { points, triangles }
}

/// A geodesic sphere of `radius` about the origin: an icosahedron with each face split into
/// `frequency`² triangles (20·frequency² in all), its points pushed out to the sphere. Points
/// are shared (no duplicates).
pub fn geodesic_sphere(frequency: usize, radius: Real) -> ClosedMesh {
    let t = (1.0 + 5f64.sqrt()) / 2.0;
    let corners: [[f64; 3]; 12] = [
        [-1.0, t, 0.0],
        [1.0, t, 0.0],
        [-1.0, -t, 0.0],
        [1.0, -t, 0.0],
        [0.0, -1.0, t],
        [0.0, 1.0, t],
        [0.0, -1.0, -t],
        [0.0, 1.0, -t],
        [t, 0.0, -1.0],
        [t, 0.0, 1.0],
        [-t, 0.0, -1.0],
        [-t, 0.0, 1.0],
    ];
    let faces: [[usize; 3]; 20] = [
        [0, 11, 5],
        [0, 5, 1],
        [0, 1, 7],
        [0, 7, 10],
        [0, 10, 11],
        [1, 5, 9],
        [5, 11, 4],
        [11, 10, 2],
        [10, 7, 6],
        [7, 1, 8],
        [3, 9, 4],
        [3, 4, 2],
        [3, 2, 6],
        [3, 6, 8],
        [3, 8, 9],
        [4, 9, 5],
        [2, 4, 11],
        [6, 2, 10],
        [8, 6, 7],
        [9, 8, 1],
    ];
    let n = frequency.max(1);
    let mut points = Vec::new();
    // A point is named by its corners and their integer weights, sorted: shared edges and
    // corners get one point, computed once.
    let mut id_of: HashMap<Vec<(usize, usize)>, u32> = HashMap::new();
    let mut point = |weights: [(usize, usize); 3]| -> u32 {
        let mut key: Vec<(usize, usize)> = weights.into_iter().filter(|w| w.1 > 0).collect();
        key.sort();
        *id_of.entry(key.clone()).or_insert_with(|| {
            let mut p = [0.0f64; 3];
            for (c, w) in &key {
                for k in 0..3 {
                    p[k] += corners[*c][k] * *w as f64;
                }
            }
            let norm = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
            let r = radius as f64 / norm;
            points.push(Point::new((p[0] * r) as Real, (p[1] * r) as Real, (p[2] * r) as Real));
            points.len() as u32 - 1
        })
    };
    let mut triangles = Vec::new();
    for [a, b, c] in faces {
        // Grid (i, j): weight i on b, j on c, the rest on a.
        let at = |i: usize, j: usize| [(a, n - i - j), (b, i), (c, j)];
        for i in 0..n {
            for j in 0..n - i {
                let p00 = point(at(i, j));
                let p10 = point(at(i + 1, j));
                let p01 = point(at(i, j + 1));
                triangles.push([p00, p10, p01]);
                if i + j + 1 < n {
                    let p11 = point(at(i + 1, j + 1));
                    triangles.push([p10, p11, p01]);
                }
            }
        }
    }
    ClosedMesh { points, triangles }
}

/// A torus about the Y axis (ring radius `ring`, tube radius `tube`), `around` × `across`
/// quads, with a seam: the first column of points is repeated, exactly, as the last.
pub fn seamed_torus(ring: Real, tube: Real, around: usize, across: usize) -> ClosedMesh {
    let mut points = Vec::new();
    for i in 0..=around {
        let u = std::f64::consts::TAU * (i % around) as f64 / around as f64;
        for j in 0..across {
            let v = std::f64::consts::TAU * j as f64 / across as f64;
            let r = ring as f64 + tube as f64 * v.cos();
            points.push(Point::new(
                (r * u.cos()) as Real,
                (tube as f64 * v.sin()) as Real,
                (r * u.sin()) as Real,
            ));
        }
    }
    let id = |i: usize, j: usize| (i * across + j % across) as u32;
    let mut triangles = Vec::new();
    for i in 0..around {
        for j in 0..across {
            let (a, b, c, d) = (id(i, j), id(i + 1, j), id(i + 1, j + 1), id(i, j + 1));
            triangles.push([a, c, b]);
            triangles.push([a, d, c]);
        }
    }
    ClosedMesh { points, triangles }
}

/// parry's oriented `TriMesh` of `points`, as `Collider` built a mesh collider before refits:
/// exact duplicates merged, the triangles with no area left out.
pub fn parry_oriented_trimesh(points: &[Point], triangles: &[[u32; 3]]) -> TriMesh {
    let mut id_of: HashMap<[u32; 3], u32> = HashMap::new();
    let (mut merged_points, mut merged_triangles) = (Vec::new(), Vec::new());
    for triangle in triangles {
        let ids = triangle.map(|v| {
            let p = flush_tiny(&points[v as usize]);
            let key = [p.x, p.y, p.z].map(|x| (x + 0.0).to_bits());
            *id_of.entry(key).or_insert_with(|| {
                merged_points.push(p);
                merged_points.len() as u32 - 1
            })
        });
        let [pa, pb, pc] = triangle.map(|v| flush_tiny(&points[v as usize]));
        let has_area = (pb - pa).cross(&(pc - pa)).norm() > Real::EPSILON;
        if ids[0] != ids[1] && ids[1] != ids[2] && ids[0] != ids[2] && has_area {
            merged_triangles.push(ids);
        }
    }
    TriMesh::with_flags(merged_points, merged_triangles, TriMeshFlags::ORIENTED).expect("a closed mesh")
}
