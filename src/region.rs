//! The region a contact spreads over (paper 3.2): vertices within `region_radius_world` of a
//! contact vertex, measured along the surface (shortest paths over the mesh edges of the input
//! animation at this frame), and sharing the contact vertex's label (`joint`/`subset` modes).
//!
//! The attenuation `D` is 1 at the contact and falls linearly to 0 at the region's radius, so the
//! spring response is continuous at the boundary.

use std::cmp::Reverse;
use std::collections::BinaryHeap;

use crate::math::Real;
use crate::mesh::{PointsAt, Topology};

/// The vertices of one frame's region, sorted by vertex index, with their geodesic distance.
#[derive(Debug, Default, Clone)]
pub struct Region {
    /// Vertex indices, ascending.
    pub vertices: Vec<u32>,
    /// Distance along the surface to the nearest seed of the same label, world units.
    pub distance_world: Vec<Real>,
    /// The seed (contact vertex) each vertex is nearest to.
    pub nearest_seed: Vec<u32>,
    /// The longest edge at a region vertex (to any neighbour, in the region or not), world.
    pub longest_edge_world: Real,
}

/// Dense per-mesh scratch reused across frames; only touched entries are reset.
#[derive(Debug, Default)]
pub struct RegionScratch {
    distance: Vec<Real>,
    seed: Vec<u32>,
    touched: Vec<u32>,
}

/// A heap entry: (distance, vertex) packed so that integer order is their order, smallest
/// first under [`Reverse`]. Distances are sums of edge lengths, never negative, and the bits of
/// a non-negative `f32` order as its value: the same deterministic ties as comparing the pair.
#[inline(always)]
fn item(distance: Real, vertex: u32) -> Reverse<u64> {
    Reverse((u64::from(distance.to_bits()) << 32) | u64::from(vertex))
}

#[inline(always)]
fn unpack(item: Reverse<u64>) -> (Real, u32) {
    (Real::from_bits((item.0 >> 32) as u32), item.0 as u32)
}

/// Multi-source shortest paths from `seeds`, bounded by `radius_world`, never crossing from one
/// label to another (`labels`: one per point; None is one region). Vertices farther than the radius are not in the region.
pub fn grow_region(
    topology: &Topology,
    points: &impl PointsAt,
    seeds: &[u32],
    labels: Option<&[i32]>,
    radius_world: Real,
    scratch: &mut RegionScratch,
) -> Region {
    let n = topology.num_points;
    if scratch.distance.len() != n {
        scratch.distance = vec![Real::INFINITY; n];
        scratch.seed = vec![u32::MAX; n];
        scratch.touched.clear();
    }
    let mut heap = BinaryHeap::new();
    let mut longest_edge: Real = 0.0;
    for &s in seeds {
        if scratch.distance[s as usize] > 0.0 {
            if scratch.distance[s as usize].is_infinite() {
                scratch.touched.push(s);
            }
            scratch.distance[s as usize] = 0.0;
            scratch.seed[s as usize] = s;
            heap.push(item(0.0, s));
        }
    }
    while let Some(top) = heap.pop() {
        let (d, v) = unpack(top);
        if d > scratch.distance[v as usize] {
            continue;
        }
        let pv = points.point(v as usize);
        for &w in topology.neighbors(v as usize) {
            // Measured before the label test: an edge to another label's region still joins
            // the two spring systems (response.rs, "apart").
            let edge = (points.point(w as usize) - pv).norm();
            longest_edge = longest_edge.max(edge);
            if labels.is_some_and(|l| l[w as usize] != l[v as usize]) {
                continue;
            }
            let nd = d + edge;
            if nd <= radius_world && nd < scratch.distance[w as usize] {
                if scratch.distance[w as usize].is_infinite() {
                    scratch.touched.push(w);
                }
                scratch.distance[w as usize] = nd;
                scratch.seed[w as usize] = scratch.seed[v as usize];
                heap.push(item(nd, w));
            }
        }
    }
    scratch.touched.sort_unstable();
    let mut region = Region { longest_edge_world: longest_edge, ..Region::default() };
    for &v in &scratch.touched {
        region.vertices.push(v);
        region.distance_world.push(scratch.distance[v as usize]);
        region.nearest_seed.push(scratch.seed[v as usize]);
        scratch.distance[v as usize] = Real::INFINITY;
        scratch.seed[v as usize] = u32::MAX;
    }
    scratch.touched.clear();
    region
}

/// The attenuation `D` at geodesic distance `distance_world`: 1 at the contact, 0 at the radius.
#[inline]
pub fn attenuation(distance_world: Real, radius_world: Real) -> Real {
    if radius_world <= 0.0 {
        return if distance_world <= 0.0 { 1.0 } else { 0.0 };
    }
    (1.0 - distance_world / radius_world).clamp(0.0, 1.0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::Point;
    use crate::mesh::Positions;

    /// A strip of quads along x, 1 unit apart.
    fn strip(n: usize) -> (Topology, Vec<Point>) {
        let mut points = Vec::new();
        for i in 0..n {
            points.push(Point::new(i as Real, 0.0, 0.0));
            points.push(Point::new(i as Real, 1.0, 0.0));
        }
        let mut tris = Vec::new();
        for i in 0..n as u32 - 1 {
            let (a, b, c, d) = (2 * i, 2 * i + 2, 2 * i + 3, 2 * i + 1);
            tris.push([a, b, c]);
            tris.push([a, c, d]);
        }
        (Topology::from_triangles(points.len(), tris), points)
    }

    #[test]
    fn region_is_bounded_by_radius_and_label() {
        let (t, p) = strip(10);
        let mut scratch = RegionScratch::default();
        let labels = vec![0; p.len()];
        let r = grow_region(&t, &Positions::exact(&p), &[0], Some(&labels), 3.0, &mut scratch);
        assert!(r.distance_world.iter().all(|&d| d <= 3.0));
        assert!(r.vertices.contains(&6) && !r.vertices.contains(&8));
        let mut labels = vec![0; p.len()];
        labels[4..].iter_mut().for_each(|l| *l = 1);
        let r = grow_region(&t, &Positions::exact(&p), &[0], Some(&labels), 3.0, &mut scratch);
        assert!(r.vertices.iter().all(|&v| v < 4));
    }

    #[test]
    fn attenuation_is_one_at_contact_and_zero_at_radius() {
        assert_eq!(attenuation(0.0, 2.0), 1.0);
        assert_eq!(attenuation(2.0, 2.0), 0.0);
        assert!((attenuation(1.0, 2.0) - 0.5).abs() < 1e-7);
    }
}
