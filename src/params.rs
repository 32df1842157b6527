//! A mesh's parameters as the engine takes them ([`ElasticParams`], and the colour's
//! [`ColorParams`]), the largest values it accepts, and the one place their ranges are checked.
//!
//! The Python package's parameter table (`python/skintouch/params.py`) reads its upper bounds
//! from these constants (exported to Python as `MAX_SECONDS`, `MAX_COORDINATE` and
//! `MAX_INTERSECTION_SCALE`), so a value the stage reader accepts is one the engine accepts.

use crate::color::ColorParams;
use crate::contact::ContactMode;
use crate::error::{Error, Result};
use crate::math::{limit, Real, MAX_COORDINATE};

/// Per-mesh parameters (the `SkinTouchElasticAPI` attributes, already resolved).
#[derive(Debug, Clone)]
pub struct ElasticParams {
    /// How far a contact spreads along the surface, world units.
    pub region_radius_world: Real,
    /// Seconds to return to the input after contact ends.
    pub recovery_time_seconds: Real,
    /// Push (eq. 1) or slide (eq. 2).
    pub contact_mode: ContactMode,
    /// Scales the pushed-out depth (1 = exactly onto the collider surface).
    pub intersection_scale: Real,
}

/// The longest time parameter accepted (a recovery, hold, fade or return time), seconds.
pub const MAX_SECONDS: Real = 1e9;

/// The largest `skintouch:intersectionScale` accepted (1 puts contacts on the surface).
pub const MAX_INTERSECTION_SCALE: Real = 10.0;

/// `value` (the attribute `what` of mesh `name`) is finite and in `[0, most]`.
fn check_range(name: &str, value: Real, what: &str, most: Real) -> Result<()> {
    if value.is_finite() && (0.0..=most).contains(&value) {
        Ok(())
    } else {
        Err(Error::parameter(name, format!("{what} is {value}; it must be between 0 and {}", limit(most))))
    }
}

/// Every per-vertex elasticity of mesh `name` is in `[0, 1]`.
pub(crate) fn check_elasticity(name: &str, elasticity: &[Real]) -> Result<()> {
    match elasticity.iter().enumerate().find(|(_, k)| !(0.0..=1.0).contains(*k)) {
        Some((i, k)) => {
            Err(Error::parameter(name, format!("elasticity at point {i} is {k}; it must be in [0, 1]")))
        }
        None => Ok(()),
    }
}

/// The uniform parameters of mesh `name` are in range.
pub(crate) fn check_elastic(name: &str, params: &ElasticParams) -> Result<()> {
    check_range(name, params.region_radius_world, "skintouch:regionRadius", MAX_COORDINATE)?;
    check_range(name, params.recovery_time_seconds, "skintouch:recoveryTime", MAX_SECONDS)?;
    check_range(name, params.intersection_scale, "skintouch:intersectionScale", MAX_INTERSECTION_SCALE)
}

/// The colour parameters of mesh `name` are in range.
pub(crate) fn check_color(name: &str, params: &ColorParams) -> Result<()> {
    let checks = [
        (params.contact_radius_world, "skintouch:contactRadius", MAX_COORDINATE),
        (params.surround_radius_world, "skintouch:surroundRadius", MAX_COORDINATE),
        (params.peak_depth_world, "skintouch:peakDepth", MAX_COORDINATE),
        (params.hold_seconds, "skintouch:holdTime", MAX_SECONDS),
        (params.fade_seconds, "skintouch:fadeTime", MAX_SECONDS),
        (params.return_seconds, "skintouch:returnTime", MAX_SECONDS),
    ];
    checks.into_iter().try_for_each(|(value, what, most)| check_range(name, value, what, most))
}

/// A cap on the dent of mesh `name` (`skintouch:maxDepth`), if any, is positive and finite.
pub(crate) fn check_max_depth(name: &str, depth: Option<Real>) -> Result<()> {
    match depth {
        Some(d) if !(d.is_finite() && d > 0.0 && d <= MAX_COORDINATE) => Err(Error::parameter(
            name,
            format!("skintouch:maxDepth is {d}; use a positive value (or 0 for no cap)"),
        )),
        _ => Ok(()),
    }
}
