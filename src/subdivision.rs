//! Subdivision surfaces: where a `catmullClark` or `loop` mesh's limit surface is, and which cage
//! displacement puts it where the dent wants it.
//!
//! USD meshes are subdivision surfaces unless they say `subdivisionScheme = "none"`: what a
//! renderer shows is the limit surface of the cage, not the cage. Each cage point has a limit
//! point, a fixed weighted sum of the cage points around it ([`LimitStencils`], one row per
//! point, rows summing to 1). The engine solves contact on the limit points (the skin the
//! renderer shows, with the cage's topology), and [`LimitStencils::cage_displacement`] turns
//! the limit points' displacement `d` back into a cage displacement `c` with `S c = d`
//! (solved around the dent, zero elsewhere, so untouched points keep their input bit for bit).
//!
//! The stencils are the textbook ones:
//!
//! - Catmull-Clark (any polygons): one subdivision step around the point (face, edge and
//!   vertex points), then the limit of the refined all-quad one-ring,
//!   `(n² V + 4 Σ E_i + Σ F_i) / (n (n + 5))` (Halstead et al. 1993).
//! - Loop (triangles): `(1 - n χ) v + χ Σ e_i`, `χ = 1 / (n + 3 / (8 β))`,
//!   `β = (5/8 - (3/8 + cos(2π/n) / 4)²) / n`.
//! - Boundaries (`interpolateBoundary` `edgeOnly`, `edgeAndCorner`) and infinitely sharp creases
//!   (two sharp edges at a point): the cubic B-spline along them, `(a + 4 v + b) / 6`.
//!   Corners (`edgeAndCorner` at a point of one face, a `cornerIndices` point, three or more
//!   sharp edges) and `interpolateBoundary = none` boundaries keep the cage point.
//! - Semi-sharp tags: a crease or corner of sharpness 1 or more is taken as infinitely sharp,
//!   one below 1 as smooth ([`SHARP`]); points on non-manifold edges keep the cage point.

use std::collections::HashMap;

use rayon::prelude::*;

use crate::error::{Error, Result};
use crate::math::{Point, Real, Vector};
use crate::mesh::PAR_MIN_LEN;

/// Creases and corners at least this sharp are taken as infinitely sharp, softer ones as smooth.
pub const SHARP: Real = 1.0;

/// Rings of points around the dent in which the cage displacement is solved
/// ([`LimitStencils::cage_displacement`]); beyond them the cage is the input's.
pub const SOLVE_RINGS: usize = 2;

/// The most sweeps of the cage solve, and the residual it stops at (a share of the largest
/// limit displacement).
pub const SOLVE_SWEEPS: usize = 400;
pub const SOLVE_TOLERANCE: f64 = 1e-6;

/// A USD `subdivisionScheme`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Scheme {
    /// `catmullClark` (USD's fallback).
    CatmullClark,
    /// `loop`: triangle meshes.
    Loop,
}

impl Scheme {
    /// The scheme of a `subdivisionScheme` token, or None for `none` and `bilinear` (the limit
    /// surface is the cage).
    pub fn parse(name: &str, token: &str) -> Result<Option<Self>> {
        match token {
            "catmullClark" => Ok(Some(Self::CatmullClark)),
            "loop" => Ok(Some(Self::Loop)),
            "none" | "bilinear" => Ok(None),
            other => Err(Error::parameter(
                name,
                format!("subdivisionScheme is '{other}'; use catmullClark, loop, bilinear or none"),
            )),
        }
    }
}

/// A USD `interpolateBoundary`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Boundary {
    /// `none`: boundary faces are not part of the limit surface (their points keep the cage's).
    None,
    /// `edgeOnly`: boundaries are B-spline curves, corners smoothed.
    EdgeOnly,
    /// `edgeAndCorner` (USD's fallback): boundaries are B-spline curves, corners kept.
    EdgeAndCorner,
}

impl Boundary {
    /// The rule of an `interpolateBoundary` token.
    pub fn parse(name: &str, token: &str) -> Result<Self> {
        match token {
            "none" => Ok(Self::None),
            "edgeOnly" => Ok(Self::EdgeOnly),
            "edgeAndCorner" => Ok(Self::EdgeAndCorner),
            other => Err(Error::parameter(
                name,
                format!("interpolateBoundary is '{other}'; use none, edgeOnly or edgeAndCorner"),
            )),
        }
    }
}

/// A mesh's sharpness tags, as USD authors them.
#[derive(Debug, Clone, Default)]
pub struct Tags {
    /// `creaseIndices`, `creaseLengths`, `creaseSharpnesses` (one per crease, or one per edge).
    pub crease_indices: Vec<i32>,
    pub crease_lengths: Vec<i32>,
    pub crease_sharpnesses: Vec<Real>,
    /// `cornerIndices`, `cornerSharpnesses`.
    pub corner_indices: Vec<i32>,
    pub corner_sharpnesses: Vec<Real>,
}

impl Tags {
    /// The sharp edges (point pairs, lower first) and the sharp corners; errors name the
    /// attribute that does not fit the mesh.
    fn sharp(&self, name: &str, num_points: usize) -> Result<SharpTags> {
        let in_range = |i: i32| i >= 0 && (i as usize) < num_points;
        let total: i64 = self.crease_lengths.iter().map(|&l| i64::from(l)).sum();
        if self.crease_lengths.iter().any(|&l| l < 2) || total != self.crease_indices.len() as i64 {
            return Err(Error::geometry(
                name,
                format!(
                    "creaseLengths (sum {total}) does not match creaseIndices ({} entries); each \
                     crease needs at least 2 points",
                    self.crease_indices.len()
                ),
            ));
        }
        if !self.crease_indices.iter().all(|&i| in_range(i))
            || !self.corner_indices.iter().all(|&i| in_range(i))
        {
            return Err(Error::geometry(
                name,
                format!("creaseIndices or cornerIndices name points outside [0, {num_points})"),
            ));
        }
        let edges_total = self.crease_lengths.iter().map(|&l| l as usize - 1).sum::<usize>();
        let per_edge = self.crease_sharpnesses.len() == edges_total;
        if self.crease_sharpnesses.len() != self.crease_lengths.len() && !per_edge {
            return Err(Error::geometry(
                name,
                format!(
                    "creaseSharpnesses has {} values for {} creases ({edges_total} edges); give one \
                     per crease or one per edge",
                    self.crease_sharpnesses.len(),
                    self.crease_lengths.len()
                ),
            ));
        }
        let mut edges = Vec::new();
        let (mut start, mut edge) = (0usize, 0usize);
        for (c, &length) in self.crease_lengths.iter().enumerate() {
            let points = &self.crease_indices[start..start + length as usize];
            for pair in points.windows(2) {
                let sharpness =
                    if per_edge { self.crease_sharpnesses[edge] } else { self.crease_sharpnesses[c] };
                if sharpness >= SHARP {
                    let (a, b) = (pair[0] as u32, pair[1] as u32);
                    edges.push((a.min(b), a.max(b)));
                }
                edge += 1;
            }
            start += length as usize;
        }
        if self.corner_sharpnesses.len() != self.corner_indices.len() {
            return Err(Error::geometry(
                name,
                format!(
                    "cornerSharpnesses has {} values for {} cornerIndices; give one per corner",
                    self.corner_sharpnesses.len(),
                    self.corner_indices.len()
                ),
            ));
        }
        let corners = self
            .corner_indices
            .iter()
            .zip(&self.corner_sharpnesses)
            .filter(|(_, &s)| s >= SHARP)
            .map(|(&i, _)| i as u32)
            .collect();
        Ok((edges, corners))
    }
}

/// The sharp edges (point pairs, lower first) and the sharp corners of a mesh.
type SharpTags = (Vec<(u32, u32)>, Vec<u32>);

/// Each cage point's limit point as a weighted sum of cage points (module docs).
#[derive(Debug, Clone)]
pub struct LimitStencils {
    offsets: Vec<u32>,
    columns: Vec<u32>,
    weights: Vec<f64>,
    /// Points sharing a face with each point (compressed rows), for growing the solve region.
    ring_offsets: Vec<u32>,
    ring: Vec<u32>,
}

/// Weights of a linear combination of cage points, being built.
#[derive(Default)]
struct Combination(HashMap<u32, f64>);

impl Combination {
    fn add(&mut self, point: u32, weight: f64) {
        *self.0.entry(point).or_insert(0.0) += weight;
    }
    fn add_face(&mut self, face: &[u32], weight: f64) {
        let share = weight / face.len() as f64;
        face.iter().for_each(|&p| self.add(p, share));
    }
}

impl LimitStencils {
    /// The limit stencils of a mesh's USD faces under `scheme` and `boundary`, with its sharp
    /// `tags`. Faces are checked as `crate::check_faces` checks them. `loop` needs triangles.
    pub fn new(
        name: &str,
        face_vertex_counts: &[i32],
        face_vertex_indices: &[i32],
        num_points: usize,
        scheme: Scheme,
        boundary: Boundary,
        tags: &Tags,
    ) -> Result<Self> {
        crate::check_faces(name, face_vertex_counts, face_vertex_indices, num_points)?;
        if scheme == Scheme::Loop && face_vertex_counts.iter().any(|&c| c != 3) {
            return Err(Error::geometry(
                name,
                "subdivisionScheme is 'loop', which subdivides triangles, but some faces are not \
                 triangles; use catmullClark or triangulate the mesh",
            ));
        }
        let (sharp_edges, corners) = tags.sharp(name, num_points)?;
        let mut faces: Vec<&[u32]> = Vec::with_capacity(face_vertex_counts.len());
        let indices: Vec<u32> = face_vertex_indices.iter().map(|&i| i as u32).collect();
        let mut start = 0usize;
        for &count in face_vertex_counts {
            faces.push(&indices[start..start + count as usize]);
            start += count as usize;
        }
        let mut faces_of: Vec<Vec<u32>> = vec![Vec::new(); num_points];
        let mut edge_faces: HashMap<(u32, u32), Vec<u32>> = HashMap::new();
        for (f, face) in faces.iter().enumerate() {
            for (k, &a) in face.iter().enumerate() {
                let b = face[(k + 1) % face.len()];
                if !faces_of[a as usize].contains(&(f as u32)) {
                    faces_of[a as usize].push(f as u32);
                }
                if a != b {
                    edge_faces.entry((a.min(b), a.max(b))).or_default().push(f as u32);
                }
            }
        }
        let mut neighbours: Vec<Vec<u32>> = vec![Vec::new(); num_points];
        for &(a, b) in edge_faces.keys() {
            neighbours[a as usize].push(b);
            neighbours[b as usize].push(a);
        }
        neighbours.iter_mut().for_each(|n| n.sort_unstable());
        let sharp: std::collections::HashSet<(u32, u32)> = sharp_edges.into_iter().collect();
        let corner: std::collections::HashSet<u32> = corners.into_iter().collect();
        let mut stencils = Self {
            offsets: vec![0],
            columns: Vec::new(),
            weights: Vec::new(),
            ring_offsets: vec![0],
            ring: Vec::new(),
        };
        for v in 0..num_points as u32 {
            let row = Self::stencil_of(
                v,
                scheme,
                boundary,
                &faces,
                &faces_of[v as usize],
                &neighbours[v as usize],
                &edge_faces,
                &sharp,
                &corner,
            );
            let mut row: Vec<(u32, f64)> = row.0.into_iter().filter(|(_, w)| *w != 0.0).collect();
            row.sort_unstable_by_key(|&(p, _)| p);
            stencils.columns.extend(row.iter().map(|&(p, _)| p));
            stencils.weights.extend(row.iter().map(|&(_, w)| w));
            stencils.offsets.push(stencils.columns.len() as u32);
            let mut ring: Vec<u32> = faces_of[v as usize]
                .iter()
                .flat_map(|&f| faces[f as usize].iter().copied())
                .filter(|&p| p != v)
                .collect();
            ring.sort_unstable();
            ring.dedup();
            stencils.ring.extend_from_slice(&ring);
            stencils.ring_offsets.push(stencils.ring.len() as u32);
        }
        Ok(stencils)
    }

    #[allow(clippy::too_many_arguments)]
    fn stencil_of(
        v: u32,
        scheme: Scheme,
        boundary: Boundary,
        faces: &[&[u32]],
        faces_of_v: &[u32],
        neighbours: &[u32],
        edge_faces: &HashMap<(u32, u32), Vec<u32>>,
        sharp: &std::collections::HashSet<(u32, u32)>,
        corner: &std::collections::HashSet<u32>,
    ) -> Combination {
        let mut row = Combination::default();
        let keep = |mut row: Combination| {
            row.add(v, 1.0);
            row
        };
        let edge = |u: u32| (v.min(u), v.max(u));
        let face_count = |u: u32| edge_faces.get(&edge(u)).map_or(0, Vec::len);
        if faces_of_v.is_empty() || corner.contains(&v) || neighbours.iter().any(|&u| face_count(u) > 2) {
            return keep(row);
        }
        let on_boundary: Vec<u32> = neighbours.iter().copied().filter(|&u| face_count(u) == 1).collect();
        let creased: Vec<u32> = neighbours.iter().copied().filter(|&u| sharp.contains(&edge(u))).collect();
        let curve = |row: &mut Combination, a: u32, b: u32| {
            row.add(a, 1.0 / 6.0);
            row.add(v, 4.0 / 6.0);
            row.add(b, 1.0 / 6.0);
        };
        if !on_boundary.is_empty() {
            let corner_here = boundary == Boundary::EdgeAndCorner && faces_of_v.len() == 1;
            if boundary == Boundary::None || on_boundary.len() != 2 || corner_here {
                return keep(row);
            }
            // Interior creases that reach the boundary make a corner.
            if creased.iter().any(|u| !on_boundary.contains(u)) {
                return keep(row);
            }
            curve(&mut row, on_boundary[0], on_boundary[1]);
            return row;
        }
        match creased.len() {
            0 | 1 => {}
            2 => {
                curve(&mut row, creased[0], creased[1]);
                return row;
            }
            _ => return keep(row),
        }
        let n = neighbours.len();
        if faces_of_v.len() != n {
            return keep(row);
        }
        let nf = n as f64;
        match scheme {
            Scheme::Loop => {
                let beta =
                    (5.0 / 8.0 - (3.0 / 8.0 + (2.0 * std::f64::consts::PI / nf).cos() / 4.0).powi(2)) / nf;
                let chi = 1.0 / (nf + 3.0 / (8.0 * beta));
                row.add(v, 1.0 - nf * chi);
                neighbours.iter().for_each(|&u| row.add(u, chi));
            }
            Scheme::CatmullClark => {
                // One step: face points F, edge points E, the new vertex point V; then the
                // limit of the refined (all-quad) one-ring around V.
                let scale = 1.0 / (nf * (nf + 5.0));
                // n² V = n (Q + 2 R + (n - 3) v), Q = mean F, R = mean edge midpoint.
                for &f in faces_of_v {
                    // n Q = Σ F, and the limit's own Σ F.
                    row.add_face(faces[f as usize], 2.0 * scale);
                }
                for &u in neighbours {
                    // n · 2 R = 2 Σ (v + u) / 2
                    row.add(v, scale);
                    row.add(u, scale);
                    // 4 E = v + u + F_a + F_b
                    row.add(v, scale);
                    row.add(u, scale);
                    for &f in &edge_faces[&edge(u)] {
                        row.add_face(faces[f as usize], scale);
                    }
                }
                row.add(v, nf * (nf - 3.0) * scale);
            }
        }
        row
    }

    /// Cage points.
    pub fn num_points(&self) -> usize {
        self.offsets.len() - 1
    }

    /// Point `v`'s stencil: (cage point, weight) pairs, ascending.
    pub fn row(&self, v: usize) -> impl Iterator<Item = (u32, f64)> + '_ {
        let range = self.offsets[v] as usize..self.offsets[v + 1] as usize;
        self.columns[range.clone()].iter().copied().zip(self.weights[range].iter().copied())
    }

    /// The limit points of `cage` (one per cage point).
    pub fn limit_points(&self, cage: &[Point]) -> Vec<Point> {
        (0..self.num_points())
            .into_par_iter()
            .with_min_len(PAR_MIN_LEN)
            .map(|v| {
                let mut p = nalgebra::Vector3::<f64>::zeros();
                for (c, w) in self.row(v) {
                    p += cage[c as usize].coords.cast::<f64>() * w;
                }
                Point::from(p.cast::<Real>())
            })
            .collect()
    }

    /// The cage displacement `c` whose limit displacement `S c` is `displacement` at the
    /// ascending `displaced` points and zero at the other points within [`SOLVE_RINGS`]
    /// rings of them (Richardson sweeps `c += d - S c`, which converge since the stencils
    /// are averaging: their spectrum lies in (0, 1]). Returns the points `c` moves, ascending,
    /// and `c` at them; every other cage point keeps its input.
    pub fn cage_displacement(&self, displaced: &[u32], displacement: &[Vector]) -> (Vec<u32>, Vec<Vector>) {
        if displaced.is_empty() {
            return (Vec::new(), Vec::new());
        }
        let mut region: Vec<u32> = displaced.to_vec();
        let mut frontier = region.clone();
        for _ in 0..SOLVE_RINGS {
            let mut next: Vec<u32> = frontier
                .iter()
                .flat_map(|&v| {
                    self.ring
                        [self.ring_offsets[v as usize] as usize..self.ring_offsets[v as usize + 1] as usize]
                        .iter()
                        .copied()
                })
                .collect();
            next.sort_unstable();
            next.dedup();
            next.retain(|v| region.binary_search(v).is_err());
            region.extend_from_slice(&next);
            region.sort_unstable();
            frontier = next;
        }
        let local: HashMap<u32, usize> = region.iter().enumerate().map(|(k, &v)| (v, k)).collect();
        let mut target = vec![nalgebra::Vector3::<f64>::zeros(); region.len()];
        for (&v, d) in displaced.iter().zip(displacement) {
            target[local[&v]] = d.cast::<f64>();
        }
        // The rows restricted to the region's columns (the cage outside it does not move).
        let rows: Vec<Vec<(usize, f64)>> = region
            .iter()
            .map(|&v| self.row(v as usize).filter_map(|(c, w)| local.get(&c).map(|&k| (k, w))).collect())
            .collect();
        let largest = target.iter().map(|t| t.amax()).fold(0.0, f64::max);
        let mut cage = target.clone();
        for _ in 0..SOLVE_SWEEPS {
            let residual: Vec<nalgebra::Vector3<f64>> = rows
                .iter()
                .zip(&target)
                .map(|(row, t)| t - row.iter().map(|&(k, w)| cage[k] * w).sum::<nalgebra::Vector3<f64>>())
                .collect();
            let worst = residual.iter().map(|r| r.amax()).fold(0.0, f64::max);
            cage.iter_mut().zip(&residual).for_each(|(c, r)| *c += r);
            if worst <= SOLVE_TOLERANCE * largest {
                break;
            }
        }
        let moved: Vec<(u32, Vector)> = region
            .iter()
            .zip(&cage)
            .map(|(&v, c)| (v, c.cast::<Real>()))
            .filter(|(_, c)| *c != Vector::zeros())
            .collect();
        moved.into_iter().unzip()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An n x n grid of quads in z = 0 (points (i, j)), right-handed.
    fn grid(n: usize) -> (Vec<i32>, Vec<i32>, Vec<Point>) {
        let points = (0..n * n).map(|k| Point::new((k % n) as Real, (k / n) as Real, 0.0)).collect();
        let (mut counts, mut indices) = (Vec::new(), Vec::new());
        for j in 0..n - 1 {
            for i in 0..n - 1 {
                let a = (j * n + i) as i32;
                counts.push(4);
                indices.extend([a, a + 1, a + 1 + n as i32, a + n as i32]);
            }
        }
        (counts, indices, points)
    }

    #[test]
    fn a_regular_quad_point_has_the_textbook_limit_stencil() {
        let (counts, indices, _) = grid(5);
        let s = LimitStencils::new(
            "g",
            &counts,
            &indices,
            25,
            Scheme::CatmullClark,
            Boundary::EdgeAndCorner,
            &Tags::default(),
        )
        .unwrap();
        let row: HashMap<u32, f64> = s.row(12).collect();
        assert!((row[&12] - 4.0 / 9.0).abs() < 1e-12);
        for e in [7, 11, 13, 17] {
            assert!((row[&e] - 1.0 / 9.0).abs() < 1e-12, "edge {e}: {}", row[&e]);
        }
        for f in [6, 8, 16, 18] {
            assert!((row[&f] - 1.0 / 36.0).abs() < 1e-12, "diagonal {f}: {}", row[&f]);
        }
        // A boundary point is on the boundary's B-spline; a corner keeps its place.
        let boundary: HashMap<u32, f64> = s.row(2).collect();
        assert_eq!(boundary.len(), 3);
        assert!((boundary[&2] - 4.0 / 6.0).abs() < 1e-12 && (boundary[&1] - 1.0 / 6.0).abs() < 1e-12);
        assert_eq!(s.row(0).collect::<Vec<_>>(), vec![(0, 1.0)]);
        let edge_only = LimitStencils::new(
            "g",
            &counts,
            &indices,
            25,
            Scheme::CatmullClark,
            Boundary::EdgeOnly,
            &Tags::default(),
        )
        .unwrap();
        assert_eq!(edge_only.row(0).count(), 3, "edgeOnly smooths the corner");
    }

    #[test]
    fn a_regular_loop_point_has_the_textbook_limit_stencil() {
        // A hexagon fan around point 0.
        let counts = [3; 6];
        let indices: Vec<i32> = (0..6).flat_map(|k| [0, 1 + k, 1 + (k + 1) % 6]).collect();
        let s = LimitStencils::new(
            "h",
            &counts,
            &indices,
            7,
            Scheme::Loop,
            Boundary::EdgeAndCorner,
            &Tags::default(),
        )
        .unwrap();
        let row: HashMap<u32, f64> = s.row(0).collect();
        assert!((row[&0] - 0.5).abs() < 1e-12);
        for k in 1..7 {
            assert!((row[&k] - 1.0 / 12.0).abs() < 1e-12);
        }
        assert!(LimitStencils::new(
            "q",
            &[4],
            &[0, 1, 2, 3],
            4,
            Scheme::Loop,
            Boundary::None,
            &Tags::default()
        )
        .is_err());
    }

    #[test]
    fn rows_sum_to_one_and_a_plane_stays_a_plane() {
        let (counts, indices, points) = grid(6);
        let s = LimitStencils::new(
            "g",
            &counts,
            &indices,
            36,
            Scheme::CatmullClark,
            Boundary::EdgeAndCorner,
            &Tags::default(),
        )
        .unwrap();
        for v in 0..36 {
            assert!((s.row(v).map(|(_, w)| w).sum::<f64>() - 1.0).abs() < 1e-12);
        }
        let limit = s.limit_points(&points);
        assert!(limit.iter().all(|p| p.z == 0.0));
        // An interior point of a flat regular grid is its own limit.
        assert!((limit[14] - points[14]).norm() < 1e-6);
    }

    #[test]
    fn a_sharp_crease_is_a_curve_and_soft_tags_are_smooth() {
        let (counts, indices, _) = grid(5);
        let tags = Tags {
            crease_indices: vec![10, 11, 12, 13, 14],
            crease_lengths: vec![5],
            crease_sharpnesses: vec![10.0],
            corner_indices: vec![6],
            corner_sharpnesses: vec![0.5],
        };
        let s = LimitStencils::new(
            "g",
            &counts,
            &indices,
            25,
            Scheme::CatmullClark,
            Boundary::EdgeAndCorner,
            &tags,
        )
        .unwrap();
        let row: HashMap<u32, f64> = s.row(12).collect();
        assert_eq!(row.len(), 3);
        assert!((row[&11] - 1.0 / 6.0).abs() < 1e-12 && (row[&13] - 1.0 / 6.0).abs() < 1e-12);
        assert_eq!(s.row(6).count(), 9, "a corner softer than SHARP is smooth");
        let bad = Tags { crease_indices: vec![1, 2], crease_lengths: vec![3], ..Tags::default() };
        assert!(LimitStencils::new("g", &counts, &indices, 25, Scheme::CatmullClark, Boundary::None, &bad)
            .is_err());
    }

    #[test]
    fn the_cage_displacement_gives_the_limit_displacement() {
        let (counts, indices, _) = grid(9);
        let s = LimitStencils::new(
            "g",
            &counts,
            &indices,
            81,
            Scheme::CatmullClark,
            Boundary::EdgeAndCorner,
            &Tags::default(),
        )
        .unwrap();
        // A dent at the centre and its neighbours.
        let displaced: Vec<u32> = vec![31, 39, 40, 41, 49];
        let d: Vec<Vector> =
            displaced.iter().map(|&v| Vector::new(0.0, 0.0, if v == 40 { -1.0 } else { -0.5 })).collect();
        let (moved, cage) = s.cage_displacement(&displaced, &d);
        let mut full = vec![Vector::zeros(); 81];
        for (&v, c) in moved.iter().zip(&cage) {
            full[v as usize] = *c;
        }
        for v in 0..81 {
            let limit: nalgebra::Vector3<f64> =
                s.row(v).map(|(c, w)| full[c as usize].cast::<f64>() * w).sum();
            let want = displaced.iter().position(|&p| p as usize == v).map_or(0.0, |k| d[k].z as f64);
            // Beyond the solve region the limit leaks a little: well under a percent.
            assert!((limit.z - want).abs() < 1e-2, "point {v}: limit moves {} not {want}", limit.z);
            if displaced.contains(&(v as u32)) {
                assert!((limit.z - want).abs() < 1e-4);
            }
        }
        assert!(
            cage[moved.iter().position(|&v| v == 40).unwrap()].z < -1.0,
            "the cage goes deeper than its limit"
        );
    }
}
