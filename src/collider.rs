//! Colliders: exact primitives (sphere, cuboid, capsule, cylinder, cone) and closed triangle
//! meshes, each posed by an affine collider-to-world transform.
//!
//! Queries take and return **world-space** points and directions. They are answered in the
//! shape's own space (`world_to_shape`), so a non-uniformly scaled sphere is an exact ellipsoid:
//! a ray `p + t d` maps to `M⁻¹p + t M⁻¹d` with the same `t`, which makes
//! [`Collider::exit_distance_world`] exact under any affine transform.
//!
//! **Elastic bodies.** A mesh collider can carry the elasticity of each of its points
//! ([`Collider::set_body_elasticity`]): it is then the input surface of an elastic mesh, and
//! [`Collider::elasticity_at_world`] gives the elasticity where a contact ray leaves it, so
//! that the two sides of a contact can share the displacement (paper 3.1).
//!
//! **Deforming meshes.** A mesh collider's points come with every pose; its triangles, their
//! pseudo-normals and its tree are a [`DeformingMesh`], built at the first pose and refitted
//! (not rebuilt) when the points move.

use parry3d::bounding_volume::Aabb;
use parry3d::query::Ray;
use parry3d::shape::{Ball, Capsule, Cone, Cuboid, Cylinder, Shape};

use crate::deforming_mesh::DeformingMesh;
use crate::error::{Error, Result};
use crate::math::{
    box_contains, is_sane_point, limit, points_box, transform_point, transform_vector, Affine, Point, Real,
    Vector, MAX_COORDINATE,
};

/// The axis of a capsule, cylinder or cone, as USD's `axis` token.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Axis {
    X,
    Y,
    Z,
}

impl Axis {
    /// Parse `"X"`, `"Y"` or `"Z"`.
    pub fn parse(name: &str, token: &str) -> Result<Self> {
        match token {
            "X" => Ok(Axis::X),
            "Y" => Ok(Axis::Y),
            "Z" => Ok(Axis::Z),
            _ => Err(Error::parameter(name, format!("axis is '{token}'; use X, Y or Z"))),
        }
    }

    /// Rotation taking parry's Y-aligned shapes to this axis (shape space → collider-local).
    fn shape_to_local(self) -> Affine {
        match self {
            Axis::Y => Affine::identity(),
            // (x, y, z) -> (y, -x, z): +Y goes to +X.
            Axis::X => Affine::new(
                0.0, -1.0, 0.0, 0.0, //
                1.0, 0.0, 0.0, 0.0, //
                0.0, 0.0, 1.0, 0.0, //
                0.0, 0.0, 0.0, 1.0,
            ),
            // (x, y, z) -> (x, -z, y): +Y goes to +Z.
            Axis::Z => Affine::new(
                1.0, 0.0, 0.0, 0.0, //
                0.0, 0.0, -1.0, 0.0, //
                0.0, 1.0, 0.0, 0.0, //
                0.0, 0.0, 0.0, 1.0,
            ),
        }
    }
}

/// The geometry of a collider in its own (local) space.
#[derive(Debug, Clone)]
pub enum ColliderShape {
    /// `UsdGeomSphere`.
    Sphere { radius_local: Real },
    /// `UsdGeomCube` (half of `size` on each axis) or any box.
    Cuboid { half_extents_local: Vector },
    /// `UsdGeomCapsule`: `half_height_local` is half the cylinder part.
    Capsule { radius_local: Real, half_height_local: Real, axis: Axis },
    /// `UsdGeomCylinder`.
    Cylinder { radius_local: Real, half_height_local: Real, axis: Axis },
    /// `UsdGeomCone`, apex towards +axis.
    Cone { radius_local: Real, half_height_local: Real, axis: Axis },
    /// A closed, consistently oriented triangle mesh whose points come with every frame.
    Mesh { num_points: usize, triangles: Vec<[u32; 3]> },
}

/// How a mesh collider follows its points from one pose to the next.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum MeshUpdates {
    /// Move the vertices and refit the tree (a rebuild only where a pose breaks the topology of
    /// the first: [`crate::deforming_mesh`]). The default.
    #[default]
    Refit,
    /// Build the mesh afresh at every pose whose points change (as before refits: the
    /// reference that tests and benchmarks compare the refit against).
    Rebuild,
}

/// A collider's geometry in its shape space: a parry primitive, or a mesh's triangles.
enum Geometry {
    Primitive(Box<dyn Shape>),
    Mesh(Box<DeformingMesh>),
}

impl Geometry {
    fn local_aabb(&self) -> Aabb {
        match self {
            Geometry::Primitive(shape) => shape.compute_local_aabb(),
            Geometry::Mesh(mesh) => mesh.local_aabb(),
        }
    }

    fn contains_local_point(&self, p: &Point) -> bool {
        match self {
            Geometry::Primitive(shape) => shape.contains_local_point(p),
            Geometry::Mesh(mesh) => mesh.contains_local_point(p),
        }
    }

    /// The nearest point of the surface (the boundary, from inside too).
    fn project_local_point(&self, p: &Point) -> Point {
        match self {
            Geometry::Primitive(shape) => shape.project_local_point(p, false).point,
            Geometry::Mesh(mesh) => mesh.project_local_point(p).point_local,
        }
    }

    /// The first boundary the ray meets before `max_time_of_impact` (hollow: from inside too).
    fn cast_local_ray(&self, ray: &Ray, max_time_of_impact: Real) -> Option<Real> {
        match self {
            Geometry::Primitive(shape) => shape.cast_local_ray(ray, max_time_of_impact, false),
            Geometry::Mesh(mesh) => {
                mesh.cast_local_ray(ray, max_time_of_impact).map(|hit| hit.time_of_impact)
            }
        }
    }
}

/// One collider and its pose at the current and the previous (sub)step.
pub struct Collider {
    /// The prim path, for messages.
    pub name: String,
    shape: ColliderShape,
    /// None for a mesh collider before its first pose.
    geometry: Option<Geometry>,
    mesh_points_local: Vec<Point>,
    mesh_updates: MeshUpdates,
    /// The elasticity of each input point, for an elastic body (None: rigid).
    body_elasticity: Option<Vec<Real>>,
    shape_to_local: Affine,
    shape_to_world: Affine,
    world_to_shape: Affine,
    previous_shape_to_world: Option<Affine>,
    /// Whether a mesh collider's points changed at its last pose (its shape between the two
    /// poses is then not its current one).
    reshaped: bool,
    aabb_world: (Point, Point),
    width_bound_world: Real,
}

impl Collider {
    /// A collider; mesh colliders get their geometry at the first [`Collider::set_pose`].
    pub fn new(name: &str, shape: ColliderShape) -> Result<Self> {
        let positive = |v: Real, what: &str| {
            if v.is_finite() && (0.0..=MAX_COORDINATE).contains(&v) {
                Ok(v)
            } else {
                Err(Error::parameter(
                    name,
                    format!("{what} is {v}; it must be between 0 and {}", limit(MAX_COORDINATE)),
                ))
            }
        };
        let (primitive, shape_to_local): (Option<Box<dyn Shape>>, Affine) = match &shape {
            ColliderShape::Sphere { radius_local } => {
                (Some(Box::new(Ball::new(positive(*radius_local, "radius")?))), Affine::identity())
            }
            ColliderShape::Cuboid { half_extents_local: h } => {
                for v in h.iter() {
                    positive(*v, "size")?;
                }
                (Some(Box::new(Cuboid::new(*h))), Affine::identity())
            }
            ColliderShape::Capsule { radius_local, half_height_local, axis } => (
                Some(Box::new(Capsule::new_y(
                    positive(*half_height_local, "height")?,
                    positive(*radius_local, "radius")?,
                ))),
                axis.shape_to_local(),
            ),
            ColliderShape::Cylinder { radius_local, half_height_local, axis } => (
                Some(Box::new(Cylinder::new(
                    positive(*half_height_local, "height")?,
                    positive(*radius_local, "radius")?,
                ))),
                axis.shape_to_local(),
            ),
            ColliderShape::Cone { radius_local, half_height_local, axis } => (
                Some(Box::new(Cone::new(
                    positive(*half_height_local, "height")?,
                    positive(*radius_local, "radius")?,
                ))),
                axis.shape_to_local(),
            ),
            ColliderShape::Mesh { num_points, triangles } => {
                if let Some(bad) = triangles.iter().flatten().find(|&&i| i as usize >= *num_points) {
                    return Err(Error::geometry(
                        name,
                        format!("uses point index {bad}, outside 0..{num_points}"),
                    ));
                }
                (None, Affine::identity())
            }
        };
        Ok(Self {
            name: name.to_owned(),
            shape,
            geometry: primitive.map(Geometry::Primitive),
            mesh_points_local: Vec::new(),
            mesh_updates: MeshUpdates::default(),
            body_elasticity: None,
            shape_to_local,
            shape_to_world: shape_to_local,
            world_to_shape: shape_to_local.try_inverse().unwrap_or_else(Affine::identity),
            previous_shape_to_world: None,
            reshaped: false,
            aabb_world: (Point::origin(), Point::origin()),
            width_bound_world: Real::INFINITY,
        })
    }

    /// Make this mesh collider the surface of an elastic mesh whose points have elasticity
    /// `elasticity` (K in [0, 1], one per point): contacts with it are shared by both sides.
    pub fn set_body_elasticity(&mut self, elasticity: Vec<Real>) -> Result<()> {
        let ColliderShape::Mesh { num_points, .. } = &self.shape else {
            return Err(Error::shape(&self.name, "only a mesh collider can be an elastic body"));
        };
        if elasticity.len() != *num_points {
            return Err(Error::shape(
                &self.name,
                format!("elasticity has {} values for {num_points} points", elasticity.len()),
            ));
        }
        if let Some((i, k)) = elasticity.iter().enumerate().find(|(_, k)| !(0.0..=1.0).contains(*k)) {
            return Err(Error::parameter(
                &self.name,
                format!("elasticity at point {i} is {k}; it must be in [0, 1]"),
            ));
        }
        self.body_elasticity = Some(elasticity);
        Ok(())
    }

    /// Whether this collider is the surface of an elastic mesh ([`Self::set_body_elasticity`]).
    pub fn is_body(&self) -> bool {
        self.body_elasticity.is_some()
    }

    /// An elastic body's elasticity at the surface point nearest `q` (world), interpolated
    /// over the triangle it lies on; 0 for a rigid collider.
    pub fn elasticity_at_world(&self, q: &Point) -> Real {
        let (Some(k), Some(Geometry::Mesh(mesh))) = (self.body_elasticity.as_deref(), &self.geometry) else {
            return 0.0;
        };
        let local = transform_point(&self.world_to_shape, q);
        let nearest = mesh.project_local_point(&local);
        let triangle = mesh.triangle_local(nearest.triangle);
        let input = mesh.input_triangle(nearest.triangle);
        let weights = barycentric(&nearest.point_local, &triangle.a, &triangle.b, &triangle.c);
        let value = weights[0] * k[input[0] as usize]
            + weights[1] * k[input[1] as usize]
            + weights[2] * k[input[2] as usize];
        value.clamp(0.0, 1.0)
    }

    /// How a mesh collider follows its points from pose to pose ([`MeshUpdates::Refit`] unless
    /// set); no effect on primitives.
    pub fn set_mesh_updates(&mut self, updates: MeshUpdates) {
        self.mesh_updates = updates;
    }

    /// Whether this collider needs points with every pose.
    pub fn is_mesh(&self) -> bool {
        matches!(self.shape, ColliderShape::Mesh { .. })
    }

    /// Pose the collider for a new (sub)step; the old pose becomes the previous one.
    ///
    /// `points_local` is required for mesh colliders (their collider-local points) and ignored
    /// for primitives. A mesh's geometry is built at its first pose and refitted when its
    /// points change (rebuilt where they break its topology: [`crate::deforming_mesh`]).
    pub fn set_pose(&mut self, collider_to_world: &Affine, points_local: Option<&[Point]>) -> Result<()> {
        if !collider_to_world.iter().all(|v| v.is_finite() && v.abs() <= MAX_COORDINATE as f64) {
            return Err(Error::geometry(
                &self.name,
                format!("its transform is not finite or beyond {}; fix the animation", limit(MAX_COORDINATE)),
            ));
        }
        let shape_to_world = collider_to_world * self.shape_to_local;
        let world_to_shape = shape_to_world.try_inverse().ok_or_else(|| {
            Error::geometry(&self.name, "its transform is singular (a zero scale); fix the animation")
        })?;
        let linear = collider_to_world.fixed_view::<3, 3>(0, 0).into_owned();
        let singular = linear.singular_values();
        let ratio = singular.max() / singular.min();
        if !(ratio.is_finite() && ratio <= MAX_SCALE_RATIO) {
            return Err(Error::geometry(
                &self.name,
                format!(
                    "its transform is nearly singular (its largest scale is {ratio:.3e} times its smallest, at most {MAX_SCALE_RATIO:e}); fix the animation"
                ),
            ));
        }
        if let ColliderShape::Mesh { num_points, triangles } = &self.shape {
            let points = points_local
                .ok_or_else(|| Error::shape(&self.name, "a mesh collider needs its points every frame"))?;
            if points.len() != *num_points {
                return Err(Error::shape(
                    &self.name,
                    format!("has {} points, expected {num_points}", points.len()),
                ));
            }
            if !points.iter().all(is_sane_point) {
                return Err(Error::geometry(
                    &self.name,
                    format!(
                        "has points that are not finite or beyond {}; fix the animation",
                        limit(MAX_COORDINATE)
                    ),
                ));
            }
            self.reshaped = self.mesh_points_local != points;
            match &mut self.geometry {
                None => {
                    self.geometry =
                        Some(Geometry::Mesh(Box::new(DeformingMesh::new(&self.name, points, triangles)?)));
                }
                Some(Geometry::Mesh(mesh)) if self.mesh_points_local != points => match self.mesh_updates {
                    MeshUpdates::Refit => {
                        mesh.update_points(&self.name, points)?;
                    }
                    MeshUpdates::Rebuild => mesh.rebuild(&self.name, points)?,
                },
                Some(_) => {}
            }
            self.mesh_points_local.clear();
            self.mesh_points_local.extend_from_slice(points);
        }
        self.previous_shape_to_world = Some(self.shape_to_world);
        self.shape_to_world = shape_to_world;
        self.world_to_shape = world_to_shape;
        let aabb = self.geometry().local_aabb();
        let (mut lo, mut hi) =
            (Point::from(Vector::repeat(Real::MAX)), Point::from(Vector::repeat(Real::MIN)));
        for corner in aabb.vertices() {
            let w = transform_point(&shape_to_world, &corner);
            lo = lo.inf(&w);
            hi = hi.sup(&w);
        }
        self.aabb_world = (lo, hi);
        self.width_bound_world = self.width_bound_at(&shape_to_world, &self.aabb_world);
        Ok(())
    }

    /// An upper bound on how narrow the collider is at its pose: the thinnest slab it fits
    /// in, world units. A collider narrower than the skin's faces can lie between vertices
    /// (a string; `edge_contact.rs`).
    #[inline]
    pub fn width_bound_world(&self) -> Real {
        self.width_bound_world
    }

    /// [`Self::width_bound_world`] at the pose `collider_to_world`, before it is set (the
    /// frame's cull); `box_world` holds a mesh collider there.
    pub fn width_bound_world_at(&self, collider_to_world: &Affine, box_world: &(Point, Point)) -> Real {
        self.width_bound_at(&(collider_to_world * self.shape_to_local), box_world)
    }

    /// The shape's box in its own space maps to a parallelepiped; across the plane of two of
    /// its edges it is `2·half_k·|L e_k|` thick (`L`: the linear part of `shape_to_world`),
    /// and the shape is no thicker. A mesh collider: the smallest side of its world box.
    fn width_bound_at(&self, shape_to_world: &Affine, box_world: &(Point, Point)) -> Real {
        let half = match self.shape {
            ColliderShape::Sphere { radius_local: r } => Vector::repeat(r),
            ColliderShape::Cuboid { half_extents_local } => half_extents_local,
            ColliderShape::Capsule { radius_local: r, half_height_local: h, .. } => Vector::new(r, h + r, r),
            ColliderShape::Cylinder { radius_local: r, half_height_local: h, .. }
            | ColliderShape::Cone { radius_local: r, half_height_local: h, .. } => Vector::new(r, h, r),
            ColliderShape::Mesh { .. } => return (box_world.1 - box_world.0).min().max(0.0),
        };
        (0..3)
            .map(|k| 2.0 * half[k] * shape_to_world.fixed_view::<3, 1>(0, k).norm() as Real)
            .fold(Real::INFINITY, Real::min)
    }

    /// The part of the world segment `a`–`b` inside the collider, as the segment's
    /// parameters `(enter, leave)` in [0, 1]; None if the segment misses it. Exact for a
    /// convex collider; for a mesh, from the first faces met from either end.
    pub fn segment_inside_world(&self, a: &Point, b: &Point) -> Option<(Real, Real)> {
        if !self.aabb_meets_segment_world(a, b) {
            return None;
        }
        let (la, lb) = (transform_point(&self.world_to_shape, a), transform_point(&self.world_to_shape, b));
        let geometry = self.geometry();
        let first_hit = |from: &Point, to: &Point| {
            if geometry.contains_local_point(from) {
                return Some(0.0);
            }
            let t = geometry.cast_local_ray(&Ray::new(*from, to - from), 1.0)?;
            t.is_finite().then_some(t.clamp(0.0, 1.0))
        };
        let enter = first_hit(&la, &lb)?;
        let leave = 1.0 - first_hit(&lb, &la)?;
        (enter < leave).then_some((enter, leave))
    }

    /// Cheap test: does the world segment `a`–`b` meet the world bounding box (slabs)?
    fn aabb_meets_segment_world(&self, a: &Point, b: &Point) -> bool {
        let (lo, hi) = &self.aabb_world;
        let (mut t0, mut t1): (Real, Real) = (0.0, 1.0);
        for k in 0..3 {
            let d = b[k] - a[k];
            if d.abs() <= Real::MIN_POSITIVE {
                if a[k] < lo[k] || a[k] > hi[k] {
                    return false;
                }
                continue;
            }
            let (u, v) = ((lo[k] - a[k]) / d, (hi[k] - a[k]) / d);
            t0 = t0.max(u.min(v));
            t1 = t1.min(u.max(v));
            if t0 > t1 {
                return false;
            }
        }
        true
    }

    /// Forget the previous pose (the first frame of a range has no motion).
    pub fn clear_motion(&mut self) {
        self.previous_shape_to_world = None;
    }

    fn geometry(&self) -> &Geometry {
        self.geometry.as_ref().expect("a mesh collider is posed before it is queried")
    }

    /// The parry shape of a primitive collider.
    fn primitive(&self) -> Option<&dyn Shape> {
        match &self.geometry {
            Some(Geometry::Primitive(shape)) => Some(shape.as_ref()),
            _ => None,
        }
    }

    /// The world-space bounding box, grown by `margin`.
    pub fn aabb_world(&self, margin: Real) -> (Point, Point) {
        let m = Vector::repeat(margin);
        (self.aabb_world.0 - m, self.aabb_world.1 + m)
    }

    /// Cheap test: is `p` inside the world bounding box?
    #[inline]
    pub fn aabb_contains_world(&self, p: &Point) -> bool {
        box_contains(&self.aabb_world, p)
    }

    /// Is the world point inside the solid collider?
    #[inline]
    pub fn contains_world(&self, p: &Point) -> bool {
        self.aabb_contains_world(p)
            && self.geometry().contains_local_point(&transform_point(&self.world_to_shape, p))
    }

    /// Is the world point `p` (inside the collider) further than [`ON_SURFACE`] from its
    /// surface? A point put on the surface can test as inside in f32, and a ray cast from it
    /// can start a hair outside and cross another part of the collider: it is on the surface.
    pub fn is_past_surface_world(&self, p: &Point) -> bool {
        (self.project_to_surface_world(p) - p).norm() > ON_SURFACE * (1.0 + p.coords.amax())
    }

    /// How far the world point `p` is inside the collider, past its surface: 0 outside it or
    /// on it (within [`ON_SURFACE`], as [`Self::is_past_surface_world`]).
    pub fn penetration_world(&self, p: &Point) -> Real {
        if !self.contains_world(p) {
            return 0.0;
        }
        let depth = (self.project_to_surface_world(p) - p).norm();
        if depth > ON_SURFACE * (1.0 + p.coords.amax()) {
            depth
        } else {
            0.0
        }
    }

    /// From a point inside the collider, the distance along `direction_world` (unit) to where the
    /// ray leaves it; `None` if it does not (an open mesh).
    ///
    /// A ray from a point on the surface into the collider can first hit where it starts (a
    /// triangle mesh reports the face under the point, at 0; a capsule's cast stops a few 1e-5
    /// in), and a mesh with defects can have faces inside its solid. A hit where the ray does
    /// not leave (a mesh face it crosses from the outer side, a support-map shape still there
    /// just past the hit) is skipped and the ray cast on from there (a few times at most).
    pub fn exit_distance_world(&self, p: &Point, direction_world: &Vector) -> Option<Real> {
        let origin = transform_point(&self.world_to_shape, p);
        let dir = transform_vector(&self.world_to_shape, direction_world);
        // Far enough past a hit (in ray lengths) to test as outside in f32.
        let past = 1e-6 * (1.0 + origin.coords.amax()) / dir.norm().max(Real::MIN_POSITIVE);
        let mut start: Real = 0.0;
        for _ in 0..MAX_EXIT_CASTS {
            let (t, leaves) = self.cast_exit_local(&(origin + dir * start), &dir, past)?;
            if leaves {
                return Some(start + t);
            }
            start += t + past;
        }
        Some(start)
    }

    /// One cast from `origin` along `dir` (shape space) to the boundary (refined where parry's
    /// cast is approximate), and whether the ray leaves the solid there.
    fn cast_exit_local(&self, origin: &Point, dir: &Vector, past: Real) -> Option<(Real, bool)> {
        let ray = Ray::new(*origin, *dir);
        let shape = match self.geometry() {
            // The ray leaves through a face it crosses along the face's outward normal (a back
            // face).
            Geometry::Mesh(mesh) => {
                let hit = mesh.cast_local_ray(&ray, Real::MAX)?;
                return hit.time_of_impact.is_finite().then_some((hit.time_of_impact, hit.is_backface));
            }
            Geometry::Primitive(shape) => shape,
        };
        match self.shape {
            // Analytic casts are exact, and from the surface they go to the far side already.
            ColliderShape::Sphere { .. } | ColliderShape::Cuboid { .. } => {
                let t = shape.cast_local_ray(&ray, Real::MAX, false)?;
                t.is_finite().then_some((t, true))
            }
            // From inside a convex shape the ray always leaves: where parry's cast misses
            // (from just inside a capsule's rounded end) or comes back behind the origin, the
            // exit is searched for from the origin.
            _ => {
                let t = shape.cast_local_ray(&ray, Real::MAX, false).filter(|t| t.is_finite()).unwrap_or(0.0);
                let t = self.refine_exit_local(origin, dir, t.max(0.0));
                Some((t, !shape.contains_local_point(&(origin + dir * (t + past)))))
            }
        }
    }

    /// Support-map ray casts from inside (capsule, cylinder, cone) are accurate to the GJK
    /// tolerance only; refine the exit by bisection on the containment test, which is exact.
    /// A cast that stops short (still inside at `t`, which is at least 0) is searched on from
    /// there in doubling steps, to the shape's size.
    fn refine_exit_local(&self, origin: &Point, dir: &Vector, t: Real) -> Real {
        let shape = self.geometry();
        let inside = |t: Real| shape.contains_local_point(&(origin + dir * t));
        let tiny = 1e-6 * (1.0 + origin.coords.amax()) / dir.norm().max(Real::MIN_POSITIVE);
        let (mut lo, mut hi) = (t, t);
        if inside(hi) {
            let reach =
                t + 4.0 * shape.local_aabb().half_extents().norm() / dir.norm().max(Real::MIN_POSITIVE);
            // Never zero (a huge direction makes `tiny` underflow), and at most 64 doublings.
            let mut step = tiny.max(t * 1e-3).max(reach * 1e-7).max(Real::MIN_POSITIVE);
            let mut grown = 0;
            while inside(hi) && hi <= reach && grown < 64 {
                lo = hi;
                hi += step;
                step *= 2.0;
                grown += 1;
            }
            if inside(hi) {
                return t;
            }
        } else {
            lo = if t > 0.0 { t * (1.0 - 1e-3) } else { 0.0 };
            if !inside(lo) {
                lo = 0.0;
            }
        }
        for _ in 0..48 {
            let mid = 0.5 * (lo + hi);
            if mid <= lo || mid >= hi {
                break;
            }
            if inside(mid) {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        hi
    }

    /// The closest point of the collider's surface to `p` (measured in the shape's own space,
    /// so approximate under non-uniform scale), in world space.
    ///
    /// Where the closest point is not defined (the centre of a sphere), the way out along +X.
    /// Always finite: `p` itself if nothing else is.
    pub fn project_to_surface_world(&self, p: &Point) -> Point {
        let local = transform_point(&self.world_to_shape, p);
        let proj = self.geometry().project_local_point(&local);
        let q = transform_point(&self.shape_to_world, &proj);
        if is_sane_point(&q) {
            return q;
        }
        let along = Vector::x();
        match self.exit_distance_world(p, &along) {
            Some(t) if t.is_finite() => p + along * t,
            _ => *p,
        }
    }

    /// A world box holding the collider wherever it is inside a frame whose pose (and, for a
    /// mesh, whose local points) moves linearly from `from` to `to`, as [`crate::Scene`]
    /// interpolates substeps. A lerped pose applied to lerped points is a convex combination of
    /// the four end combinations, so the box of those four boxes holds every substep.
    pub fn swept_aabb_world(
        &self,
        from: (&Affine, Option<&[Point]>),
        to: (&Affine, Option<&[Point]>),
    ) -> (Point, Point) {
        let mut lo = Point::from(Vector::repeat(Real::INFINITY));
        let mut hi = Point::from(Vector::repeat(Real::NEG_INFINITY));
        let mut local_boxes: Vec<(Point, Point)> = Vec::with_capacity(2);
        if self.is_mesh() {
            for points in [from.1, to.1].into_iter().flatten() {
                local_boxes.push(points_box(points));
            }
            if local_boxes.is_empty() && !self.mesh_points_local.is_empty() {
                local_boxes.push(points_box(&self.mesh_points_local));
            }
        } else if let Some(shape) = self.primitive() {
            let aabb = shape.compute_local_aabb();
            local_boxes.push((aabb.mins, aabb.maxs));
        }
        for pose in [from.0, to.0] {
            let shape_to_world = pose * self.shape_to_local;
            for (bmin, bmax) in &local_boxes {
                for corner in parry3d::bounding_volume::Aabb::new(*bmin, *bmax).vertices() {
                    let w = transform_point(&shape_to_world, &corner);
                    lo = lo.inf(&w);
                    hi = hi.sup(&w);
                }
            }
        }
        (lo, hi)
    }

    /// The largest distance a corner of the collider's bounding box travels between two
    /// collider-to-world poses (its motion over a frame), world units; 0 before it is posed.
    pub fn corner_motion_world(&self, from: &Affine, to: &Affine) -> Real {
        let Some(geometry) = self.geometry.as_ref() else { return 0.0 };
        let (from, to) = (from * self.shape_to_local, to * self.shape_to_local);
        geometry
            .local_aabb()
            .vertices()
            .iter()
            .map(|corner| (transform_point(&to, corner) - transform_point(&from, corner)).norm())
            .fold(0.0, Real::max)
    }

    /// The map from the collider at fraction `tau` of its last pose change (0: the previous
    /// pose, 1: this one; the affine blend the substeps interpolate) to the collider now: a
    /// world point `p` is where `map · p` is relative to the collider now, and a direction
    /// there turns by the map's linear part. None when it has no previous pose, did not move,
    /// changed its points at this pose (a deforming mesh: its shape in between is not its
    /// shape now), or where the blend is singular.
    pub fn pose_change_from_fraction(&self, tau: f64) -> Option<Affine> {
        let previous = self.previous_shape_to_world?;
        if previous == self.shape_to_world || self.reshaped {
            return None;
        }
        let between = previous * (1.0 - tau) + self.shape_to_world * tau;
        Some(self.shape_to_world * between.try_inverse()?)
    }

    /// How far the collider's material point at `p` moved since the previous pose (`M_j`).
    pub fn point_motion_world(&self, p: &Point) -> Vector {
        match &self.previous_shape_to_world {
            None => Vector::zeros(),
            Some(previous) => {
                let local = transform_point(&self.world_to_shape, p);
                p - transform_point(previous, &local)
            }
        }
    }
}

/// How far inside a collider a point may be and still count as on its surface, relative to
/// its largest coordinate (f32 rounding of a point put on the surface is about 1e-7 of it).
pub const ON_SURFACE: Real = 1e-5;

/// The most casts one exit query makes.
const MAX_EXIT_CASTS: usize = 4;

/// The largest ratio of a collider transform's largest to smallest scale (its condition
/// number): beyond it, rays cast in the collider's own space lose their precision.
pub const MAX_SCALE_RATIO: f64 = 1e6;

/// Barycentric weights of `p` (on or near the triangle's plane) in the triangle `a b c`;
/// the nearest corner's for a degenerate triangle.
fn barycentric(p: &Point, a: &Point, b: &Point, c: &Point) -> [Real; 3] {
    let (e0, e1, e2) = (b - a, c - a, p - a);
    let (d00, d01, d11) = (e0.dot(&e0), e0.dot(&e1), e1.dot(&e1));
    let (d20, d21) = (e2.dot(&e0), e2.dot(&e1));
    let denominator = d00 * d11 - d01 * d01;
    let v = (d11 * d20 - d01 * d21) / denominator;
    let w = (d00 * d21 - d01 * d20) / denominator;
    let tiny = Real::EPSILON * (d00 * d11).max(Real::MIN_POSITIVE);
    if denominator.abs() <= tiny || !(v.is_finite() && w.is_finite()) {
        // Degenerate (or too large to measure in f32): the nearest corner.
        let d = [(p - a).norm(), (p - b).norm(), (p - c).norm()];
        let k = (0..3).min_by(|&i, &j| d[i].total_cmp(&d[j])).unwrap_or(0);
        let mut weights = [0.0; 3];
        weights[k] = 1.0;
        return weights;
    }
    let v = v.clamp(0.0, 1.0);
    let w = w.clamp(0.0, 1.0 - v);
    [1.0 - v - w, v, w]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn translated(x: f64, y: f64, z: f64) -> Affine {
        Affine::new_translation(&nalgebra::Vector3::new(x, y, z))
    }

    #[test]
    fn exit_from_inside_every_primitive() {
        let shapes = [
            ColliderShape::Sphere { radius_local: 1.0 },
            ColliderShape::Cuboid { half_extents_local: Vector::new(1.0, 1.0, 1.0) },
            ColliderShape::Capsule { radius_local: 1.0, half_height_local: 0.5, axis: Axis::Z },
            ColliderShape::Cylinder { radius_local: 1.0, half_height_local: 2.0, axis: Axis::X },
            ColliderShape::Cone { radius_local: 1.0, half_height_local: 1.0, axis: Axis::Y },
        ];
        for shape in shapes {
            let mut c = Collider::new("c", shape).unwrap();
            c.set_pose(&translated(0.0, 0.0, 0.0), None).unwrap();
            let p = Point::new(0.0, -0.5, 0.0);
            assert!(c.contains_world(&p));
            let t = c.exit_distance_world(&p, &Vector::new(0.0, -1.0, 0.0)).expect("exit");
            let exit = p + Vector::new(0.0, -t, 0.0);
            let back = c.project_to_surface_world(&exit);
            assert!((back - exit).norm() < 1e-5, "exit point {exit:?} is on the surface");
        }
    }

    /// Regression (the hypothesis press with a capsule): from points a hair inside a capsule,
    /// parry's cast could come back behind the origin, and the exit distance was negative: a
    /// contact then pushed the skin the wrong way, up through the capsule to its top.
    #[test]
    fn exits_from_just_inside_a_capsule_are_ahead_and_on_its_surface() {
        let shape = ColliderShape::Capsule { radius_local: 0.1, half_height_local: 0.2, axis: Axis::X };
        let mut c = Collider::new("c", shape).unwrap();
        c.set_pose(&translated(1.1125, 0.0, 0.1 - 1e-5), None).unwrap();
        let mut checked = 0;
        for i in 0..=40 {
            let p = Point::new(0.7 + 0.02 * i as Real, 0.0, 0.0);
            if !c.contains_world(&p) {
                continue;
            }
            for k in 0..24 {
                let a = std::f32::consts::TAU * k as Real / 24.0;
                let d = Vector::new(a.cos(), 0.3 * a.sin(), a.sin()).normalize();
                let t = c.exit_distance_world(&p, &d).expect("a convex shape is always left");
                assert!(t >= 0.0, "{p:?} along {d:?}: {t}");
                let q = p + d * t;
                assert!((c.project_to_surface_world(&q) - q).norm() < 1e-4, "{p:?} along {d:?}: {q:?}");
                checked += 1;
            }
        }
        assert!(checked > 100, "{checked}");
    }

    #[test]
    fn scaled_sphere_is_an_exact_ellipsoid() {
        let mut m = Affine::new_nonuniform_scaling(&nalgebra::Vector3::new(2.0, 1.0, 1.0));
        m[(0, 3)] = 5.0;
        let mut c = Collider::new("e", ColliderShape::Sphere { radius_local: 1.0 }).unwrap();
        c.set_pose(&m, None).unwrap();
        let t = c.exit_distance_world(&Point::new(5.0, 0.0, 0.0), &Vector::new(1.0, 0.0, 0.0)).unwrap();
        assert!((t - 2.0).abs() < 1e-6, "{t}");
    }

    #[test]
    fn the_pose_change_from_a_fraction_of_the_last_move() {
        let mut c = Collider::new("s", ColliderShape::Sphere { radius_local: 1.0 }).unwrap();
        assert!(c.pose_change_from_fraction(0.5).is_none(), "no pose yet");
        c.set_pose(&translated(0.0, 0.0, 0.0), None).unwrap();
        c.set_pose(&translated(0.0, 0.0, 0.0), None).unwrap();
        assert!(c.pose_change_from_fraction(0.5).is_none(), "it did not move");
        c.set_pose(&translated(0.0, -1.0, 0.0), None).unwrap();
        let now = c.pose_change_from_fraction(1.0).unwrap();
        assert!((now - Affine::identity()).norm() < 1e-12, "{now}");
        // Its centre half-way there is where its centre is now.
        let half = c.pose_change_from_fraction(0.5).unwrap();
        let centre = transform_point(&half, &Point::new(0.0, -0.5, 0.0));
        assert!((centre - Point::new(0.0, -1.0, 0.0)).norm() < 1e-6, "{centre:?}");
        // A turn: the blend of two rotations is mapped back onto the collider now.
        let turned = nalgebra::Rotation3::from_axis_angle(&nalgebra::Vector3::z_axis(), 0.5).to_homogeneous();
        c.set_pose(&turned, None).unwrap();
        let start = c.pose_change_from_fraction(0.0).unwrap();
        let p = transform_point(&start, &Point::new(0.0, -1.0, 0.0));
        let expected = transform_point(&turned, &Point::new(0.0, 0.0, 0.0));
        assert!((p - expected).norm() < 1e-6, "the centre at the previous pose: {p:?}");
    }

    #[test]
    fn a_mesh_that_changed_its_points_has_no_pose_in_between() {
        let points = [
            Point::new(0.0, 0.0, 0.0),
            Point::new(1.0, 0.0, 0.0),
            Point::new(0.0, 1.0, 0.0),
            Point::new(0.0, 0.0, 1.0),
        ];
        let triangles = vec![[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]];
        let mut c = Collider::new("m", ColliderShape::Mesh { num_points: 4, triangles }).unwrap();
        c.set_pose(&translated(0.0, 0.0, 0.0), Some(&points)).unwrap();
        c.set_pose(&translated(0.5, 0.0, 0.0), Some(&points)).unwrap();
        assert!(c.pose_change_from_fraction(0.5).is_some(), "a rigid move");
        let mut bent = points;
        bent[3].z = 1.5;
        c.set_pose(&translated(1.0, 0.0, 0.0), Some(&bent)).unwrap();
        assert!(c.pose_change_from_fraction(0.5).is_none(), "its shape changed");
        c.set_pose(&translated(1.5, 0.0, 0.0), Some(&bent)).unwrap();
        assert!(c.pose_change_from_fraction(0.5).is_some(), "rigid again");
    }

    #[test]
    fn motion_of_a_translated_collider() {
        let mut c = Collider::new("s", ColliderShape::Sphere { radius_local: 1.0 }).unwrap();
        c.set_pose(&translated(0.0, 0.0, 0.0), None).unwrap();
        c.set_pose(&translated(0.0, -0.25, 0.0), None).unwrap();
        let m = c.point_motion_world(&Point::new(0.0, 0.5, 0.0));
        assert!((m - Vector::new(0.0, -0.25, 0.0)).norm() < 1e-6);
    }
}
