//! Peaks between substeps: the deepest contact a vertex had while a collider moved from one
//! substep to the next.
//!
//! A substep sees each collider at one pose. A collider sliding over the skin moves a share of
//! its region radius from one substep to the next (`substep_length_fraction`), and the contact
//! of a vertex it passes over is deepest somewhere in between. Seen at the substeps alone, the
//! dent a vertex then recovers from (sim.rs, "Recovery") is its contact at the substep nearest
//! that peak: up to a tenth of the dent shallower, with four substeps per region radius.
//!
//! So at each substep, the candidates are also tested against each moving rigid collider at
//! [`PEAK_SAMPLES`]` - 1` evenly spaced fractions of the substep before it, each with the contact
//! it would have had there (eq. 1, from its input point at that fraction). The deepest of
//! those, where it is deeper than what the vertex holds then, is held from that time on, as
//! if a substep had been taken there. These are exact contacts at the collider's own poses in
//! between, not an extrapolation of held samples; the spring response is still solved at the
//! substeps only.
//!
//! **A pose in between.** A collider whose pose is an affine blend of its last two poses
//! (as the substeps interpolate it) puts a point at a fraction of the substep where the map
//! [`Collider::pose_change_from_fraction`] puts it relative to the collider now, so the queries
//! run against the collider as it is posed, and the displacement found turns back by the
//! inverse of the map. A mesh collider whose points changed at this pose, and an elastic body,
//! are not sampled in between (their shape in between is not their shape now).

use rayon::prelude::*;

use crate::collider::Collider;
use crate::contact::{contact_inside, motion_scale, ContactMode};
use crate::math::{transform_point, transform_vector, Affine, Point, Real, Vector};
use crate::mesh::PAR_MIN_SPARSE;

/// Each substep is sampled at `k / PEAK_SAMPLES` of its length, `k = 1 .. PEAK_SAMPLES - 1`,
/// for peaks in between: a contact peak is then missed by at most an eighth of the substep's
/// motion, where the substeps alone miss it by up to a half.
pub const PEAK_SAMPLES: u32 = 4;

/// A vertex's deepest contact between the substep before and this one.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Peak {
    /// Vertex index.
    pub vertex: u32,
    /// The contact's displacement there, world units (turned to the collider's pose then).
    pub displacement_world: Vector,
    /// How deep it was inside the collider there, world units (as [`crate::contact::Contact::depth_world`]).
    pub depth_world: Real,
    /// Where in the substep, in (0, 1): 0 is the substep before, 1 this one.
    pub fraction: Real,
    /// The side it was pushed to (see [`crate::contact::Contact::side`]).
    pub side: i8,
}

/// One collider at one fraction of the substep: its map to now and back.
struct Sample<'a> {
    collider: &'a Collider,
    index: usize,
    fraction: Real,
    to_now: Affine,
    back: Affine,
}

/// The candidates (ascending) that were inside a moving rigid collider between the substep
/// before and this one, each with its deepest contact there (ascending by vertex).
///
/// `point_at(i, fraction)`: vertex `i`'s input point at that fraction of the substep;
/// `normal_of`, `motion_of`, `known_side_of` and `body_within` are as for
/// [`crate::contact::par_find_contacts`], at this substep (the skin's normal and motion change
/// little within one). Rigid vertices (`elasticity` 0) are left out: they show no dent.
#[allow(clippy::too_many_arguments)]
pub fn par_find_peaks(
    candidates: &[u32],
    elasticity: &[Real],
    point_at: &(impl Fn(usize, Real) -> Point + Sync),
    normal_of: &(impl Fn(usize) -> Vector + Sync),
    motion_of: &(impl Fn(usize) -> Vector + Sync),
    known_side_of: &(impl Fn(usize, usize, &Vector) -> Option<Real> + Sync),
    body_within: &(impl Fn(usize, Real) -> bool + Sync),
    dt_seconds: Real,
    colliders: &[Collider],
    enabled: &[bool],
    mode: ContactMode,
    intersection_scale: Real,
) -> Vec<Peak> {
    let mut samples: Vec<Sample<'_>> = Vec::new();
    for (index, collider) in colliders.iter().enumerate() {
        if !enabled[index] || collider.is_body() {
            continue;
        }
        for k in 1..PEAK_SAMPLES {
            let fraction = k as f64 / PEAK_SAMPLES as f64;
            let Some(to_now) = collider.pose_change_from_fraction(fraction) else { continue };
            let Some(back) = to_now.try_inverse() else { continue };
            samples.push(Sample { collider, index, fraction: fraction as Real, to_now, back });
        }
    }
    if samples.is_empty() {
        return Vec::new();
    }
    let motion_scale = motion_scale(dt_seconds);
    candidates
        .par_iter()
        .with_min_len(PAR_MIN_SPARSE)
        .filter_map(|&v| {
            let i = v as usize;
            if elasticity[i] <= 0.0 {
                return None;
            }
            let mut best: Option<Peak> = None;
            let mut local: Option<(Vector, Vector)> = None;
            for sample in &samples {
                let q = transform_point(&sample.to_now, &point_at(i, sample.fraction));
                if !sample.collider.contains_world(&q) {
                    continue;
                }
                let (normal, motion) = *local.get_or_insert_with(|| (normal_of(i), motion_of(i)));
                let n = transform_vector(&sample.to_now, &normal).try_normalize(0.0).unwrap_or(normal);
                let contact = contact_inside(
                    sample.collider,
                    sample.index,
                    i,
                    &q,
                    &n,
                    &transform_vector(&sample.to_now, &motion),
                    known_side_of(i, sample.index, &n),
                    &|reach| body_within(i, reach),
                    elasticity[i],
                    motion_scale,
                    mode,
                    intersection_scale,
                );
                let displacement = transform_vector(&sample.back, &contact.displacement_world);
                if displacement.iter().all(|x| x.is_finite())
                    && best.is_none_or(|b| displacement.norm() > b.displacement_world.norm())
                {
                    best = Some(Peak {
                        vertex: v,
                        displacement_world: displacement,
                        depth_world: contact.depth_world,
                        fraction: sample.fraction,
                        side: contact.side,
                    });
                }
            }
            best
        })
        .collect()
}
