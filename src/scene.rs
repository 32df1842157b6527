//! One shot ([`Scene`]): its elastic meshes, colliders, excluded pairs and solver settings,
//! stepped frame by frame (DESIGN.md "The engine").
//!
//! A frame: the cull (cull.rs) of each mesh against the boxes its colliders sweep; the
//! number of substeps (enough that no collider moves more than the settings' fraction of the
//! smallest region radius, or of its own width if it is thin, in one); a substep of no length
//! at the frame start where a collider's velocity jumps; then each substep with the colliders
//! and the input posed by linear interpolation from the previous frame (elastic_mesh.rs);
//! then each mesh's sparse result. A mesh is stepped on its engine vertices: the limit points
//! of a subdivision surface (subdivision.rs), one per set of welded copies (weld.rs); its
//! result is turned back into a displacement of the input's points. Everything carried from one frame to the next lives in the
//! scene (each mesh's memory, and the previous frame's inputs), so a range can be resumed by
//! keeping the scene.

use std::borrow::Cow;
use std::collections::HashSet;

use crate::collider::{Collider, ColliderShape, MeshUpdates};
use crate::color::ColorParams;
use crate::cull::{par_scan, ScanBox};
use crate::edge_contact::{par_edge_reach, EdgeTest};
use crate::elastic_mesh::{ElasticMesh, MeshStep, SubstepInputs};
use crate::error::{Error, Result};
use crate::math::{limit, Affine, Point, Real, Vector, MAX_COORDINATE};
use crate::mesh::Positions;
use crate::quality::{SolverSettings, MAX_SUBSTEPS};

/// A frame gets a substep of no length at its start when a collider's motion per substep
/// changes there by more than this share of what one substep may resolve (`Scene::step`).
pub const ONSET_SHARE: Real = 0.25;

/// One shot: elastic meshes, colliders, excluded pairs and solver settings.
pub struct Scene {
    /// Elastic meshes, in the order they were added.
    meshes: Vec<ElasticMesh>,
    /// Colliders, in the order they were added.
    colliders: Vec<Collider>,
    /// For each collider, the mesh whose input surface it is ([`Scene::add_body_collider`]).
    body_mesh: Vec<Option<usize>>,
    excluded: HashSet<(usize, usize)>,
    /// Solver settings (iterations, substeps).
    settings: SolverSettings,
    previous: Option<PreviousFrame>,
}

/// The previous frame's inputs, kept to interpolate substeps.
struct PreviousFrame {
    mesh_points_world: Vec<Vec<Point>>,
    collider_to_world: Vec<Affine>,
    collider_points_local: Vec<Option<Vec<Point>>>,
    /// Each collider's pose change over that frame's last substep (zero on a first frame).
    last_substep_motion: Vec<Affine>,
}

impl Scene {
    /// An empty scene.
    pub fn new(settings: SolverSettings) -> Result<Self> {
        if settings.substeps == 0 {
            return Err(Error::parameter("substeps", "is 0; use at least 1"));
        }
        Ok(Self {
            meshes: Vec::new(),
            colliders: Vec::new(),
            body_mesh: Vec::new(),
            excluded: HashSet::new(),
            settings,
            previous: None,
        })
    }

    /// The elastic meshes, in the order they were added.
    pub fn meshes(&self) -> &[ElasticMesh] {
        &self.meshes
    }

    /// The colliders, in the order they were added (elastic bodies' included).
    pub fn colliders(&self) -> &[Collider] {
        &self.colliders
    }

    /// The solver settings.
    pub fn settings(&self) -> &SolverSettings {
        &self.settings
    }

    /// Turn on the colour change for mesh `mesh` ([`ElasticMesh::set_color`]).
    pub fn set_mesh_color(&mut self, mesh: usize, params: ColorParams) -> Result<()> {
        let count = self.meshes.len();
        let target = self.meshes.get_mut(mesh).ok_or_else(|| {
            Error::shape("set_mesh_color", format!("no mesh {mesh} (the scene has {count})"))
        })?;
        target.set_color(params)
    }

    /// Cap every dent of mesh `mesh` ([`ElasticMesh::set_max_depth`]).
    pub fn set_max_depth(&mut self, mesh: usize, depth: Option<Real>) -> Result<()> {
        let count = self.meshes.len();
        let target = self.meshes.get_mut(mesh).ok_or_else(|| {
            Error::shape("set_max_depth", format!("no mesh {mesh} (the scene has {count})"))
        })?;
        target.set_max_depth(depth)
    }

    /// How every mesh collider follows its points' changes ([`Collider::set_mesh_updates`]).
    pub fn set_mesh_updates(&mut self, updates: MeshUpdates) {
        for collider in &mut self.colliders {
            collider.set_mesh_updates(updates);
        }
    }

    /// Add an elastic mesh; returns its index.
    pub fn add_mesh(&mut self, mesh: ElasticMesh) -> usize {
        self.meshes.push(mesh);
        self.meshes.len() - 1
    }

    /// Add a collider; returns its index.
    pub fn add_collider(&mut self, collider: Collider) -> usize {
        self.colliders.push(collider);
        self.body_mesh.push(None);
        self.colliders.len() - 1
    }

    /// Add mesh `mesh`'s input surface as a collider, with its elasticity (two elastic bodies,
    /// paper 3.1); returns the collider's index. It follows the mesh's input points (the pose
    /// and points [`Scene::step`] gets for it are the identity and None) and never touches
    /// its own mesh. A contact with it moves the skin to where the two bodies meet, each
    /// giving way by `K / (K_i + K_j)` of the overlap (`K_j` being its elasticity where the
    /// contact ray leaves it; contact.rs, "Two elastic bodies"); the other mesh, touched by
    /// this one's body collider, stops on the same surface. No skin is pushed out of an
    /// elastic body.
    pub fn add_body_collider(&mut self, mesh: usize) -> Result<usize> {
        let Some(m) = self.meshes.get(mesh) else {
            return Err(Error::shape("add_body_collider", format!("no mesh {mesh}")));
        };
        let shape =
            ColliderShape::Mesh { num_points: m.num_vertices(), triangles: m.topology.triangles.clone() };
        let mut collider = Collider::new(&m.name, shape)?;
        collider.set_body_elasticity(m.elasticity.clone())?;
        self.colliders.push(collider);
        self.body_mesh.push(Some(mesh));
        let c = self.colliders.len() - 1;
        self.excluded.insert((mesh, c));
        self.meshes[mesh].own_body = Some(c);
        Ok(c)
    }

    /// The mesh whose input surface collider `collider` is, if it is an elastic body.
    pub fn body_mesh(&self, collider: usize) -> Option<usize> {
        self.body_mesh.get(collider).copied().flatten()
    }

    /// This collider never touches this mesh.
    pub fn exclude_pair(&mut self, mesh: usize, collider: usize) -> Result<()> {
        if mesh >= self.meshes.len() || collider >= self.colliders.len() {
            return Err(Error::shape("exclude_pair", format!("no mesh {mesh} or collider {collider}")));
        }
        self.excluded.insert((mesh, collider));
        Ok(())
    }

    /// Advance one frame of `dt_seconds`.
    ///
    /// `mesh_points_world[m]`: mesh `m`'s input points at this frame, world space.
    /// `collider_to_world[c]`: collider `c`'s transform; `collider_points_local[c]`: a mesh
    /// collider's points in its own space (None for primitives). With more than one substep,
    /// the inputs are interpolated linearly from the previous frame's.
    pub fn step(
        &mut self,
        dt_seconds: Real,
        mesh_points_world: &[impl AsRef<[Point]> + Sync],
        collider_to_world: &[Affine],
        collider_points_local: &[Option<Vec<Point>>],
    ) -> Result<Vec<MeshStep>> {
        // On a pool thread: the many small parallel loops then cost a function call each, not
        // a hand-over from this thread to the pool and back (~10 µs).
        rayon::scope(|_| {
            self.check_inputs(dt_seconds, mesh_points_world, collider_to_world, collider_points_local)?;
            // Each mesh is stepped on its engine vertices: the limit points of a subdivision
            // surface, one per set of welded copies (ElasticMesh::engine_points); its result is
            // turned back into the input's points (ElasticMesh::input_step).
            let vertex_points: Vec<Cow<'_, [Point]>> = self
                .meshes
                .iter()
                .zip(mesh_points_world)
                .map(|(mesh, points)| mesh.engine_points(points.as_ref()))
                .collect::<Result<_>>()?;
            let steps =
                self.step_in_pool(dt_seconds, &vertex_points, collider_to_world, collider_points_local)?;
            Ok(steps.into_iter().zip(&self.meshes).map(|(step, mesh)| mesh.input_step(step)).collect())
        })
    }

    fn step_in_pool(
        &mut self,
        dt_seconds: Real,
        mesh_points_world: &[impl AsRef<[Point]> + Sync],
        collider_to_world: &[Affine],
        collider_points_local: &[Option<Vec<Point>>],
    ) -> Result<Vec<MeshStep>> {
        // Elastic bodies follow their mesh's input: the identity pose and the mesh's points.
        let (body_poses, body_points);
        let (collider_to_world, collider_points_local) = if self.body_mesh.iter().any(Option::is_some) {
            body_poses = collider_to_world
                .iter()
                .zip(&self.body_mesh)
                .map(|(pose, body)| if body.is_some() { Affine::identity() } else { *pose })
                .collect::<Vec<_>>();
            body_points = collider_points_local
                .iter()
                .zip(&self.body_mesh)
                .map(|(points, body)| match body {
                    Some(m) => Some(mesh_points_world[*m].as_ref().to_vec()),
                    None => points.clone(),
                })
                .collect::<Vec<_>>();
            (body_poses.as_slice(), body_points.as_slice())
        } else {
            (collider_to_world, collider_points_local)
        };
        let boxes: Vec<(Point, Point)> = self
            .colliders
            .iter()
            .enumerate()
            .map(|(c, collider)| {
                let to = (&collider_to_world[c], collider_points_local[c].as_deref());
                let from = self
                    .previous
                    .as_ref()
                    .map_or(to, |p| (&p.collider_to_world[c], p.collider_points_local[c].as_deref()));
                collider.swept_aabb_world(from, to)
            })
            .collect();
        let enabled: Vec<Vec<bool>> = (0..self.meshes.len())
            .map(|m| (0..self.colliders.len()).map(|c| !self.excluded.contains(&(m, c))).collect())
            .collect();
        // One pass over each mesh's points: their sanity, the cull, and whether they moved.
        let mut scans = Vec::with_capacity(self.meshes.len());
        for (m, mesh) in self.meshes.iter_mut().enumerate() {
            // Grown by the largest held displacement: a dented vertex can be that far from
            // its input point.
            let to = mesh_points_world[m].as_ref();
            if mesh.edge_reach_world.is_empty() {
                mesh.edge_reach_world = par_edge_reach(&mesh.topology, to);
                mesh.longest_edge_world = mesh.edge_reach_world.iter().copied().fold(0.0, Real::max);
            }
            // A thin collider is tested at edges (edge_contact.rs): its box takes in both
            // ends of any edge it is tested at and crosses.
            let mesh_boxes: Vec<ScanBox> = boxes
                .iter()
                .zip(&enabled[m])
                .enumerate()
                .filter(|(_, (_, &e))| e)
                .map(|(c, ((lo, hi), _))| {
                    let width = self.colliders[c].width_bound_world_at(&collider_to_world[c], &(*lo, *hi));
                    let grow = Vector::repeat(mesh.state.memory.max_held_world);
                    ScanBox {
                        lo: lo - grow,
                        hi: hi + grow,
                        edges_longer_than: mesh.edge_test(width).edges_longer_than(),
                    }
                })
                .collect();
            let from = self.previous.as_ref().map(|p| p.mesh_points_world[m].as_slice());
            let is_body = self.body_mesh.contains(&Some(m));
            let scan = par_scan(from, to, &mesh_boxes, &mesh.edge_reach_world, is_body);
            if let Some(i) = scan.first_bad {
                return Err(Error::geometry(
                    &mesh.name,
                    format!(
                        "point {} is {:?}, not finite or beyond {}; fix the animation",
                        mesh.input_point(i),
                        to[i].coords.as_slice(),
                        limit(MAX_COORDINATE)
                    ),
                ));
            }
            scans.push(scan);
        }
        // An elastic body's motion is its points' (its pose is the identity).
        let body_motion = scans.iter().map(|s| s.max_motion_world).fold(0.0, Real::max);
        let substeps = self.substeps_for(
            self.previous.as_ref().map(|p| p.collider_to_world.as_slice()),
            collider_to_world,
            body_motion,
        );
        let previous = self.previous.take();
        // A mesh's input is static when it is the same as the previous frame's: nothing turns.
        let input_static: Vec<bool> = scans.iter().map(|s| previous.is_some() && !s.moved).collect();
        let candidates: Vec<Vec<u32>> = scans.into_iter().map(|s| s.candidates).collect();
        let mut reports: Vec<MeshStep> = candidates
            .iter()
            .map(|c| MeshStep { substeps, candidate_count: c.len(), ..MeshStep::default() })
            .collect();
        let sub_dt = dt_seconds / substeps as Real;
        if let Some(p) = previous.as_ref().filter(|p| self.velocity_jumps(p, collider_to_world, substeps)) {
            // A collider's velocity jumps at the frame start (a linear key, the first frame it
            // moves): the contacts there see the new motion at once, before it has moved. A
            // substep of no length at the frame start, with this frame's motion, gives them the
            // push direction of an arbitrarily fine step; else the first substep would see the
            // collider already a substep along (the result would follow the substep length).
            let back = 1.0 / substeps as f64;
            let mut posed = true;
            for (c, collider) in self.colliders.iter_mut().enumerate() {
                let start = p.collider_to_world[c];
                let before = start * (1.0 + back) - collider_to_world[c] * back;
                let points = p.collider_points_local[c].as_deref();
                posed &=
                    collider.set_pose(&before, points).is_ok() && collider.set_pose(&start, points).is_ok();
            }
            if posed {
                for (m, mesh) in self.meshes.iter_mut().enumerate() {
                    if candidates[m].is_empty() {
                        continue;
                    }
                    let from = p.mesh_points_world[m].as_slice();
                    let at = Positions::exact(from);
                    let before = Positions::between(from, mesh_points_world[m].as_ref(), -(back as Real));
                    let inputs = SubstepInputs {
                        dt_seconds: sub_dt,
                        advance_seconds: 0.0,
                        at: &at,
                        before: Some(&before),
                        candidates: &candidates[m],
                        input_static: input_static[m],
                        colliders: &self.colliders,
                        enabled: &enabled[m],
                        settings: &self.settings,
                    };
                    mesh.substep(&inputs, &mut reports[m]);
                }
                reports.iter_mut().for_each(|r| r.substeps += 1);
            } else {
                // A pose it cannot take (extrapolated to a singular scale): as before, no
                // frame-start substep, and the first substep moves from the frame start.
                for (c, collider) in self.colliders.iter_mut().enumerate() {
                    collider.set_pose(&p.collider_to_world[c], p.collider_points_local[c].as_deref())?;
                }
            }
        }
        for s in 1..=substeps {
            let alpha = s as f64 / substeps as f64;
            let interpolate = previous.is_some() && s < substeps;
            for (c, collider) in self.colliders.iter_mut().enumerate() {
                let (pose, pts) = match (&previous, interpolate) {
                    (Some(p), true) => (
                        p.collider_to_world[c] * (1.0 - alpha) + collider_to_world[c] * alpha,
                        lerp_points(
                            p.collider_points_local[c].as_deref(),
                            collider_points_local[c].as_deref(),
                            alpha as Real,
                        ),
                    ),
                    _ => (collider_to_world[c], collider_points_local[c].clone()),
                };
                collider.set_pose(&pose, pts.as_deref())?;
                if previous.is_none() && s == 1 {
                    collider.clear_motion();
                }
            }
            for (m, mesh) in self.meshes.iter_mut().enumerate() {
                if candidates[m].is_empty() && mesh.is_idle() {
                    mesh.state.time_seconds += sub_dt as f64;
                    mesh.state.response_memo.clear();
                    continue;
                }
                let to = mesh_points_world[m].as_ref();
                let from = previous.as_ref().map_or(to, |p| p.mesh_points_world[m].as_slice());
                let position = |s: u32| {
                    let a = s as Real / substeps as Real;
                    // A still input is this frame's points at every substep (read directly).
                    if s >= substeps || input_static[m] {
                        Positions::exact(to)
                    } else {
                        Positions::between(from, to, a)
                    }
                };
                let at = position(s);
                let before = previous.as_ref().map(|_| position(s - 1));
                let inputs = SubstepInputs {
                    dt_seconds: sub_dt,
                    advance_seconds: sub_dt,
                    at: &at,
                    before: before.as_ref(),
                    candidates: &candidates[m],
                    input_static: input_static[m],
                    colliders: &self.colliders,
                    enabled: &enabled[m],
                    settings: &self.settings,
                };
                mesh.substep(&inputs, &mut reports[m]);
            }
        }
        for (m, mesh) in self.meshes.iter_mut().enumerate() {
            mesh.finish(mesh_points_world[m].as_ref(), input_static[m], &mut reports[m]);
        }
        // Keep this frame's inputs, reusing the previous frame's buffers.
        let last_substep_motion: Vec<Affine> = match &previous {
            Some(p) => collider_to_world
                .iter()
                .zip(&p.collider_to_world)
                .map(|(to, from)| (to - from) / substeps as f64)
                .collect(),
            None => vec![Affine::zeros(); collider_to_world.len()],
        };
        let mut kept = previous.unwrap_or_else(|| PreviousFrame {
            mesh_points_world: vec![Vec::new(); self.meshes.len()],
            collider_to_world: Vec::new(),
            collider_points_local: Vec::new(),
            last_substep_motion: Vec::new(),
        });
        kept.last_substep_motion = last_substep_motion;
        for (buffer, points) in kept.mesh_points_world.iter_mut().zip(mesh_points_world) {
            buffer.clear();
            buffer.extend_from_slice(points.as_ref());
        }
        kept.collider_to_world = collider_to_world.to_vec();
        kept.collider_points_local = collider_points_local.to_vec();
        self.previous = Some(kept);
        Ok(reports)
    }

    /// Substeps for this frame: the setting, or enough that no collider moves more than
    /// `substep_length_fraction` of the smallest region radius in one (or of its own width,
    /// if it is thin).
    /// `body_motion_world`: the farthest a point of an elastic body moved this frame.
    fn substeps_for(
        &self,
        previous_poses: Option<&[Affine]>,
        poses: &[Affine],
        body_motion_world: Real,
    ) -> u32 {
        let base = self.settings.substeps;
        let fraction = self.settings.substep_length_fraction;
        let Some(previous_poses) = previous_poses else { return base };
        let radius = self.smallest_region_radius();
        if fraction.is_nan() || fraction <= 0.0 || !radius.is_finite() {
            return base;
        }
        let motion = self
            .colliders
            .iter()
            .zip(previous_poses.iter().zip(poses))
            .map(|(c, (from, to))| c.corner_motion_world(from, to) / self.resolved_length(c, to, radius))
            .fold(body_motion_world / radius, Real::max);
        let needed = (motion / fraction).ceil();
        if needed.is_finite() {
            base.max(needed.min(MAX_SUBSTEPS as Real) as u32)
        } else {
            base
        }
    }

    /// The smallest positive region radius of the meshes (infinite if none has one).
    fn smallest_region_radius(&self) -> Real {
        self.meshes
            .iter()
            .map(|m| m.params.region_radius_world)
            .filter(|r| *r > 0.0)
            .fold(Real::INFINITY, Real::min)
    }

    /// The length a collider at `pose` may move in a substep, in units of the substep length
    /// fraction: the smallest region radius `radius`, or its own width if that is less and it
    /// is thin (edge_contact.rs: one that moves further than it is wide in a substep would
    /// jump past the dent it made).
    fn resolved_length(&self, collider: &Collider, pose: &Affine, radius: Real) -> Real {
        let width = collider.width_bound_world_at(pose, &collider.aabb_world(0.0));
        let thin = width > 0.0 && self.meshes.iter().any(|m| m.edge_test(width) != EdgeTest::Never);
        if thin {
            radius.min(width)
        } else {
            radius
        }
    }

    /// Whether a rigid collider that touches a mesh (at the end of the previous frame) changes
    /// its motion per substep at this frame's start by more than [`ONSET_SHARE`] of what a
    /// substep may resolve (`substep_length_fraction` of [`Self::resolved_length`]): then the
    /// frame gets a substep of no length at its start.
    fn velocity_jumps(&self, previous: &PreviousFrame, poses: &[Affine], substeps: u32) -> bool {
        let fraction = self.settings.substep_length_fraction;
        let radius = self.smallest_region_radius();
        if substeps >= MAX_SUBSTEPS || fraction.is_nan() || fraction <= 0.0 || !radius.is_finite() {
            return false;
        }
        self.colliders.iter().enumerate().any(|(c, collider)| {
            let (Some(start), Some(old)) =
                (previous.collider_to_world.get(c), previous.last_substep_motion.get(c))
            else {
                return false;
            };
            // Only where it touches a mesh now (at the end of the previous frame).
            let touching =
                self.meshes.iter().any(|m| m.state.collider_push_world.get(c).is_some_and(Option::is_some));
            if self.body_mesh[c].is_some() || !touching {
                return false;
            }
            let new = (poses[c] - start) / substeps as f64;
            let jump = collider.corner_motion_world(&(start + old), &(start + new));
            jump > ONSET_SHARE * fraction * self.resolved_length(collider, &poses[c], radius)
        })
    }

    fn check_inputs(
        &self,
        dt_seconds: Real,
        mesh_points_world: &[impl AsRef<[Point]> + Sync],
        collider_to_world: &[Affine],
        collider_points_local: &[Option<Vec<Point>>],
    ) -> Result<()> {
        if !(dt_seconds.is_finite() && dt_seconds > 0.0) {
            return Err(Error::parameter(
                "step",
                format!("dt_seconds is {dt_seconds}; it must be positive (check timeCodesPerSecond)"),
            ));
        }
        if mesh_points_world.len() != self.meshes.len() {
            return Err(Error::shape(
                "step",
                format!("{} point arrays for {} meshes", mesh_points_world.len(), self.meshes.len()),
            ));
        }
        if collider_to_world.len() != self.colliders.len()
            || collider_points_local.len() != self.colliders.len()
        {
            return Err(Error::shape(
                "step",
                format!("transforms/points for {} colliders expected", self.colliders.len()),
            ));
        }
        for (c, body) in self.body_mesh.iter().enumerate() {
            if body.is_some() && collider_points_local[c].is_some() {
                return Err(Error::shape(
                    &self.colliders[c].name,
                    "is an elastic body, which follows its mesh's input; pass None for its points",
                ));
            }
        }
        for (mesh, points) in self.meshes.iter().zip(mesh_points_world) {
            let points = points.as_ref();
            if points.len() != mesh.num_points() {
                return Err(Error::shape(
                    &mesh.name,
                    format!("has {} points this frame, expected {}", points.len(), mesh.num_points()),
                ));
            }
        }
        Ok(())
    }
}

fn lerp_points(a: Option<&[Point]>, b: Option<&[Point]>, alpha: Real) -> Option<Vec<Point>> {
    match (a, b) {
        (Some(a), Some(b)) if a.len() == b.len() => {
            Some(a.iter().zip(b).map(|(p, q)| p + (q - p) * alpha).collect())
        }
        (_, b) => b.map(|b| b.to_vec()),
    }
}
