//! Spring relaxation over a contact region (paper 3.2, eq. 3).
//!
//! Each region vertex is joined to its mesh neighbours by springs whose natural length (and
//! direction) is the edge of the input animation at this frame, so a spring's force is
//! `(d_j - d_i)` for displacements `d`, scaled by `K_i D_i` as in eq. 3. Against it acts the
//! restoring force towards the input shape. Written as a screening length `ℓ_i = K_i D_i R`
//! (`R` = region radius), the equilibrium of one vertex is
//!
//! ```text
//! d_i = ω_i · mean_j d_j,   ω_i = 4ℓ_i² / (4ℓ_i² + h_i²)
//! ```
//!
//! with `h_i` the mean edge length at `i`: a discrete screened Laplace equation whose response
//! does not depend on the mesh resolution. `K = 0` or `D = 0` gives `ω = 0` (the vertex stays on
//! the input), contact vertices are held at their contact displacement, and vertices outside the
//! region are held at zero. Jacobi sweeps with a double buffer: ω ≤ 1 makes every sweep a
//! contraction, so the solve is stable for any K, region size and step, and its result does not
//! depend on the thread count.

use rayon::prelude::*;

use crate::math::{Real, Vector};
use crate::mesh::{Topology, PAR_MIN_LEN};

/// Solver knobs: the speed-for-accuracy trade.
#[derive(Debug, Clone, Copy)]
pub struct RelaxSettings {
    /// Maximum Jacobi sweeps per (sub)step (default 64).
    pub iterations: u32,
    /// Stop once no vertex moved more than this fraction of the largest held displacement in a
    /// sweep (default 1e-4).
    pub tolerance: Real,
}

impl Default for RelaxSettings {
    fn default() -> Self {
        Self { iterations: 64, tolerance: 1e-4 }
    }
}

/// What one solve did.
#[derive(Debug, Clone, Copy, Default)]
pub struct RelaxReport {
    /// Sweeps run.
    pub iterations: u32,
    /// Largest change in the last sweep, world units.
    pub last_change_world: Real,
}

/// Dense per-mesh scratch reused across frames.
#[derive(Debug, Default)]
pub struct RelaxScratch {
    local_of: Vec<u32>,
    offsets: Vec<u32>,
    neighbors: Vec<u32>,
    degree: Vec<Real>,
    next: Vec<Vector>,
}

/// Relax `displacement` (one entry per `vertices`, ascending) in place.
///
/// `held[k]` is `Some(d)` for vertices held at `d` (contacts, rigid vertices); `weight[k]` is
/// `ω_k` for the others. The initial `displacement` is the first guess.
pub fn par_relax_inplace(
    topology: &Topology,
    vertices: &[u32],
    held: &[Option<Vector>],
    weight: &[Real],
    settings: &RelaxSettings,
    displacement: &mut [Vector],
    scratch: &mut RelaxScratch,
) -> RelaxReport {
    let m = vertices.len();
    if scratch.local_of.len() != topology.num_points {
        scratch.local_of = vec![u32::MAX; topology.num_points];
    }
    for (k, &v) in vertices.iter().enumerate() {
        scratch.local_of[v as usize] = k as u32;
    }
    scratch.offsets.clear();
    scratch.neighbors.clear();
    scratch.degree.clear();
    scratch.offsets.push(0);
    for &v in vertices {
        let nb = topology.neighbors(v as usize);
        for &w in nb {
            let local = scratch.local_of[w as usize];
            if local != u32::MAX {
                scratch.neighbors.push(local);
            }
        }
        scratch.offsets.push(scratch.neighbors.len() as u32);
        scratch.degree.push(nb.len().max(1) as Real);
    }
    for &v in vertices {
        scratch.local_of[v as usize] = u32::MAX;
    }

    let scale = held.iter().flatten().map(|d| d.norm()).fold(0.0, Real::max);
    let threshold = settings.tolerance * scale;
    scratch.next.clear();
    scratch.next.resize(m, Vector::zeros());
    let mut report = RelaxReport::default();
    if scale == 0.0 {
        displacement.iter_mut().zip(held).for_each(|(d, h)| *d = h.unwrap_or_else(Vector::zeros));
        return report;
    }
    let (offsets, neighbors, degree) = (&scratch.offsets, &scratch.neighbors, &scratch.degree);
    for _ in 0..settings.iterations {
        let current: &[Vector] = displacement;
        let change = scratch
            .next
            .par_iter_mut()
            .with_min_len(PAR_MIN_LEN)
            .enumerate()
            .map(|(k, out)| {
                *out = match held[k] {
                    Some(d) => d,
                    None => {
                        let mut sum = Vector::zeros();
                        for &j in &neighbors[offsets[k] as usize..offsets[k + 1] as usize] {
                            sum += current[j as usize];
                        }
                        sum * (weight[k] / degree[k])
                    }
                };
                (*out - current[k]).norm()
            })
            .reduce(|| 0.0, Real::max);
        displacement.copy_from_slice(&scratch.next);
        report.iterations += 1;
        report.last_change_world = change;
        if change <= threshold {
            break;
        }
    }
    report
}

/// `ω` for a vertex with elasticity `k`, attenuation `d`, mean edge length `h`, region radius `r`.
#[inline]
pub fn spring_weight(k: Real, d: Real, h: Real, r: Real) -> Real {
    let ell = k.clamp(0.0, 1.0) * d.clamp(0.0, 1.0) * r.max(0.0);
    let e2 = 4.0 * ell * ell;
    if e2 <= 0.0 {
        return 0.0;
    }
    if h.is_nan() || h <= 0.0 {
        return 1.0;
    }
    e2 / (e2 + h * h)
}
