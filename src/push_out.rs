//! Moving a point that ended inside a rigid collider back out to its surface: along the
//! inverse normal on a closed surface ([`push_out`]), or to the nearest surface point on an
//! open one ([`nudged_out`]), always a hair past the surface so that it tests as outside in
//! `f32`. The substep's last phase (`elastic_mesh.rs`) uses these, so that no soft vertex ends
//! inside a collider.

use crate::collider::Collider;
use crate::math::{Point, Real, Vector};

/// Move `x` (inside `collider`) to where a ray along `inward` leaves it, or to the nearest
/// surface point if that ray does not leave. A point on the surface stays where it is
/// ([`Collider::is_past_surface_world`]).
pub(crate) fn push_out(collider: &Collider, x: &Point, inward: &Vector) -> Point {
    if !collider.is_past_surface_world(x) {
        return *x;
    }
    if inward.norm() > 0.5 {
        if let Some(t) = collider.exit_distance_world(x, inward) {
            return a_hair_past(&(x + inward * t), inward, t);
        }
    }
    collider.project_to_surface_world(x)
}

/// The surface point `q` nearest to `from` (inside a collider), a hair further out.
pub(crate) fn nudged_out(q: &Point, from: &Point) -> Point {
    let out = q - from;
    let length = out.norm();
    if !(length > 0.0 && length.is_finite()) {
        return *q;
    }
    a_hair_past(q, &(out / length), length)
}

/// The surface point `q`, reached along the unit `direction` after `travelled`, a hair further
/// along so that it tests as outside the collider in f32.
fn a_hair_past(q: &Point, direction: &Vector, travelled: Real) -> Point {
    q + direction * (travelled.abs() * 1e-6 + q.coords.amax() * Real::EPSILON * 4.0)
}
