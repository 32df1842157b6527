//! The memory of a dent: each displaced vertex remembers the displacement it was last held
//! at and when ([`Recovering`]), and eases back to the input over the recovery time.
//!
//! That displacement eases to zero over `recovery_time_seconds` (`1 - smoothstep`, monotone,
//! no overshoot), turning with the vertex normal as the animation moves. A vertex shows
//! whichever is larger: the current contact response or its recovering displacement. Where
//! the two are within [`BLEND_BAND`] of each other in length it shows a smooth blend of them
//! ([`response_share`]), and is held at that once the response has the larger share: the two
//! can point different ways (a dent pushed along the collider's motion, then pressed along
//! the normal), and picking one by a hair of length made what a vertex showed jump with the
//! substep length (on the hand, the reference at half its step moved 3.9 % of the dent from
//! itself; 0.5 % with the blend). Because the memory is a hold time, a vertex that is only
//! recovering is not visited by the substeps; its displacement is evaluated once, for the
//! frame's result. A moving collider's contacts between substeps (`peaks.rs`) are held from
//! the time they were deepest ([`held_peaks`]).

use crate::contact::Contact;
use crate::math::{cap_length, ease_out, Real, Vector};
use crate::peaks::Peak;

/// A displaced vertex: the displacement it was last held at (the contact response, or where
/// it was pushed out), when, and its normal then. What it shows at time `t` is that
/// displacement eased out over the recovery time and turned with its normal since. At the
/// end of a frame in which the input moved, the held displacement is turned to the normal
/// then (so a frame with a still input turns nothing).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Recovering {
    pub(crate) vertex: u32,
    pub(crate) held_world: Vector,
    pub(crate) normal_at_hold_world: Vector,
    pub(crate) held_at_seconds: f64,
    /// The side a contact last dented it to (+1 along its inverse normal, -1 along its
    /// normal, 0 none: held by the region or a push-out only), kept while it recovers.
    pub(crate) side: i8,
}

/// Every displaced vertex of a mesh (ascending): the whole memory of its dent.
#[derive(Debug, Clone, Default)]
pub(crate) struct RecoveryMemory {
    /// The displaced vertices, ascending.
    pub(crate) recovering: Vec<Recovering>,
    /// The largest held displacement in `recovering` (how far a dented vertex can be from
    /// its input point, for the cull).
    pub(crate) max_held_world: Real,
}

impl RecoveryMemory {
    /// The vertices held now (ascending) replace or join the recovering ones.
    pub(crate) fn hold(&mut self, held_now: Vec<Recovering>) {
        if held_now.is_empty() {
            return;
        }
        let largest = held_now.iter().map(|r| r.held_world.norm()).fold(0.0, Real::max);
        self.max_held_world = self.max_held_world.max(largest);
        // In place while each vertex held now is one already remembered (a dent held again);
        // the first that is new falls back to the merge, which then writes the entries
        // replaced so far again with the same values.
        let mut k = 0;
        let mut in_place = true;
        for r in &held_now {
            while k < self.recovering.len() && self.recovering[k].vertex < r.vertex {
                k += 1;
            }
            match self.recovering.get_mut(k) {
                Some(kept) if kept.vertex == r.vertex => *kept = *r,
                _ => {
                    in_place = false;
                    break;
                }
            }
        }
        if in_place {
            return;
        }
        let old = std::mem::take(&mut self.recovering);
        let mut merged = Vec::with_capacity(old.len() + held_now.len());
        let (mut a, mut b) = (0, 0);
        while a < old.len() || b < held_now.len() {
            let va = old.get(a).map_or(u32::MAX, |r| r.vertex);
            let vb = held_now.get(b).map_or(u32::MAX, |r| r.vertex);
            if va < vb {
                merged.push(old[a]);
                a += 1;
            } else {
                merged.push(held_now[b]);
                a += usize::from(va == vb);
                b += 1;
            }
        }
        self.recovering = merged;
    }
}

/// Where a vertex's response and its recovering dent are this close in length (a share of the
/// longer), it shows a blend of the two rather than the longer ("Recovery").
pub const BLEND_BAND: Real = 0.02;

/// The share of the response in what a vertex shows, against its recovering dent `base`: 1
/// where the response is the longer by more than [`BLEND_BAND`], 0 where the dent is, and in
/// between a smoothstep of the difference in length, so that what it shows is continuous.
pub(crate) fn response_share(response: &Vector, base: &Vector) -> Real {
    let (r, b) = (response.norm(), base.norm());
    let longer = r.max(b);
    if longer.is_nan() || longer <= 0.0 {
        return 1.0;
    }
    let w = (0.5 + (r - b) / (2.0 * BLEND_BAND * longer)).clamp(0.0, 1.0);
    w * w * (3.0 - 2.0 * w)
}

/// How far through a recovery of `recovery_seconds` `r` is at time `t` (1 and more: recovered).
#[inline]
pub(crate) fn recovery_fraction(r: &Recovering, t: f64, recovery_seconds: Real) -> Real {
    let since = t - r.held_at_seconds;
    let time = recovery_seconds as f64;
    if time > 0.0 {
        (since / time) as Real
    } else if since > 0.0 {
        1.0
    } else {
        0.0
    }
}

/// The peaks between the substep before (at `start_seconds`) and this one (`length_seconds`
/// later) that a vertex holds from then on (ascending): those deeper than its contact now
/// (else this substep holds that) and than what it shows then from `recovering`. Capped at
/// `max_depth` and at `thickness_cap(vertex, displacement)` (a length), as a contact is; with
/// how many of those held were shortened by the thickness cap (the step's report).
#[allow(clippy::too_many_arguments)]
pub(crate) fn held_peaks(
    peaks: &[Peak],
    contacts: &[Contact],
    recovering: &[Recovering],
    start_seconds: f64,
    length_seconds: f64,
    recovery_seconds: Real,
    max_depth: Option<Real>,
    thickness_cap: &impl Fn(u32, &Vector) -> Option<Real>,
    normal_of: &impl Fn(usize) -> Vector,
) -> (Vec<Recovering>, usize) {
    let mut thickness_capped = 0;
    let held = peaks
        .iter()
        .filter_map(|peak| {
            let v = peak.vertex;
            let mut held =
                max_depth.map_or(peak.displacement_world, |most| cap_length(peak.displacement_world, most));
            let mut capped = false;
            if let Some(most) = thickness_cap(v, &held) {
                capped = held.norm() > most;
                held = cap_length(held, most);
            }
            let length = held.norm();
            let contact = contacts.binary_search_by_key(&v, |c| c.vertex).ok();
            if contact.is_some_and(|k| contacts[k].displacement_world.norm() >= length) {
                return None;
            }
            let time = start_seconds + peak.fraction as f64 * length_seconds;
            let memory = recovering.binary_search_by_key(&v, |r| r.vertex).ok().map(|k| &recovering[k]);
            if memory.is_some_and(|r| {
                r.held_world.norm() * ease_out(recovery_fraction(r, time, recovery_seconds)) >= length
            }) {
                return None;
            }
            thickness_capped += usize::from(capped);
            Some(Recovering {
                vertex: v,
                held_world: held,
                normal_at_hold_world: normal_of(v as usize),
                held_at_seconds: time,
                side: peak.side,
            })
        })
        .collect();
    (held, thickness_capped)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The longer of a response and a dent is shown outside the band; inside it the share moves
    /// smoothly, so what a vertex shows does not jump when two vectors that point different
    /// ways trade places by a hair of length (picking the longer jumped by 2 sin 15° of it).
    #[test]
    fn a_response_and_a_dent_of_nearly_one_length_blend_continuously() {
        let dent = Vector::new(0.0, 0.0, -1.0);
        let turned = |length: Real| Vector::new(0.0, 0.5_f32.sin(), -0.5_f32.cos()) * length;
        assert_eq!(response_share(&turned(1.0 + 2.0 * BLEND_BAND), &dent), 1.0);
        assert_eq!(response_share(&turned(1.0 - 2.0 * BLEND_BAND), &dent), 0.0);
        assert!((response_share(&turned(1.0), &dent) - 0.5).abs() < 1e-6);
        assert_eq!(response_share(&Vector::zeros(), &Vector::zeros()), 1.0);
        let shown = |length: Real| {
            let w = response_share(&turned(length), &dent);
            turned(length) * w + dent * (1.0 - w)
        };
        let (mut previous, mut share) = (shown(0.9), 0.0);
        for k in 1..=2000 {
            let length = 0.9 + 0.2 * k as Real / 2000.0;
            let now = shown(length);
            assert!((now - previous).norm() < 5e-3, "a jump of {} at {length}", (now - previous).norm());
            let w = response_share(&turned(length), &dent);
            assert!(w >= share, "the share grows with the response");
            (previous, share) = (now, w);
        }
    }
}
