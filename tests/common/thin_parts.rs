//! Thin parts for the thin-part suites (`tests/thin.rs`, issue 20): a closed slab (a thin box),
//! a closed string (a thin tube with capped ends) and an open shell (a hemisphere with no
//! inside), as points and triangles (counter-clockwise seen from outside), world space.

#![allow(dead_code)]

use std::collections::HashMap;

use _engine::math::{Point, Real, Vector};
use _engine::Topology;

/// A closed box of sizes `size` about the origin, `cells[k]` cells along axis `k` on each
/// face, each point shared by the faces that meet there, outward normals.
pub fn slab(size: Vector, cells: [usize; 3]) -> (Topology, Vec<Point>) {
    let mut index: HashMap<[usize; 3], u32> = HashMap::new();
    let mut points: Vec<Point> = Vec::new();
    let mut point = |lattice: [usize; 3]| -> u32 {
        *index.entry(lattice).or_insert_with(|| {
            let p =
                Point::from(Vector::from_fn(|k, _| size[k] * (lattice[k] as Real / cells[k] as Real - 0.5)));
            points.push(p);
            points.len() as u32 - 1
        })
    };
    let mut triangles = Vec::new();
    for axis in 0..3 {
        // (u, v, axis) right-handed: u × v is +axis.
        let (u, v) = ((axis + 1) % 3, (axis + 2) % 3);
        for high in [false, true] {
            for i in 0..cells[u] {
                for j in 0..cells[v] {
                    let corner = |di: usize, dj: usize| {
                        let mut l = [0; 3];
                        l[axis] = if high { cells[axis] } else { 0 };
                        l[u] = i + di;
                        l[v] = j + dj;
                        l
                    };
                    let [a, b, c, d] =
                        [corner(0, 0), corner(1, 0), corner(1, 1), corner(0, 1)].map(&mut point);
                    if high {
                        triangles.extend([[a, b, c], [a, c, d]]);
                    } else {
                        triangles.extend([[a, c, b], [a, d, c]]);
                    }
                }
            }
        }
    }
    (Topology::from_triangles(points.len(), triangles), points)
}

/// A closed string: a tube of `radius` along X, `length` long, about the origin, with
/// `segments` points around and `rings + 1` rings along, its ends capped by a fan to a point
/// on the axis; outward normals.
pub fn tube(radius: Real, length: Real, segments: usize, rings: usize) -> (Topology, Vec<Point>) {
    let mut points = Vec::new();
    for r in 0..=rings {
        let x = length * (r as Real / rings as Real - 0.5);
        for s in 0..segments {
            let a = std::f32::consts::TAU * s as Real / segments as Real;
            points.push(Point::new(x, radius * a.cos(), radius * a.sin()));
        }
    }
    let at = |r: usize, s: usize| (r * segments + s % segments) as u32;
    let mut triangles = Vec::new();
    for r in 0..rings {
        for s in 0..segments {
            let (a, b, c, d) = (at(r, s), at(r, s + 1), at(r + 1, s + 1), at(r + 1, s));
            triangles.extend([[a, b, c], [a, c, d]]);
        }
    }
    let (left, right) = (points.len() as u32, points.len() as u32 + 1);
    points.push(Point::new(-length / 2.0, 0.0, 0.0));
    points.push(Point::new(length / 2.0, 0.0, 0.0));
    for s in 0..segments {
        triangles.push([left, at(0, s + 1), at(0, s)]);
        triangles.push([right, at(rings, s), at(rings, s + 1)]);
    }
    (Topology::from_triangles(points.len(), triangles), points)
}

/// An open shell: the upper half (y ≥ 0) of a sphere of `radius` about the origin, `rings`
/// bands from the pole to the rim and `segments` around, normals outward; it has no inside
/// (an open surface: contacts may come from either side).
pub fn shell(radius: Real, rings: usize, segments: usize) -> (Topology, Vec<Point>) {
    let mut points = vec![Point::new(0.0, radius, 0.0)];
    for r in 1..=rings {
        let theta = std::f32::consts::FRAC_PI_2 * r as Real / rings as Real;
        for s in 0..segments {
            let phi = std::f32::consts::TAU * s as Real / segments as Real;
            points.push(Point::new(
                radius * theta.sin() * phi.cos(),
                radius * theta.cos(),
                radius * theta.sin() * phi.sin(),
            ));
        }
    }
    let ring = |r: usize, s: usize| (1 + (r - 1) * segments + s % segments) as u32;
    let mut triangles = Vec::new();
    for s in 0..segments {
        triangles.push([0, ring(1, s + 1), ring(1, s)]);
        for r in 1..rings {
            let (a, b, c, d) = (ring(r, s), ring(r, s + 1), ring(r + 1, s + 1), ring(r + 1, s));
            triangles.extend([[a, b, c], [a, c, d]]);
        }
    }
    (Topology::from_triangles(points.len(), triangles), points)
}
