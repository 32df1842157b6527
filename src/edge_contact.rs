//! Contacts between vertices (issue 5): a collider thinner than the skin's faces.
//!
//! The paper finds contacts at vertices: a vertex inside a collider is pushed out. A guitar
//! string lying across a coarse fingertip can sink between the vertices without any being
//! inside it, and, once it is deeper than it is thick, it is below the input surface
//! altogether, so no vertex is ever inside it however hard it presses.
//!
//! So a **thin** collider ([`EdgeTest`]) is tested at edges too: at those longer than half
//! its width, or at all of them if it is narrower than the region a dent spreads over. The
//! test is on the surface as it shows now (the input plus each vertex's recovering dent):
//! where a collider crosses an edge whose two ends are not contacts, the middle of the part
//! inside is a contact point `m`. It is pushed out as a vertex would be, its normal, motion,
//! side and elasticity interpolated along the edge ([`crate::contact::contact_inside`]).
//! Both ends of the edge then take the displacement that point needs from the input (the
//! dent shown there plus the push), so the edge passes where the collider's surface is, and
//! neither end goes further than the collider is deep below the input surface there. As the
//! string sinks, each substep finds it a little past the dent it made, so the skin stays
//! wrapped around it down to the thickness cap, and the colour timers start and hold as for
//! any contact.
//!
//! The cull grows a thin collider's box by each vertex's longest edge, so both ends of an
//! edge it crosses are candidates; the substeps follow its width, so it never moves further
//! than it is wide between two tests. A collider is never tested at edges with an end
//! already in contact: those are the paper's vertex contacts, and the region spreads from
//! them. What is not seen: a point (a cone's tip, a needle) pressed into the middle of a face
//! without crossing an edge; and an edge whose ends face more than 60° apart
//! ([`EDGE_MIN_COS`]: the rim of a thin part, a string's corner), whose in-between normal is
//! no way into the part.
//!
//! **Only the input's contacts** (issue 20). A contact on the shown surface is one only where
//! the collider lies between the input point and the dented one (`from_input`): the string
//! that sank below the input keeps the skin wrapped, but a ball that has left the input no
//! longer drags the dent it made, and a string the dent alone reaches holds none of it.

use rayon::prelude::*;

use crate::collider::Collider;
use crate::contact::{contact_inside, motion_scale, Contact, SkinQueries};
use crate::math::{Point, Real, Vector};
use crate::mesh::{PointsAt, Topology, PAR_MIN_SPARSE};

/// An edge whose ends' normals are further apart than this cosine (60°) is not tested: it
/// joins two sides of a thin part (issue 20: a ball grazing a coarse thin box pushed both
/// ends of its rim's edges through the part by the ball's chord along the normal in between).
pub const EDGE_MIN_COS: Real = 0.5;

/// How much longer than on the first frame a mesh's edges are taken to grow as it moves (for
/// the cull, which must see both ends of any edge a thin collider crosses).
pub const EDGE_STRETCH: Real = 1.5;

/// Which edges of a mesh a collider is tested at.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum EdgeTest {
    /// None: it is wide enough to find at vertices (the paper's contacts).
    Never,
    /// Those longer than this (half its width): it can lie between their ends.
    LongerThan(Real),
    /// All: it is narrower than the region a dent spreads over, so it can sink into the
    /// dent it makes deeper than it is thick, below every input vertex.
    Every,
}

impl EdgeTest {
    /// The test for a collider of width (at most) `width_world` against a mesh whose edges
    /// are at most `longest_edge_world` long and whose dents spread over `region_radius_world`.
    pub fn for_collider(width_world: Real, longest_edge_world: Real, region_radius_world: Real) -> Self {
        if width_world < region_radius_world {
            EdgeTest::Every
        } else if width_world < 2.0 * longest_edge_world {
            EdgeTest::LongerThan(0.5 * width_world)
        } else {
            EdgeTest::Never
        }
    }

    /// Whether an edge `length_world` long is tested.
    #[inline]
    pub fn applies(self, length_world: Real) -> bool {
        length_world > self.edges_longer_than()
    }

    /// The length above which edges are tested (infinite: none).
    #[inline]
    pub fn edges_longer_than(self) -> Real {
        match self {
            EdgeTest::Never => Real::INFINITY,
            EdgeTest::LongerThan(length) => length,
            EdgeTest::Every => 0.0,
        }
    }
}

/// The fewest vertices [`par_edge_reach`] gives a thread at a time.
pub const EDGE_REACH_MIN_LEN: usize = 4096;

/// Per vertex, its longest edge at `points` times [`EDGE_STRETCH`], world units: how far
/// from a collider's box the other end of an edge it crosses can be.
pub fn par_edge_reach(topology: &Topology, points: &[Point]) -> Vec<Real> {
    (0..topology.num_points)
        .into_par_iter()
        .with_min_len(EDGE_REACH_MIN_LEN)
        .map(|v| {
            EDGE_STRETCH
                * topology
                    .neighbors(v)
                    .iter()
                    .map(|&w| (points[w as usize] - points[v]).norm())
                    .fold(0.0, Real::max)
        })
        .collect()
}

/// The contacts at the edges of the `candidates` (ascending) with the colliders, each at the
/// edges its `tests` entry takes, for vertices that are not among `vertex_contacts`
/// (ascending by vertex); ascending by vertex, one per vertex (the largest).
///
/// `shown_of(i)` is the displacement vertex `i` shows now (its recovering dent); `at` and
/// `skin` are as for [`crate::contact::par_find_contacts`].
#[allow(clippy::too_many_arguments)]
pub fn par_find_edge_contacts(
    topology: &Topology,
    candidates: &[u32],
    vertex_contacts: &[Contact],
    at: &impl PointsAt,
    shown_of: &(impl Fn(usize) -> Vector + Sync),
    skin: &SkinQueries<'_>,
    colliders: &[Collider],
    tests: &[EdgeTest],
) -> Vec<Contact> {
    let active: Vec<usize> = (0..colliders.len()).filter(|&c| tests[c] != EdgeTest::Never).collect();
    if active.is_empty() {
        return Vec::new();
    }
    let motion_scale = motion_scale(skin.dt_seconds);
    let (elasticity, normal_of, motion_of) = (skin.elasticity, skin.normal_of, skin.motion_of);
    let (known_side_of, body_within) = (skin.known_side_of, skin.body_within);
    let is_contact = |v: u32| vertex_contacts.binary_search_by_key(&v, |c| c.vertex).is_ok();
    let is_candidate = |v: u32| candidates.binary_search(&v).is_ok();
    let mut found: Vec<Contact> = candidates
        .par_iter()
        .with_min_len(PAR_MIN_SPARSE)
        .flat_map_iter(|&a| {
            let mut out: Vec<Contact> = Vec::new();
            if is_contact(a) {
                return out;
            }
            let ai = a as usize;
            let mut shown_a: Option<Vector> = None;
            for &b in topology.neighbors(ai) {
                // Each edge once: from its smaller end if both are candidates.
                if b == a || (b < a && is_candidate(b)) || is_contact(b) {
                    continue;
                }
                let bi = b as usize;
                if elasticity[ai] <= 0.0 && elasticity[bi] <= 0.0 {
                    continue;
                }
                let length = (at.point(bi) - at.point(ai)).norm();
                if !active.iter().any(|&c| tests[c].applies(length)) {
                    continue;
                }
                let ha = *shown_a.get_or_insert_with(|| shown_of(ai));
                let hb = shown_of(bi);
                let (pa, pb) = (at.point(ai) + ha, at.point(bi) + hb);
                let mut best: Option<(Contact, Real, Vector)> = None;
                for &c in &active {
                    if !tests[c].applies(length) {
                        continue;
                    }
                    let collider = &colliders[c];
                    let Some((enter, leave)) = collider.segment_inside_world(&pa, &pb) else { continue };
                    let s = 0.5 * (enter + leave);
                    let m = pa + (pb - pa) * s;
                    if !collider.contains_world(&m) {
                        continue;
                    }
                    // An edge whose ends face far apart joins the two sides of a thin part
                    // (its rim, a string's corner) or of a fold: the normal in between is no
                    // way into the part, so it is not tested (its ends are, as vertices).
                    let (na, nb) = (normal_of(ai), normal_of(bi));
                    if na.dot(&nb) < EDGE_MIN_COS {
                        continue;
                    }
                    let Some(n) = (na * (1.0 - s) + nb * s).try_normalize(1e-6) else {
                        continue;
                    };
                    let motion = motion_of(ai) * (1.0 - s) + motion_of(bi) * s;
                    let known = known_side_of(ai, c, &n).or_else(|| known_side_of(bi, c, &n));
                    let k = elasticity[ai] * (1.0 - s) + elasticity[bi] * s;
                    let contact = contact_inside(
                        collider,
                        c,
                        ai,
                        &m,
                        &n,
                        &motion,
                        known,
                        &|reach| body_within(ai, reach),
                        k,
                        motion_scale,
                        skin.mode,
                        skin.intersection_scale,
                    );
                    if best.is_none_or(|(b, _, _)| {
                        contact.displacement_world.norm() > b.displacement_world.norm()
                    }) {
                        best = Some((contact, s, n));
                    }
                }
                if let Some((contact, s, n)) = best {
                    let Some((displacement, depth)) = from_input(
                        &colliders[contact.collider as usize],
                        &contact,
                        &(pa + (pb - pa) * s),
                        &(ha * (1.0 - s) + hb * s),
                        &n,
                    ) else {
                        continue;
                    };
                    for v in [a, b] {
                        out.push(Contact {
                            vertex: v,
                            depth_world: depth,
                            displacement_world: displacement,
                            ..contact
                        });
                    }
                }
            }
            out
        })
        .collect();
    // One per vertex, the largest; ties to the first found (the order is fixed).
    found.sort_by_key(|c| c.vertex);
    found.dedup_by(|later, kept| {
        if later.vertex != kept.vertex {
            return false;
        }
        if later.displacement_world.norm() > kept.displacement_world.norm() {
            *kept = *later;
        }
        true
    });
    found
}

/// The displacement from the input that an edge contact at `m` (on the shown surface, which
/// is `shown` from the input there; unit normal `normal`) asks of both ends of its edge, and
/// its depth below the input surface; None where the collider is not in the input skin there.
///
/// That is the dent already shown there plus the contact's push, but never more than the
/// way from the input surface through to the collider's far side along the push's side of
/// the normal: an edge whose other end cannot follow (a rigid vertex, a collider it is pinned
/// against) asks the same again each substep, and never more.
///
/// **Only where the input is touched** (issue 20). The shown surface is tested so that a string
/// that has sunk below the input surface keeps the skin wrapped under it: the collider is then
/// in the skin the dent moved out of, between the input point and the dented one. A collider
/// that the ray from the input point along the push's side of the normal meets only further
/// on than the dent goes, or not at all, is not touching the input skin there, and is no
/// contact: else a dent dragged along by a ball that has left the input, or carried into a
/// string lying beside the mesh (on the far side of a thin part, or a shell's inside),
/// found itself inside a collider again each substep and was held there, reported in
/// contact, long after the input was clear.
fn from_input(
    collider: &Collider,
    contact: &Contact,
    m: &Point,
    shown: &Vector,
    normal: &Vector,
) -> Option<(Vector, Real)> {
    let push = contact.displacement_world;
    let mut total = shown + push;
    let inward = if push.dot(normal) <= 0.0 { -normal } else { *normal };
    let input = m - shown;
    let reach = 2.0 * total.norm() + contact.depth_world;
    let (enter, leave) = collider.segment_inside_world(&input, &(input + inward * reach))?;
    // A hair over the dent, for a collider that meets the input point itself.
    let dented = shown.dot(&inward).max(0.0);
    if enter * reach > dented + 1e-4 * reach {
        return None;
    }
    let through = leave * reach;
    let most = through.max(push.norm());
    let length = total.norm();
    if length > most && length > 0.0 {
        total *= most / length;
    }
    Some((total, through.max(contact.depth_world)))
}

/// `a` and `b` (each ascending by vertex, no vertex in both) in one list, ascending.
pub fn merge_by_vertex(a: Vec<Contact>, b: Vec<Contact>) -> Vec<Contact> {
    if b.is_empty() {
        return a;
    }
    let mut merged = Vec::with_capacity(a.len() + b.len());
    let (mut i, mut j) = (0, 0);
    while i < a.len() || j < b.len() {
        if j >= b.len() || (i < a.len() && a[i].vertex < b[j].vertex) {
            merged.push(a[i]);
            i += 1;
        } else {
            merged.push(b[j]);
            j += 1;
        }
    }
    merged
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn thin_against_edges_or_region() {
        assert_eq!(EdgeTest::for_collider(0.01, 0.1, 0.0), EdgeTest::LongerThan(0.005));
        assert!(EdgeTest::LongerThan(0.005).applies(0.1) && !EdgeTest::LongerThan(0.005).applies(0.004));
        assert_eq!(EdgeTest::for_collider(0.3, 0.1, 0.0), EdgeTest::Never);
        assert!(!EdgeTest::Never.applies(Real::MAX));
        assert_eq!(EdgeTest::for_collider(0.3, 0.1, 0.5), EdgeTest::Every);
        assert!(EdgeTest::Every.applies(1e-9));
    }
}
