//! Subdivision surfaces: where a `catmullClark` or `loop` mesh's limit surface is, and which cage
//! displacement puts it where the dent wants it.
//!
//! USD meshes are subdivision surfaces unless they say `subdivisionScheme = "none"`: what a
//! renderer shows is the limit surface of the cage, not the cage. [`LimitStencils`] samples it
//! at the limit points of the once-refined mesh (each cage point's own limit point first, then
//! each face's and edge's), each a fixed weighted sum of cage points (rows summing to 1). The
//! engine steps those samples with the refined mesh's faces, so contact holds at four times as
//! many places as the cage has points (the sagitta of a ball over a face shrinks four-fold), and
//! [`LimitStencils::cage_displacement`] turns the samples' displacement `d` back into the cage
//! displacement `c` that best gives it, `min |S c - d|` over the dent and the samples its cage
//! points reach (zero elsewhere, so untouched points keep their input bit for bit).
//!
//! The subdivision and limit rules are the textbook ones:
//!
//! - Catmull-Clark (any polygons): face points (centroids), edge points
//!   `(a + b + F_1 + F_2) / 4`, vertex points `(Q + 2 R + (n - 3) v) / n`; the limit of a point
//!   by one more step, then the limit of the all-quad one-ring,
//!   `(n² V + 4 Σ E_i + Σ F_i) / (n (n + 5))` (Halstead et al. 1993).
//! - Loop (triangles): edge points `3/8 (a + b) + 1/8 (c + d)`, vertex points
//!   `(1 - n β) v + β Σ e_i`, `β = (5/8 - (3/8 + cos(2π/n) / 4)²) / n`; limits
//!   `(1 - n χ) v + χ Σ e_i`, `χ = 1 / (n + 3 / (8 β))`.
//! - Boundaries (`interpolateBoundary` `edgeOnly`, `edgeAndCorner`) and infinitely sharp creases
//!   (two sharp edges at a point): the cubic B-spline along them (edge points at midpoints,
//!   vertex points `(a + 6 v + b) / 8`, limits `(a + 4 v + b) / 6`).
//!   Corners (`edgeAndCorner` at a point of one face, a `cornerIndices` point, three or more
//!   sharp edges) and `interpolateBoundary = none` boundaries keep the cage point.
//! - Semi-sharp tags: a crease or corner of sharpness 1 or more is taken as infinitely sharp,
//!   one below 1 as smooth ([`SHARP`]); points on non-manifold edges keep the cage point.

use std::collections::HashMap;

use rayon::prelude::*;

use crate::error::{Error, Result};
use crate::math::{Point, Real, Vector};
use crate::mesh::PAR_MIN_LEN;

/// The most refinements of a cage for its samples ([`LimitStencils::new`]).
pub const MAX_SUBDIVISION_LEVELS: u32 = 1;

/// Creases and corners at least this sharp are taken as infinitely sharp, softer ones as smooth.
pub const SHARP: Real = 1.0;

/// Rings of samples around the dent whose cage points the cage displacement may move
/// ([`LimitStencils::cage_displacement`]); beyond them the cage is the input's.
pub const SOLVE_RINGS: usize = 2;

/// The most conjugate-gradient sweeps of a cage solve, and the residual of its normal equations
/// it stops at (a share of the residual it starts from).
pub const SOLVE_SWEEPS: usize = 40;
pub const SOLVE_TOLERANCE: f64 = 1e-4;

/// Rounds of the cage solve that weigh samples left short of the dent ten times more, until
/// none is short by more than [`SINK_SHARE`] of the largest displacement.
pub const SINK_ROUNDS: usize = 3;
pub const SINK_SHARE: f64 = 5e-3;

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

/// Weights of a linear combination of points, being built.
#[derive(Default, Clone)]
struct Combination(HashMap<u32, f64>);

impl Combination {
    fn add(&mut self, point: u32, weight: f64) {
        *self.0.entry(point).or_insert(0.0) += weight;
    }
    fn add_face(&mut self, face: &[u32], weight: f64) {
        let share = weight / face.len() as f64;
        face.iter().for_each(|&p| self.add(p, share));
    }
    fn add_scaled(&mut self, other: &Combination, weight: f64) {
        other.0.iter().for_each(|(&p, &w)| self.add(p, w * weight));
    }
    /// The terms, ascending, without zeros.
    fn sorted(self) -> Vec<(u32, f64)> {
        let mut terms: Vec<(u32, f64)> = self.0.into_iter().filter(|(_, w)| *w != 0.0).collect();
        terms.sort_unstable_by_key(|&(p, _)| p);
        terms
    }
}

/// Which position of a point [`Cage::vertex_row`] gives.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Rule {
    /// Its vertex point after one subdivision step.
    Step,
    /// Its limit point.
    Limit,
}

/// How a point is subdivided: kept where it is (a corner, a non-manifold or `none` boundary
/// point), along the B-spline of a boundary or a sharp crease through its two neighbours, or
/// smoothly.
enum Kind {
    Keep,
    Curve(u32, u32),
    Smooth,
}

/// A polygon mesh's connectivity and sharpness, at one level of subdivision.
struct Cage {
    scheme: Scheme,
    boundary: Boundary,
    faces: Vec<Vec<u32>>,
    faces_of: Vec<Vec<u32>>,
    neighbours: Vec<Vec<u32>>,
    edge_faces: HashMap<(u32, u32), Vec<u32>>,
    sharp: std::collections::HashSet<(u32, u32)>,
    corner: std::collections::HashSet<u32>,
}

fn edge(a: u32, b: u32) -> (u32, u32) {
    (a.min(b), a.max(b))
}

impl Cage {
    fn new(
        scheme: Scheme,
        boundary: Boundary,
        faces: Vec<Vec<u32>>,
        num_points: usize,
        sharp: std::collections::HashSet<(u32, u32)>,
        corner: std::collections::HashSet<u32>,
    ) -> Self {
        let mut faces_of: Vec<Vec<u32>> = vec![Vec::new(); num_points];
        let mut edge_faces: HashMap<(u32, u32), Vec<u32>> = HashMap::new();
        for (f, face) in faces.iter().enumerate() {
            for (k, &a) in face.iter().enumerate() {
                let b = face[(k + 1) % face.len()];
                if !faces_of[a as usize].contains(&(f as u32)) {
                    faces_of[a as usize].push(f as u32);
                }
                if a != b {
                    edge_faces.entry(edge(a, b)).or_default().push(f as u32);
                }
            }
        }
        let mut neighbours: Vec<Vec<u32>> = vec![Vec::new(); num_points];
        for &(a, b) in edge_faces.keys() {
            neighbours[a as usize].push(b);
            neighbours[b as usize].push(a);
        }
        neighbours.iter_mut().for_each(|n| n.sort_unstable());
        Self { scheme, boundary, faces, faces_of, neighbours, edge_faces, sharp, corner }
    }

    fn num_points(&self) -> usize {
        self.faces_of.len()
    }

    fn face_count(&self, a: u32, b: u32) -> usize {
        self.edge_faces.get(&edge(a, b)).map_or(0, Vec::len)
    }

    /// Whether edge (a, b) is subdivided as a curve (a boundary or a sharp crease), not smoothly.
    fn edge_is_sharp(&self, a: u32, b: u32) -> bool {
        self.face_count(a, b) != 2 || self.sharp.contains(&edge(a, b))
    }

    fn kind(&self, v: u32) -> Kind {
        let faces_of_v = &self.faces_of[v as usize];
        let neighbours = &self.neighbours[v as usize];
        if faces_of_v.is_empty()
            || self.corner.contains(&v)
            || neighbours.iter().any(|&u| self.face_count(v, u) > 2)
        {
            return Kind::Keep;
        }
        let on_boundary: Vec<u32> =
            neighbours.iter().copied().filter(|&u| self.face_count(v, u) == 1).collect();
        let creased: Vec<u32> =
            neighbours.iter().copied().filter(|&u| self.sharp.contains(&edge(v, u))).collect();
        if !on_boundary.is_empty() {
            let corner_here = self.boundary == Boundary::EdgeAndCorner && faces_of_v.len() == 1;
            // Interior creases that reach the boundary make a corner.
            if self.boundary == Boundary::None
                || on_boundary.len() != 2
                || corner_here
                || creased.iter().any(|u| !on_boundary.contains(u))
            {
                return Kind::Keep;
            }
            return Kind::Curve(on_boundary[0], on_boundary[1]);
        }
        match creased.len() {
            0 | 1 if faces_of_v.len() == neighbours.len() => Kind::Smooth,
            2 => Kind::Curve(creased[0], creased[1]),
            _ => Kind::Keep,
        }
    }

    /// Point `v`'s limit position (module docs).
    fn limit_row(&self, v: u32) -> Combination {
        self.vertex_row(v, Rule::Limit)
    }

    /// Point `v` after one subdivision step (`Rule::Step`: its vertex point) or at its limit
    /// (`Rule::Limit`), as a combination of this level's points (module docs).
    fn vertex_row(&self, v: u32, rule: Rule) -> Combination {
        let mut row = Combination::default();
        match self.kind(v) {
            Kind::Keep => row.add(v, 1.0),
            Kind::Curve(a, b) => {
                let end = if rule == Rule::Limit { 1.0 / 6.0 } else { 1.0 / 8.0 };
                row.add(a, end);
                row.add(v, 1.0 - 2.0 * end);
                row.add(b, end);
            }
            Kind::Smooth => {
                let neighbours = &self.neighbours[v as usize];
                let nf = neighbours.len() as f64;
                match self.scheme {
                    Scheme::Loop => {
                        let beta = loop_beta(nf);
                        let w = if rule == Rule::Limit { 1.0 / (nf + 3.0 / (8.0 * beta)) } else { beta };
                        row.add(v, 1.0 - nf * w);
                        neighbours.iter().for_each(|&u| row.add(u, w));
                    }
                    Scheme::CatmullClark => {
                        // Step: (Q + 2 R + (n - 3) v) / n, Q the mean face point, R the mean
                        // edge midpoint. Limit: one more step, then the all-quad one-ring's
                        // limit, (n² V + 4 Σ E + Σ F) / (n (n + 5)) with 4 E = v + u + F_a + F_b.
                        // Both are a Σ F + b Σ (v + u) + c Σ (F_a + F_b) + d v over the faces
                        // and edges at v.
                        let (faces, edges, edge_faces, own) = if rule == Rule::Limit {
                            let s = 1.0 / (nf * (nf + 5.0));
                            (2.0 * s, 2.0 * s, s, nf * (nf - 3.0) * s)
                        } else {
                            (1.0 / (nf * nf), 1.0 / (nf * nf), 0.0, (nf - 3.0) / nf)
                        };
                        for &f in &self.faces_of[v as usize] {
                            row.add_face(&self.faces[f as usize], faces);
                        }
                        for &u in neighbours {
                            row.add(v, edges);
                            row.add(u, edges);
                            if edge_faces != 0.0 {
                                for &f in &self.edge_faces[&edge(v, u)] {
                                    row.add_face(&self.faces[f as usize], edge_faces);
                                }
                            }
                        }
                        row.add(v, own);
                    }
                }
            }
        }
        row
    }

    /// One subdivision step: each new point as a combination of this level's points (vertex
    /// points first, in this level's order, then Catmull-Clark's face points, then the edge
    /// points by ascending edge), the new faces, and the new sharp edges and corners.
    fn refine(&self) -> (Vec<Combination>, Cage) {
        let n = self.num_points();
        let mut edges: Vec<(u32, u32)> = self.edge_faces.keys().copied().collect();
        edges.sort_unstable();
        let face_base = n as u32;
        let edge_base =
            face_base + if self.scheme == Scheme::CatmullClark { self.faces.len() as u32 } else { 0 };
        let edge_point: HashMap<(u32, u32), u32> =
            edges.iter().enumerate().map(|(k, &e)| (e, edge_base + k as u32)).collect();
        let mut rows: Vec<Combination> = Vec::with_capacity(edge_base as usize + edges.len());
        // Vertex points.
        rows.extend((0..n as u32).map(|v| self.vertex_row(v, Rule::Step)));
        // Face points.
        if self.scheme == Scheme::CatmullClark {
            for face in &self.faces {
                let mut row = Combination::default();
                row.add_face(face, 1.0);
                rows.push(row);
            }
        }
        // Edge points.
        for &(a, b) in &edges {
            let mut row = Combination::default();
            if self.edge_is_sharp(a, b) {
                row.add(a, 0.5);
                row.add(b, 0.5);
            } else {
                let around = &self.edge_faces[&(a, b)];
                match self.scheme {
                    Scheme::CatmullClark => {
                        row.add(a, 0.25);
                        row.add(b, 0.25);
                        around.iter().for_each(|&f| row.add_face(&self.faces[f as usize], 0.25));
                    }
                    Scheme::Loop => {
                        row.add(a, 3.0 / 8.0);
                        row.add(b, 3.0 / 8.0);
                        for &f in around {
                            let opposite = self.faces[f as usize].iter().copied().find(|&p| p != a && p != b);
                            opposite.into_iter().for_each(|p| row.add(p, 1.0 / 8.0));
                        }
                    }
                }
            }
            rows.push(row);
        }
        // New faces, wound as their parents.
        let mut faces = Vec::new();
        for (f, face) in self.faces.iter().enumerate() {
            let k = face.len();
            let e = |i: usize| edge_point[&edge(face[i % k], face[(i + 1) % k])];
            match self.scheme {
                Scheme::CatmullClark => {
                    for (i, &v) in face.iter().enumerate() {
                        faces.push(vec![v, e(i), face_base + f as u32, e(i + k - 1)]);
                    }
                }
                Scheme::Loop => {
                    for (i, &v) in face.iter().enumerate() {
                        faces.push(vec![v, e(i), e(i + 2)]);
                    }
                    faces.push(vec![e(0), e(1), e(2)]);
                }
            }
        }
        let sharp = self
            .sharp
            .iter()
            .filter(|e| edge_point.contains_key(e))
            .flat_map(|&(a, b)| {
                let m = edge_point[&(a, b)];
                [edge(a, m), edge(m, b)]
            })
            .collect();
        let cage = Cage::new(self.scheme, self.boundary, faces, rows.len(), sharp, self.corner.clone());
        (rows, cage)
    }
}

/// Loop's vertex weight: `(5/8 - (3/8 + cos(2π/n) / 4)²) / n`.
fn loop_beta(n: f64) -> f64 {
    (5.0 / 8.0 - (3.0 / 8.0 + (2.0 * std::f64::consts::PI / n).cos() / 4.0).powi(2)) / n
}

/// Where a subdivision surface is sampled, as sums of its cage points (module docs): the limit
/// points of its once-refined mesh, whose faces the engine steps.
#[derive(Debug, Clone)]
pub struct LimitStencils {
    num_points: usize,
    /// One row per sample (compressed): the cage points and their weights, ascending.
    offsets: Vec<u32>,
    columns: Vec<u32>,
    weights: Vec<f64>,
    /// The samples' faces (USD counts and indices), wound as the cage's.
    sample_counts: Vec<i32>,
    sample_indices: Vec<i32>,
    /// Samples sharing a face with each sample (compressed rows), for growing the solve region.
    ring_offsets: Vec<u32>,
    ring: Vec<u32>,
    /// The samples each cage point weighs in (compressed rows, ascending).
    reader_offsets: Vec<u32>,
    readers: Vec<u32>,
}

impl LimitStencils {
    /// The samples of a mesh's USD faces under `scheme` and `boundary`, with its sharp `tags`:
    /// the limit points of the cage refined `levels` times (0: the cage points' own; 1: also
    /// each face's and edge's). Faces are checked as `crate::check_faces` checks them; `loop`
    /// needs triangles.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        name: &str,
        face_vertex_counts: &[i32],
        face_vertex_indices: &[i32],
        num_points: usize,
        scheme: Scheme,
        boundary: Boundary,
        tags: &Tags,
        levels: u32,
    ) -> Result<Self> {
        if levels > MAX_SUBDIVISION_LEVELS {
            return Err(Error::parameter(
                name,
                format!("subdivision levels {levels}; use 0 to {MAX_SUBDIVISION_LEVELS}"),
            ));
        }
        crate::check_faces(name, face_vertex_counts, face_vertex_indices, num_points)?;
        if scheme == Scheme::Loop && face_vertex_counts.iter().any(|&c| c != 3) {
            return Err(Error::geometry(
                name,
                "subdivisionScheme is 'loop', which subdivides triangles, but some faces are not \
                 triangles; use catmullClark or triangulate the mesh",
            ));
        }
        let (sharp_edges, corners) = tags.sharp(name, num_points)?;
        let mut faces = Vec::with_capacity(face_vertex_counts.len());
        let mut start = 0usize;
        for &count in face_vertex_counts {
            faces
                .push(face_vertex_indices[start..start + count as usize].iter().map(|&i| i as u32).collect());
            start += count as usize;
        }
        let cage = Cage::new(
            scheme,
            boundary,
            faces,
            num_points,
            sharp_edges.into_iter().collect(),
            corners.into_iter().collect(),
        );
        let (refine, refined) = if levels == 0 {
            let identity = (0..num_points as u32)
                .map(|v| {
                    let mut row = Combination::default();
                    row.add(v, 1.0);
                    row
                })
                .collect();
            (identity, cage)
        } else {
            cage.refine()
        };
        // Each sample's limit point over the refined points, then over the cage's.
        let rows: Vec<Vec<(u32, f64)>> = (0..refined.num_points() as u32)
            .into_par_iter()
            .with_min_len(PAR_MIN_LEN / 16)
            .map(|m| {
                let mut row = Combination::default();
                for (&p, &w) in &refined.limit_row(m).0 {
                    row.add_scaled(&refine[p as usize], w);
                }
                row.sorted()
            })
            .collect();
        let mut stencils = Self {
            num_points,
            offsets: vec![0],
            columns: Vec::new(),
            weights: Vec::new(),
            sample_counts: refined.faces.iter().map(|f| f.len() as i32).collect(),
            sample_indices: refined.faces.iter().flatten().map(|&p| p as i32).collect(),
            ring_offsets: vec![0],
            ring: Vec::new(),
            reader_offsets: vec![0; num_points + 1],
            readers: Vec::new(),
        };
        for row in &rows {
            row.iter().for_each(|&(c, _)| stencils.reader_offsets[c as usize + 1] += 1);
        }
        for c in 0..num_points {
            stencils.reader_offsets[c + 1] += stencils.reader_offsets[c];
        }
        let mut fill = stencils.reader_offsets.clone();
        stencils.readers = vec![0; stencils.reader_offsets[num_points] as usize];
        for (m, row) in rows.iter().enumerate() {
            for &(c, _) in row {
                stencils.readers[fill[c as usize] as usize] = m as u32;
                fill[c as usize] += 1;
            }
        }
        for row in rows {
            stencils.columns.extend(row.iter().map(|&(p, _)| p));
            stencils.weights.extend(row.iter().map(|&(_, w)| w));
            stencils.offsets.push(stencils.columns.len() as u32);
        }
        for m in 0..refined.num_points() {
            let mut ring: Vec<u32> = refined.faces_of[m]
                .iter()
                .flat_map(|&f| refined.faces[f as usize].iter().copied())
                .filter(|&p| p as usize != m)
                .collect();
            ring.sort_unstable();
            ring.dedup();
            stencils.ring.extend_from_slice(&ring);
            stencils.ring_offsets.push(stencils.ring.len() as u32);
        }
        Ok(stencils)
    }

    /// Cage points.
    pub fn num_points(&self) -> usize {
        self.num_points
    }

    /// Samples of the limit surface: the cage points' own limit points first (sample `v` is
    /// cage point `v`'s), then the refined mesh's face and edge points'.
    pub fn num_samples(&self) -> usize {
        self.offsets.len() - 1
    }

    /// The samples' faces, as USD `faceVertexCounts` and `faceVertexIndices`.
    pub fn sample_faces(&self) -> (&[i32], &[i32]) {
        (&self.sample_counts, &self.sample_indices)
    }

    /// Sample `m`'s stencil: (cage point, weight) pairs, ascending.
    pub fn row(&self, m: usize) -> impl Iterator<Item = (u32, f64)> + '_ {
        let range = self.offsets[m] as usize..self.offsets[m + 1] as usize;
        self.columns[range.clone()].iter().copied().zip(self.weights[range].iter().copied())
    }

    /// The samples of `cage`'s limit surface.
    pub fn limit_points(&self, cage: &[Point]) -> Vec<Point> {
        (0..self.num_samples())
            .into_par_iter()
            .with_min_len(PAR_MIN_LEN)
            .map(|m| {
                let mut p = nalgebra::Vector3::<f64>::zeros();
                for (c, w) in self.row(m) {
                    p += cage[c as usize].coords.cast::<f64>() * w;
                }
                Point::from(p.cast::<Real>())
            })
            .collect()
    }

    /// A per-cage-point value per sample: the stencil's weighted mean.
    pub fn sample_means(&self, per_point: &[Real]) -> Vec<Real> {
        (0..self.num_samples())
            .map(|m| self.row(m).map(|(c, w)| per_point[c as usize] as f64 * w).sum::<f64>() as Real)
            .collect()
    }

    /// A per-cage-point label per sample: the label of its heaviest cage point (the lowest
    /// label among equally heavy ones, as on a subset's border).
    pub fn sample_labels(&self, labels: &[i32]) -> Vec<i32> {
        (0..self.num_samples())
            .map(|m| {
                let heaviest = self.row(m).map(|(_, w)| w).fold(0.0, f64::max);
                self.row(m)
                    .filter(|&(_, w)| w >= heaviest * (1.0 - 1e-9))
                    .map(|(c, _)| labels[c as usize])
                    .min()
                    .unwrap_or(0)
            })
            .collect()
    }

    /// For each sample the first sample it is a copy of (`crate::Weld::from_first_copies`'s
    /// input), given the cage's `first_copy`: samples whose stencils are the same once each
    /// cage point is read as its first copy (a UV seam's two sides give equal limit points).
    pub fn sample_copies(&self, first_copy: &[u32]) -> Vec<u32> {
        let mut first_of_key: HashMap<Vec<(u32, i64)>, u32> = HashMap::new();
        (0..self.num_samples() as u32)
            .map(|m| {
                let mut row = Combination::default();
                self.row(m as usize).for_each(|(c, w)| row.add(first_copy[c as usize], w));
                let key: Vec<(u32, i64)> = row
                    .sorted()
                    .into_iter()
                    .map(|(c, w)| (c, (w * (1u64 << 40) as f64).round() as i64))
                    .collect();
                *first_of_key.entry(key).or_insert(m)
            })
            .collect()
    }

    /// The cage displacement `c` whose samples' displacement `S c` is `displacement` at the
    /// ascending `displaced` samples and zero at the other samples within [`SOLVE_RINGS`]
    /// rings of them, in least squares (CGLS per axis, [`SINK_ROUNDS`] weighing the samples
    /// left short of the dent more, each from the last). Only the cage points those samples
    /// read move. Returns them, ascending, and `c` at them; every other cage point keeps its
    /// input.
    pub fn cage_displacement(&self, displaced: &[u32], displacement: &[Vector]) -> (Vec<u32>, Vec<Vector>) {
        if displaced.is_empty() {
            return (Vec::new(), Vec::new());
        }
        let mut region: Vec<u32> = displaced.to_vec();
        let mut frontier = region.clone();
        for _ in 0..SOLVE_RINGS {
            let mut next: Vec<u32> = frontier
                .iter()
                .flat_map(|&m| {
                    self.ring
                        [self.ring_offsets[m as usize] as usize..self.ring_offsets[m as usize + 1] as usize]
                        .iter()
                        .copied()
                })
                .collect();
            next.sort_unstable();
            next.dedup();
            next.retain(|m| region.binary_search(m).is_err());
            region.extend_from_slice(&next);
            region.sort_unstable();
            frontier = next;
        }
        // The cage points the region's samples read are the unknowns; every sample any of
        // them weighs in is an equation (so that the surface beyond the region stays put).
        let mut points: Vec<u32> =
            region.iter().flat_map(|&m| self.row(m as usize).map(|(c, _)| c)).collect();
        points.sort_unstable();
        points.dedup();
        let mut region: Vec<u32> = points
            .iter()
            .flat_map(|&c| {
                self.readers
                    [self.reader_offsets[c as usize] as usize..self.reader_offsets[c as usize + 1] as usize]
                    .iter()
                    .copied()
            })
            .collect();
        region.sort_unstable();
        region.dedup();
        let local: HashMap<u32, usize> = points.iter().enumerate().map(|(k, &c)| (c, k)).collect();
        let rows: Vec<Vec<(usize, f64)>> = region
            .iter()
            .map(|&m| self.row(m as usize).filter_map(|(c, w)| local.get(&c).map(|&k| (k, w))).collect())
            .collect();
        let mut target = vec![[0.0f64; 3]; region.len()];
        for (&m, d) in displaced.iter().zip(displacement) {
            let k = region.binary_search(&m).expect("displaced samples are in the region");
            target[k] = [d.x as f64, d.y as f64, d.z as f64];
        }
        let largest = target.iter().flatten().fold(0.0f64, |a, &b| a.max(b.abs()));
        // Where the cage cannot take the dent's shape (a dent narrower than its faces), least
        // squares would leave some samples short of the dent (inside the collider) and others
        // past it; rounds that weigh the samples left short more trade sinking for floating.
        let mut weight = vec![1.0f64; region.len()];
        let mut cage = vec![[0.0f64; 3]; points.len()];
        for _ in 0..SINK_ROUNDS {
            let weighted: Vec<Vec<(usize, f64)>> = rows
                .iter()
                .zip(&weight)
                .map(|(row, &w)| row.iter().map(|&(k, x)| (k, x * w.sqrt())).collect())
                .collect();
            for axis in 0..3 {
                let t: Vec<f64> = target.iter().zip(&weight).map(|(t, &w)| t[axis] * w.sqrt()).collect();
                let c = cgls(&weighted, &t, cage.iter().map(|c| c[axis]).collect());
                cage.iter_mut().zip(c).for_each(|(v, x)| v[axis] = x);
            }
            let mut short = false;
            for ((row, t), w) in rows.iter().zip(&target).zip(weight.iter_mut()) {
                let length = (t[0] * t[0] + t[1] * t[1] + t[2] * t[2]).sqrt();
                if length == 0.0 {
                    continue;
                }
                let mut got = [0.0f64; 3];
                for &(k, x) in row {
                    (0..3).for_each(|a| got[a] += x * cage[k][a]);
                }
                let along = (0..3).map(|a| got[a] * t[a]).sum::<f64>() / length;
                if length - along > SINK_SHARE * largest {
                    *w *= 10.0;
                    short = true;
                }
            }
            if !short {
                break;
            }
        }
        let moved: Vec<(u32, Vector)> = points
            .iter()
            .copied()
            .zip(cage.iter().map(|c| Vector::new(c[0] as Real, c[1] as Real, c[2] as Real)))
            .filter(|(_, c)| *c != Vector::zeros())
            .collect();
        moved.into_iter().unzip()
    }
}

/// Least squares `min |A x - t|` by conjugate gradients on the normal equations (CGLS), from
/// `x`; `rows` are A's rows over `x.len()` unknowns. Stops when the residual of the normal
/// equations is under [`SOLVE_TOLERANCE`] of its start (or after [`SOLVE_SWEEPS`]).
fn cgls(rows: &[Vec<(usize, f64)>], t: &[f64], mut x: Vec<f64>) -> Vec<f64> {
    let columns = x.len();
    let times =
        |x: &[f64]| -> Vec<f64> { rows.iter().map(|row| row.iter().map(|&(k, w)| w * x[k]).sum()).collect() };
    let times_transposed = |y: &[f64]| -> Vec<f64> {
        let mut out = vec![0.0; columns];
        for (row, &yi) in rows.iter().zip(y) {
            row.iter().for_each(|&(k, w)| out[k] += w * yi);
        }
        out
    };
    let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| x * y).sum::<f64>();
    let mut r: Vec<f64> = t.iter().zip(times(&x)).map(|(t, ax)| t - ax).collect();
    let mut s = times_transposed(&r);
    let mut p = s.clone();
    let mut gamma = dot(&s, &s);
    let tolerance = SOLVE_TOLERANCE * gamma.sqrt();
    for _ in 0..SOLVE_SWEEPS {
        if gamma.sqrt() <= tolerance || gamma == 0.0 {
            break;
        }
        let q = times(&p);
        let qq = dot(&q, &q);
        if qq == 0.0 {
            break;
        }
        let alpha = gamma / qq;
        x.iter_mut().zip(&p).for_each(|(x, p)| *x += alpha * p);
        r.iter_mut().zip(&q).for_each(|(r, q)| *r -= alpha * q);
        s = times_transposed(&r);
        let next = dot(&s, &s);
        let beta = next / gamma;
        gamma = next;
        p.iter_mut().zip(&s).for_each(|(p, s)| *p = s + beta * *p);
    }
    x
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Once-refined stencils of a test mesh (named "m").
    fn stencils(
        counts: &[i32],
        indices: &[i32],
        num_points: usize,
        scheme: Scheme,
        boundary: Boundary,
        tags: &Tags,
    ) -> Result<LimitStencils> {
        LimitStencils::new("m", counts, indices, num_points, scheme, boundary, tags, 1)
    }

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
        let s =
            stencils(&counts, &indices, 25, Scheme::CatmullClark, Boundary::EdgeAndCorner, &Tags::default())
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
        let edge_only =
            stencils(&counts, &indices, 25, Scheme::CatmullClark, Boundary::EdgeOnly, &Tags::default())
                .unwrap();
        assert_eq!(edge_only.row(0).count(), 3, "edgeOnly smooths the corner");
    }

    #[test]
    fn a_regular_loop_point_has_the_textbook_limit_stencil() {
        // A hexagon fan around point 0.
        let counts = [3; 6];
        let indices: Vec<i32> = (0..6).flat_map(|k| [0, 1 + k, 1 + (k + 1) % 6]).collect();
        let s =
            stencils(&counts, &indices, 7, Scheme::Loop, Boundary::EdgeAndCorner, &Tags::default()).unwrap();
        let row: HashMap<u32, f64> = s.row(0).collect();
        assert!((row[&0] - 0.5).abs() < 1e-12);
        for k in 1..7 {
            assert!((row[&k] - 1.0 / 12.0).abs() < 1e-12);
        }
        assert!(stencils(&[4], &[0, 1, 2, 3], 4, Scheme::Loop, Boundary::None, &Tags::default()).is_err());
    }

    #[test]
    fn rows_sum_to_one_and_a_plane_stays_a_plane() {
        let (counts, indices, points) = grid(6);
        let s =
            stencils(&counts, &indices, 36, Scheme::CatmullClark, Boundary::EdgeAndCorner, &Tags::default())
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
        let s =
            stencils(&counts, &indices, 25, Scheme::CatmullClark, Boundary::EdgeAndCorner, &tags).unwrap();
        let row: HashMap<u32, f64> = s.row(12).collect();
        assert_eq!(row.len(), 3);
        assert!((row[&11] - 1.0 / 6.0).abs() < 1e-12 && (row[&13] - 1.0 / 6.0).abs() < 1e-12);
        assert_eq!(s.row(6).count(), 9, "a corner softer than SHARP is smooth");
        let bad = Tags { crease_indices: vec![1, 2], crease_lengths: vec![3], ..Tags::default() };
        assert!(stencils(&counts, &indices, 25, Scheme::CatmullClark, Boundary::None, &bad).is_err());
    }

    #[test]
    fn the_cage_displacement_gives_the_limit_displacement() {
        let (counts, indices, points) = grid(13);
        let s =
            stencils(&counts, &indices, 169, Scheme::CatmullClark, Boundary::EdgeAndCorner, &Tags::default())
                .unwrap();
        assert_eq!(s.num_samples(), 169 + 144 + 2 * 12 * 13, "cage, face and edge points");
        // A smooth dent of radius 3 about the centre, at every sample it reaches.
        let samples = s.limit_points(&points);
        let centre = Point::new(6.0, 6.0, 0.0);
        let dent = |p: &Point| {
            let r2 = (p - centre).norm_squared() / 9.0;
            if r2 < 1.0 {
                -(1.0 - r2).powi(2)
            } else {
                0.0
            }
        };
        let displaced: Vec<u32> =
            (0..s.num_samples() as u32).filter(|&m| dent(&samples[m as usize]) != 0.0).collect();
        let d: Vec<Vector> =
            displaced.iter().map(|&m| Vector::new(0.0, 0.0, dent(&samples[m as usize]))).collect();
        let (moved, cage) = s.cage_displacement(&displaced, &d);
        let mut dented = points.clone();
        for (&v, c) in moved.iter().zip(&cage) {
            dented[v as usize] += c;
        }
        let after = s.limit_points(&dented);
        let worst = (0..s.num_samples())
            .map(|m| (after[m].z - samples[m].z - dent(&samples[m])).abs())
            .fold(0.0, Real::max);
        assert!(worst < 0.03, "the limit surface is {worst} from the dent (of depth 1)");
        let centre_point = moved.iter().position(|&v| v == 6 * 13 + 6).unwrap();
        assert!(cage[centre_point].z < -1.0, "the cage goes deeper than its limit");
        assert!(moved.len() < 169, "far from the dent the cage is the input's");
    }
}
