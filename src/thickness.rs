//! The thickness cap (issue 5): no dent goes through the far side of a thin part.
//!
//! When a collider sinks deeper than a finger is thick, the contact response alone would
//! push the near skin past the far skin. Each contact's displacement is therefore capped at
//! [`THICKNESS_SHARE`] of the skin's local thickness: the distance from the vertex along its
//! dent (the inverse normal, for a press) to where that ray leaves the mesh (a far-side face,
//! one facing along the ray). With a little under half, skin pressed from both sides never
//! meets in the middle. The push-out and the recovering dents keep to the same cap, so no
//! vertex leaves a collider through the far side either.
//!
//! The probe holds the faces around the candidates (the vertices inside a collider's swept
//! box) within reach of the substep's contacts, so it sees any far side a dent could reach.
//! When the contacts face one way (all their vertex normals within [`ONE_SIDE_COS`] of their
//! mean) it is needed only if some faces behind them do not face their way; with none (any
//! press on one side of a surface, or a press shallower than the part is thick) there is no
//! far side near, and the cap costs one pass over those candidates.

use parry3d::query::{Ray, RayCullingMode};
use parry3d::shape::TriMesh;
use rayon::prelude::*;

use crate::contact::Contact;
use crate::math::{flush_tiny, Point, Real, Vector};
use crate::mesh::{PointsAt, Topology, PAR_MIN_SPARSE};

/// The share of the local thickness a dent may take: a little under half, so that skin
/// pressed from both sides, whose dents lean apart, still leaves a gap.
pub const THICKNESS_SHARE: Real = 0.45;

/// Where the cast along a dent finds no far side, the part is measured along the inverse
/// normal, and the dent's share that way taken as at least this ([`ThicknessProbe::cap_world`]):
/// the least inward share of a push (cos 78°, contact.rs), so no dent into a part goes further
/// than 0.45 / 0.2 = 2.25 times its thickness.
pub const RIM_MIN_SHARE: Real = 0.2;

/// Where a ray meets the far side at an edge or a corner and misses both faces there, it is
/// cast again this share of the vertex's mean edge to either side
/// ([`ThicknessProbe::far_side_world`]).
pub const EDGE_HAIR: Real = 1e-5;

/// Normals all within this cosine (30°) of their mean are on one side.
pub const ONE_SIDE_COS: Real = 0.866;

/// Whether `normals` (unit) all face one way: within [`ONE_SIDE_COS`] of their mean.
pub fn one_sided(normals: &[Vector]) -> bool {
    let mean = normals.iter().fold(Vector::zeros(), |s, n| s + n);
    let length = mean.norm();
    length > 0.0 && normals.iter().all(|n| n.dot(&mean) >= ONE_SIDE_COS * length)
}

/// The faces around the contacts, to measure the skin's thickness under a vertex.
pub struct ThicknessProbe {
    faces: TriMesh,
}

impl ThicknessProbe {
    /// A probe over the faces with a corner among `vertices` (ascending, of one mesh at
    /// `at`); None if they have no face with an area.
    pub fn new(topology: &Topology, at: &impl PointsAt, vertices: &[u32]) -> Option<Self> {
        faces_near(topology, at, vertices).map(|faces| Self { faces })
    }

    /// The probe a substep needs, if any: over the `candidates` within reach of the
    /// `dented` vertices (those in contact, and those held at a deeper contact between
    /// substeps: their box, grown by `longest`, the longest dent there or still recovering,
    /// over [`THICKNESS_SHARE`]: no far side further away can be reached).
    /// When the dents face one way, only if some of those are behind them and not facing
    /// their way (the only faces a dent can leave the part through). None when nothing is
    /// dented or no far side is near.
    pub fn near(
        topology: &Topology,
        at: &impl PointsAt,
        candidates: &[u32],
        dented: &[u32],
        longest: Real,
    ) -> Option<Self> {
        if dented.is_empty() || candidates.len() < 2 {
            return None;
        }
        let reach = Vector::repeat(longest / THICKNESS_SHARE);
        let (lo, hi) = dented.iter().fold(
            (Point::from(Vector::repeat(Real::INFINITY)), Point::from(Vector::repeat(Real::NEG_INFINITY))),
            |(lo, hi), &v| {
                let p = at.point(v as usize);
                (lo.inf(&p), hi.sup(&p))
            },
        );
        let (lo, hi) = (lo - reach, hi + reach);
        let near: Vec<u32> = candidates
            .iter()
            .copied()
            .filter(|&v| {
                let p = at.point(v as usize);
                (0..3).all(|k| p[k] >= lo[k] && p[k] <= hi[k])
            })
            .collect();
        // Dents that face one way (a press on one side, rays within 30° of the inverse mean
        // normal) can only leave through faces behind them that do not face that way (within
        // 60°): if there are none, there is no far side near.
        let dented_normals: Vec<Vector> =
            dented.iter().map(|&v| topology.vertex_normal(at, v as usize)).collect();
        if !one_sided(&dented_normals) {
            return Self::new(topology, at, &near);
        }
        let mean = dented_normals.iter().fold(Vector::zeros(), |s, n| s + n).normalize();
        let centre = dented.iter().fold(Vector::zeros(), |s, &v| s + at.point(v as usize).coords)
            / dented.len() as Real;
        let behind = near.par_iter().with_min_len(PAR_MIN_SPARSE).any(|&v| {
            let p = at.point(v as usize);
            (p.coords - centre).dot(&mean) < 0.0 && topology.vertex_normal(at, v as usize).dot(&mean) < 0.5
        });
        // With a far side near, every vertex the substep visits may need it, from either side.
        if behind {
            Self::new(topology, at, &near)
        } else {
            None
        }
    }

    /// The most vertex `i` may be displaced by `displacement`: [`THICKNESS_SHARE`] of the
    /// distance along it to the far side, if that is within `displacement / THICKNESS_SHARE`.
    ///
    /// **At the rim of a thin part** (issue 20) a dent can run alongside the part's own side:
    /// from a vertex on the edge of a thin box, a dent across the box's thickness that leans
    /// a hair outward leaves through the side face it starts on (or skims along it) and never
    /// meets the far side, though it goes through the part all the same. Where the cast along
    /// the dent finds no far side, the part is measured along the inverse normal instead, and
    /// the far side along the dent taken as that over the share of the dent going that way
    /// (`c = dent · -normal`, at least [`RIM_MIN_SHARE`]; the same distance on a flat part, so
    /// the cap is continuous across the rim). Uncapped, a ball grazing a coarse thin box by
    /// 0.11 dented its rim 0.94 through the part and out of the far side of the ball.
    pub fn cap_world(
        &self,
        topology: &Topology,
        at: &impl PointsAt,
        i: usize,
        displacement: &Vector,
    ) -> Option<Real> {
        let reach = displacement.norm();
        if !(reach > 0.0 && reach.is_finite()) {
            return None;
        }
        let direction = displacement / reach;
        if let Some(far) = self.far_side_world(topology, at, i, &direction, reach / THICKNESS_SHARE) {
            return Some(THICKNESS_SHARE * far);
        }
        let inward = -topology.vertex_normal(at, i);
        let share = direction.dot(&inward);
        // A dent out of the part (or NaN) goes through no far side.
        if share.is_nan() || share <= 0.0 {
            return None;
        }
        let share = share.max(RIM_MIN_SHARE);
        let far = self.far_side_world(topology, at, i, &inward, share * reach / THICKNESS_SHARE)?;
        Some(THICKNESS_SHARE * far / share)
    }

    /// The distance from vertex `i` along `direction` (unit) to the far side of the part it
    /// is on (the first face facing along the ray), if that is within `reach`.
    ///
    /// A ray that meets the far side exactly at an edge or a corner can miss both faces there
    /// in f32: across a tube with an even number of sides, every vertex's inverse normal
    /// passes through the opposite vertex, and a string 0.005 thick grazed by a ball 0.02
    /// deep was dented 0.53 (issue 20). So a ray that misses is cast again a hair
    /// ([`EDGE_HAIR`] of the vertex's mean edge, or a few f32 steps of its coordinates) to two
    /// sides of it, and the nearest hit kept: enough to fall on one face at an edge, too little
    /// to reach a face the ray itself passes by.
    pub fn far_side_world(
        &self,
        topology: &Topology,
        at: &impl PointsAt,
        i: usize,
        direction: &Vector,
        reach: Real,
    ) -> Option<Real> {
        // A hair along the ray, past the vertex's own faces.
        let edge = topology.mean_edge_length(at, i);
        let start = 1e-4 * edge;
        let from = at.point(i) + direction * start;
        let cast = |origin: Point| {
            let ray = Ray::new(origin, *direction);
            self.faces
                .cast_local_ray_with_culling(&ray, reach, RayCullingMode::IgnoreFrontfaces)
                .map(|hit| hit.time_of_impact)
        };
        if let Some(t) = cast(from) {
            return Some(t + start);
        }
        let across = direction
            .cross(&Vector::x())
            .try_normalize(0.1)
            .unwrap_or_else(|| direction.cross(&Vector::y()).normalize());
        let other = direction.cross(&across);
        // Far less than the edge, but more than f32 can tell apart at these coordinates.
        let hair = (EDGE_HAIR * edge).max(16.0 * Real::EPSILON * from.coords.amax());
        [across, other]
            .iter()
            .filter_map(|side| cast(from + side * hair))
            .reduce(Real::min)
            .map(|t| t + start)
    }

    /// Cap each contact's displacement at its [`Self::cap_world`]; returns how many were.
    pub fn cap_contacts(&self, topology: &Topology, at: &impl PointsAt, contacts: &mut [Contact]) -> usize {
        contacts
            .par_iter_mut()
            .with_min_len(PAR_MIN_SPARSE)
            .map(|c| {
                let length = c.displacement_world.norm();
                match self.cap_world(topology, at, c.vertex as usize, &c.displacement_world) {
                    Some(most) if length > most => {
                        c.displacement_world *= most / length;
                        1
                    }
                    _ => 0,
                }
            })
            .sum()
    }
}

/// The faces with a corner among `vertices`, at `at`, without those that have no area;
/// None if there is none.
fn faces_near(topology: &Topology, at: &impl PointsAt, vertices: &[u32]) -> Option<TriMesh> {
    let mut faces: Vec<u32> =
        vertices.iter().flat_map(|&v| topology.vertex_triangles(v as usize)).copied().collect();
    faces.sort_unstable();
    faces.dedup();
    let mut corners: Vec<u32> = faces.iter().flat_map(|&f| topology.triangles[f as usize]).collect();
    corners.sort_unstable();
    corners.dedup();
    let index = |v: u32| corners.binary_search(&v).map_or(0, |k| k as u32);
    let points: Vec<Point> = corners.iter().map(|&v| flush_tiny(&at.point(v as usize))).collect();
    let triangles: Vec<[u32; 3]> = faces
        .iter()
        .map(|&f| topology.triangles[f as usize].map(index))
        .filter(|t| {
            let [a, b, c] = t.map(|v| points[v as usize]);
            let area = (b - a).cross(&(c - a)).norm();
            area.is_finite() && area > Real::EPSILON * (b - a).norm_squared().max(Real::MIN_POSITIVE)
        })
        .collect();
    if triangles.is_empty() {
        return None;
    }
    TriMesh::new(points, triangles).ok()
}
