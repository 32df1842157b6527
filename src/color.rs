//! Colour change (paper 3.4, Figs. 11-13): per-vertex weights of the base, contact and
//! surround textures, driven by the contact state of the deformation step.
//!
//! - **Patches and peaks.** The vertices in contact with one collider form patches (connected
//!   along mesh edges); each patch's peak is its deepest penetration, and its colour strength is
//!   `min(1, peak / peak_depth)`: a light touch shows less than a hard press. Every patch has
//!   its own peak, with no per-contact parameters (the paper's limitation 2, removed).
//! - **Where.** Along the surface from the nearest contact vertex, distance `r`: the contact
//!   weight is 1 up to half the contact radius and eases to 0 at 1.5 times it; the whole
//!   coloured area eases out over the outer part of the surround radius; the surround weight is
//!   the rest of that area.
//! - **When.** A vertex touched this frame remembers its weights. After release it holds them
//!   for `hold`, turns contact into surround over `fade`, and surround into base over `return`
//!   (smoothstep eases, so every stage boundary is continuous). A new touch during any stage
//!   takes the larger contact weight and never removes surround weight abruptly, so it does not
//!   jump either; only a first contact may start at full strength at once.
//!
//! The weights `(base, contact, surround)` are non-negative and sum to 1 at every vertex.

use std::collections::HashMap;

use crate::contact::Contact;
use crate::math::Real;
use crate::mesh::Topology;

/// Colour parameters of one mesh (`SkinTouchColorAPI`, resolved to world units and seconds).
#[derive(Debug, Clone, Copy)]
pub struct ColorParams {
    /// Where the contact colour reaches, along the surface, world units.
    pub contact_radius_world: Real,
    /// Where the surround colour reaches, along the surface, world units.
    pub surround_radius_world: Real,
    /// Press depth at full strength, world units.
    pub peak_depth_world: Real,
    /// Seconds the contact colour is held after release.
    pub hold_seconds: Real,
    /// Seconds from contact to surround colour.
    pub fade_seconds: Real,
    /// Seconds from surround to base colour.
    pub return_seconds: Real,
}

/// `smoothstep(0, 1, x)`.
#[inline]
fn smoothstep(x: Real) -> Real {
    let x = x.clamp(0.0, 1.0);
    x * x * (3.0 - 2.0 * x)
}

/// `1` below `start`, `0` above `end`, smooth in between (a step at `start` if they meet).
#[inline]
fn falloff(r: Real, start: Real, end: Real) -> Real {
    if end <= start {
        return if r <= start { 1.0 } else { 0.0 };
    }
    1.0 - smoothstep((r - start) / (end - start))
}

impl ColorParams {
    /// The colour strength of a patch whose deepest penetration is `peak_depth_world`.
    pub fn strength(&self, peak_depth_world: Real) -> Real {
        if self.peak_depth_world.is_nan() || self.peak_depth_world <= 0.0 {
            return 1.0;
        }
        (peak_depth_world / self.peak_depth_world).clamp(0.0, 1.0)
    }

    /// Target `(contact, surround)` weights at surface distance `r` from a contact of `strength`.
    pub fn target(&self, r: Real, strength: Real) -> (Real, Real) {
        let rc = self.contact_radius_world.max(0.0);
        let rs = self.surround_radius_world.max(0.0);
        let contact = falloff(r, 0.5 * rc, 1.5 * rc);
        let outer_start = rc.min(rs) + 0.5 * (rs - rc).max(0.0);
        let area = falloff(r, outer_start, rs).max(contact);
        (strength * contact, strength * (area - contact))
    }

    /// The remembered `(contact, surround)` weights `seconds` after release from `(c0, s0)`.
    pub fn remembered(&self, c0: Real, s0: Real, seconds: Real) -> (Real, Real) {
        let (hold, fade, back) =
            (self.hold_seconds.max(0.0), self.fade_seconds.max(0.0), self.return_seconds.max(0.0));
        if seconds <= hold {
            return (c0, s0);
        }
        let t = seconds - hold;
        if t < fade {
            let a = smoothstep(t / fade);
            return (c0 * (1.0 - a), s0 + c0 * a);
        }
        let t = t - fade;
        if t < back {
            let b = smoothstep(t / back);
            return (0.0, (s0 + c0) * (1.0 - b));
        }
        (0.0, 0.0)
    }

    /// Seconds after release until a vertex is pure base again.
    pub fn total_seconds(&self) -> Real {
        self.hold_seconds.max(0.0) + self.fade_seconds.max(0.0) + self.return_seconds.max(0.0)
    }
}

/// Combine the remembered weights with this frame's target: the larger contact weight wins and
/// the surround weight keeps what it had, within what is left (continuous in both).
#[inline]
pub fn combine(remembered: (Real, Real), target: (Real, Real)) -> (Real, Real) {
    let contact = remembered.0.max(target.0).clamp(0.0, 1.0);
    let surround = remembered.1.max(target.1).clamp(0.0, 1.0 - contact);
    (contact, surround)
}

/// One vertex's colour memory: the weights it was last touched at, the seconds since, and
/// its weights now. Vertices with no memory are pure base.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ColorMemory {
    /// Vertex index.
    pub vertex: u32,
    /// (contact, surround) when it was last touched.
    pub held: (Real, Real),
    /// Seconds since then.
    pub since_seconds: Real,
    /// (contact, surround) now.
    pub now: (Real, Real),
}

impl ColorMemory {
    /// (base, contact, surround) now, summing to 1.
    #[inline]
    pub fn weights(&self) -> [Real; 3] {
        let (c, s) = self.now;
        [(1.0 - c - s).max(0.0), c, s]
    }
}

/// Advance the memory of every remembered vertex (`memory`, ascending by vertex) by
/// `dt_seconds` and combine it with this step's `targets` (ascending by vertex, non-zero):
/// the new memory, ascending, without the vertices that are back at pure base.
pub fn advance(
    params: &ColorParams,
    memory: &[ColorMemory],
    targets: &[(u32, (Real, Real))],
    dt_seconds: Real,
) -> Vec<ColorMemory> {
    let mut out = Vec::with_capacity(memory.len() + targets.len());
    let (mut a, mut b) = (0, 0);
    while a < memory.len() || b < targets.len() {
        let va = memory.get(a).map_or(u32::MAX, |m| m.vertex);
        let vb = targets.get(b).map_or(u32::MAX, |t| t.0);
        let (vertex, held, since, target) = if va < vb {
            a += 1;
            (va, memory[a - 1].held, memory[a - 1].since_seconds, (0.0, 0.0))
        } else if vb < va {
            b += 1;
            (vb, (0.0, 0.0), Real::INFINITY, targets[b - 1].1)
        } else {
            a += 1;
            b += 1;
            (va, memory[a - 1].held, memory[a - 1].since_seconds, targets[b - 1].1)
        };
        let since = since + dt_seconds;
        let now = combine(params.remembered(held.0, held.1, since), target);
        let entry = if target != (0.0, 0.0) {
            ColorMemory { vertex, held: now, since_seconds: 0.0, now }
        } else {
            ColorMemory { vertex, held, since_seconds: since, now }
        };
        if entry.now != (0.0, 0.0) {
            out.push(entry);
        }
    }
    out
}

/// Colour strength of each contact: that of its patch (the contact vertices of one collider
/// connected along mesh edges), from the patch's deepest penetration.
pub(crate) fn patch_strengths(topology: &Topology, contacts: &[Contact], params: &ColorParams) -> Vec<Real> {
    let index_of: HashMap<u32, usize> = contacts.iter().enumerate().map(|(k, c)| (c.vertex, k)).collect();
    let mut parent: Vec<usize> = (0..contacts.len()).collect();
    fn root(parent: &mut [usize], mut k: usize) -> usize {
        while parent[k] != k {
            parent[k] = parent[parent[k]];
            k = parent[k];
        }
        k
    }
    for (k, c) in contacts.iter().enumerate() {
        for w in topology.neighbors(c.vertex as usize) {
            if let Some(&j) = index_of.get(w) {
                if contacts[j].collider == c.collider {
                    let (a, b) = (root(&mut parent, k), root(&mut parent, j));
                    parent[a.max(b)] = a.min(b);
                }
            }
        }
    }
    let mut peak = vec![0.0 as Real; contacts.len()];
    for (k, contact) in contacts.iter().enumerate() {
        let r = root(&mut parent, k);
        peak[r] = peak[r].max(contact.depth_world);
    }
    (0..contacts.len()).map(|k| params.strength(peak[root(&mut parent, k)])).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params() -> ColorParams {
        ColorParams {
            contact_radius_world: 1.0,
            surround_radius_world: 3.0,
            peak_depth_world: 0.5,
            hold_seconds: 0.5,
            fade_seconds: 1.0,
            return_seconds: 2.0,
        }
    }

    #[test]
    fn stage_boundaries_are_exact() {
        let p = params();
        assert_eq!(p.remembered(0.8, 0.2, 0.5), (0.8, 0.2));
        let (c, s) = p.remembered(0.8, 0.2, 1.5);
        assert!(c.abs() < 1e-6 && (s - 1.0).abs() < 1e-6);
        let (c, s) = p.remembered(0.8, 0.2, 1.0);
        assert!((c - 0.4).abs() < 1e-6 && (s - 0.6).abs() < 1e-6, "half way through the fade");
        assert_eq!(p.remembered(0.8, 0.2, 3.5), (0.0, 0.0));
    }

    #[test]
    fn targets_stay_on_the_simplex_and_fall_off() {
        let p = params();
        for k in 0..=400 {
            let r = k as Real * 0.01;
            let (c, s) = p.target(r, 1.0);
            assert!(c >= 0.0 && s >= 0.0 && c + s <= 1.0 + 1e-6, "r = {r}: {c} {s}");
        }
        assert_eq!(p.target(0.0, 1.0), (1.0, 0.0));
        assert_eq!(p.target(3.0, 1.0), (0.0, 0.0));
        assert!(p.target(2.0, 1.0).1 > 0.5);
        assert_eq!(p.target(0.0, 0.25), (0.25, 0.0));
        assert_eq!(p.strength(0.25), 0.5);
    }

    #[test]
    fn a_new_touch_never_jumps() {
        let p = params();
        // Mid-fade memory, and a new press whose target grows from zero.
        let memory = p.remembered(1.0, 0.0, 1.0);
        assert_eq!(combine(memory, (0.0, 0.0)), memory);
        let mut previous = memory;
        for k in 1..=100 {
            let now = combine(memory, p.target(0.0, k as Real / 100.0));
            assert!((now.0 - previous.0).abs() <= 0.011 && (now.1 - previous.1).abs() <= 0.011);
            previous = now;
        }
    }
}
