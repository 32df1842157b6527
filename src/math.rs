//! Type aliases for the engine's geometry, so the code never spells raw nalgebra types.
//!
//! Positions and displacements are `f32` (USD `point3f`, parry3d's `Real`); affine transforms
//! are kept in `f64` (USD `matrix4d`) and applied in `f64` before rounding back.

/// Scalar used for positions, lengths and displacements.
pub type Real = f32;
/// A point in some space (the name of the variable says which).
pub type Point = nalgebra::Point3<Real>;
/// A displacement or direction.
pub type Vector = nalgebra::Vector3<Real>;
/// An affine transform in column-vector convention (`p' = M p`), `f64`.
pub type Affine = nalgebra::Matrix4<f64>;

/// `v`, shortened to `most` if it is longer.
pub fn cap_length(v: Vector, most: Real) -> Vector {
    let length = v.norm();
    if length > most {
        v * (most / length)
    } else {
        v
    }
}

/// Apply an affine transform to a point.
#[inline]
pub fn transform_point(m: &Affine, p: &Point) -> Point {
    let v = m * nalgebra::Vector4::new(p.x as f64, p.y as f64, p.z as f64, 1.0);
    Point::new(v.x as Real, v.y as Real, v.z as Real)
}

/// Apply the linear part of an affine transform to a vector (no translation).
#[inline]
pub fn transform_vector(m: &Affine, v: &Vector) -> Vector {
    let r = m * nalgebra::Vector4::new(v.x as f64, v.y as f64, v.z as f64, 0.0);
    Vector::new(r.x as Real, r.y as Real, r.z as Real)
}

/// The box (min, max corners) of `points`; empty (min +inf, max -inf) for none.
pub fn points_box(points: &[Point]) -> (Point, Point) {
    points.iter().fold(
        (Point::from(Vector::repeat(Real::INFINITY)), Point::from(Vector::repeat(Real::NEG_INFINITY))),
        |(lo, hi), p| (lo.inf(p), hi.sup(p)),
    )
}

/// Whether `p` is inside the box `(lo, hi)`, faces included (never for a NaN coordinate).
#[inline]
pub fn box_contains((lo, hi): &(Point, Point), p: &Point) -> bool {
    p.x >= lo.x && p.y >= lo.y && p.z >= lo.z && p.x <= hi.x && p.y <= hi.y && p.z <= hi.z
}

/// `1 - smoothstep(0, 1, x)`: 1 at 0, 0 from 1 on, monotone, flat at both ends.
#[inline]
pub fn ease_out(x: Real) -> Real {
    let x = x.clamp(0.0, 1.0);
    1.0 - x * x * (3.0 - 2.0 * x)
}

/// Turn `v` by the rotation that takes unit `from` to unit `to`. Unchanged when the two are
/// equal, when either is degenerate, or when they are (nearly) opposite.
pub fn turn_with_normal(v: &Vector, from: &Vector, to: &Vector) -> Vector {
    if from == to || from.norm() < 0.5 || to.norm() < 0.5 || from.dot(to) < -0.99 {
        return *v;
    }
    match nalgebra::Rotation3::rotation_between(from, to) {
        Some(rotation) => {
            let turned = rotation * v;
            if turned.iter().all(|c| c.is_finite()) {
                turned
            } else {
                *v
            }
        }
        None => *v,
    }
}

/// The largest coordinate or length the engine accepts, in any unit: squared distances and
/// sums of them stay finite in `f32` (a finite but astronomically large value is a broken
/// scene, not geometry).
pub const MAX_COORDINATE: Real = 1e15;

/// Coordinates smaller than this are taken as 0 where parry builds a bounding-volume tree:
/// its binned build divides by the spread of the triangle centres, which overflows (and
/// panics) when the spread is subnormal. No geometry lives at this scale.
pub const TINY_COORDINATE: Real = 1e-30;

/// `p` with its components smaller than [`TINY_COORDINATE`] set to 0.
#[inline]
pub fn flush_tiny(p: &Point) -> Point {
    p.map(|x| if x.abs() < TINY_COORDINATE { 0.0 } else { x })
}

/// Whether every component of `p` is finite and within [`MAX_COORDINATE`].
#[inline]
pub fn is_sane_point(p: &Point) -> bool {
    p.coords.iter().all(|v| v.is_finite() && v.abs() <= MAX_COORDINATE)
}

/// A limit for a message: `10`, or `1e15` for large ones.
pub fn limit(x: Real) -> String {
    if x.abs() >= 1e6 {
        format!("{x:e}")
    } else {
        format!("{x}")
    }
}
