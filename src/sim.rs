//! The simulation: one [`Scene`] per shot, stepped frame by frame (DESIGN.md "The engine").
//!
//! Per elastic mesh and (sub)step, with the input animation as the rest of every spring:
//! contact → region → spring relaxation → recovery → push-out. Everything carried from one
//! frame to the next lives in [`MeshState`], so a range can be resumed by keeping the scene.
//!
//! Recovery: each vertex remembers the displacement it was last held at and the time since;
//! that displacement eases to zero over `recovery_time_seconds` (`1 - smoothstep`, monotone, no
//! overshoot), turning with the vertex normal as the animation moves. A vertex shows whichever
//! is larger: the current contact response or its recovering displacement.

use std::collections::HashSet;

use rayon::prelude::*;

use crate::collider::Collider;
use crate::color::{combine, ColorParams, ColorState};
use crate::contact::{par_find_contacts, Contact, ContactMode};
use crate::error::{Error, Result};
use crate::math::{ease_out, turn_with_normal, Affine, Point, Real, Vector};
use crate::mesh::{Topology, PAR_MIN_LEN};
use crate::region::{attenuation, grow_region, RegionScratch};
use crate::springs::{par_relax_inplace, spring_weight, RelaxScratch, RelaxSettings};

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

/// Solver settings shared by the scene: the speed-for-accuracy knob.
#[derive(Debug, Clone, Copy)]
pub struct SolverSettings {
    /// Relaxation sweeps and tolerance per (sub)step.
    pub relax: RelaxSettings,
    /// Substeps per frame at least (≥ 1); collider and skin motion are interpolated linearly
    /// inside a frame.
    pub substeps: u32,
    /// More substeps are added so that no collider moves more than this fraction of the
    /// smallest region radius in one substep (0 turns it off; default 0.5): a fast tap is not
    /// missed between frames.
    pub substep_length_fraction: Real,
}

/// The most substeps a frame gets, whatever the collider speed.
pub const MAX_SUBSTEPS: u32 = 256;

impl Default for SolverSettings {
    fn default() -> Self {
        Self { relax: RelaxSettings::default(), substeps: 1, substep_length_fraction: 0.5 }
    }
}

/// State carried from frame to frame for one mesh.
#[derive(Debug, Default, Clone)]
pub struct MeshState {
    previous_points: Option<Vec<Point>>,
    previous_normals: Vec<Vector>,
    held_displacement: Vec<Vector>,
    seconds_since_held: Vec<Real>,
}

/// One elastic mesh: topology, per-vertex elasticity and labels, parameters and state.
pub struct ElasticMesh {
    /// Prim path, for messages.
    pub name: String,
    topology: Topology,
    elasticity: Vec<Real>,
    region_labels: Vec<i32>,
    params: ElasticParams,
    state: MeshState,
    region_scratch: RegionScratch,
    relax_scratch: RelaxScratch,
    color: Option<MeshColor>,
}

/// Colour parameters, memory and scratch of a mesh with `SkinTouchColorAPI`.
struct MeshColor {
    params: ColorParams,
    state: ColorState,
    scratch: RegionScratch,
    unlabelled: Vec<i32>,
    weights: Vec<[Real; 3]>,
}

/// One mesh's result for one frame.
#[derive(Debug, Clone)]
pub struct MeshStep {
    /// Input points plus displacement, world space.
    pub points_world: Vec<Point>,
    /// Unit vertex normals of `points_world`.
    pub normals_world: Vec<Vector>,
    /// Unit vertex normals of the input points, computed the same way (so that authored
    /// normals can be turned by exactly the change the dent made).
    pub input_normals_world: Vec<Vector>,
    /// Vertices inside a collider (last substep).
    pub contact_vertex_count: usize,
    /// Deepest penetration of the input points along the inverse normal, world units.
    pub max_depth_world: Real,
    /// Deepest soft vertex left inside a collider after relaxation, world units.
    pub max_residual_penetration_world: Real,
    /// Largest displacement, world units.
    pub max_displacement_world: Real,
    /// Relaxation sweeps run (sum over substeps).
    pub iterations: u32,
    /// Weights (base, contact, surround) per vertex, summing to 1; None without colour.
    pub blend_weights: Option<Vec<[Real; 3]>>,
    /// Substeps this frame took (the setting, or more for fast colliders).
    pub substeps: u32,
}

impl MeshStep {
    /// Whether any vertex differs from the input.
    pub fn moved(&self) -> bool {
        self.max_displacement_world > 0.0
    }
}

impl ElasticMesh {
    /// An elastic mesh. `elasticity` and `region_labels` have one entry per point.
    pub fn new(
        name: &str,
        topology: Topology,
        elasticity: Vec<Real>,
        region_labels: Vec<i32>,
        params: ElasticParams,
    ) -> Result<Self> {
        let n = topology.num_points;
        if elasticity.len() != n {
            return Err(Error::shape(
                name,
                format!("elasticity has {} values for {n} points", elasticity.len()),
            ));
        }
        if region_labels.len() != n {
            return Err(Error::shape(
                name,
                format!("region labels have {} values for {n} points", region_labels.len()),
            ));
        }
        if let Some((i, k)) = elasticity.iter().enumerate().find(|(_, k)| !(0.0..=1.0).contains(*k)) {
            return Err(Error::parameter(
                name,
                format!("elasticity at point {i} is {k}; it must be in [0, 1]"),
            ));
        }
        let check = |v: Real, what: &str| {
            if v.is_finite() && v >= 0.0 {
                Ok(())
            } else {
                Err(Error::parameter(name, format!("{what} is {v}; it must be finite and not negative")))
            }
        };
        check(params.region_radius_world, "skintouch:regionRadius")?;
        check(params.recovery_time_seconds, "skintouch:recoveryTime")?;
        check(params.intersection_scale, "skintouch:intersectionScale")?;
        Ok(Self {
            name: name.to_owned(),
            topology,
            elasticity,
            region_labels,
            params,
            state: MeshState::default(),
            region_scratch: RegionScratch::default(),
            relax_scratch: RelaxScratch::default(),
            color: None,
        })
    }

    /// Turn on the colour change for this mesh (`SkinTouchColorAPI`).
    pub fn set_color(&mut self, params: ColorParams) -> Result<()> {
        let checks = [
            (params.contact_radius_world, "skintouch:contactRadius"),
            (params.surround_radius_world, "skintouch:surroundRadius"),
            (params.peak_depth_world, "skintouch:peakDepth"),
            (params.hold_seconds, "skintouch:holdTime"),
            (params.fade_seconds, "skintouch:fadeTime"),
            (params.return_seconds, "skintouch:returnTime"),
        ];
        for (value, what) in checks {
            if !(value.is_finite() && value >= 0.0) {
                return Err(Error::parameter(
                    &self.name,
                    format!("{what} is {value}; it must be finite and not negative"),
                ));
            }
        }
        let n = self.num_points();
        self.color = Some(MeshColor {
            params,
            state: ColorState::new(n),
            scratch: RegionScratch::default(),
            unlabelled: vec![0; n],
            weights: vec![[1.0, 0.0, 0.0]; n],
        });
        Ok(())
    }

    /// Advance the colour memory by one (sub)step from this step's contacts.
    fn update_color(&mut self, dt_seconds: Real, points: &[Point], contacts: &[Contact]) {
        let Some(color) = self.color.as_mut() else { return };
        let n = points.len();
        let mut target = vec![(0.0, 0.0); n];
        if !contacts.is_empty() {
            let strength = patch_strengths(&self.topology, contacts, &color.params);
            let seeds: Vec<u32> = contacts.iter().map(|c| c.vertex).collect();
            let reach = color.params.surround_radius_world.max(1.5 * color.params.contact_radius_world);
            let region =
                grow_region(&self.topology, points, &seeds, &color.unlabelled, reach, &mut color.scratch);
            let strength_of: std::collections::HashMap<u32, Real> =
                contacts.iter().zip(&strength).map(|(c, &s)| (c.vertex, s)).collect();
            for k in 0..region.vertices.len() {
                let s = strength_of.get(&region.nearest_seed[k]).copied().unwrap_or(0.0);
                target[region.vertices[k] as usize] = color.params.target(region.distance_world[k], s);
            }
        }
        let params = color.params;
        color
            .weights
            .par_iter_mut()
            .with_min_len(PAR_MIN_LEN)
            .zip(color.state.held.par_iter_mut())
            .zip(color.state.since.par_iter_mut())
            .zip(target.par_iter())
            .for_each(|(((w, held), since), &t)| {
                *since += dt_seconds;
                let remembered = params.remembered(held.0, held.1, *since);
                let (c, s) = combine(remembered, t);
                if t != (0.0, 0.0) {
                    *held = (c, s);
                    *since = 0.0;
                }
                *w = [(1.0 - c - s).max(0.0), c, s];
            });
    }

    /// Number of points.
    pub fn num_points(&self) -> usize {
        self.topology.num_points
    }

    /// One (sub)step: `points` is the input animation at this time; returns the displacement.
    fn substep(
        &mut self,
        dt_seconds: Real,
        points: &[Point],
        colliders: &[Collider],
        enabled: &[bool],
        settings: &SolverSettings,
        report: &mut MeshStep,
    ) -> Vec<Vector> {
        let n = points.len();
        let mut normals = vec![Vector::zeros(); n];
        self.topology.par_vertex_normals(points, &mut normals);
        let state = &mut self.state;
        if state.held_displacement.len() != n {
            state.held_displacement = vec![Vector::zeros(); n];
            state.seconds_since_held = vec![Real::INFINITY; n];
        }
        let motion: Vec<Vector> = match &state.previous_points {
            Some(previous) => points.iter().zip(previous).map(|(p, q)| p - q).collect(),
            None => vec![Vector::zeros(); n],
        };

        // Recovery baseline: held displacements turned with their normals and eased out.
        let recovery_time = self.params.recovery_time_seconds;
        let previous_normals = &state.previous_normals;
        let mut displacement: Vec<Vector> = state
            .held_displacement
            .par_iter_mut()
            .with_min_len(PAR_MIN_LEN)
            .zip(state.seconds_since_held.par_iter_mut())
            .enumerate()
            .map(|(i, (held, since))| {
                if *held == Vector::zeros() {
                    return Vector::zeros();
                }
                if let Some(old) = previous_normals.get(i) {
                    *held = turn_with_normal(held, old, &normals[i]);
                }
                *since += dt_seconds;
                let fraction = if recovery_time > 0.0 { *since / recovery_time } else { 1.0 };
                let eased = *held * ease_out(fraction);
                if fraction >= 1.0 {
                    *held = Vector::zeros();
                }
                eased
            })
            .collect();

        // Contacts, region, springs.
        let contacts = par_find_contacts(
            points,
            &normals,
            &motion,
            dt_seconds,
            colliders,
            enabled,
            self.params.contact_mode,
            self.params.intersection_scale,
        );
        report.contact_vertex_count = contacts.len();
        report.max_depth_world =
            report.max_depth_world.max(contacts.iter().map(|c| c.depth_world).fold(0.0, Real::max));
        let mut held_now = vec![false; n];
        if !contacts.is_empty() {
            let seeds: Vec<u32> = contacts.iter().map(|c| c.vertex).collect();
            let radius = self.params.region_radius_world;
            let region = grow_region(
                &self.topology,
                points,
                &seeds,
                &self.region_labels,
                radius,
                &mut self.region_scratch,
            );
            // Contact displacement by vertex.
            let mut contact_at = std::collections::HashMap::with_capacity(contacts.len());
            for c in &contacts {
                contact_at.insert(c.vertex, c.displacement_world);
            }
            let m = region.vertices.len();
            let mut held = Vec::with_capacity(m);
            let mut weight = Vec::with_capacity(m);
            let mut guess = Vec::with_capacity(m);
            for k in 0..m {
                let v = region.vertices[k] as usize;
                let kv = self.elasticity[v];
                let d = attenuation(region.distance_world[k], radius);
                let contact = contact_at.get(&(v as u32)).copied();
                let h = match (kv > 0.0, contact) {
                    (false, _) => Some(Vector::zeros()),
                    (true, Some(c)) => Some(c),
                    (true, None) => None,
                };
                held.push(h);
                weight.push(spring_weight(kv, d, self.topology.mean_edge_length(points, v), radius));
                let seed_displacement =
                    contact_at.get(&region.nearest_seed[k]).copied().unwrap_or_else(Vector::zeros);
                guess.push(h.unwrap_or(seed_displacement * (kv * d * d)));
            }
            let relax = par_relax_inplace(
                &self.topology,
                &region.vertices,
                &held,
                &weight,
                &settings.relax,
                &mut guess,
                &mut self.relax_scratch,
            );
            report.iterations += relax.iterations;
            for (&v, solved) in region.vertices.iter().zip(&guess) {
                let v = v as usize;
                if self.elasticity[v] > 0.0 && solved.norm_squared() >= displacement[v].norm_squared() {
                    displacement[v] = *solved;
                    held_now[v] = *solved != Vector::zeros();
                }
            }
        }

        // Push-out: no soft vertex ends inside a collider.
        let elasticity = &self.elasticity;
        let pushed: Vec<(usize, Vector)> = (0..n)
            .into_par_iter()
            .with_min_len(PAR_MIN_LEN)
            .filter_map(|i| {
                if elasticity[i] <= 0.0 {
                    return None;
                }
                let mut x = points[i] + displacement[i];
                let mut moved = false;
                for (c, collider) in colliders.iter().enumerate() {
                    if enabled[c] && collider.contains_world(&x) {
                        x = push_out(collider, &x, &-normals[i]);
                        moved = true;
                    }
                }
                moved.then(|| (i, x - points[i]))
            })
            .collect();
        for (i, d) in pushed {
            displacement[i] = d;
            held_now[i] = true;
        }

        // Residual penetration and state.
        let residual = (0..n)
            .into_par_iter()
            .with_min_len(PAR_MIN_LEN)
            .filter(|&i| elasticity[i] > 0.0)
            .map(|i| {
                let x = points[i] + displacement[i];
                colliders
                    .iter()
                    .enumerate()
                    .filter(|(c, collider)| enabled[*c] && collider.contains_world(&x))
                    .map(|(_, collider)| (collider.project_to_surface_world(&x) - x).norm())
                    .fold(0.0, Real::max)
            })
            .reduce(|| 0.0, Real::max);
        report.max_residual_penetration_world = report.max_residual_penetration_world.max(residual);
        for i in 0..n {
            if held_now[i] {
                state.held_displacement[i] = displacement[i];
                state.seconds_since_held[i] = 0.0;
            }
        }
        state.previous_points = Some(points.to_vec());
        state.previous_normals = normals;
        self.update_color(dt_seconds, points, &contacts);
        displacement
    }
}

/// Colour strength of each contact: that of its patch (the contact vertices of one collider
/// connected along mesh edges), from the patch's deepest penetration.
fn patch_strengths(topology: &Topology, contacts: &[Contact], params: &ColorParams) -> Vec<Real> {
    let index_of: std::collections::HashMap<u32, usize> =
        contacts.iter().enumerate().map(|(k, c)| (c.vertex, k)).collect();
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

/// Move `x` (inside `collider`) to where a ray along `inward` leaves it, or to the nearest
/// surface point if that ray does not leave.
fn push_out(collider: &Collider, x: &Point, inward: &Vector) -> Point {
    if inward.norm() > 0.5 {
        if let Some(t) = collider.exit_distance_world(x, inward) {
            // A hair past the surface, so that the point tests as outside in f32.
            let out = x + inward * t;
            let nudge = inward * (t.abs() * 1e-6 + out.coords.amax() * Real::EPSILON * 4.0);
            return out + nudge;
        }
    }
    collider.project_to_surface_world(x)
}

/// One shot: elastic meshes, colliders, excluded pairs and solver settings.
pub struct Scene {
    /// Elastic meshes, in the order they were added.
    pub meshes: Vec<ElasticMesh>,
    /// Colliders, in the order they were added.
    pub colliders: Vec<Collider>,
    excluded: HashSet<(usize, usize)>,
    /// Solver settings (iterations, substeps).
    pub settings: SolverSettings,
    previous_inputs: Option<FrameInputs>,
}

/// One frame's inputs, kept to interpolate substeps: mesh points, collider poses and points.
type FrameInputs = (Vec<Vec<Point>>, Vec<Affine>, Vec<Option<Vec<Point>>>);

impl Scene {
    /// An empty scene.
    pub fn new(settings: SolverSettings) -> Result<Self> {
        if settings.substeps == 0 {
            return Err(Error::parameter("substeps", "is 0; use at least 1"));
        }
        Ok(Self {
            meshes: Vec::new(),
            colliders: Vec::new(),
            excluded: HashSet::new(),
            settings,
            previous_inputs: None,
        })
    }

    /// Add an elastic mesh; returns its index.
    pub fn add_mesh(&mut self, mesh: ElasticMesh) -> usize {
        self.meshes.push(mesh);
        self.meshes.len() - 1
    }

    /// Add a collider; returns its index.
    pub fn add_collider(&mut self, collider: Collider) -> usize {
        self.colliders.push(collider);
        self.colliders.len() - 1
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
    /// collider's points in its own space (None for primitives). With `substeps > 1`, the
    /// inputs are interpolated linearly from the previous frame's.
    pub fn step(
        &mut self,
        dt_seconds: Real,
        mesh_points_world: &[Vec<Point>],
        collider_to_world: &[Affine],
        collider_points_local: &[Option<Vec<Point>>],
    ) -> Result<Vec<MeshStep>> {
        self.check_inputs(dt_seconds, mesh_points_world, collider_to_world, collider_points_local)?;
        let previous = self.previous_inputs.take();
        let substeps = self.substeps_for(previous.as_ref().map(|p| p.1.as_slice()), collider_to_world);
        let mut reports: Vec<MeshStep> = self
            .meshes
            .iter()
            .map(|_| MeshStep {
                points_world: Vec::new(),
                normals_world: Vec::new(),
                input_normals_world: Vec::new(),
                contact_vertex_count: 0,
                max_depth_world: 0.0,
                max_residual_penetration_world: 0.0,
                max_displacement_world: 0.0,
                iterations: 0,
                blend_weights: None,
                substeps,
            })
            .collect();
        let mut last_displacements: Vec<Vec<Vector>> = vec![Vec::new(); self.meshes.len()];
        let first = previous.is_none();
        for s in 1..=substeps {
            let alpha = s as f64 / substeps as f64;
            let interpolate = previous.is_some() && s < substeps;
            for (c, collider) in self.colliders.iter_mut().enumerate() {
                let (pose, pts) = match (&previous, interpolate) {
                    (Some((_, poses, points)), true) => (
                        poses[c] * (1.0 - alpha) + collider_to_world[c] * alpha,
                        lerp_points(points[c].as_deref(), collider_points_local[c].as_deref(), alpha as Real),
                    ),
                    _ => (collider_to_world[c], collider_points_local[c].clone()),
                };
                collider.set_pose(&pose, pts.as_deref())?;
                if first && s == 1 {
                    collider.clear_motion();
                }
            }
            let sub_dt = dt_seconds / substeps as Real;
            for (m, mesh) in self.meshes.iter_mut().enumerate() {
                let points: Vec<Point> = match (&previous, interpolate) {
                    (Some((meshes, _, _)), true) => {
                        lerp_points(Some(&meshes[m]), Some(&mesh_points_world[m]), alpha as Real)
                            .unwrap_or_default()
                    }
                    _ => mesh_points_world[m].clone(),
                };
                let enabled: Vec<bool> =
                    (0..self.colliders.len()).map(|c| !self.excluded.contains(&(m, c))).collect();
                let report = &mut reports[m];
                last_displacements[m] =
                    mesh.substep(sub_dt, &points, &self.colliders, &enabled, &self.settings, report);
            }
        }
        for (m, mesh) in self.meshes.iter().enumerate() {
            let report = &mut reports[m];
            let d = &last_displacements[m];
            report.points_world = mesh_points_world[m].iter().zip(d).map(|(p, d)| p + d).collect();
            report.max_displacement_world = d.iter().map(|d| d.norm()).fold(0.0, Real::max);
            let mut normals = vec![Vector::zeros(); mesh.num_points()];
            mesh.topology.par_vertex_normals(&report.points_world, &mut normals);
            report.normals_world = normals;
            // The last substep ran on exactly this frame's input and kept its normals.
            report.input_normals_world = mesh.state.previous_normals.clone();
            report.blend_weights = mesh.color.as_ref().map(|c| c.weights.clone());
        }
        self.previous_inputs =
            Some((mesh_points_world.to_vec(), collider_to_world.to_vec(), collider_points_local.to_vec()));
        Ok(reports)
    }

    /// Substeps for this frame: the setting, or enough that no collider moves more than
    /// `substep_length_fraction` of the smallest region radius in one.
    fn substeps_for(&self, previous_poses: Option<&[Affine]>, poses: &[Affine]) -> u32 {
        let base = self.settings.substeps;
        let fraction = self.settings.substep_length_fraction;
        let Some(previous_poses) = previous_poses else { return base };
        let radius = self
            .meshes
            .iter()
            .map(|m| m.params.region_radius_world)
            .filter(|r| *r > 0.0)
            .fold(Real::INFINITY, Real::min);
        if fraction.is_nan() || fraction <= 0.0 || !radius.is_finite() {
            return base;
        }
        let motion = self
            .colliders
            .iter()
            .zip(previous_poses.iter().zip(poses))
            .map(|(c, (from, to))| c.corner_motion_world(from, to))
            .fold(0.0, Real::max);
        let needed = (motion / (fraction * radius)).ceil();
        if needed.is_finite() {
            base.max(needed.min(MAX_SUBSTEPS as Real) as u32)
        } else {
            base
        }
    }

    fn check_inputs(
        &self,
        dt_seconds: Real,
        mesh_points_world: &[Vec<Point>],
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
        for (mesh, points) in self.meshes.iter().zip(mesh_points_world) {
            if points.len() != mesh.num_points() {
                return Err(Error::shape(
                    &mesh.name,
                    format!("has {} points this frame, expected {}", points.len(), mesh.num_points()),
                ));
            }
            if let Some(i) = points.iter().position(|p| !p.coords.iter().all(|v| v.is_finite())) {
                return Err(Error::geometry(
                    &mesh.name,
                    format!("point {i} is not finite; fix the animation"),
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
