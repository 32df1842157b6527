//! The engine fuzz harness, shared by the cargo-fuzz target (`fuzz/fuzz_targets/engine.rs`)
//! and the corpus replay test (`tests/fuzz_corpus.rs`).
//!
//! Bytes become a scene through `arbitrary`: a polygon mesh (random counts and indices, so
//! out-of-range and degenerate faces too), per-vertex elasticity, parameters, optional colour,
//! up to three colliders of every kind (mesh colliders with random triangles), solver settings
//! and a few frames of random points, poses and time steps. Any float may be NaN, infinite,
//! tiny or huge. The only allowed outcomes are `Ok` or a typed [`_engine::Error`]; a panic is a
//! bug. On `Ok`, every number the step returns must be finite.

use arbitrary::{Arbitrary, Result, Unstructured};

use _engine::math::{Affine, Point, Real, Vector};
use _engine::ColorParams;
use _engine::ContactMode;
use _engine::RelaxSettings;
use _engine::Topology;
use _engine::{Axis, Collider, ColliderShape};
use _engine::{ElasticMesh, ElasticParams, Scene, SolverSettings};

/// Mostly sane floats, sometimes extreme ones.
fn real(u: &mut Unstructured, scale: Real) -> Result<Real> {
    Ok(match u.int_in_range(0..=15u8)? {
        0 => Real::NAN,
        1 => Real::INFINITY,
        2 => -Real::INFINITY,
        3 => 0.0,
        4 => Real::MAX,
        5 => 1e-9,
        6 => -1.0,
        7 => Real::arbitrary(u)?,
        _ => (u.int_in_range(-1000..=1000i32)? as Real / 1000.0) * scale,
    })
}

fn point(u: &mut Unstructured, scale: Real) -> Result<Point> {
    Ok(Point::new(real(u, scale)?, real(u, scale)?, real(u, scale)?))
}

fn pose(u: &mut Unstructured) -> Result<Affine> {
    let mut m = Affine::identity();
    match u.int_in_range(0..=3u8)? {
        0 => {}
        1 => {
            for k in 0..3 {
                m[(k, 3)] = real(u, 2.0)? as f64;
            }
        }
        _ => {
            for r in 0..3 {
                for c in 0..4 {
                    m[(r, c)] = real(u, 2.0)? as f64;
                }
            }
        }
    }
    Ok(m)
}

fn axis(u: &mut Unstructured) -> Result<Axis> {
    Ok(*u.choose(&[Axis::X, Axis::Y, Axis::Z])?)
}

/// faceVertexCounts, faceVertexIndices, the number of points and the points.
type Polygons = (Vec<i32>, Vec<i32>, usize, Vec<Point>);

/// A grid-like sheet most of the time (so that contacts happen), random faces otherwise.
fn polygons(u: &mut Unstructured) -> Result<Polygons> {
    if u.ratio(3u8, 4u8)? {
        let (cols, rows) = (u.int_in_range(1..=10usize)?, u.int_in_range(1..=10usize)?);
        let n = (cols + 1) * (rows + 1);
        let mut counts = Vec::new();
        let mut indices = Vec::new();
        for j in 0..rows {
            for i in 0..cols {
                let a = (j * (cols + 1) + i) as i32;
                counts.push(4);
                indices.extend([a, a + 1, a + cols as i32 + 2, a + cols as i32 + 1]);
            }
        }
        let h = 1.0 / cols.max(rows) as Real;
        let mut points: Vec<Point> = (0..n)
            .map(|k| Point::new((k % (cols + 1)) as Real * h - 0.5, (k / (cols + 1)) as Real * h - 0.5, 0.0))
            .collect();
        for _ in 0..u.int_in_range(0..=3u8)? {
            let k = u.choose_index(n)?;
            points[k] = point(u, 1.0)?;
        }
        Ok((counts, indices, n, points))
    } else {
        let n = u.int_in_range(0..=12usize)?;
        let faces = u.int_in_range(0..=12usize)?;
        let mut counts = Vec::new();
        let mut indices = Vec::new();
        for _ in 0..faces {
            let c = u.int_in_range(0..=5i32)?;
            counts.push(c);
            for _ in 0..c {
                indices.push(u.int_in_range(-1..=n as i32)?);
            }
        }
        let points = (0..n).map(|_| point(u, 1.0)).collect::<Result<Vec<_>>>()?;
        Ok((counts, indices, n, points))
    }
}

fn collider(u: &mut Unstructured, k: usize) -> Result<(Collider, Option<Vec<Point>>)> {
    let r = |u: &mut Unstructured| real(u, 0.5);
    let shape = match u.int_in_range(0..=5u8)? {
        0 => ColliderShape::Sphere { radius_local: r(u)? },
        1 => ColliderShape::Cuboid { half_extents_local: Vector::new(r(u)?, r(u)?, r(u)?) },
        2 => ColliderShape::Capsule { radius_local: r(u)?, half_height_local: r(u)?, axis: axis(u)? },
        3 => ColliderShape::Cylinder { radius_local: r(u)?, half_height_local: r(u)?, axis: axis(u)? },
        4 => ColliderShape::Cone { radius_local: r(u)?, half_height_local: r(u)?, axis: axis(u)? },
        _ => {
            let num_points = u.int_in_range(0..=8usize)?;
            let triangles = (0..u.int_in_range(0..=8usize)?)
                .map(|_| Ok([0; 3].map(|_| u.int_in_range(0..=num_points as u32).unwrap_or(0))))
                .collect::<Result<Vec<_>>>()?;
            ColliderShape::Mesh { num_points, triangles }
        }
    };
    let points = match &shape {
        ColliderShape::Mesh { num_points, .. } => {
            Some((0..*num_points).map(|_| point(u, 0.5)).collect::<Result<Vec<_>>>()?)
        }
        _ => None,
    };
    match Collider::new(&format!("/C{k}"), shape) {
        Ok(c) => Ok((c, points)),
        Err(_) => Err(arbitrary::Error::IncorrectFormat),
    }
}

/// Build and step one scene from `data`. Panics only on a bug.
pub fn run(data: &[u8]) {
    let mut u = Unstructured::new(data);
    let _ = run_scene(&mut u, false);
}

/// The same scenes with a second random mesh, the two being elastic bodies (each a collider
/// for the other, `Scene::add_body_collider`).
pub fn run_bodies(data: &[u8]) {
    let mut u = Unstructured::new(data);
    let _ = run_scene(&mut u, true);
}

fn run_scene(u: &mut Unstructured, two_bodies: bool) -> Result<()> {
    let settings = SolverSettings {
        relax: RelaxSettings { iterations: u.int_in_range(0..=40u32)?, tolerance: real(u, 0.01)? },
        substeps: u.int_in_range(0..=6u32)?,
        substep_length_fraction: real(u, 1.0)?,
        subdivision_levels: 0,
    };
    let Ok(mut scene) = Scene::new(settings) else { return Ok(()) };
    let (counts, indices, n, mut points) = polygons(u)?;
    let topology = match Topology::from_polygons("/M", &counts, &indices, n, bool::arbitrary(u)?) {
        Ok(t) => t,
        Err(_) => return Ok(()),
    };
    let elasticity = (0..n)
        .map(|_| Ok(if u.ratio(1u8, 8u8)? { real(u, 1.0)? } else { u.int_in_range(0..=4u8)? as Real / 4.0 }))
        .collect::<Result<Vec<_>>>()?;
    let labels = (0..n).map(|_| u.int_in_range(0..=2i32)).collect::<Result<Vec<_>>>()?;
    let params = ElasticParams {
        region_radius_world: real(u, 0.5)?,
        recovery_time_seconds: real(u, 1.0)?,
        contact_mode: if bool::arbitrary(u)? { ContactMode::Push } else { ContactMode::Slide },
        intersection_scale: real(u, 2.0)?,
    };
    let Ok(mut mesh) = ElasticMesh::new("/M", topology, elasticity, labels, params) else { return Ok(()) };
    if bool::arbitrary(u)? {
        let color = ColorParams {
            contact_radius_world: real(u, 0.3)?,
            surround_radius_world: real(u, 0.5)?,
            peak_depth_world: real(u, 0.1)?,
            hold_seconds: real(u, 0.5)?,
            fade_seconds: real(u, 0.5)?,
            return_seconds: real(u, 0.5)?,
        };
        if mesh.set_color(color).is_err() {
            return Ok(());
        }
    }
    mesh.set_output_normals(bool::arbitrary(u)?);
    if u.ratio(1u8, 4u8)? && mesh.set_max_depth(Some(real(u, 0.1)?)).is_err() {
        return Ok(());
    }
    scene.add_mesh(mesh);
    let mut mesh_points = vec![std::mem::take(&mut points)];
    let mut collider_points = Vec::new();
    for k in 0..u.int_in_range(0..=3usize)? {
        let (c, p) = collider(u, k)?;
        scene.add_collider(c);
        collider_points.push(p);
    }
    if !collider_points.is_empty() && u.ratio(1u8, 6u8)? {
        let _ = scene.exclude_pair(0, u.choose_index(collider_points.len())?);
    }
    // Two elastic bodies: a second random mesh, each a collider for the other.
    let mut bodies = 0;
    if two_bodies {
        let (counts, indices, n2, points2) = polygons(u)?;
        let Ok(topology) = Topology::from_polygons("/N", &counts, &indices, n2, bool::arbitrary(u)?) else {
            return Ok(());
        };
        let k = (0..n2).map(|_| Ok(u.int_in_range(0..=4u8)? as Real / 4.0)).collect::<Result<Vec<_>>>()?;
        let params = ElasticParams {
            region_radius_world: real(u, 0.5)?,
            recovery_time_seconds: real(u, 1.0)?,
            contact_mode: ContactMode::Push,
            intersection_scale: 1.0,
        };
        let Ok(other) = ElasticMesh::new("/N", topology, k, vec![0; n2], params) else { return Ok(()) };
        scene.add_mesh(other);
        mesh_points.push(points2);
        for m in 0..2 {
            if scene.add_body_collider(m).is_err() {
                return Ok(());
            }
            collider_points.push(None);
            bodies += 1;
        }
    }
    let rigid = collider_points.len() - bodies;
    for _ in 0..u.int_in_range(1..=6u8)? {
        let dt = if u.ratio(1u8, 8u8)? { real(u, 1.0)? } else { 1.0 / u.int_in_range(1..=1000u16)? as Real };
        let mut poses = (0..rigid).map(|_| pose(u)).collect::<Result<Vec<_>>>()?;
        poses.extend(std::iter::repeat_n(Affine::identity(), bodies));
        for points in mesh_points.iter_mut() {
            if u.ratio(1u8, 3u8)? && !points.is_empty() {
                let k = u.choose_index(points.len())?;
                points[k] = point(u, 1.0)?;
            }
        }
        for p in collider_points.iter_mut().flatten() {
            if !p.is_empty() && u.ratio(1u8, 3u8)? {
                let k = u.choose_index(p.len())?;
                p[k] = point(u, 0.5)?;
            }
        }
        match scene.step(dt, &mesh_points, &poses, &collider_points) {
            Ok(steps) => {
                for s in &steps {
                    let finite = |v: &Vector| v.iter().all(|c| c.is_finite());
                    assert!(s.displacement_world.iter().all(finite), "non-finite displacement");
                    assert!(s.normals_world.iter().all(finite) && s.input_normals_world.iter().all(finite));
                    assert!(
                        s.max_displacement_world.is_finite() && s.max_depth_world.is_finite(),
                        "max displacement {} depth {}; colliders {:?}",
                        s.max_displacement_world,
                        s.max_depth_world,
                        scene.colliders().iter().map(|c| c.aabb_world(0.0)).collect::<Vec<_>>()
                    );
                    assert!(s.max_residual_penetration_world.is_finite());
                    if let Some(c) = &s.color {
                        for w in &c.weights {
                            assert!(w.iter().all(|x| x.is_finite() && *x >= 0.0), "{w:?}");
                            assert!((w.iter().sum::<Real>() - 1.0).abs() < 1e-4, "{w:?}");
                        }
                    }
                }
            }
            Err(_) => return Ok(()),
        }
    }
    Ok(())
}
