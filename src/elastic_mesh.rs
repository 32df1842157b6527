//! One elastic mesh ([`ElasticMesh`]): its topology, per-vertex elasticity and labels,
//! parameters and memory, and what a substep does to it ([`ElasticMesh::substep`]); and its
//! result for a frame ([`MeshStep`]).
//!
//! A substep runs in phases over the same inputs ([`SubstepInputs`]), each a method:
//! `find_contacts` (vertices and edges inside a collider, eqs. 1-2, and the deepest contacts
//! between substeps) → `record_contacts` → `cap_dents` (`skintouch:maxDepth`, and half the
//! local thickness of the skin, thickness.rs: no dent goes through the far side of a finger)
//! → `hold_peaks` → `solve_response` (region and springs, response.rs) → `shown` (the
//! response against the recovering dent, recovery.rs) → `push_out` (no soft vertex ends
//! inside a rigid collider) → `remember` → `update_color`. Everything after the contacts
//! works on sparse, ascending vertex lists: the contacts, their region, the vertices still
//! recovering and those whose colour is not yet back to base. Where a collider goes deeper
//! than a cap the skin stays inside it and the step reports the residual.
//!
//! After a frame's last substep, `finish` fills the frame's sparse [`MeshStep`]: the vertices
//! that moved and their displacement, and the vertices whose normal changed.

use std::borrow::Cow;
use std::collections::HashMap;
use std::sync::OnceLock;

use rayon::prelude::*;

use crate::collider::Collider;
use crate::color::{advance, patch_strengths, ColorMemory, ColorParams};
use crate::contact::{par_find_contacts, Contact, SkinQueries};
use crate::edge_contact::{merge_by_vertex, par_find_edge_contacts, EdgeTest};
use crate::error::{Error, Result};
use crate::math::{
    cap_length, ease_out, is_sane_point, limit, turn_with_normal, Point, Real, Vector, MAX_COORDINATE,
};
use crate::mesh::{Displaced, PointsAt, Positions, Topology, PAR_MIN_SPARSE};
use crate::params::{check_color, check_elastic, check_elasticity, check_max_depth, ElasticParams};
use crate::peaks::{par_find_peaks, Peak};
use crate::push_out::{nudged_out, push_out};
use crate::quality::SolverSettings;
use crate::recovery::{held_peaks, recovery_fraction, response_share, Recovering, RecoveryMemory};
use crate::region::{grow_region, RegionScratch};
use crate::response::{par_solve_response, ResponseInputs, ResponseMemo};
use crate::springs::RelaxScratch;
use crate::subdivision::LimitStencils;
use crate::thickness::ThicknessProbe;
use crate::weld::Weld;

/// What one substep works from (`Scene::step` fills it in, scene.rs).
pub(crate) struct SubstepInputs<'a> {
    /// The length of its motion, seconds.
    pub(crate) dt_seconds: Real,
    /// How far it advances the clock: `dt_seconds`, or 0 for the frame-start substep.
    pub(crate) advance_seconds: Real,
    /// The input animation at this time.
    pub(crate) at: &'a Positions<'a>,
    /// The input at the previous substep (None on the first frame).
    pub(crate) before: Option<&'a Positions<'a>>,
    /// This frame's culled vertices (cull.rs; boxes grown by the largest held displacement,
    /// so a dented vertex near a collider is one), ascending.
    pub(crate) candidates: &'a [u32],
    /// The input is the same as the previous frame's: nothing turns.
    pub(crate) input_static: bool,
    /// Every collider of the scene, posed for this substep.
    pub(crate) colliders: &'a [Collider],
    /// Per collider, whether it may touch this mesh.
    pub(crate) enabled: &'a [bool],
    /// The scene's solver settings.
    pub(crate) settings: &'a SolverSettings,
}

/// The contacts a substep found, capped, and what caps them.
struct Touches {
    /// At vertices and edges, ascending by vertex.
    contacts: Vec<Contact>,
    /// The deepest contacts between the substep before and this one (peaks.rs).
    peaks: Vec<Peak>,
    /// The faces near the dented vertices, for the thickness cap (None: no far side near).
    probe: Option<ThicknessProbe>,
}

/// State carried from (sub)step to (sub)step for one mesh; sparse, ascending by vertex.
#[derive(Debug, Clone)]
pub(crate) struct MeshState {
    /// Time of the current substep since the first frame, seconds.
    pub(crate) time_seconds: f64,
    /// Every displaced vertex: the whole memory of the dent (recovery.rs).
    pub(crate) memory: RecoveryMemory,
    /// The last substep's solved region (ascending), to warm-start the next solve.
    last_solved: Vec<(u32, Vector)>,
    /// The last substep's contact groups and their solutions (response.rs).
    pub(crate) response_memo: ResponseMemo,
    /// Per collider, the unit mean push of its contacts with this mesh in the last substep
    /// (None if it had none): the side it touches an open surface from (contact.rs).
    pub(crate) collider_push_world: Vec<Option<Vector>>,
}

impl Default for MeshState {
    fn default() -> Self {
        Self {
            time_seconds: 0.0,
            memory: RecoveryMemory::default(),
            last_solved: Vec::new(),
            response_memo: ResponseMemo::default(),
            collider_push_world: Vec::new(),
        }
    }
}

/// One elastic mesh: topology, per-vertex elasticity and labels, parameters and state.
pub struct ElasticMesh {
    /// Prim path, for messages.
    pub name: String,
    pub(crate) topology: Topology,
    pub(crate) elasticity: Vec<Real>,
    /// One label per point, or None when every point has the same one.
    region_labels: Option<Vec<i32>>,
    pub(crate) params: ElasticParams,
    pub(crate) state: MeshState,
    region_scratch: RegionScratch,
    relax_scratch: RelaxScratch,
    /// Vertex -> index into the displaced list (u32::MAX elsewhere), filled only while used.
    slot: Vec<u32>,
    /// Whether [`MeshStep`] carries normals (only wanted when the input authors them).
    output_normals: bool,
    /// The deepest a contact may dent the skin (`skintouch:maxDepth`), world units.
    max_depth_world: Option<Real>,
    color: Option<MeshColor>,
    /// Per vertex, its longest edge on the first frame times `EDGE_STRETCH`, and the largest
    /// of those (edge_contact.rs); empty until the first frame.
    pub(crate) edge_reach_world: Vec<Real>,
    pub(crate) longest_edge_world: Real,
    /// The input points' engine vertices when some coincide in the rest pose (weld.rs); the
    /// topology, the per-vertex data and the state are then on engine vertices.
    weld: Option<Weld>,
    /// The samples of a subdivision surface (subdivision.rs): contact is solved on them, and
    /// the dent given back as a cage displacement.
    subdivision: Option<LimitStencils>,
    /// The scene's collider that is this mesh's own input surface, if it is an elastic body
    /// (`Scene::add_body_collider`): where it meets another body (contact.rs).
    pub(crate) own_body: Option<usize>,
}

/// Colour parameters, memory and scratch of a mesh with `SkinTouchColorAPI`.
struct MeshColor {
    params: ColorParams,
    memory: Vec<ColorMemory>,
    scratch: RegionScratch,
}

/// The colour of one frame: the vertices not at pure base, ascending, and their weights.
#[derive(Debug, Clone, Default)]
pub struct ColorWeights {
    /// Vertex indices, ascending.
    pub vertices: Vec<u32>,
    /// (base, contact, surround), summing to 1, per vertex in `vertices`.
    pub weights: Vec<[Real; 3]>,
}

/// One mesh's result for one frame. Sparse: every vertex not listed equals the input.
#[derive(Debug, Clone, Default)]
pub struct MeshStep {
    /// Vertices the dent moves, ascending.
    pub displaced_vertices: Vec<u32>,
    /// Their displacement from the input, world space.
    pub displacement_world: Vec<Vector>,
    /// Vertices whose vertex normal the dent changes (the displaced ones and their
    /// neighbours), ascending.
    pub normal_vertices: Vec<u32>,
    /// Unit normals of the dented points at `normal_vertices`.
    pub normals_world: Vec<Vector>,
    /// Unit normals of the input points at `normal_vertices`, computed the same way (so that
    /// authored normals can be turned by exactly the change the dent made).
    pub input_normals_world: Vec<Vector>,
    /// Vertices inside a collider (the most in one substep: a fast collider that touches the
    /// skin between two frames only is counted).
    pub contact_vertex_count: usize,
    /// Vertices that passed the bounding-box cull this frame (tested against the exact shapes).
    pub candidate_count: usize,
    /// Vertices whose dent (a contact's, or one held between substeps) or push-out was held at
    /// half the local thickness (summed over substeps).
    pub thickness_capped_count: usize,
    /// Deepest penetration of the input points along the inverse normal, world units; against
    /// an elastic body, the overlap of the two input bodies through the point where they meet
    /// (contact.rs, "Two elastic bodies").
    pub max_depth_world: Real,
    /// Deepest soft vertex left inside a collider after relaxation, world units.
    pub max_residual_penetration_world: Real,
    /// Largest displacement, world units.
    pub max_displacement_world: Real,
    /// Relaxation sweeps run (sum over substeps).
    pub iterations: u32,
    /// Colour weights; None without colour.
    pub color: Option<ColorWeights>,
    /// Substeps this frame took (the setting, or more for fast colliders).
    pub substeps: u32,
}

impl MeshStep {
    /// Whether any vertex differs from the input.
    pub fn moved(&self) -> bool {
        !self.displaced_vertices.is_empty()
    }

    /// Whether any vertex is not pure base colour.
    pub fn colored(&self) -> bool {
        self.color.as_ref().is_some_and(|c| !c.vertices.is_empty())
    }

    /// The dented points: `input_world` (this frame's input) plus the displacement.
    pub fn points_world(&self, input_world: &[Point]) -> Vec<Point> {
        let mut points = input_world.to_vec();
        for (&v, d) in self.displaced_vertices.iter().zip(&self.displacement_world) {
            points[v as usize] += d;
        }
        points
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
        check_elasticity(name, &elasticity)?;
        check_elastic(name, &params)?;
        let one_region = region_labels.windows(2).all(|w| w[0] == w[1]);
        Ok(Self {
            name: name.to_owned(),
            topology,
            elasticity,
            region_labels: (!one_region).then_some(region_labels),
            params,
            state: MeshState::default(),
            region_scratch: RegionScratch::default(),
            relax_scratch: RelaxScratch::default(),
            slot: Vec::new(),
            output_normals: true,
            max_depth_world: None,
            color: None,
            edge_reach_world: Vec::new(),
            longest_edge_world: 0.0,
            weld: None,
            subdivision: None,
            own_body: None,
        })
    }

    /// An elastic mesh whose input points `weld` maps to engine vertices (weld.rs):
    /// `topology` is on the engine vertices (from [`Weld::weld_faces`]); `elasticity` and
    /// `region_labels` have one entry per input point, and each engine vertex takes the mean
    /// elasticity and the lowest label of its copies.
    pub fn welded(
        name: &str,
        topology: Topology,
        weld: Weld,
        elasticity: &[Real],
        region_labels: &[i32],
        params: ElasticParams,
    ) -> Result<Self> {
        let n = weld.num_points();
        if topology.num_points != weld.num_vertices() {
            return Err(Error::shape(
                name,
                format!(
                    "the topology has {} vertices, the weld {}",
                    topology.num_points,
                    weld.num_vertices()
                ),
            ));
        }
        if elasticity.len() != n || region_labels.len() != n {
            return Err(Error::shape(
                name,
                format!(
                    "{} elasticities and {} region labels for {n} points",
                    elasticity.len(),
                    region_labels.len()
                ),
            ));
        }
        check_elasticity(name, elasticity)?;
        let mut mesh =
            Self::new(name, topology, weld.mean_of(elasticity), weld.min_of(region_labels), params)?;
        mesh.weld = Some(weld);
        Ok(mesh)
    }

    /// Turn on the colour change for this mesh (`SkinTouchColorAPI`).
    pub fn set_color(&mut self, params: ColorParams) -> Result<()> {
        check_color(&self.name, &params)?;
        self.color = Some(MeshColor { params, memory: Vec::new(), scratch: RegionScratch::default() });
        Ok(())
    }

    /// Whether each frame's [`MeshStep`] carries the changed vertex normals (default true;
    /// they cost two normals per vertex near the dent).
    pub fn set_output_normals(&mut self, on: bool) {
        self.output_normals = on;
    }

    /// Cap every dent at `depth` world units (`skintouch:maxDepth`; None: no cap). Where a
    /// collider goes deeper the skin stops there and stays inside it, which the step reports
    /// as residual penetration so that the animation can be fixed.
    pub fn set_max_depth(&mut self, depth: Option<Real>) -> Result<()> {
        check_max_depth(&self.name, depth)?;
        self.max_depth_world = depth;
        Ok(())
    }

    /// Number of input points (what each frame's points have).
    pub fn num_points(&self) -> usize {
        match (&self.subdivision, &self.weld) {
            (Some(stencils), _) => stencils.num_points(),
            (None, Some(weld)) => weld.num_points(),
            (None, None) => self.topology.num_points,
        }
    }

    /// Number of engine vertices: the input points, less the copies welded into one.
    pub fn num_vertices(&self) -> usize {
        self.topology.num_points
    }

    /// The weld of coinciding input points, if any.
    pub fn weld(&self) -> Option<&Weld> {
        self.weld.as_ref()
    }

    /// An elastic mesh whose input points are the cage of a subdivision surface: the engine
    /// steps the samples of its limit surface (`stencils`, subdivision.rs), welded where the
    /// cage's `first_copy` says points are copies (weld.rs). `elasticity` and `region_labels`
    /// have one entry per cage point; each sample takes its stencil's mean elasticity and its
    /// heaviest cage point's label.
    pub fn subdivided(
        name: &str,
        stencils: LimitStencils,
        first_copy: Option<&[u32]>,
        elasticity: &[Real],
        region_labels: &[i32],
        params: ElasticParams,
        left_handed: bool,
    ) -> Result<Self> {
        let n = stencils.num_points();
        if elasticity.len() != n || region_labels.len() != n || first_copy.is_some_and(|f| f.len() != n) {
            return Err(Error::shape(
                name,
                format!(
                    "{} elasticities, {} region labels and {} first copies for {n} points",
                    elasticity.len(),
                    region_labels.len(),
                    first_copy.map_or(n, <[u32]>::len)
                ),
            ));
        }
        check_elasticity(name, elasticity)?;
        let sample_elasticity = stencils.sample_means(elasticity);
        let sample_labels = stencils.sample_labels(region_labels);
        let weld = match first_copy {
            Some(first) => Weld::from_first_copies(name, &stencils.sample_copies(first))?,
            None => None,
        };
        let (counts, indices) = stencils.sample_faces();
        let mut mesh = match weld {
            Some(weld) => {
                let (counts, indices) = weld.weld_faces(counts, indices);
                let topology =
                    Topology::from_polygons(name, &counts, &indices, weld.num_vertices(), left_handed)?;
                Self::welded(name, topology, weld, &sample_elasticity, &sample_labels, params)?
            }
            None => {
                let topology =
                    Topology::from_polygons(name, counts, indices, stencils.num_samples(), left_handed)?;
                Self::new(name, topology, sample_elasticity, sample_labels, params)?
            }
        };
        mesh.subdivision = Some(stencils);
        Ok(mesh)
    }

    /// The limit stencils, if the mesh is a subdivision surface.
    pub fn subdivision(&self) -> Option<&LimitStencils> {
        self.subdivision.as_ref()
    }

    /// This frame's input points as the engine steps them: the samples of a subdivision
    /// surface's limit surface, then one per engine vertex (each set of welded copies' first). Points the
    /// engine does not read (copies) are checked as the scan checks the rest.
    pub(crate) fn engine_points<'a>(&self, points: &'a [Point]) -> Result<Cow<'a, [Point]>> {
        if self.weld.is_none() && self.subdivision.is_none() {
            return Ok(Cow::Borrowed(points));
        }
        if let Some(i) = points.iter().position(|p| !is_sane_point(p)) {
            return Err(Error::geometry(
                &self.name,
                format!(
                    "point {i} is {:?}, not finite or beyond {}; fix the animation",
                    points[i].coords.as_slice(),
                    limit(MAX_COORDINATE)
                ),
            ));
        }
        let limit_points = self.subdivision.as_ref().map(|s| s.limit_points(points));
        let points = limit_points.as_deref().unwrap_or(points);
        Ok(Cow::Owned(match &self.weld {
            Some(weld) => weld.vertex_points(points),
            None => points.to_vec(),
        }))
    }

    /// A frame's result on engine vertices as a result on the input's points: spread to every
    /// welded copy, and a subdivision surface's limit displacement turned into the cage
    /// displacement that gives it (its points and values replace `displaced_vertices` and
    /// `displacement_world`; normals and colour are the cage points' limit points').
    pub(crate) fn input_step(&self, step: MeshStep) -> MeshStep {
        let mut step = match &self.weld {
            Some(weld) => weld.spread_step(step),
            None => step,
        };
        if let Some(stencils) = &self.subdivision {
            (step.displaced_vertices, step.displacement_world) =
                stencils.cage_displacement(&step.displaced_vertices, &step.displacement_world);
            // Normals and colour at the cage points' own limit points (the first samples).
            let n = stencils.num_points() as u32;
            let keep = step.normal_vertices.partition_point(|&m| m < n);
            step.normal_vertices.truncate(keep);
            step.normals_world.truncate(keep);
            step.input_normals_world.truncate(keep);
            if let Some(color) = step.color.as_mut() {
                let keep = color.vertices.partition_point(|&m| m < n);
                color.vertices.truncate(keep);
                color.weights.truncate(keep);
            }
        }
        step
    }

    /// The input point engine vertex `v` is (its first copy's), or for a subdivision
    /// surface's sample the cage point that weighs most in it (for messages).
    pub(crate) fn input_point(&self, v: usize) -> usize {
        let sample = self.weld.as_ref().map_or(v, |w| w.copies(v)[0] as usize);
        match &self.subdivision {
            Some(stencils) => {
                stencils
                    .row(sample)
                    .fold((0, f64::MIN), |best, (c, w)| if w > best.1 { (c as usize, w) } else { best })
                    .0
            }
            None => sample,
        }
    }

    /// Area-weighted unit vertex normals at this frame's input `points`, one per input point:
    /// those of its engine vertex (a subdivision surface's: of its limit point).
    pub fn input_vertex_normals(&self, points: &[Point]) -> Result<Vec<Vector>> {
        let engine = self.engine_points(points)?;
        let mut normals = vec![Vector::zeros(); self.num_vertices()];
        self.topology.par_vertex_normals(&engine, &mut normals);
        let mut per_sample = match &self.weld {
            Some(weld) => (0..weld.num_points()).map(|i| normals[weld.vertex_of(i) as usize]).collect(),
            None => normals,
        };
        // A subdivision surface's cage points are its first samples.
        per_sample.truncate(self.num_points());
        Ok(per_sample)
    }

    /// The mesh's topology.
    pub fn topology(&self) -> &Topology {
        &self.topology
    }

    /// Which edges a collider `width_world` wide (at most) is tested at (edge_contact.rs).
    pub(crate) fn edge_test(&self, width_world: Real) -> EdgeTest {
        EdgeTest::for_collider(width_world, self.longest_edge_world, self.params.region_radius_world)
    }

    /// Whether a substep with no candidate would change nothing: nothing displaced, nothing
    /// recovering, no colour memory.
    pub(crate) fn is_idle(&self) -> bool {
        self.state.memory.recovering.is_empty() && self.color.as_ref().is_none_or(|c| c.memory.is_empty())
    }

    /// Advance the colour memory by one (sub)step from this step's contacts.
    fn update_color(&mut self, dt_seconds: Real, at: &Positions, contacts: &[Contact]) {
        let Some(color) = self.color.as_mut() else { return };
        let mut targets: Vec<(u32, (Real, Real))> = Vec::new();
        if !contacts.is_empty() {
            let strength = patch_strengths(&self.topology, contacts, &color.params);
            let seeds: Vec<u32> = contacts.iter().map(|c| c.vertex).collect();
            let reach = color.params.surround_radius_world.max(1.5 * color.params.contact_radius_world);
            let region = grow_region(&self.topology, at, &seeds, None, reach, &mut color.scratch);
            let strength_of: HashMap<u32, Real> =
                contacts.iter().zip(&strength).map(|(c, &s)| (c.vertex, s)).collect();
            for k in 0..region.vertices.len() {
                let s = strength_of.get(&region.nearest_seed[k]).copied().unwrap_or(0.0);
                let target = color.params.target(region.distance_world[k], s);
                if target != (0.0, 0.0) {
                    targets.push((region.vertices[k], target));
                }
            }
        }
        color.memory = advance(&color.params, &color.memory, &targets, dt_seconds);
    }

    /// What recovering vertex `r` shows at time `t`: its held displacement eased out and,
    /// if the input moves this frame (`turn`), turned from its normal at the end of the
    /// previous frame (or when it was held) to its normal now.
    #[inline]
    fn recovered(&self, r: &Recovering, t: f64, at: &Positions, turn: bool) -> Vector {
        let eased = r.held_world * ease_out(self.recovery_fraction(r, t));
        if turn {
            let normal = self.topology.vertex_normal(at, r.vertex as usize);
            turn_with_normal(&eased, &r.normal_at_hold_world, &normal)
        } else {
            eased
        }
    }

    /// How far through its recovery `r` is at time `t` (1 and more: recovered).
    #[inline]
    fn recovery_fraction(&self, r: &Recovering, t: f64) -> Real {
        recovery_fraction(r, t, self.params.recovery_time_seconds)
    }

    /// One (sub)step (`s`: its inputs), in phases: the contacts, the caps on their dents, the
    /// peaks between substeps held, the spring response, what each visited vertex shows, the
    /// push-out, the memory and the colour.
    ///
    /// Only the candidates and the region are visited: a vertex that is only recovering
    /// costs nothing here, since what it shows follows from when and where it was held.
    pub(crate) fn substep(&mut self, s: &SubstepInputs, report: &mut MeshStep) {
        self.state.time_seconds += s.advance_seconds as f64;
        let t = self.state.time_seconds;
        let (contacts, peaks) = self.find_contacts(s, t);
        self.record_contacts(s, &contacts, report);
        let touches = self.cap_dents(s, contacts, peaks, report);
        if !touches.peaks.is_empty() {
            self.hold_peaks(s, t, &touches, report);
        }
        let solved = self.solve_response(s, &touches.contacts, report);
        let mut visited = self.shown(s, t, &solved);
        self.state.last_solved = solved;
        self.push_out(s, &touches, &mut visited, report);
        self.remember(s, t, &visited, &touches.contacts);
        self.update_color(s.advance_seconds, s.at, &touches.contacts);
    }

    /// The contacts among the candidates at time `t` (at vertices, then at the edges a thin
    /// collider crosses, edge_contact.rs), ascending by vertex; and the deepest contact each
    /// candidate had between the substep before and this one (peaks.rs), none in the
    /// frame-start substep (it has no length).
    fn find_contacts(&self, s: &SubstepInputs, t: f64) -> (Vec<Contact>, Vec<Peak>) {
        let (at, before, candidates) = (s.at, s.before, s.candidates);
        let turn = !s.input_static;
        let topology = &self.topology;
        let normal_of = |i: usize| topology.vertex_normal(at, i);
        let motion_of = |i: usize| before.map_or_else(Vector::zeros, |b| at.point(i) - b.point(i));
        let recovering = &self.state.memory.recovering;
        // The side a contact pushes to (contact.rs, "Which side"): on a closed surface always
        // the inverse normal; elsewhere the side a contact dented the vertex to, while that
        // dent recovers. (Not the side a region response or a push-out leans to: an
        // unconverged spring solve can lean a hair either way.)
        let held_side_of = |i: usize| {
            if topology.on_closed_surface(i) {
                return Some(1.0);
            }
            let k = recovering.binary_search_by_key(&(i as u32), |r| r.vertex).ok()?;
            (recovering[k].side != 0).then_some(Real::from(recovering[k].side))
        };
        let collider_push = &self.state.collider_push_world;
        let known_side_of = |i: usize, c: usize, normal: &Vector| {
            held_side_of(i).or_else(|| {
                let push = collider_push.get(c).copied().flatten()?;
                let along = push.dot(normal);
                (along.abs() > 0.2).then_some(if along < 0.0 { 1.0 } else { -1.0 })
            })
        };
        // The faces around the candidates, built only if a contact on an open surface may be
        // from behind (contact.rs, `contact_side`).
        let own_faces: OnceLock<Option<ThicknessProbe>> = OnceLock::new();
        let body_within = |i: usize, reach: Real| {
            own_faces
                .get_or_init(|| ThicknessProbe::new(topology, at, candidates))
                .as_ref()
                .is_some_and(|faces| faces.far_side_world(topology, at, i, &-normal_of(i), reach).is_some())
        };
        let skin = SkinQueries {
            elasticity: &self.elasticity,
            normal_of: &normal_of,
            motion_of: &motion_of,
            known_side_of: &known_side_of,
            body_within: &body_within,
            own_body: self.own_body.and_then(|c| s.colliders.get(c)),
            dt_seconds: s.dt_seconds,
            mode: self.params.contact_mode,
            intersection_scale: self.params.intersection_scale,
        };
        let contacts = par_find_contacts(candidates, at, &skin, s.colliders, s.enabled);
        // Between vertices: the edges a thin collider crosses (edge_contact.rs).
        let tests: Vec<EdgeTest> = s
            .colliders
            .iter()
            .zip(s.enabled)
            .map(|(c, &e)| if e { self.edge_test(c.width_bound_world()) } else { EdgeTest::Never })
            .collect();
        let contacts = if tests.iter().any(|&t| t != EdgeTest::Never) {
            let shown_of = |i: usize| {
                recovering
                    .binary_search_by_key(&(i as u32), |r| r.vertex)
                    .map_or_else(|_| Vector::zeros(), |k| self.recovered(&recovering[k], t, at, turn))
            };
            let between = par_find_edge_contacts(
                topology,
                candidates,
                &contacts,
                at,
                &shown_of,
                &skin,
                s.colliders,
                &tests,
            );
            merge_by_vertex(contacts, between)
        } else {
            contacts
        };
        // Between the substep before and this one (peaks.rs): the deepest contact each
        // candidate had while a collider moved. Not in the frame-start substep (no length).
        let peaks = if s.advance_seconds > 0.0 {
            let point_at = |i: usize, fraction: Real| match before {
                Some(b) => {
                    let from = b.point(i);
                    from + (at.point(i) - from) * fraction
                }
                None => at.point(i),
            };
            par_find_peaks(candidates, &point_at, &skin, s.colliders, s.enabled)
        } else {
            Vec::new()
        };
        (contacts, peaks)
    }

    /// Remember the side each collider pushes this mesh from, and report the contacts.
    fn record_contacts(&mut self, s: &SubstepInputs, contacts: &[Contact], report: &mut MeshStep) {
        let mut push = vec![Vector::zeros(); s.colliders.len()];
        for contact in contacts {
            push[contact.collider as usize] +=
                contact.displacement_world.try_normalize(0.0).unwrap_or_default();
        }
        self.state.collider_push_world = push.iter().map(|p| p.try_normalize(Real::EPSILON)).collect();
        report.contact_vertex_count = report.contact_vertex_count.max(contacts.len());
        report.max_depth_world =
            report.max_depth_world.max(contacts.iter().map(|c| c.depth_world).fold(0.0, Real::max));
    }

    /// The contacts capped at `skintouch:maxDepth` and, with the faces near the dented
    /// vertices (the thickness probe), at half the local thickness: no dent through the far
    /// side of a thin part (the push-out keeps to the same cap). In contact between the
    /// substeps counts as in contact (the report).
    fn cap_dents(
        &self,
        s: &SubstepInputs,
        contacts: Vec<Contact>,
        peaks: Vec<Peak>,
        report: &mut MeshStep,
    ) -> Touches {
        let mut contacts: Vec<Contact> = match self.max_depth_world {
            None => contacts,
            Some(most) => contacts
                .into_iter()
                .map(|mut c| {
                    c.displacement_world = cap_length(c.displacement_world, most);
                    c
                })
                .collect(),
        };
        let mut dented: Vec<u32> =
            contacts.iter().map(|c| c.vertex).chain(peaks.iter().map(|p| p.vertex)).collect();
        if !peaks.is_empty() {
            dented.sort_unstable();
            dented.dedup();
            report.contact_vertex_count = report.contact_vertex_count.max(dented.len());
            let deepest = peaks.iter().map(|p| p.depth_world).fold(0.0, Real::max);
            report.max_depth_world = report.max_depth_world.max(deepest);
        }
        let longest = contacts
            .iter()
            .map(|c| c.displacement_world.norm())
            .chain(peaks.iter().map(|p| p.displacement_world.norm()))
            .fold(self.state.memory.max_held_world, Real::max);
        let probe = ThicknessProbe::near(&self.topology, s.at, s.candidates, &dented, longest);
        if let Some(probe) = &probe {
            report.thickness_capped_count += probe.cap_contacts(&self.topology, s.at, &mut contacts);
        }
        Touches { contacts, peaks, probe }
    }

    /// Hold the peaks between the substeps that are deeper than what their vertices show
    /// (recovery.rs, `held_peaks`), from the time they were deepest.
    fn hold_peaks(&mut self, s: &SubstepInputs, t: f64, touches: &Touches, report: &mut MeshStep) {
        let (topology, at) = (&self.topology, s.at);
        let normal_of = |i: usize| topology.vertex_normal(at, i);
        let thickness_cap = |v: u32, displacement: &Vector| {
            touches.probe.as_ref().and_then(|probe| probe.cap_world(topology, at, v as usize, displacement))
        };
        let (held, thickness_capped) = held_peaks(
            &touches.peaks,
            &touches.contacts,
            &self.state.memory.recovering,
            t - s.advance_seconds as f64,
            s.advance_seconds as f64,
            self.params.recovery_time_seconds,
            self.max_depth_world,
            &thickness_cap,
            &normal_of,
        );
        report.thickness_capped_count += thickness_capped;
        self.state.memory.hold(held);
    }

    /// Region and springs: the solved displacement of each soft region vertex, ascending.
    fn solve_response(
        &mut self,
        s: &SubstepInputs,
        contacts: &[Contact],
        report: &mut MeshStep,
    ) -> Vec<(u32, Vector)> {
        let inputs = ResponseInputs {
            topology: &self.topology,
            at: s.at,
            elasticity: &self.elasticity,
            labels: self.region_labels.as_deref(),
            radius_world: self.params.region_radius_world,
            relax: &s.settings.relax,
        };
        let response = par_solve_response(
            &inputs,
            contacts,
            &self.state.last_solved,
            s.input_static,
            &mut self.state.response_memo,
            &mut self.region_scratch,
            &mut self.relax_scratch,
        );
        report.iterations += response.iterations;
        response.solved
    }

    /// What each visited vertex shows: the larger of its recovery and the response (blended
    /// where they are within `BLEND_BAND` of each other: `response_share`), for the region;
    /// its recovery, for a recovering candidate outside the region (it may be dented into a
    /// collider). (vertex, displacement, held now), ascending.
    fn shown(&self, s: &SubstepInputs, t: f64, solved: &[(u32, Vector)]) -> Vec<(u32, Vector, bool)> {
        let (at, turn) = (s.at, !s.input_static);
        let recovering = &self.state.memory.recovering;
        let find = |v: u32| recovering.binary_search_by_key(&v, |r| r.vertex).ok();
        let mut visited: Vec<(u32, Vector, bool)> = solved
            .par_iter()
            .with_min_len(PAR_MIN_SPARSE)
            .map(|&(v, response)| {
                let base =
                    find(v).map_or_else(Vector::zeros, |k| self.recovered(&recovering[k], t, at, turn));
                let w = response_share(&response, &base);
                (v, response * w + base * (1.0 - w), w >= 0.5 && response != Vector::zeros())
            })
            .collect();
        let (mut a, mut b) = (0, 0);
        let mut outside: Vec<(u32, Vector, bool)> = Vec::new();
        for &v in s.candidates {
            while a < solved.len() && solved[a].0 < v {
                a += 1;
            }
            if a < solved.len() && solved[a].0 == v {
                continue;
            }
            while b < recovering.len() && recovering[b].vertex < v {
                b += 1;
            }
            if b < recovering.len() && recovering[b].vertex == v {
                outside.push((v, self.recovered(&recovering[b], t, at, turn), false));
            }
        }
        if !outside.is_empty() {
            // Both ascending and disjoint: merge.
            let inside = std::mem::take(&mut visited);
            visited.reserve(inside.len() + outside.len());
            let (mut a, mut b) = (inside.into_iter().peekable(), outside.into_iter().peekable());
            loop {
                let next = match (a.peek(), b.peek()) {
                    (Some(x), Some(y)) => {
                        if x.0 < y.0 {
                            a.next()
                        } else {
                            b.next()
                        }
                    }
                    (Some(_), None) => a.next(),
                    (None, Some(_)) => b.next(),
                    (None, None) => break,
                };
                visited.extend(next);
            }
        }
        visited
    }

    /// Push-out: no soft vertex ends inside a rigid collider that touches the input skin
    /// (one with a contact, at a vertex or an edge or between the substeps, this substep).
    /// Only a visited vertex can be: an undisplaced one inside a collider is a contact, and a
    /// dented one is a candidate. An elastic body shares the overlap (it is dented too), so
    /// nothing is pushed out of it. A collider clear of the input does not hold the dent
    /// (issue 20): a recovering dent that runs into a string lying beside the mesh, never
    /// touched by the input, passes it rather than being held on it for as long as it stays
    /// there. Whatever a vertex shows, it is then held within half the local thickness
    /// (`probe`).
    fn push_out(
        &self,
        s: &SubstepInputs,
        touches: &Touches,
        visited: &mut [(u32, Vector, bool)],
        report: &mut MeshStep,
    ) {
        let probe = touches.probe.as_ref();
        let (topology, at) = (&self.topology, s.at);
        let normal_of = |i: usize| topology.vertex_normal(at, i);
        let max_depth = self.max_depth_world;
        let elasticity = &self.elasticity;
        let mut touching = vec![false; s.colliders.len()];
        for c in touches.contacts.iter().map(|c| c.collider).chain(touches.peaks.iter().map(|p| p.collider)) {
            touching[c as usize] = true;
        }
        let rigid: Vec<(&Collider, bool)> = s
            .colliders
            .iter()
            .zip(s.enabled)
            .zip(&touching)
            .filter(|((c, &e), _)| e && !c.is_body())
            .map(|((c, _), &t)| (c, t))
            .collect();
        let residual = visited
            .par_iter_mut()
            .with_min_len(PAR_MIN_SPARSE)
            .map(|(v, displacement, held_now)| {
                let i = *v as usize;
                if elasticity[i] <= 0.0 {
                    return (0.0, 0);
                }
                let p = at.point(i);
                let mut x = p + *displacement;
                let mut normal: Option<Vector> = None;
                let mut moved = false;
                for collider in rigid.iter().filter(|(_, touching)| *touching).map(|(c, _)| c) {
                    if collider.contains_world(&x) {
                        // On a closed surface, out along the inverse normal. On an open one
                        // (contact.rs, "Which side": either side may be the way out), to the
                        // nearest surface point: skin a collider runs into is moved no further
                        // than the collider moved, and not carried across it.
                        x = if topology.on_closed_surface(i) {
                            let n = *normal.get_or_insert_with(|| normal_of(i));
                            push_out(collider, &x, &-n)
                        } else if collider.is_past_surface_world(&x) {
                            nudged_out(&collider.project_to_surface_world(&x), &x)
                        } else {
                            x
                        };
                        moved = true;
                    }
                }
                if moved {
                    *displacement = max_depth.map_or(x - p, |most| cap_length(x - p, most));
                    *held_now = true;
                }
                // Whatever it shows (a response, a push-out, a recovering dent), no vertex goes
                // past half the thickness where a far side is near.
                let mut capped = 0;
                if let Some(probe) = probe {
                    let length = displacement.norm();
                    if let Some(most) = probe.cap_world(topology, at, i, displacement) {
                        if length > most {
                            *displacement *= most / length;
                            capped = 1;
                        }
                    }
                }
                x = p + *displacement;
                // Against every rigid collider: skin a dent carried into one clear of the input
                // is left there, and reported.
                let residual = rigid.iter().map(|(c, _)| c.penetration_world(&x)).fold(0.0, Real::max);
                (residual, capped)
            })
            .reduce(|| (0.0, 0), |a, b| (a.0.max(b.0), a.1 + b.1));
        let (residual, capped) = residual;
        report.thickness_capped_count += capped;
        report.max_residual_penetration_world = report.max_residual_penetration_world.max(residual);
    }

    /// Memory: the vertices held now replace or join the recovering ones, with the side their
    /// contact dented them to and their normal now.
    fn remember(&mut self, s: &SubstepInputs, t: f64, visited: &[(u32, Vector, bool)], contacts: &[Contact]) {
        let (topology, at) = (&self.topology, s.at);
        let normal_of = |i: usize| topology.vertex_normal(at, i);
        let recovering = &self.state.memory.recovering;
        let held_now: Vec<Recovering> = visited
            .par_iter()
            .with_min_len(PAR_MIN_SPARSE)
            .filter(|e| e.2)
            .map(|&(v, displacement, _)| {
                let contact = contacts.binary_search_by_key(&v, |c| c.vertex).ok();
                let held = recovering.binary_search_by_key(&v, |r| r.vertex).ok();
                let side = match (contact, held) {
                    (Some(k), _) => contacts[k].side,
                    (None, Some(k)) => recovering[k].side,
                    (None, None) => 0,
                };
                // On a still input a held vertex's normal then is its normal now (the end of a
                // frame in which the input moved turns it to the input's normal).
                let normal = match held {
                    Some(k) if s.input_static => recovering[k].normal_at_hold_world,
                    _ => normal_of(v as usize),
                };
                Recovering {
                    vertex: v,
                    held_world: displacement,
                    normal_at_hold_world: normal,
                    held_at_seconds: t,
                    side,
                }
            })
            .collect();
        self.state.memory.hold(held_now);
    }

    /// Fill the frame's sparse results after its last substep (`input_world`: this frame's
    /// input) and forget the vertices that have recovered.
    pub(crate) fn finish(&mut self, input_world: &[Point], input_static: bool, report: &mut MeshStep) {
        let t = self.state.time_seconds;
        let input = Positions::exact(input_world);
        let moving = !input_static;
        let topology = &self.topology;
        let updated: Vec<Option<(Recovering, Vector)>> = self
            .state
            .memory
            .recovering
            .par_iter()
            .with_min_len(PAR_MIN_SPARSE)
            .map(|r| {
                if self.recovery_fraction(r, t) >= 1.0 {
                    return None;
                }
                let mut r = *r;
                if moving {
                    let normal = topology.vertex_normal(&input, r.vertex as usize);
                    r.held_world = turn_with_normal(&r.held_world, &r.normal_at_hold_world, &normal);
                    r.normal_at_hold_world = normal;
                }
                Some((r, self.recovered(&r, t, &input, false)))
            })
            .collect();
        let mut kept = Vec::with_capacity(updated.len());
        let (mut displaced, mut displacement) = (Vec::new(), Vec::new());
        let mut largest_held: Real = 0.0;
        for (r, d) in updated.into_iter().flatten() {
            kept.push(r);
            largest_held = largest_held.max(r.held_world.norm());
            if d != Vector::zeros() {
                displaced.push(r.vertex);
                displacement.push(d);
            }
        }
        self.state.memory.recovering = kept;
        self.state.memory.max_held_world = largest_held;
        report.max_displacement_world = displacement.iter().map(|d| d.norm()).fold(0.0, Real::max);
        if self.output_normals && !displaced.is_empty() {
            self.changed_normals(&input, &displaced, &displacement, report);
        }
        report.displaced_vertices = displaced;
        report.displacement_world = displacement;
        report.color = self.color.as_ref().map(|c| ColorWeights {
            vertices: c.memory.iter().map(|m| m.vertex).collect(),
            weights: c.memory.iter().map(ColorMemory::weights).collect(),
        });
    }

    /// The normals the dent changes: at the displaced vertices and their neighbours, of the
    /// dented and of the input points.
    fn changed_normals(
        &mut self,
        input: &Positions,
        displaced: &[u32],
        displacement: &[Vector],
        report: &mut MeshStep,
    ) {
        if self.slot.len() != input.len() {
            self.slot = vec![u32::MAX; input.len()];
        }
        for (k, &v) in displaced.iter().enumerate() {
            self.slot[v as usize] = k as u32;
        }
        // The ring: displaced vertices and their neighbours, each once (marked in `slot`).
        const RING: u32 = u32::MAX - 1;
        let mut ring: Vec<u32> = displaced.to_vec();
        for &v in displaced {
            for &w in self.topology.neighbors(v as usize) {
                if self.slot[w as usize] == u32::MAX {
                    self.slot[w as usize] = RING;
                    ring.push(w);
                }
            }
        }
        ring.sort_unstable();
        let dented = Displaced { base: input, slot: &self.slot, displacement };
        let (normals, input_normals): (Vec<Vector>, Vec<Vector>) = ring
            .par_iter()
            .with_min_len(PAR_MIN_SPARSE)
            .map(|&v| {
                (
                    self.topology.vertex_normal(&dented, v as usize),
                    self.topology.vertex_normal(input, v as usize),
                )
            })
            .unzip();
        for &v in &ring {
            self.slot[v as usize] = u32::MAX;
        }
        report.normal_vertices = ring;
        report.normals_world = normals;
        report.input_normals_world = input_normals;
    }
}
