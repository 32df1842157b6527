//! Welding: input points that coincide in the rest pose are one engine vertex.
//!
//! glTF and FBX exports split a skin at every UV seam and hard edge (a character's points are
//! often half seam copies), and some meshes are several shells that meet without sharing
//! points. Solved point by point, the copies of one place would dent apart and crack the
//! skin. A [`Weld`] maps each input point to one engine vertex, so the region spreads across
//! the seam, a contact at one copy holds them all, and every copy gets the same displacement.
//!
//! [`coincident_points`] finds the copies: points within [`WELD_SHARE`] of the rest pose's
//! bounding-box diagonal of each other, with the same key (the caller's: e.g. the same skin
//! influences, so that the copies also move together when posed). [`Weld`] then carries
//! the engine's side: the faces on engine vertices, the per-point inputs gathered per vertex
//! (each frame's points from each vertex's first copy), and each frame's sparse result
//! spread back to every copy, so the output keeps the input's points, count and order.

use std::collections::HashMap;

use crate::elastic_mesh::{ColorWeights, MeshStep};
use crate::error::{Error, Result};
use crate::math::{points_box, Point, Real};

/// Points closer than this share of the rest pose's bounding-box diagonal are one vertex.
pub const WELD_SHARE: Real = 1e-6;

/// For each point, the first point (lowest index) it coincides with: itself when it has no
/// earlier copy. Two points coincide when they are within [`WELD_SHARE`] of the bounding-box
/// diagonal of `rest_points` of each other (a chain of such neighbours is one group) and have
/// the same `keys` entry (None: all keys equal).
pub fn coincident_points(name: &str, rest_points: &[Point], keys: Option<&[i32]>) -> Result<Vec<u32>> {
    let n = rest_points.len();
    if keys.is_some_and(|k| k.len() != n) {
        return Err(Error::shape(name, format!("{} weld keys for {n} points", keys.map_or(0, <[i32]>::len))));
    }
    if let Some(bad) = rest_points.iter().position(|p| !p.coords.iter().all(|c| c.is_finite())) {
        return Err(Error::geometry(name, format!("rest point {bad} is not finite; author finite points")));
    }
    let mut parent: Vec<u32> = (0..n as u32).collect();
    if n < 2 {
        return Ok(parent);
    }
    let (lo, hi) = points_box(rest_points);
    let tolerance = WELD_SHARE * (hi - lo).norm();
    // Cells of the tolerance's size (at least one float step at the box's largest coordinate,
    // so that cell indices stay finite): a point's copies are in its cell or a neighbour.
    let magnitude = lo.coords.abs().max().max(hi.coords.abs().max());
    let cell = tolerance.max(magnitude * Real::EPSILON).max(Real::MIN_POSITIVE);
    let cell_of = |p: &Point| p.coords.map(|c| (c / cell).floor() as i64);
    let mut cells: HashMap<[i64; 3], Vec<u32>> = HashMap::with_capacity(n);
    for (i, p) in rest_points.iter().enumerate() {
        let c = cell_of(p);
        cells.entry([c.x, c.y, c.z]).or_default().push(i as u32);
    }
    fn root(parent: &mut [u32], mut k: u32) -> u32 {
        while parent[k as usize] != k {
            parent[k as usize] = parent[parent[k as usize] as usize];
            k = parent[k as usize];
        }
        k
    }
    let key = |i: usize| keys.map_or(0, |k| k[i]);
    for (i, p) in rest_points.iter().enumerate() {
        let c = cell_of(p);
        for dx in -1..=1 {
            for dy in -1..=1 {
                for dz in -1..=1 {
                    let Some(others) = cells.get(&[c.x + dx, c.y + dy, c.z + dz]) else { continue };
                    for &j in others.iter().filter(|&&j| (j as usize) < i) {
                        let j = j as usize;
                        if key(j) == key(i) && (rest_points[j] - p).norm() <= tolerance {
                            let (a, b) = (root(&mut parent, i as u32), root(&mut parent, j as u32));
                            let (first, second) = (a.min(b), a.max(b));
                            parent[second as usize] = first;
                        }
                    }
                }
            }
        }
    }
    // The union keeps the lowest index as each group's root.
    Ok((0..n as u32).map(|i| root(&mut parent, i)).collect())
}

/// Input points to engine vertices and back (module docs).
#[derive(Debug, Clone)]
pub struct Weld {
    /// Input point -> engine vertex.
    vertex_of_point: Vec<u32>,
    /// Engine vertex -> its input points (compressed rows, ascending within a row; the first
    /// is the vertex's first copy).
    copy_offsets: Vec<u32>,
    copies: Vec<u32>,
}

impl Weld {
    /// The weld of `first_copy` ([`coincident_points`]'s result: for each point, the lowest
    /// point it coincides with), or None when no two points coincide. Engine vertices are
    /// numbered by their first copies, ascending.
    pub fn from_first_copies(name: &str, first_copy: &[u32]) -> Result<Option<Self>> {
        let n = first_copy.len();
        for (i, &f) in first_copy.iter().enumerate() {
            if f as usize > i || first_copy[f as usize] != f {
                return Err(Error::shape(
                    name,
                    format!(
                        "weld: point {i} names {f} as its first copy, which is not a first copy before it"
                    ),
                ));
            }
        }
        if first_copy.iter().enumerate().all(|(i, &f)| f as usize == i) {
            return Ok(None);
        }
        let mut vertex_of_point = vec![0u32; n];
        let mut vertices = 0u32;
        for i in 0..n {
            let f = first_copy[i] as usize;
            vertex_of_point[i] = if f == i {
                vertices += 1;
                vertices - 1
            } else {
                vertex_of_point[f]
            };
        }
        let mut copy_offsets = vec![0u32; vertices as usize + 1];
        for &v in &vertex_of_point {
            copy_offsets[v as usize + 1] += 1;
        }
        for v in 0..vertices as usize {
            copy_offsets[v + 1] += copy_offsets[v];
        }
        let mut fill = copy_offsets.clone();
        let mut copies = vec![0u32; n];
        for (i, &v) in vertex_of_point.iter().enumerate() {
            copies[fill[v as usize] as usize] = i as u32;
            fill[v as usize] += 1;
        }
        Ok(Some(Self { vertex_of_point, copy_offsets, copies }))
    }

    /// Input points.
    pub fn num_points(&self) -> usize {
        self.vertex_of_point.len()
    }

    /// Engine vertices.
    pub fn num_vertices(&self) -> usize {
        self.copy_offsets.len() - 1
    }

    /// The input points that are engine vertex `v`, ascending.
    #[inline]
    pub fn copies(&self, v: usize) -> &[u32] {
        &self.copies[self.copy_offsets[v] as usize..self.copy_offsets[v + 1] as usize]
    }

    /// The engine vertex of input point `i`.
    #[inline]
    pub fn vertex_of(&self, i: usize) -> u32 {
        self.vertex_of_point[i]
    }

    /// USD faces on engine vertices: each face's indices mapped, corners that become the
    /// same vertex as the one before (cyclically) dropped, and faces left with fewer than three
    /// corners dropped (they had no area in the rest pose).
    pub fn weld_faces(
        &self,
        face_vertex_counts: &[i32],
        face_vertex_indices: &[i32],
    ) -> (Vec<i32>, Vec<i32>) {
        let mut counts = Vec::with_capacity(face_vertex_counts.len());
        let mut indices = Vec::with_capacity(face_vertex_indices.len());
        let mut start = 0usize;
        let mut face = Vec::new();
        for &count in face_vertex_counts {
            let corners = &face_vertex_indices[start..start + count as usize];
            start += count as usize;
            face.clear();
            for &i in corners {
                let v = self.vertex_of_point[i as usize] as i32;
                if face.last() != Some(&v) {
                    face.push(v);
                }
            }
            while face.len() > 1 && face.first() == face.last() {
                face.pop();
            }
            if face.len() >= 3 {
                counts.push(face.len() as i32);
                indices.extend_from_slice(&face);
            }
        }
        (counts, indices)
    }

    /// One value per engine vertex: its first copy's.
    pub fn first_of<T: Copy>(&self, per_point: &[T]) -> Vec<T> {
        (0..self.num_vertices()).map(|v| per_point[self.copies(v)[0] as usize]).collect()
    }

    /// One value per engine vertex: the mean over its copies.
    pub fn mean_of(&self, per_point: &[Real]) -> Vec<Real> {
        (0..self.num_vertices())
            .map(|v| {
                let copies = self.copies(v);
                copies.iter().map(|&i| per_point[i as usize]).sum::<Real>() / copies.len() as Real
            })
            .collect()
    }

    /// One label per engine vertex: the lowest of its copies' (as on a region subset's border).
    pub fn min_of(&self, per_point: &[i32]) -> Vec<i32> {
        (0..self.num_vertices())
            .map(|v| self.copies(v).iter().map(|&i| per_point[i as usize]).min().unwrap_or(0))
            .collect()
    }

    /// This frame's input points per engine vertex (each vertex's first copy).
    pub fn vertex_points(&self, points: &[Point]) -> Vec<Point> {
        self.first_of(points)
    }

    /// Sparse values at ascending engine `vertices`, spread to every copy: the input points,
    /// ascending, and each one's value.
    fn spread<T: Clone>(&self, vertices: &[u32], values: &[T]) -> (Vec<u32>, Vec<T>) {
        let mut pairs: Vec<(u32, usize)> = vertices
            .iter()
            .enumerate()
            .flat_map(|(k, &v)| self.copies(v as usize).iter().map(move |&i| (i, k)))
            .collect();
        pairs.sort_unstable_by_key(|&(i, _)| i);
        let points = pairs.iter().map(|&(i, _)| i).collect();
        let spread = pairs.iter().map(|&(_, k)| values[k].clone()).collect();
        (points, spread)
    }

    /// A frame's result on engine vertices as a result on input points: every list of
    /// vertices and its values spread to all copies. Counts (contacts, candidates) stay
    /// counts of engine vertices.
    pub fn spread_step(&self, mut step: MeshStep) -> MeshStep {
        (step.displaced_vertices, step.displacement_world) =
            self.spread(&step.displaced_vertices, &step.displacement_world);
        let normals: Vec<_> =
            step.normals_world.iter().copied().zip(step.input_normals_world.iter().copied()).collect();
        let (normal_points, normals) = self.spread(&step.normal_vertices, &normals);
        step.normal_vertices = normal_points;
        (step.normals_world, step.input_normals_world) = normals.into_iter().unzip();
        if let Some(color) = step.color.take() {
            let (vertices, weights) = self.spread(&color.vertices, &color.weights);
            step.color = Some(ColorWeights { vertices, weights });
        }
        step
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::Vector;

    fn p(x: Real, y: Real, z: Real) -> Point {
        Point::new(x, y, z)
    }

    #[test]
    fn copies_within_the_tolerance_are_one_vertex_and_keys_keep_them_apart() {
        let points =
            [p(0.0, 0.0, 0.0), p(1.0, 0.0, 0.0), p(0.0, 0.0, 0.0), p(1.0, 1e-7, 0.0), p(0.0, 1.0, 0.0)];
        assert_eq!(coincident_points("m", &points, None).unwrap(), vec![0, 1, 0, 1, 4]);
        let keys = [0, 0, 1, 0, 0];
        assert_eq!(coincident_points("m", &points, Some(&keys)).unwrap(), vec![0, 1, 2, 1, 4]);
        // A thousandth of the diagonal apart is not a copy.
        let apart = [p(0.0, 0.0, 0.0), p(1e-3, 0.0, 0.0), p(1.0, 1.0, 1.0)];
        assert_eq!(coincident_points("m", &apart, None).unwrap(), vec![0, 1, 2]);
    }

    #[test]
    fn far_from_the_origin_exact_copies_still_weld() {
        let points = [p(1e6, 0.0, 0.0), p(1e6 + 0.5, 0.0, 0.0), p(1e6, 0.0, 0.0)];
        assert_eq!(coincident_points("m", &points, None).unwrap(), vec![0, 1, 0]);
    }

    #[test]
    fn no_copies_is_no_weld_and_bad_maps_are_refused() {
        assert!(Weld::from_first_copies("m", &[0, 1, 2]).unwrap().is_none());
        assert!(Weld::from_first_copies("m", &[0, 2, 2]).is_err());
        assert!(Weld::from_first_copies("m", &[0, 0, 1]).is_err());
    }

    #[test]
    fn faces_are_mapped_and_degenerate_corners_dropped() {
        // Points 0..4 a quad; 4 is a copy of 1; 5 is a copy of 0.
        let weld = Weld::from_first_copies("m", &[0, 1, 2, 3, 1, 0]).unwrap().unwrap();
        assert_eq!(weld.num_vertices(), 4);
        assert_eq!(weld.copies(1), &[1, 4]);
        let (counts, indices) = weld.weld_faces(&[4, 3, 3], &[5, 4, 2, 3, 0, 1, 4, 0, 2, 5]);
        // The quad maps; [0, 1, 1] has one distinct edge left and goes; [0, 2, 0] likewise.
        assert_eq!(counts, vec![4]);
        assert_eq!(indices, vec![0, 1, 2, 3]);
    }

    #[test]
    fn a_step_is_spread_to_every_copy_in_order() {
        let weld = Weld::from_first_copies("m", &[0, 1, 0, 1, 4]).unwrap().unwrap();
        assert_eq!(weld.num_vertices(), 3);
        let d = |x: Real| Vector::new(x, 0.0, 0.0);
        let step = MeshStep {
            displaced_vertices: vec![0, 2],
            displacement_world: vec![d(1.0), d(2.0)],
            normal_vertices: vec![1],
            normals_world: vec![d(3.0)],
            input_normals_world: vec![d(4.0)],
            color: Some(ColorWeights { vertices: vec![1], weights: vec![[0.5, 0.5, 0.0]] }),
            ..MeshStep::default()
        };
        let spread = weld.spread_step(step);
        assert_eq!(spread.displaced_vertices, vec![0, 2, 4]);
        assert_eq!(spread.displacement_world, vec![d(1.0), d(1.0), d(2.0)]);
        assert_eq!(spread.normal_vertices, vec![1, 3]);
        assert_eq!(spread.normals_world, vec![d(3.0), d(3.0)]);
        assert_eq!(spread.input_normals_world, vec![d(4.0), d(4.0)]);
        assert_eq!(spread.color.unwrap().vertices, vec![1, 3]);
        assert_eq!(weld.mean_of(&[1.0, 2.0, 3.0, 4.0, 5.0]), vec![2.0, 3.0, 5.0]);
        assert_eq!(weld.min_of(&[3, 2, 1, 4, 5]), vec![1, 2, 5]);
    }
}
