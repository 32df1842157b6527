//! Meshes shared by the engine's integration tests (`engine.rs`, `properties.rs`, ...).

#![allow(dead_code)] // each test crate uses some of them

use _engine::math::{Point, Real, Vector};
use _engine::Topology;

/// A flat n x n sheet in the XZ plane, spacing `h`, centred on the origin, normal +Y.
pub fn sheet(n: usize, h: Real) -> (Topology, Vec<Point>) {
    let offset = (n - 1) as Real * h / 2.0;
    let points: Vec<Point> = (0..n * n)
        .map(|k| Point::new((k % n) as Real * h - offset, 0.0, (k / n) as Real * h - offset))
        .collect();
    let mut triangles = Vec::new();
    for j in 0..n - 1 {
        for i in 0..n - 1 {
            let a = (j * n + i) as u32;
            let (b, c, d) = (a + 1, a + n as u32, a + n as u32 + 1);
            triangles.push([a, c, b]);
            triangles.push([b, c, d]);
        }
    }
    (Topology::from_triangles(points.len(), triangles), points)
}

/// A closed UV ellipsoid (`rings` latitude bands, `segments` around, one point at each pole
/// on ±Y) with semi-axes `radii` about `centre`, outward normals.
pub fn ellipsoid(rings: usize, segments: usize, radii: Vector, centre: Point) -> (Topology, Vec<Point>) {
    let mut points = vec![centre + Vector::new(0.0, radii.y, 0.0)];
    for r in 1..rings {
        let theta = std::f32::consts::PI * r as Real / rings as Real;
        for s in 0..segments {
            let phi = 2.0 * std::f32::consts::PI * s as Real / segments as Real;
            let d = Vector::new(theta.sin() * phi.cos(), theta.cos(), theta.sin() * phi.sin());
            points.push(centre + d.component_mul(&radii));
        }
    }
    points.push(centre - Vector::new(0.0, radii.y, 0.0));
    let ring = |r: usize, s: usize| (1 + (r - 1) * segments + s % segments) as u32;
    let bottom = points.len() as u32 - 1;
    let mut triangles = Vec::new();
    for s in 0..segments {
        triangles.push([0, ring(1, s + 1), ring(1, s)]);
        triangles.push([bottom, ring(rings - 1, s), ring(rings - 1, s + 1)]);
        for r in 1..rings - 1 {
            let (a, b, c, d) = (ring(r, s), ring(r, s + 1), ring(r + 1, s), ring(r + 1, s + 1));
            triangles.push([a, b, d]);
            triangles.push([a, d, c]);
        }
    }
    (Topology::from_triangles(points.len(), triangles), points)
}
