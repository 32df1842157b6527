//! Mesh topology: fan triangulation of USD polygons, vertex adjacency, vertex normals.
//!
//! A [`Topology`] is built once per mesh per shot; positions come with every frame.

use rayon::prelude::*;

use crate::error::{Error, Result};
use crate::math::{Point, Real, Vector};

/// Below this many vertices a loop stays on one thread (a rayon fork-join costs ~15 µs).
pub(crate) const PAR_MIN_LEN: usize = 4096;

/// The same for loops over a few vertices that each do more work (normals, ray casts).
pub(crate) const PAR_MIN_SPARSE: usize = 256;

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
    /// Faces with fewer than three vertices are an error; indices must be in `0..num_points`.
    pub fn from_polygons(
        name: &str,
        face_vertex_counts: &[i32],
        face_vertex_indices: &[i32],
        num_points: usize,
        left_handed: bool,
    ) -> Result<Self> {
        if num_points == 0 {
            return Err(Error::geometry(
                name,
                "the mesh has no points; give it geometry or remove the skintouch API",
            ));
        }
        let total: i64 = face_vertex_counts.iter().map(|&c| c as i64).sum();
        if total != face_vertex_indices.len() as i64 {
            return Err(Error::geometry(
                name,
                format!(
                    "faceVertexCounts add up to {total} but faceVertexIndices has {} entries; re-export the mesh",
                    face_vertex_indices.len()
                ),
            ));
        }
        let mut triangles = Vec::with_capacity(face_vertex_indices.len());
        let mut start = 0usize;
        for (face, &count) in face_vertex_counts.iter().enumerate() {
            if count < 3 {
                return Err(Error::geometry(
                    name,
                    format!("face {face} has {count} vertices; every face needs at least 3"),
                ));
            }
            let face_indices = &face_vertex_indices[start..start + count as usize];
            for &i in face_indices {
                if i < 0 || i as usize >= num_points {
                    return Err(Error::geometry(
                        name,
                        format!(
                            "face {face} uses point index {i}, outside 0..{num_points}; fix faceVertexIndices"
                        ),
                    ));
                }
            }
            for k in 1..face_indices.len() - 1 {
                let (a, b, c) = (face_indices[0] as u32, face_indices[k] as u32, face_indices[k + 1] as u32);
                triangles.push(if left_handed { [a, c, b] } else { [a, b, c] });
            }
            start += count as usize;
        }
        if triangles.is_empty() {
            return Err(Error::geometry(
                name,
                "the mesh has no faces; give it geometry or remove the skintouch API",
            ));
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
        // Vertex -> unique neighbours, sorted (deterministic).
        let mut neighbor_offsets = Vec::with_capacity(num_points + 1);
        let mut neighbors = Vec::with_capacity(triangles.len() * 3);
        neighbor_offsets.push(0u32);
        let mut scratch: Vec<u32> = Vec::new();
        for v in 0..num_points {
            scratch.clear();
            let (a, b) = (triangle_offsets[v] as usize, triangle_offsets[v + 1] as usize);
            for &ti in &vertex_triangles[a..b] {
                for &w in &triangles[ti as usize] {
                    if w as usize != v {
                        scratch.push(w);
                    }
                }
            }
            scratch.sort_unstable();
            scratch.dedup();
            neighbors.extend_from_slice(&scratch);
            neighbor_offsets.push(neighbors.len() as u32);
        }
        neighbors.shrink_to_fit();
        let mut topology = Self {
            num_points,
            triangles,
            neighbor_offsets,
            neighbors,
            triangle_offsets,
            vertex_triangles,
            closed_bits: Vec::new(),
        };
        topology.closed_bits = topology.closed_surface_bits();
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
    /// once each way (a boundary, a fin, a face wound the other way, a degenerate face).
    fn closed_surface_bits(&self) -> Vec<u64> {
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
        for v in 0..n {
            let good = self.neighbors(v).iter().all(|&w| {
                let (mut out, mut into) = (0, 0);
                for &ti in self.vertex_triangles(v) {
                    let t = self.triangles[ti as usize];
                    for k in 0..3 {
                        let (a, b) = (t[k], t[(k + 1) % 3]);
                        out += usize::from(a == v as u32 && b == w);
                        into += usize::from(a == w && b == v as u32);
                    }
                }
                out == 1 && into == 1
            }) && self.vertex_triangles(v).iter().all(|&ti| {
                let t = self.triangles[ti as usize];
                t[0] != t[1] && t[1] != t[2] && t[0] != t[2]
            });
            if !good {
                let r = root(&mut parent, v as u32) as usize;
                open[r] = true;
            }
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

    /// Whether there are no points.
    pub fn is_empty(&self) -> bool {
        self.to.is_empty()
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
        assert!(e.to_string().contains("point index 5"), "{e}");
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
