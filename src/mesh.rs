//! Mesh topology: fan triangulation of USD polygons, vertex adjacency, vertex normals.
//!
//! A [`Topology`] is built once per mesh per shot; positions come with every frame.

use rayon::prelude::*;

use crate::error::Result;
use crate::faces::check_faces;
use crate::math::{Point, Real, Vector};

/// Below this many vertices a loop stays on one thread (a rayon fork-join costs ~15 µs).
pub const PAR_MIN_LEN: usize = 4096;

/// The same for loops over a few vertices that each do more work (normals, ray casts).
pub const PAR_MIN_SPARSE: usize = 256;

/// The vertices a thread takes at a time while a [`Topology`] is built.
pub const TOPOLOGY_BLOCK: usize = 16384;

/// Triangles and vertex adjacency of one mesh, in compressed-row form.
#[derive(Debug, Clone)]
pub struct Topology {
    /// Number of points.
    pub num_points: usize,
    /// Counter-clockwise triangles (right-handed), after fan triangulation.
    pub triangles: Vec<[u32; 3]>,
    neighbor_offsets: Vec<u32>,
    neighbors: Vec<u32>,
    triangle_offsets: Vec<u32>,
    vertex_triangles: Vec<u32>,
    /// One bit per vertex: it is on a closed surface ([`Topology::on_closed_surface`]).
    closed_bits: Vec<u64>,
}

impl Topology {
    /// Fan-triangulate USD `faceVertexCounts`/`faceVertexIndices`.
    ///
    /// `left_handed` flips the winding so that normals point outward for `orientation = leftHanded`.
    /// The faces are checked first ([`check_faces`]: at least three vertices each, indices in
    /// `0..num_points`).
    pub fn from_polygons(
        name: &str,
        face_vertex_counts: &[i32],
        face_vertex_indices: &[i32],
        num_points: usize,
        left_handed: bool,
    ) -> Result<Self> {
        check_faces(name, face_vertex_counts, face_vertex_indices, num_points)?;
        let mut triangles = Vec::with_capacity(face_vertex_indices.len());
        let mut start = 0usize;
        for &count in face_vertex_counts {
            let face_indices = &face_vertex_indices[start..start + count as usize];
            for k in 1..face_indices.len() - 1 {
                let (a, b, c) = (face_indices[0] as u32, face_indices[k] as u32, face_indices[k + 1] as u32);
                triangles.push(if left_handed { [a, c, b] } else { [a, b, c] });
            }
            start += count as usize;
        }
        Ok(Self::from_triangles(num_points, triangles))
    }

    /// Build adjacency from triangles whose indices are known to be in range.
    pub fn from_triangles(num_points: usize, triangles: Vec<[u32; 3]>) -> Self {
        // Vertex -> triangles.
        let mut triangle_counts = vec![0u32; num_points + 1];
        for t in &triangles {
            for &v in t {
                triangle_counts[v as usize + 1] += 1;
            }
        }
        let triangle_offsets = prefix_sum(&triangle_counts);
        let mut fill = triangle_offsets.clone();
        let mut vertex_triangles = vec![0u32; triangles.len() * 3];
        for (ti, t) in triangles.iter().enumerate() {
            for &v in t {
                vertex_triangles[fill[v as usize] as usize] = ti as u32;
                fill[v as usize] += 1;
            }
        }
        // Vertex -> unique neighbours, sorted, and whether its edges are closed; built in fixed
        // blocks of vertices on the threads and joined in order (the same whatever the thread
        // count).
        let blocks: Vec<(Vec<u32>, Vec<u32>, Vec<bool>)> = (0..num_points.div_ceil(TOPOLOGY_BLOCK))
            .into_par_iter()
            .map(|block| {
                let vertices = block * TOPOLOGY_BLOCK..((block + 1) * TOPOLOGY_BLOCK).min(num_points);
                let mut counts = Vec::with_capacity(vertices.len());
                let mut closed = Vec::with_capacity(vertices.len());
                let (mut lists, mut next, mut prev) = (Vec::new(), Vec::new(), Vec::new());
                for v in vertices {
                    let at_v =
                        &vertex_triangles[triangle_offsets[v] as usize..triangle_offsets[v + 1] as usize];
                    let before = lists.len();
                    closed.push(adjacency_at(&triangles, at_v, v as u32, (&mut next, &mut prev), &mut lists));
                    counts.push((lists.len() - before) as u32);
                }
                (counts, lists, closed)
            })
            .collect();
        let mut neighbor_offsets = Vec::with_capacity(num_points + 1);
        neighbor_offsets.push(0u32);
        let mut neighbors = Vec::with_capacity(blocks.iter().map(|(_, lists, _)| lists.len()).sum());
        let mut closed = Vec::with_capacity(num_points);
        for (counts, lists, closed_block) in blocks {
            for count in counts {
                neighbor_offsets.push(neighbor_offsets[neighbor_offsets.len() - 1] + count);
            }
            neighbors.extend_from_slice(&lists);
            closed.extend_from_slice(&closed_block);
        }
        let mut topology = Self {
            num_points,
            triangles,
            neighbor_offsets,
            neighbors,
            triangle_offsets,
            vertex_triangles,
            closed_bits: Vec::new(),
        };
        topology.closed_bits = topology.closed_surface_bits(&closed);
        topology
    }

    /// Is vertex `v` on a closed surface: a connected part of the mesh in which every edge is
    /// shared by exactly two faces, wound the same way? Behind such skin is the body (and its
    /// winding is checked when the shot opens), so its normals tell the outside; an open
    /// surface (a sheet, a fin, a shell with a seam) can be touched from either side.
    #[inline]
    pub fn on_closed_surface(&self, v: usize) -> bool {
        self.closed_bits.get(v / 64).is_some_and(|w| w >> (v % 64) & 1 == 1)
    }

    /// The bits of [`Topology::on_closed_surface`]: union the vertices of each triangle into
    /// parts, and mark a part open where an edge at one of its vertices is not used exactly
    /// once each way (a boundary, a fin, a face wound the other way, a degenerate face):
    /// `closed[v]` says whether the edges at `v` are ([`adjacency_at`]).
    fn closed_surface_bits(&self, closed: &[bool]) -> Vec<u64> {
        let n = self.num_points;
        let mut parent: Vec<u32> = (0..n as u32).collect();
        fn root(parent: &mut [u32], mut k: u32) -> u32 {
            while parent[k as usize] != k {
                parent[k as usize] = parent[parent[k as usize] as usize];
                k = parent[k as usize];
            }
            k
        }
        for t in &self.triangles {
            let a = root(&mut parent, t[0]);
            for &w in &t[1..] {
                let b = root(&mut parent, w);
                if a != b {
                    let (lo, hi) = (a.min(b), a.max(b));
                    parent[hi as usize] = lo;
                }
            }
        }
        let mut open = vec![false; n];
        for v in (0..n).filter(|&v| !closed[v]) {
            let r = root(&mut parent, v as u32) as usize;
            open[r] = true;
        }
        let mut bits = vec![0u64; n.div_ceil(64)];
        for v in 0..n {
            let r = root(&mut parent, v as u32) as usize;
            if !self.vertex_triangles(v).is_empty() && !open[r] {
                bits[v / 64] |= 1 << (v % 64);
            }
        }
        bits
    }

    /// Heap bytes held (for the memory bench).
    pub fn heap_bytes(&self) -> usize {
        self.triangles.capacity() * 12
            + 4 * (self.neighbor_offsets.capacity()
                + self.neighbors.capacity()
                + self.triangle_offsets.capacity()
                + self.vertex_triangles.capacity())
            + 8 * self.closed_bits.capacity()
    }

    /// The distinct vertices sharing an edge with `v`, sorted.
    #[inline]
    pub fn neighbors(&self, v: usize) -> &[u32] {
        &self.neighbors[self.neighbor_offsets[v] as usize..self.neighbor_offsets[v + 1] as usize]
    }

    /// Triangles that use `v`.
    #[inline]
    pub fn vertex_triangles(&self, v: usize) -> &[u32] {
        &self.vertex_triangles[self.triangle_offsets[v] as usize..self.triangle_offsets[v + 1] as usize]
    }

    /// Area-weighted unit vertex normals of `points` (zero for isolated or fully degenerate vertices).
    pub fn par_vertex_normals(&self, points: &[Point], normals: &mut [Vector]) {
        let at = Positions::exact(points);
        normals.par_iter_mut().with_min_len(PAR_MIN_LEN).enumerate().for_each(|(v, n)| {
            *n = self.vertex_normal(&at, v);
        });
    }

    /// The area-weighted unit normal at `v` (zero for an isolated or fully degenerate vertex),
    /// with the points given by `at` (so that one vertex costs only its own triangles).
    #[inline]
    pub fn vertex_normal(&self, at: &impl PointsAt, v: usize) -> Vector {
        let mut sum = Vector::zeros();
        for &ti in self.vertex_triangles(v) {
            let [a, b, c] = self.triangles[ti as usize];
            let (pa, pb, pc) = (at.point(a as usize), at.point(b as usize), at.point(c as usize));
            sum += (pb - pa).cross(&(pc - pa));
        }
        let len = sum.norm();
        if len > Real::MIN_POSITIVE && len.is_finite() {
            sum / len
        } else {
            Vector::zeros()
        }
    }

    /// Mean length of the edges at `v` (0 for an isolated vertex).
    #[inline]
    pub fn mean_edge_length(&self, at: &impl PointsAt, v: usize) -> Real {
        let nb = self.neighbors(v);
        if nb.is_empty() {
            return 0.0;
        }
        let p = at.point(v);
        let sum: Real = nb.iter().map(|&w| (at.point(w as usize) - p).norm()).sum();
        sum / nb.len() as Real
    }
}

/// Where the points of a mesh are, vertex by vertex: lets a step read only the vertices it
/// needs, without building a full array per substep.
pub trait PointsAt: Sync {
    /// The position of vertex `v`, world space.
    fn point(&self, v: usize) -> Point;
}

/// The input animation inside a frame: linear from the previous frame's points to this
/// frame's, at `alpha` in (0, 1] (1 is exactly this frame's points).
#[derive(Debug, Clone, Copy)]
pub struct Positions<'a> {
    from: &'a [Point],
    to: &'a [Point],
    alpha: Real,
}

impl<'a> Positions<'a> {
    /// Exactly `points`.
    pub fn exact(points: &'a [Point]) -> Self {
        Self { from: points, to: points, alpha: 1.0 }
    }

    /// `from + (to - from) * alpha`; `alpha >= 1` is exactly `to`.
    pub fn between(from: &'a [Point], to: &'a [Point], alpha: Real) -> Self {
        debug_assert_eq!(from.len(), to.len());
        Self { from, to, alpha }
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        self.to.len()
    }
}

impl PointsAt for Positions<'_> {
    #[inline]
    fn point(&self, v: usize) -> Point {
        if self.alpha >= 1.0 {
            self.to[v]
        } else {
            let p = self.from[v];
            p + (self.to[v] - p) * self.alpha
        }
    }
}

/// Points displaced at a few vertices: `base`, plus `displacement[slot[v]]` where `slot[v]`
/// is an index into `displacement` (any larger value means not displaced).
pub struct Displaced<'a, P: PointsAt> {
    /// The undisplaced points.
    pub base: &'a P,
    /// Per vertex: its index in `displacement`, or a larger value.
    pub slot: &'a [u32],
    /// The displacements.
    pub displacement: &'a [Vector],
}

impl<P: PointsAt> PointsAt for Displaced<'_, P> {
    #[inline]
    fn point(&self, v: usize) -> Point {
        let p = self.base.point(v);
        match self.displacement.get(self.slot[v] as usize) {
            Some(d) => p + d,
            None => p,
        }
    }
}

/// The sorted distinct neighbours of `v` (the other vertices of its faces `at_v`), appended to
/// `neighbours`; and whether every edge at `v` is used exactly once each way, by faces that are
/// not degenerate. Each face at `v` has one edge out of it (to the vertex after `v`) and one
/// into it (from the vertex before); so the edges are, exactly when the vertices after `v` are
/// distinct, the vertices before are distinct, and the two are the same set, which is then the
/// neighbours. `scratch` is two lists for those vertices.
fn adjacency_at(
    triangles: &[[u32; 3]],
    at_v: &[u32],
    v: u32,
    (next, prev): (&mut Vec<u32>, &mut Vec<u32>),
    neighbours: &mut Vec<u32>,
) -> bool {
    next.clear();
    prev.clear();
    for &ti in at_v {
        let t = triangles[ti as usize];
        if t[0] == t[1] || t[1] == t[2] || t[0] == t[2] {
            // A degenerate face: its other vertices are neighbours all the same.
            next.clear();
            next.extend(at_v.iter().flat_map(|&ti| triangles[ti as usize]).filter(|&w| w != v));
            next.sort_unstable();
            next.dedup();
            neighbours.extend_from_slice(next);
            return false;
        }
        let k = t.iter().position(|&w| w == v).unwrap_or_default();
        next.push(t[(k + 1) % 3]);
        prev.push(t[(k + 2) % 3]);
    }
    next.sort_unstable();
    prev.sort_unstable();
    let (mut i, mut j) = (0, 0);
    loop {
        let w = match (next.get(i), prev.get(j)) {
            (Some(&a), Some(&b)) => a.min(b),
            (Some(&a), None) => a,
            (None, Some(&b)) => b,
            (None, None) => break,
        };
        while next.get(i) == Some(&w) {
            i += 1;
        }
        while prev.get(j) == Some(&w) {
            j += 1;
        }
        neighbours.push(w);
    }
    next.windows(2).all(|w| w[0] < w[1]) && next == prev
}

fn prefix_sum(counts: &[u32]) -> Vec<u32> {
    let mut out = Vec::with_capacity(counts.len());
    let mut acc = 0u32;
    for &c in counts {
        acc += c;
        out.push(acc);
    }
    out
}

/// A flat `n` x `n` grid of unit cells in z = 0, two triangles a cell (for the unit tests).
#[cfg(test)]
pub(crate) fn unit_grid(n: usize) -> (Topology, Vec<Point>) {
    let points: Vec<Point> = (0..n * n).map(|k| Point::new((k % n) as Real, (k / n) as Real, 0.0)).collect();
    let mut triangles = Vec::new();
    for j in 0..n - 1 {
        for i in 0..n - 1 {
            let a = (j * n + i) as u32;
            triangles.push([a, a + 1, a + n as u32 + 1]);
            triangles.push([a, a + n as u32 + 1, a + n as u32]);
        }
    }
    (Topology::from_triangles(n * n, triangles), points)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quad_is_fan_triangulated_and_adjacent() {
        let t = Topology::from_polygons("quad", &[4], &[0, 1, 2, 3], 4, false).unwrap();
        assert_eq!(t.triangles, vec![[0, 1, 2], [0, 2, 3]]);
        assert_eq!(t.neighbors(0), &[1, 2, 3]);
        assert_eq!(t.neighbors(1), &[0, 2]);
    }

    #[test]
    fn out_of_range_index_is_an_error() {
        let e = Topology::from_polygons("m", &[3], &[0, 1, 5], 3, false).unwrap_err();
        assert!(e.to_string().contains("faceVertexIndices has values in [0, 5]"), "{e}");
    }

    /// The definition [`adjacency_at`] stands for: each neighbour's edge counted in both
    /// directions over every face at the vertex.
    fn closed_at_by_counting(t: &Topology, v: usize) -> bool {
        t.neighbors(v).iter().all(|&w| {
            let (mut out, mut into) = (0, 0);
            for &ti in t.vertex_triangles(v) {
                let f = t.triangles[ti as usize];
                for k in 0..3 {
                    let (a, b) = (f[k], f[(k + 1) % 3]);
                    out += usize::from(a == v as u32 && b == w);
                    into += usize::from(a == w && b == v as u32);
                }
            }
            out == 1 && into == 1
        }) && t.vertex_triangles(v).iter().all(|&ti| {
            let f = t.triangles[ti as usize];
            f[0] != f[1] && f[1] != f[2] && f[0] != f[2]
        })
    }

    #[test]
    fn adjacency_at_is_the_count_of_each_edge_both_ways_and_every_other_vertex() {
        // A closed octahedron, then the same with faces dropped, flipped, doubled or made
        // degenerate, and random triangle soups over few vertices (many repeats).
        let octahedron: Vec<[u32; 3]> =
            vec![[0, 2, 4], [2, 1, 4], [1, 3, 4], [3, 0, 4], [2, 0, 5], [1, 2, 5], [3, 1, 5], [0, 3, 5]];
        let mut cases = vec![octahedron.clone()];
        for k in 0..octahedron.len() {
            let mut dropped = octahedron.clone();
            dropped.remove(k);
            let mut flipped = octahedron.clone();
            flipped[k].swap(1, 2);
            let mut doubled = octahedron.clone();
            doubled.push(octahedron[k]);
            let mut degenerate = octahedron.clone();
            degenerate[k][2] = degenerate[k][0];
            cases.extend([dropped, flipped, doubled, degenerate]);
        }
        let mut state = 12345u64;
        let mut draw = |n: u64| {
            state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            ((state >> 33) % n) as u32
        };
        for _ in 0..2000 {
            let faces = 1 + draw(10) as usize;
            cases.push((0..faces).map(|_| [draw(6), draw(6), draw(6)]).collect());
        }
        let (mut next, mut prev) = (Vec::new(), Vec::new());
        let mut closed = 0;
        for triangles in cases {
            let t = Topology::from_triangles(6, triangles.clone());
            for v in 0..6 {
                let mut neighbours = Vec::new();
                let fast = adjacency_at(
                    &t.triangles,
                    t.vertex_triangles(v),
                    v as u32,
                    (&mut next, &mut prev),
                    &mut neighbours,
                );
                assert_eq!(fast, closed_at_by_counting(&t, v), "vertex {v} of {triangles:?}");
                let mut every: Vec<u32> =
                    t.vertex_triangles(v).iter().flat_map(|&ti| t.triangles[ti as usize]).collect();
                every.retain(|&w| w as usize != v);
                every.sort_unstable();
                every.dedup();
                assert_eq!(neighbours, every, "vertex {v} of {triangles:?}");
                assert_eq!(t.neighbors(v), &every[..], "vertex {v} of {triangles:?}");
                closed += usize::from(fast && !t.vertex_triangles(v).is_empty());
            }
        }
        assert!(closed > 6, "the cases hold closed vertices ({closed})");
    }

    #[test]
    fn left_handed_flips_normals() {
        let pts = [Point::new(0.0, 0.0, 0.0), Point::new(1.0, 0.0, 0.0), Point::new(0.0, 1.0, 0.0)];
        let mut n = [Vector::zeros(); 3];
        Topology::from_polygons("r", &[3], &[0, 1, 2], 3, false).unwrap().par_vertex_normals(&pts, &mut n);
        assert!((n[0].z - 1.0).abs() < 1e-6);
        Topology::from_polygons("l", &[3], &[0, 1, 2], 3, true).unwrap().par_vertex_normals(&pts, &mut n);
        assert!((n[0].z + 1.0).abs() < 1e-6);
    }
}
