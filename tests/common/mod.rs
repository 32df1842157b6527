//! Meshes shared by the engine's integration tests (`engine.rs`, `properties.rs`).

use _engine::math::{Point, Real};
use _engine::mesh::Topology;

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
