//! Peaks between substeps: the deepest contact a vertex had while a collider moved from one
//! substep to the next.
//!
//! A substep sees each collider at one pose. A collider sliding over the skin moves a share of
//! its region radius from one substep to the next (`substep_length_fraction`), and the contact
//! of a vertex it passes over is deepest somewhere in between. Seen at the substeps alone, the
//! dent a vertex then recovers from (recovery.rs) is its contact at the substep nearest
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

use parry3d::bounding_volume::Aabb;
use rayon::prelude::*;

use crate::collider::Collider;
use crate::contact::{contact_inside, motion_scale, SkinQueries};
use crate::math::{box_contains, points_box, transform_point, transform_vector, Affine, Point, Real, Vector};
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
    /// Collider index in the scene.
    pub collider: u32,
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
    /// A box (world, at this fraction) that holds every point the map puts in the collider's
    /// box now: a point outside it is not inside the collider there, with no transform.
    reach_world: (Point, Point),
}

/// The box of the collider's world box mapped by `back`, grown by a margin well past the
/// rounding of a point mapped there and back (so it never turns away a point that
/// [`Collider::contains_world`] would take).
fn reach_world(collider: &Collider, back: &Affine) -> (Point, Point) {
    let (lo, hi) = collider.aabb_world(0.0);
    let corners = Aabb::new(lo, hi).vertices().map(|corner| transform_point(back, &corner));
    let reach = points_box(&corners);
    let size = (reach.1 - reach.0).norm();
    let extent = reach.0.coords.amax().max(reach.1.coords.amax());
    let margin = Vector::repeat(1e-3 * size + 1e-5 * (1.0 + extent));
    let reach = (reach.0 - margin, reach.1 + margin);
    if reach.0.iter().chain(reach.1.iter()).all(|x| x.is_finite()) {
        reach
    } else {
        // A map too large to bound in f32: every finite point is let through to the exact test.
        (Point::from(Vector::repeat(Real::NEG_INFINITY)), Point::from(Vector::repeat(Real::INFINITY)))
    }
}

/// The candidates (ascending) that were inside a moving rigid collider between the substep
/// before and this one, each with its deepest contact there (ascending by vertex).
///
/// `point_at(i, fraction)`: vertex `i`'s input point at that fraction of the substep; `skin`
/// is as for [`crate::contact::par_find_contacts`], at this substep (the skin's normal and
/// motion change little within one). Rigid vertices (`elasticity` 0) are left out: they show
/// no dent.
pub fn par_find_peaks(
    candidates: &[u32],
    point_at: &(impl Fn(usize, Real) -> Point + Sync),
    skin: &SkinQueries<'_>,
    colliders: &[Collider],
    enabled: &[bool],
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
            let reach_world = reach_world(collider, &back);
            samples.push(Sample { collider, index, fraction: fraction as Real, to_now, back, reach_world });
        }
    }
    if samples.is_empty() {
        return Vec::new();
    }
    let motion_scale = motion_scale(skin.dt_seconds);
    let elasticity = skin.elasticity;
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
                let p = point_at(i, sample.fraction);
                if !box_contains(&sample.reach_world, &p) {
                    continue;
                }
                let q = transform_point(&sample.to_now, &p);
                if !sample.collider.contains_world(&q) {
                    continue;
                }
                let (normal, motion) =
                    *local.get_or_insert_with(|| ((skin.normal_of)(i), (skin.motion_of)(i)));
                let n = transform_vector(&sample.to_now, &normal).try_normalize(0.0).unwrap_or(normal);
                let contact = contact_inside(
                    sample.collider,
                    sample.index,
                    i,
                    &q,
                    &n,
                    &transform_vector(&sample.to_now, &motion),
                    (skin.known_side_of)(i, sample.index, &n),
                    &|reach| (skin.body_within)(i, reach),
                    elasticity[i],
                    motion_scale,
                    skin.mode,
                    skin.intersection_scale,
                );
                let displacement = transform_vector(&sample.back, &contact.displacement_world);
                if displacement.iter().all(|x| x.is_finite())
                    && best.is_none_or(|b| displacement.norm() > b.displacement_world.norm())
                {
                    best = Some(Peak {
                        vertex: v,
                        collider: sample.index as u32,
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::collider::ColliderShape;

    #[test]
    fn a_sample_box_holds_every_point_the_collider_holds_there() {
        // A scaled ball that moved and turned: at each fraction, a point the map puts inside
        // the collider now is inside the sample's box.
        let mut c = Collider::new("s", ColliderShape::Sphere { radius_local: 0.3 }).unwrap();
        let mut from = Affine::new_nonuniform_scaling(&nalgebra::Vector3::new(2.0, 1.0, 0.5));
        from[(0, 3)] = 0.4;
        let turn = nalgebra::Rotation3::from_axis_angle(&nalgebra::Vector3::y_axis(), 0.7).to_homogeneous();
        let mut to = turn * from;
        to[(2, 3)] = -0.6;
        c.set_pose(&from, None).unwrap();
        c.set_pose(&to, None).unwrap();
        let mut held = 0;
        for k in 1..PEAK_SAMPLES {
            let fraction = k as f64 / PEAK_SAMPLES as f64;
            let to_now = c.pose_change_from_fraction(fraction).unwrap();
            let reach = reach_world(&c, &to_now.try_inverse().unwrap());
            for i in 0..40 {
                for j in 0..40 {
                    for l in 0..40 {
                        let p = Point::new(
                            -1.0 + 0.05 * i as Real,
                            -1.0 + 0.05 * j as Real,
                            -1.5 + 0.05 * l as Real,
                        );
                        if c.contains_world(&transform_point(&to_now, &p)) {
                            held += 1;
                            assert!(box_contains(&reach, &p), "{p:?} at {fraction} is outside {reach:?}");
                        }
                    }
                }
            }
        }
        assert!(held > 100, "the grid reaches the collider ({held} points)");
    }

    #[test]
    fn a_map_too_large_to_bound_lets_every_point_through() {
        let mut c = Collider::new("s", ColliderShape::Sphere { radius_local: 1.0 }).unwrap();
        c.set_pose(&Affine::identity(), None).unwrap();
        // Every corner goes past f32's range along x, where the box would be NaN.
        let far = Affine::new_translation(&nalgebra::Vector3::new(1e39, 0.0, 0.0));
        let reach = reach_world(&c, &far);
        assert!(box_contains(&reach, &Point::new(1e30, -1e30, 0.0)), "{reach:?}");
    }
}
