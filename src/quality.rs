//! The solver's speed-for-accuracy knob: [`SolverSettings`], the named quality presets
//! ([`PRESETS`]: `draft`, `balanced`, `reference`) and the most substeps a frame may take.
//!
//! The presets live here and nowhere else: the Python package reads them from the engine
//! (`quality_presets()`), and the CLI's help quotes them from there. `docs/benchmarks.md` has
//! what each costs and how far it is from `reference`, and how they were chosen.

use crate::math::Real;
use crate::springs::RelaxSettings;

/// Solver settings shared by the scene: the speed-for-accuracy knob.
#[derive(Debug, Clone, Copy)]
pub struct SolverSettings {
    /// Relaxation sweeps and tolerance per (sub)step.
    pub relax: RelaxSettings,
    /// Substeps per frame at least (≥ 1); collider and skin motion are interpolated linearly
    /// inside a frame.
    pub substeps: u32,
    /// More substeps are added so that no collider moves more than this fraction of the
    /// smallest region radius in one substep, or of its own width if it is thinner than the
    /// faces (0 turns it off): a fast tap is not missed between frames.
    pub substep_length_fraction: Real,
    /// How many times a subdivision surface's cage is refined for the samples of its limit
    /// surface that contact is solved at (subdivision.rs): 0, the cage points' own limit
    /// points; 1, also each face's and edge's, which quarters the depth a ball sinks between
    /// samples for four times the work.
    pub subdivision_levels: u32,
}

/// The most substeps a frame gets, whatever the collider speed.
pub const MAX_SUBSTEPS: u32 = 256;

/// The quality presets, by name: `draft` while blocking a shot, `balanced` (the default) for
/// everything else, `reference` as the converged ground truth the others are measured
/// against (`docs/benchmarks.md` has what each costs and how far it is from `reference`).
pub const PRESETS: [(&str, SolverSettings); 3] = [
    (
        "draft",
        SolverSettings {
            relax: RelaxSettings { iterations: 64, tolerance: 1e-3 },
            substeps: 1,
            substep_length_fraction: 0.2,
            subdivision_levels: 0,
        },
    ),
    (
        "balanced",
        SolverSettings {
            relax: RelaxSettings { iterations: 64, tolerance: 1e-5 },
            substeps: 1,
            substep_length_fraction: 1.0 / 32.0,
            subdivision_levels: 0,
        },
    ),
    (
        "reference",
        SolverSettings {
            relax: RelaxSettings { iterations: 20_000, tolerance: 1e-6 },
            substeps: 16,
            substep_length_fraction: 1.0 / 32.0,
            subdivision_levels: 1,
        },
    ),
];

impl SolverSettings {
    /// The preset called `name` (see [`PRESETS`]).
    pub fn preset(name: &str) -> Option<Self> {
        PRESETS.iter().find(|(n, _)| *n == name).map(|(_, s)| *s)
    }
}

impl Default for SolverSettings {
    /// The `balanced` preset.
    fn default() -> Self {
        PRESETS[1].1
    }
}

impl Default for RelaxSettings {
    /// The `balanced` preset's.
    fn default() -> Self {
        SolverSettings::default().relax
    }
}
