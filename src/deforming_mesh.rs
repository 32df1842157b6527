//! Deforming triangle meshes: the geometry of a mesh collider whose points move every pose
//! (a skinned hand used as a collider, an elastic body's surface).
//!
//! A [`DeformingMesh`] owns a closed, consistently oriented triangle mesh with a **fixed
//! topology**, in the collider's local space (the units of its points): its vertices, its
//! triangles, their pseudo-normals and a parry [`Bvh`] over the triangles. A new pose moves
//! the vertices ([`DeformingMesh::update_points`]): the pseudo-normals are recomputed and the
//! tree is refitted (its leaves get the triangles' new boxes, its inner nodes are re-merged),
//! not rebuilt. The queries are those a collider needs from parry's `TriMesh` built with
//! `TriMeshFlags::ORIENTED`, answered the same way: containment by the sign of the
//! Bærentzen–Aanæs pseudo-normal at the nearest feature (the face normal on a face, the sum of
//! the two face normals on an edge, the angle-weighted sum on a vertex), nearest surface point,
//! ray casts that say whether the ray leaves the solid where it hits (a back face).
//!
//! **Degenerate input**, as the collider always had it: exact duplicate points are merged into
//! one vertex (a mesh split along its UV seams still shares its edges for the pseudo-normals),
//! and triangles with no area (a repeated point, three collinear points) are left out, since
//! their zero normal would make points far away test inside when one is nearest. With a fixed
//! topology this is decided at the **first pose** (and at every rebuild). A later pose that
//! breaks it is answered by a full rebuild from that pose's points, which then becomes the
//! topology refits start from: two input points merged into one vertex are no longer at the
//! same position, a kept triangle has lost all its area, or a triangle left out has gained
//! one. Input points that come together after the build are not merged (their triangles keep
//! their own vertices), unless that collapses a kept triangle.
//!
//! **Ties.** Where two triangles are equally near a point (an edge or a vertex they share), or
//! a ray meets two at once, parry's `TriMesh` answers with whichever its tree meets first. Here
//! a query answers with the least (distance or ray parameter, triangle index), and its search
//! looks at every triangle within rounding of the best (its boxes are taken a band of about 80
//! ulps nearer): the answer does not depend on the tree, so queries on a refitted tree give the
//! same bits as on a tree built afresh from the same points.
//!
//! Costs: a refit is O(n) (no hashing, no sorting); a rebuild is the merge and parry's binned
//! build, O(n log n). A refitted tree's boxes are those of its first pose's grouping: after a
//! large deformation its queries are slower than on a fresh tree (`benches/collider.rs`,
//! `docs/benchmarks.md`).

use std::cell::Cell;

use parry3d::bounding_volume::Aabb;
use parry3d::partitioning::{Bvh, BvhBuildStrategy, BvhNode};
use parry3d::query::{PointQuery, PointQueryWithLocation, Ray, RayCast};
use parry3d::shape::{FeatureId, Triangle, TrianglePointLocation};

use crate::error::{Error, Result};
use crate::math::{flush_tiny, Point, Real, Vector};

/// No vertex: an input point that no triangle uses.
const NO_VERTEX: u32 = u32::MAX;

/// Width of the band of near-equal candidates a query breaks ties in, relative to its
/// coordinates (about 80 ulps): wider than the rounding of a triangle's projection or ray cast.
const TIE_BAND: Real = 1e-5;

/// What [`DeformingMesh::update_points`] did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Update {
    /// The vertices moved, the normals were recomputed and the tree refitted.
    Refit,
    /// The pose broke the topology built at the first pose (see the module doc): rebuilt.
    Rebuilt,
}

/// The nearest surface point to a query point, local space.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SurfacePoint {
    /// The nearest point of the surface.
    pub point_local: Point,
    /// The triangle it lies on (an index into the kept triangles).
    pub triangle: u32,
    /// Whether the query point is inside the solid (pseudo-normal sign test).
    pub is_inside: bool,
}

/// Where a ray first meets the surface, local space.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RayHit {
    /// The ray parameter of the hit (in lengths of the ray's direction).
    pub time_of_impact: Real,
    /// The unit normal of the triangle hit, facing the ray's origin.
    pub normal_local: Vector,
    /// The triangle hit (an index into the kept triangles).
    pub triangle: u32,
    /// The ray crosses the triangle along its outward normal: it leaves the solid there.
    pub is_backface: bool,
}

/// A closed, consistently oriented triangle mesh with fixed topology whose points move (see the
/// module doc). Local space; lengths in the units of its points.
#[derive(Clone)]
pub struct DeformingMesh {
    /// The input triangles as given (input point indices), all of them.
    input_triangles: Vec<[u32; 3]>,
    /// The number of input points.
    num_points: usize,
    /// Each input point's vertex ([`NO_VERTEX`] if no triangle uses it).
    vertex_of_point: Vec<u32>,
    /// Each vertex's first input point: its position at every pose.
    point_of_vertex: Vec<u32>,
    /// The vertices (input points with duplicates merged, tiny coordinates flushed to 0).
    vertices_local: Vec<Point>,
    /// The triangles kept (those with an area at the build pose), over vertices.
    triangles: Vec<[u32; 3]>,
    /// Each kept triangle's input triangle (input point indices).
    triangles_input: Vec<[u32; 3]>,
    /// The triangles left out for having no area with three distinct vertices, over vertices:
    /// one that gains an area rebuilds.
    flat_triangles: Vec<[u32; 3]>,
    /// Each kept triangle's edges AB, BC, CA, as indices into `edge_pseudo_normals`.
    triangle_edges: Vec<[u32; 3]>,
    /// Each edge's pseudo-normal: the sum of the unit normals of the triangles on it.
    edge_pseudo_normals: Vec<Vector>,
    /// Each vertex's pseudo-normal: the unit normals of its triangles weighted by their angles there.
    vertex_pseudo_normals: Vec<Vector>,
    /// The tree over the kept triangles (leaf `t`: triangle `t`).
    bvh: Bvh,
    /// The largest absolute coordinate of the vertices, for the tie band.
    scale_local: Real,
}

impl DeformingMesh {
    /// Build from the input points `points_local` and the triangles `triangles_input` (input
    /// point indices): merge duplicates, leave out triangles with no area, compute the
    /// pseudo-normals and build the tree. `name` (the prim) is for error messages.
    pub fn new(name: &str, points_local: &[Point], triangles_input: &[[u32; 3]]) -> Result<Self> {
        if let Some(bad) = triangles_input.iter().flatten().find(|&&i| i as usize >= points_local.len()) {
            return Err(Error::geometry(
                name,
                format!("uses point index {bad}, outside 0..{}", points_local.len()),
            ));
        }
        Self::built(name, triangles_input.to_vec(), points_local)
    }

    /// A mesh of the input triangles `input_triangles` built at the input points `points_local`.
    fn built(name: &str, input_triangles: Vec<[u32; 3]>, points_local: &[Point]) -> Result<Self> {
        let mut mesh = Self {
            input_triangles,
            num_points: points_local.len(),
            vertex_of_point: Vec::new(),
            point_of_vertex: Vec::new(),
            vertices_local: Vec::new(),
            triangles: Vec::new(),
            triangles_input: Vec::new(),
            flat_triangles: Vec::new(),
            triangle_edges: Vec::new(),
            edge_pseudo_normals: Vec::new(),
            vertex_pseudo_normals: Vec::new(),
            bvh: Bvh::new(),
            scale_local: 0.0,
        };
        mesh.merge(points_local);
        if mesh.triangles.is_empty() {
            return Err(Error::geometry(
                name,
                "has no triangle with an area at this pose; it must be a closed mesh",
            ));
        }
        mesh.index_edges();
        mesh.compute_pseudo_normals();
        let leaves = mesh
            .triangles
            .iter()
            .enumerate()
            .map(|(t, corners)| (t, triangle_of(&mesh.vertices_local, corners).local_aabb()));
        mesh.bvh = Bvh::from_iter(BvhBuildStrategy::Binned, leaves);
        mesh.scale_local = scale_of(&mesh.bvh.root_aabb());
        Ok(mesh)
    }

    /// Move the vertices to the input points `points_local` (one per input point, as given to
    /// [`Self::new`]): recompute the pseudo-normals and refit the tree, or rebuild where the
    /// pose breaks the topology (see the module doc). An error if the mesh has no triangle with
    /// an area left at this pose (the mesh is then refitted to it, as a collapsed surface).
    pub fn update_points(&mut self, name: &str, points_local: &[Point]) -> Result<Update> {
        self.check_count(name, points_local)?;
        for (v, &i) in self.point_of_vertex.iter().enumerate() {
            self.vertices_local[v] = flush_tiny(&points_local[i as usize]);
        }
        let merged_still_together = self
            .vertex_of_point
            .iter()
            .zip(points_local)
            .all(|(&v, p)| v == NO_VERTEX || flush_tiny(p) == self.vertices_local[v as usize]);
        let vertices = &self.vertices_local;
        let keeps_topology = merged_still_together
            && self.triangles.iter().all(|t| has_area(&triangle_of(vertices, t)))
            && !self.flat_triangles.iter().any(|t| has_area(&triangle_of(vertices, t)));
        if keeps_topology {
            self.refit();
            return Ok(Update::Refit);
        }
        match self.rebuild(name, points_local) {
            Ok(()) => Ok(Update::Rebuilt),
            Err(e) => {
                // Still a consistent mesh (the tree holds the triangles where they are).
                self.refit();
                Err(e)
            }
        }
    }

    /// The pseudo-normals and the tree at the current vertices.
    fn refit(&mut self) {
        self.compute_pseudo_normals();
        for (t, corners) in self.triangles.iter().enumerate() {
            let aabb = triangle_of(&self.vertices_local, corners).local_aabb();
            self.bvh.insert_or_update_partially(aabb, t as u32, 0.0);
        }
        self.bvh.refit_without_opt();
        self.scale_local = scale_of(&self.bvh.root_aabb());
    }

    /// Build everything afresh from the input points `points_local`, as [`Self::new`] does, with
    /// the same input triangles: the rebuild [`Self::update_points`] falls back to (and the
    /// benchmark's reference). On an error the mesh is unchanged.
    pub fn rebuild(&mut self, name: &str, points_local: &[Point]) -> Result<()> {
        self.check_count(name, points_local)?;
        *self = Self::built(name, self.input_triangles.clone(), points_local)?;
        Ok(())
    }

    fn check_count(&self, name: &str, points_local: &[Point]) -> Result<()> {
        if points_local.len() != self.num_points {
            return Err(Error::shape(
                name,
                format!("has {} points, expected {}", points_local.len(), self.num_points),
            ));
        }
        Ok(())
    }

    /// Merge exact duplicates (by position; -0 and 0 are one) and sort the input triangles
    /// into kept (three vertices, an area), flat (three vertices, no area) and collapsed.
    fn merge(&mut self, points_local: &[Point]) {
        let mut id_of: std::collections::HashMap<[u32; 3], u32> = std::collections::HashMap::new();
        self.vertex_of_point = vec![NO_VERTEX; points_local.len()];
        for triangle in &self.input_triangles {
            let ids = triangle.map(|i| {
                let p = flush_tiny(&points_local[i as usize]);
                let key = [p.x, p.y, p.z].map(|x| (x + 0.0).to_bits());
                let id = *id_of.entry(key).or_insert_with(|| {
                    self.vertices_local.push(p);
                    self.point_of_vertex.push(i);
                    self.vertices_local.len() as u32 - 1
                });
                self.vertex_of_point[i as usize] = id;
                id
            });
            if ids[0] == ids[1] || ids[1] == ids[2] || ids[0] == ids[2] {
                continue;
            }
            // The same test as parry's for a triangle having a normal.
            if has_area(&triangle_of(&self.vertices_local, &ids)) {
                self.triangles.push(ids);
                self.triangles_input.push(*triangle);
            } else {
                self.flat_triangles.push(ids);
            }
        }
    }

    /// Number the edges of the kept triangles (a pair of vertices, either way round).
    fn index_edges(&mut self) {
        let mut id_of: std::collections::HashMap<(u32, u32), u32> = std::collections::HashMap::new();
        for [a, b, c] in &self.triangles {
            let edges = [(*a, *b), (*b, *c), (*c, *a)].map(|(u, v)| {
                let next = id_of.len() as u32;
                *id_of.entry((u.min(v), u.max(v))).or_insert(next)
            });
            self.triangle_edges.push(edges);
        }
        self.edge_pseudo_normals = vec![Vector::zeros(); id_of.len()];
    }

    /// The pseudo-normals at the current vertices, summed in triangle order as parry's
    /// `TriMesh` does.
    fn compute_pseudo_normals(&mut self) {
        self.vertex_pseudo_normals.clear();
        self.vertex_pseudo_normals.resize(self.vertices_local.len(), Vector::zeros());
        self.edge_pseudo_normals.iter_mut().for_each(|n| *n = Vector::zeros());
        for (corners, edges) in self.triangles.iter().zip(&self.triangle_edges) {
            let triangle = triangle_of(&self.vertices_local, corners);
            // Every kept triangle has an area at the current pose (else it was rebuilt).
            let Some(n) = triangle.normal() else { continue };
            let angles = [
                (triangle.b - triangle.a).angle(&(triangle.c - triangle.a)),
                (triangle.a - triangle.b).angle(&(triangle.c - triangle.b)),
                (triangle.b - triangle.c).angle(&(triangle.a - triangle.c)),
            ];
            for (v, angle) in corners.iter().zip(angles) {
                self.vertex_pseudo_normals[*v as usize] += *n * angle;
            }
            for e in edges {
                self.edge_pseudo_normals[*e as usize] += *n;
            }
        }
    }

    /// The number of triangles kept (the valid triangle indices are below it).
    pub fn num_triangles(&self) -> usize {
        self.triangles.len()
    }

    /// Triangle `t` at the current pose, local space.
    pub fn triangle_local(&self, t: u32) -> Triangle {
        triangle_of(&self.vertices_local, &self.triangles[t as usize])
    }

    /// Triangle `t`'s input triangle (input point indices, as given).
    pub fn input_triangle(&self, t: u32) -> [u32; 3] {
        self.triangles_input[t as usize]
    }

    /// The box of the mesh at the current pose (the root of its tree), local space.
    pub fn local_aabb(&self) -> Aabb {
        self.bvh.root_aabb()
    }

    /// The pseudo-normal of triangle `t` at the feature `location` (unnormalised).
    fn pseudo_normal(&self, t: u32, location: &TrianglePointLocation) -> Vector {
        match location {
            TrianglePointLocation::OnFace(..) | TrianglePointLocation::OnSolid => {
                self.triangle_local(t).scaled_normal()
            }
            // parry numbers the edges AB, BC, AC; `triangle_edges` holds AB, BC, CA.
            TrianglePointLocation::OnEdge(i, _) => {
                self.edge_pseudo_normals[self.triangle_edges[t as usize][*i as usize % 3] as usize]
            }
            TrianglePointLocation::OnVertex(i) => {
                self.vertex_pseudo_normals[self.triangles[t as usize][*i as usize % 3] as usize]
            }
        }
    }

    /// How much nearer than its box a candidate of a query may be and still have to be looked
    /// at (a tie, within rounding): the query's coordinates' rounding, widened by
    /// [`TIE_BAND`]; `length` converts coordinates to the query's unit (a ray's length).
    fn tie_band(&self, origin: &Point, length: Real) -> Real {
        TIE_BAND * (self.scale_local + origin.coords.amax()) / length
    }

    /// The nearest surface point to `point_local`, with the inside test (see the module doc).
    ///
    /// One best-first search of the tree (parry's `find_best`), whose boxes are taken
    /// [`Self::tie_band`] nearer than they are so that no triangle within rounding of the best
    /// is pruned, and whose leaves win by (distance, triangle index).
    pub fn project_local_point(&self, point_local: &Point) -> SurfacePoint {
        let p = point_local;
        let band = self.tie_band(p, 1.0);
        let best = Cell::new((Real::MAX, u32::MAX));
        let nearest = self.bvh.find_best(
            Real::MAX,
            |node: &BvhNode, _| node.aabb().distance_to_local_point(p, true) - band,
            |t, best_cost| {
                let (projection, location) =
                    self.triangle_local(t).project_local_point_and_get_location(p, false);
                let d = nalgebra::distance(&projection.point, p);
                ((d, t) < best.get()).then(|| {
                    best.set((d, t));
                    (winning_cost(d, best_cost), (projection.point, location))
                })
            },
        );
        let Some((t, (_, (point, location)))) = nearest else {
            // Only a tree with no leaf (never built so) has no nearest triangle.
            return SurfacePoint { point_local: *p, triangle: 0, is_inside: false };
        };
        let is_inside = (p - point).dot(&self.pseudo_normal(t, &location)) <= 0.0;
        SurfacePoint { point_local: point, triangle: t, is_inside }
    }

    /// Is `point_local` inside the solid? The pseudo-normal sign at the nearest feature.
    pub fn contains_local_point(&self, point_local: &Point) -> bool {
        self.project_local_point(point_local).is_inside
    }

    /// The first hit of `ray` (local space) before `max_time_of_impact`, either side of a face;
    /// the search is [`Self::project_local_point`]'s, by (ray parameter, triangle index).
    pub fn cast_local_ray(&self, ray: &Ray, max_time_of_impact: Real) -> Option<RayHit> {
        let band = self.tie_band(&ray.origin, ray.dir.norm().max(Real::MIN_POSITIVE));
        let best = Cell::new((Real::MAX, u32::MAX));
        let (t, (_, hit)) = self.bvh.find_best(
            max_time_of_impact,
            |node: &BvhNode, best_so_far| match node.cast_ray(ray, best_so_far + band) {
                Real::MAX => Real::MAX,
                toi => toi - band,
            },
            |t, best_cost| {
                let hit =
                    self.triangle_local(t).cast_local_ray_and_get_normal(ray, best_cost + band, false)?;
                let toi = hit.time_of_impact;
                ((toi, t) < best.get()).then(|| {
                    best.set((toi, t));
                    (winning_cost(toi, best_cost), hit)
                })
            },
        )?;
        let hit = RayHit {
            time_of_impact: hit.time_of_impact,
            normal_local: hit.normal,
            triangle: t,
            is_backface: hit.feature == FeatureId::Face(1),
        };
        (hit.time_of_impact < max_time_of_impact).then_some(hit)
    }
}

/// The cost a leaf that wins by (cost, index) reports to `find_best`, which takes a leaf only
/// if it costs less than the best so far: `cost`, or just below the best where the two are
/// equal (a tie won on the index; the band keeps the search's pruning wide of that ulp).
fn winning_cost(cost: Real, best_cost: Real) -> Real {
    if cost < best_cost {
        cost
    } else if best_cost > 0.0 {
        Real::from_bits(best_cost.to_bits() - 1)
    } else if best_cost == 0.0 {
        -Real::from_bits(1)
    } else {
        Real::from_bits(best_cost.to_bits() + 1)
    }
}

fn triangle_of(vertices: &[Point], corners: &[u32; 3]) -> Triangle {
    let [a, b, c] = corners.map(|v| vertices[v as usize]);
    Triangle::new(a, b, c)
}

/// Whether the triangle has a normal, by parry's own test (`Triangle::normal`).
fn has_area(triangle: &Triangle) -> bool {
    triangle.scaled_normal().norm() > Real::EPSILON
}

fn scale_of(aabb: &Aabb) -> Real {
    aabb.mins.coords.amax().max(aabb.maxs.coords.amax())
}

#[cfg(test)]
mod tests {
    use super::*;
    use parry3d::shape::{TriMesh, TriMeshFlags};

    /// A torus (ring 1, tube 0.3) with a seam: the first ring of points repeated, exactly, as
    /// the last; outward.
    fn seamed_torus(around: usize, across: usize) -> (Vec<Point>, Vec<[u32; 3]>) {
        let mut points = Vec::new();
        for i in 0..=around {
            let u = std::f32::consts::TAU * (i % around) as Real / around as Real;
            for j in 0..across {
                let v = std::f32::consts::TAU * j as Real / across as Real;
                let r = 1.0 + 0.3 * v.cos();
                points.push(Point::new(r * u.cos(), 0.3 * v.sin(), r * u.sin()));
            }
        }
        let id = |i: usize, j: usize| (i * across + j % across) as u32;
        let mut triangles = Vec::new();
        for i in 0..around {
            for j in 0..across {
                triangles.push([id(i, j), id(i + 1, j + 1), id(i + 1, j)]);
                triangles.push([id(i, j), id(i, j + 1), id(i + 1, j + 1)]);
            }
        }
        (points, triangles)
    }

    /// The pseudo-normals are parry's, bit for bit, on the same merged mesh (parry merges the
    /// same way with `MERGE_DUPLICATE_VERTICES`, numbering vertices in the order they are met).
    #[test]
    fn pseudo_normals_are_parrys() {
        let (points, triangles) = seamed_torus(16, 8);
        let mesh = DeformingMesh::new("torus", &points, &triangles).unwrap();
        assert!(mesh.vertices_local.len() < points.len(), "the seam is merged");
        let flags = TriMeshFlags::ORIENTED | TriMeshFlags::MERGE_DUPLICATE_VERTICES;
        let parry = TriMesh::with_flags(points.clone(), triangles.clone(), flags).unwrap();
        assert_eq!(parry.vertices(), &mesh.vertices_local[..]);
        assert_eq!(parry.indices(), &mesh.triangles[..]);
        let normals = parry.pseudo_normals().unwrap();
        assert_eq!(normals.vertices_pseudo_normal, mesh.vertex_pseudo_normals);
        for (t, edges) in mesh.triangle_edges.iter().enumerate() {
            let ours = edges.map(|e| mesh.edge_pseudo_normals[e as usize]);
            assert_eq!(normals.edges_pseudo_normal[t], ours, "triangle {t}");
        }
        assert!(mesh.contains_local_point(&Point::new(1.0, 0.0, 0.0)));
        assert!(!mesh.contains_local_point(&Point::origin()));
    }

    #[test]
    fn a_tie_won_on_the_index_costs_just_less_than_the_best() {
        assert_eq!(winning_cost(0.5, 1.0), 0.5);
        for best in [1.0, 1e-30, 0.0, Real::MIN_POSITIVE, 3e7] {
            let cost = winning_cost(best, best);
            assert!(
                cost < best && best - cost <= best.abs() * Real::EPSILON + 2.0 * Real::from_bits(1),
                "{best}"
            );
        }
    }
}
