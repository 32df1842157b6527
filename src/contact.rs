//! Contact (paper 3.1, Fig. 3): which vertices are inside a collider, and where they must go.
//!
//! A vertex `i` of the input animation that lies inside a collider casts a ray along its inverse
//! normal to the collider's surface: the exit point `j` at depth `L`. The direction it is pushed
//! follows the relative motion of collider and skin, `M_j - M_i` (eq. 1, `push`), or the bisector
//! of that motion and the inverse normal (eq. 2, `slide`); with no relative motion it is the
//! inverse normal. The vertex moves by `L` along that direction (eq. 1's `f_i = L·dir`), then on
//! along the inverse normal to where it leaves the collider, so it ends exactly on the surface
//! (times `intersection_scale`) and a sideways push is never longer than the depth.
//!
//! **Which side.** The inverse normal is the way in only when the collider came from the side
//! the normal faces. On a closed surface it always did (behind the skin is the body, and a
//! collider there came through it: a deep press, held by the thickness cap), so there the
//! normal decides. An open surface (a single-sided sheet, a fin, a shell with a seam, faces
//! wound the wrong way) can be touched from behind, and a ray along the inverse normal would
//! then cross the whole collider. So there each contact first picks its side
//! ([`contact_side`]): a dented vertex keeps the side it was dented to, a collider already
//! touching the mesh keeps pushing the way it did (its contacts' mean push, from the last
//! substep, where that is clearly to one side of the vertex); a contact new to both takes
//! the far side only when the collider could not have come through the front in this step and
//! the way out behind is the shorter one. With no motion to go by (a collider already inside
//! on the first frame), the normal decides, as in the paper: a deep teleported press and a
//! light touch from behind look the same then.
//!
//! **Two elastic bodies** (paper 3.1): when the collider is another elastic mesh's surface,
//! the skin goes `K_i / (K_i + K_j)` of the way, `K_i` being its elasticity and `K_j` the
//! other body's where the ray leaves it. The other mesh, touched by this one, takes the rest,
//! so the two surfaces meet in between; the split is the same whichever is called the collider.

use rayon::prelude::*;

use crate::collider::Collider;
use crate::math::{Point, Real, Vector};
use crate::mesh::{PointsAt, PAR_MIN_SPARSE};

/// How a contact moves the skin (`skintouch:contactMode`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ContactMode {
    /// Eq. 1, Fig. 4(b): along the collider's motion relative to the skin.
    Push,
    /// Eq. 2, Fig. 4(c): half way between that motion and the inverse normal.
    Slide,
}

/// The relative motion is the collider's velocity relative to the skin times this time, so
/// the push direction is the same whatever the frame rate or the number of substeps (one
/// frame at 24 fps, about the paper's 0.02 s step).
pub const PUSH_TIME_SCALE_SECONDS: Real = 1.0 / 24.0;

/// What a (sub)step's relative motion is scaled by: [`PUSH_TIME_SCALE_SECONDS`] over its length.
pub fn motion_scale(dt_seconds: Real) -> Real {
    if dt_seconds > 0.0 {
        PUSH_TIME_SCALE_SECONDS / dt_seconds
    } else {
        0.0
    }
}

/// The smallest share of the inverse normal kept in a push direction, so that a collider moving
/// along the skin still pushes into it (cos 78°).
const MIN_INWARD: Real = 0.2;

/// One vertex inside a collider.
#[derive(Debug, Clone, Copy)]
pub struct Contact {
    /// Vertex index.
    pub vertex: u32,
    /// Collider index in the scene.
    pub collider: u32,
    /// Depth `L` along the inverse normal, world units.
    pub depth_world: Real,
    /// Displacement that puts the vertex on the collider surface (its share of that, against
    /// an elastic body), world units.
    pub displacement_world: Vector,
    /// The side it was pushed to ("Which side"): +1 along the inverse normal, -1 along the
    /// normal, 0 to the nearest surface point (no normal to go by).
    pub side: i8,
}

/// The unit direction a contact pushes the skin, from the relative motion `motion_world`
/// (`M_j - M_i` over this step), the inverse normal `inward` (unit) and the depth `L`.
///
/// The motion is taken as `M + L·inward` (less any part of `M` pointing out of the skin), so the direction turns continuously from the inverse
/// normal (motion much smaller than the depth: a press, or skin sliding a hair under a held
/// prop) to the relative motion (eq. 1, motion much larger than the depth). No frame-to-frame
/// jitter of a tiny motion can swing the push sideways.
pub fn push_direction(
    mode: ContactMode,
    motion_world: &Vector,
    inward: &Vector,
    depth_world: Real,
) -> Vector {
    // A collider withdrawing from the skin does not pull it out: drop the outward part.
    let outward = motion_world.dot(inward).min(0.0);
    let blended = motion_world - inward * outward + inward * depth_world.max(0.0);
    let length = blended.norm();
    if !length.is_finite() || length <= Real::EPSILON * 16.0 * (1.0 + inward.norm()) {
        return *inward;
    }
    let m = blended / length;
    let raw = match mode {
        ContactMode::Push => m,
        ContactMode::Slide => {
            let bisector = m + inward;
            let n = bisector.norm();
            if n < 1e-6 {
                return *inward;
            }
            bisector / n
        }
    };
    // Keep at least MIN_INWARD of the direction into the skin (continuous in the motion).
    let along = raw.dot(inward);
    if along >= MIN_INWARD {
        return raw;
    }
    let tangent = raw - inward * along;
    let tn = tangent.norm();
    if tn < 1e-6 {
        return *inward;
    }
    let sin = (1.0 - MIN_INWARD * MIN_INWARD).sqrt();
    (tangent / tn) * sin + inward * MIN_INWARD
}

/// What the contact searches ask of the skin at one (sub)step ([`par_find_contacts`],
/// [`crate::edge_contact::par_find_edge_contacts`], [`crate::peaks::par_find_peaks`]), and how
/// its contacts push. The searches call the closures only for vertices inside a collider.
pub struct SkinQueries<'a> {
    /// The mesh's K per point (for the share against an elastic body).
    pub elasticity: &'a [Real],
    /// `normal_of(i)`: the unit vertex normal.
    pub normal_of: &'a (dyn Fn(usize) -> Vector + Sync),
    /// `motion_of(i)`: `M_i`, the vertex's motion since the previous (sub)step in the input
    /// animation.
    pub motion_of: &'a (dyn Fn(usize) -> Vector + Sync),
    /// `known_side_of(i, c, normal)`: the side vertex `i` is pushed to by collider `c` if that
    /// is already known (+1 along its inverse normal, -1 along its normal): on a closed
    /// surface, dented, or touched by a collider that already pushes the skin around it one way.
    pub known_side_of: &'a (dyn Fn(usize, usize, &Vector) -> Option<Real> + Sync),
    /// `body_within(i, reach)`: whether the far side of the part vertex `i` is on lies within
    /// `reach` along its inverse normal (its own mesh behind it).
    pub body_within: &'a (dyn Fn(usize, Real) -> bool + Sync),
    /// How long the motion lasted, seconds.
    pub dt_seconds: Real,
    /// Push (eq. 1) or slide (eq. 2).
    pub mode: ContactMode,
    /// Scales the pushed-out depth (1 = exactly onto the collider surface).
    pub intersection_scale: Real,
}

/// The candidates (vertices that passed the bounding-box cull, ascending) that are inside one
/// of `colliders` (those for which `enabled` is true), with their contact; in candidate order.
///
/// `at` gives the input points and `skin` the rest of what a contact needs of the skin there
/// ([`SkinQueries`]). Normals are computed only for vertices inside a collider.
pub fn par_find_contacts(
    candidates: &[u32],
    at: &impl PointsAt,
    skin: &SkinQueries<'_>,
    colliders: &[Collider],
    enabled: &[bool],
) -> Vec<Contact> {
    let motion_scale = motion_scale(skin.dt_seconds);
    let active: Vec<usize> = (0..colliders.len()).filter(|&c| enabled[c]).collect();
    if active.is_empty() {
        return Vec::new();
    }
    candidates
        .par_iter()
        .with_min_len(PAR_MIN_SPARSE)
        .filter_map(|&v| {
            let i = v as usize;
            let p = at.point(i);
            let mut best: Option<Contact> = None;
            let mut normal: Option<Vector> = None;
            for &c in &active {
                let collider = &colliders[c];
                if !collider.contains_world(&p) {
                    continue;
                }
                let n = *normal.get_or_insert_with(|| (skin.normal_of)(i));
                let contact = contact_inside(
                    collider,
                    c,
                    i,
                    &p,
                    &n,
                    &(skin.motion_of)(i),
                    (skin.known_side_of)(i, c, &n),
                    &|reach| (skin.body_within)(i, reach),
                    skin.elasticity[i],
                    motion_scale,
                    skin.mode,
                    skin.intersection_scale,
                );
                if best.is_none_or(|b| contact.displacement_world.norm() > b.displacement_world.norm()) {
                    best = Some(contact);
                }
            }
            best
        })
        .collect()
}

/// The contact of vertex `i` at `p`, inside `collider` (index `c`): `normal` is the unit skin
/// normal there, `vertex_motion` the skin's motion this step, `known_side` the side if it is
/// already known (see [`par_find_contacts`]), `body_within(reach)` whether the skin's own far
/// side is within `reach` along the inverse normal, and `elasticity` the skin's K there.
#[allow(clippy::too_many_arguments)]
pub fn contact_inside(
    collider: &Collider,
    c: usize,
    i: usize,
    p: &Point,
    normal: &Vector,
    vertex_motion: &Vector,
    known_side: Option<Real>,
    body_within: &impl Fn(Real) -> bool,
    elasticity: Real,
    motion_scale: Real,
    mode: ContactMode,
    intersection_scale: Real,
) -> Contact {
    let n = *normal;
    let (side, exit) = match known_side {
        Some(side) if side > 0.0 => (side, None),
        // Behind, unless its own body is in the collider in front of it.
        Some(side) => {
            let front = collider.exit_distance_world(p, &-n);
            if front.is_some_and(body_within) {
                (1.0, Some(front))
            } else {
                (side, None)
            }
        }
        None => contact_side(collider, p, &n, vertex_motion, body_within),
    };
    let inward = -n * side;
    let mut contact =
        contact_with(collider, c, i, p, &inward, exit, vertex_motion, motion_scale, mode, intersection_scale);
    if inward.norm() >= 0.5 {
        contact.side = if side > 0.0 { 1 } else { -1 };
    }
    if collider.is_body() {
        let other = collider.elasticity_at_world(&(p + inward * contact.depth_world));
        contact.displacement_world *= body_share(elasticity, other);
    }
    contact
}

/// The share of a contact's displacement the skin takes against an elastic body:
/// `K_i / (K_i + K_j)` (all of it against a rigid point of the body, none where the skin
/// itself is rigid).
pub fn body_share(skin_elasticity: Real, body_elasticity: Real) -> Real {
    let total = skin_elasticity + body_elasticity;
    if total > 0.0 {
        skin_elasticity / total
    } else {
        0.0
    }
}

/// Which side a new contact at `p` (inside `collider`) is pushed to: +1 along the inverse of
/// the unit normal `normal`, -1 along the normal (+1 where there is no motion to go by), and
/// the way out on that side if it was cast (`Some(exit distance)`).
///
/// The vertex was outside the collider one step ago (it would be dented otherwise), so the
/// collider came over it in this step, by `r`: its motion relative to the vertex there. Through
/// the front if it moved into the front (`r·n ≤ 0`) at least as far as the way out behind the
/// vertex (the depth along the inverse normal): the paper's case, and the only one that costs
/// nothing more. Otherwise it came through whichever side is the shorter way out, so a fast
/// collider past its middle in one step still pushes from the front, and a light touch from
/// behind pushes the skin away from it. But where the skin's own far side is in the collider
/// in front of the vertex (`body_within(front exit)`: a shell whose seam leaves it open, or
/// skin welded nowhere), the collider came through the body, and the normal decides.
pub fn contact_side(
    collider: &Collider,
    p: &Point,
    normal: &Vector,
    vertex_motion: &Vector,
    body_within: &impl Fn(Real) -> bool,
) -> (Real, Option<Option<Real>>) {
    let r = collider.point_motion_world(p) - vertex_motion;
    let moved = r.norm();
    if !moved.is_finite() || moved <= Real::EPSILON * (1.0 + p.coords.amax()) || normal.norm() < 0.5 {
        return (1.0, None);
    }
    let front = collider.exit_distance_world(p, &-normal);
    if r.dot(normal) <= 0.0 && front.is_some_and(|t| t <= moved * (1.0 + 1e-3)) {
        return (1.0, Some(front));
    }
    let back = collider.exit_distance_world(p, normal);
    match (front, back) {
        (Some(f), Some(b)) if b < f && !body_within(f) => (-1.0, Some(back)),
        _ => (1.0, Some(front)),
    }
}

/// The contact of vertex `i` at `p` with `collider` (index `c`), pushed along `inward` (unit,
/// the side already chosen; `exit`: the way out along it, if already cast) or, where that is
/// degenerate, to the nearest surface point.
#[allow(clippy::too_many_arguments)]
fn contact_with(
    collider: &Collider,
    c: usize,
    i: usize,
    p: &Point,
    inward: &Vector,
    exit: Option<Option<Real>>,
    vertex_motion: &Vector,
    motion_scale: Real,
    mode: ContactMode,
    intersection_scale: Real,
) -> Contact {
    let inward = *inward;
    let projected = || {
        let q = collider.project_to_surface_world(p);
        (q - p, (q - p).norm())
    };
    if inward.norm() < 0.5 {
        // Degenerate normal: the nearest way out.
        let (d, depth) = projected();
        return Contact {
            vertex: i as u32,
            collider: c as u32,
            depth_world: depth,
            displacement_world: d * intersection_scale,
            side: 0,
        };
    }
    let depth = exit.unwrap_or_else(|| collider.exit_distance_world(p, &inward));
    let relative =
        (collider.point_motion_world(&(p + inward * depth.unwrap_or(0.0))) - vertex_motion) * motion_scale;
    let direction = push_direction(mode, &relative, &inward, depth.unwrap_or(0.0));
    let displacement = match depth {
        // Eq. 1/2: move by L along the push direction (or less, where the collider ends
        // sooner), then, if still inside, on along the inverse normal to the surface. The
        // sideways part of a push is thus never more than the depth.
        // Where the push direction leaves the collider first, the vertex is on its surface
        // there and goes no further (a containment test or a cast from a point on the surface
        // can go either way in f32, and a cast from a hair outside would hit another part).
        Some(l) => match collider.exit_distance_world(p, &direction) {
            Some(t) if t <= l => direction * t,
            _ => {
                let q = p + direction * l;
                let rest = if collider.contains_world(&q) && collider.is_past_surface_world(&q) {
                    collider.exit_distance_world(&q, &inward).unwrap_or(0.0)
                } else {
                    0.0
                };
                direction * l + inward * rest
            }
        },
        None => projected().0,
    };
    Contact {
        vertex: i as u32,
        collider: c as u32,
        depth_world: depth.unwrap_or_else(|| projected().1),
        displacement_world: displacement * intersection_scale,
        side: 0,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn push_follows_motion_slide_bisects() {
        let inward = Vector::new(0.0, -1.0, 0.0);
        let motion = Vector::new(1.0, -1.0, 0.0);
        let push = push_direction(ContactMode::Push, &motion, &inward, 0.0);
        assert!((push - motion.normalize()).norm() < 1e-6);
        let slide = push_direction(ContactMode::Slide, &motion, &inward, 0.0);
        let expected = (motion.normalize() + inward).normalize();
        assert!((slide - expected).norm() < 1e-6);
        assert!(slide.dot(&inward) > push.dot(&inward));
    }

    #[test]
    fn no_motion_pushes_along_inverse_normal_and_tangent_motion_keeps_inward_share() {
        let inward = Vector::new(0.0, 0.0, -1.0);
        assert_eq!(push_direction(ContactMode::Push, &Vector::zeros(), &inward, 0.1), inward);
        // A motion much smaller than the depth barely turns the push.
        let tiny = push_direction(ContactMode::Push, &Vector::new(1e-4, 0.0, 0.0), &inward, 0.1);
        assert!(tiny.dot(&inward) > 0.999);
        // A withdrawing collider pushes along the inverse normal.
        let out = push_direction(ContactMode::Push, &Vector::new(0.0, 0.0, 0.05), &inward, 0.01);
        assert!((out - inward).norm() < 1e-6);
        let d = push_direction(ContactMode::Push, &Vector::new(1.0, 0.0, 0.0), &inward, 0.0);
        assert!((d.dot(&inward) - MIN_INWARD).abs() < 1e-6 && (d.norm() - 1.0).abs() < 1e-6);
    }
}
