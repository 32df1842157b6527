//! The simulation: one [`Scene`] per shot, stepped frame by frame (DESIGN.md "The engine").
//!
//! Per elastic mesh and (sub)step, with the input animation as the rest of every spring:
//! cull → contact → region → spring relaxation → recovery → push-out. Everything carried from
//! one frame to the next lives in [`MeshState`], so a range can be resumed by keeping the scene.
//!
//! **Only what the scene requires.** Once a frame, each mesh's vertices are tested against the
//! box every enabled collider sweeps over the frame ([`Collider::swept_aabb_world`]); only the
//! vertices inside one (the candidates) are tested against the exact shapes. Everything after
//! that works on sparse, ascending vertex lists: the contacts, their region, the vertices still
//! recovering and those whose colour is not yet back to base. A frame with no candidate, no
//! recovery and no colour memory does nothing more for that mesh. Results are sparse too
//! ([`MeshStep`]): the vertices that moved and their displacement, and the vertices whose
//! normal changed.
//!
//! **Recovery.** Each displaced vertex remembers the displacement it was last held at and
//! when; that displacement eases to zero over `recovery_time_seconds` (`1 - smoothstep`,
//! monotone, no overshoot), turning with the vertex normal as the animation moves. A vertex
//! shows whichever is larger: the current contact response or its recovering displacement.
//! Where the two are within [`BLEND_BAND`] of each other in length it shows a smooth blend of
//! them, and is held at that once the response has the larger share: the two can point
//! different ways (a dent pushed along the collider's motion, then pressed along the normal),
//! and picking one by a hair of length made what a vertex showed jump with the substep length
//! (on the hand, the reference at half its step moved 3.9 % of the dent from itself; 0.5 %
//! with the blend).
//! Because the memory is a hold time, a vertex that is only recovering is not visited by the
//! substeps; its displacement is evaluated once, for the frame's result. A moving collider's
//! contacts are also sampled between the substeps ([`crate::peaks`]): a vertex it was deeper
//! inside in between is held at that deeper contact, from then.
//!
//! **Caps.** `skintouch:maxDepth` ([`ElasticMesh::set_max_depth`]) bounds every dent, and so
//! does half the local thickness of the skin ([`crate::thickness`]): no dent goes through the
//! far side of a finger. Where a collider goes deeper the skin stays inside it and the step
//! reports the residual.

use std::collections::{HashMap, HashSet};
use std::sync::OnceLock;

use rayon::prelude::*;

use crate::collider::{Collider, ColliderShape};
use crate::color::{advance, ColorMemory, ColorParams};
use crate::contact::{par_find_contacts, Contact, ContactMode, SkinQueries};
use crate::edge_contact::{merge_by_vertex, par_edge_reach, par_find_edge_contacts, EdgeTest};
use crate::error::{Error, Result};
use crate::math::{
    ease_out, is_sane_point, limit, turn_with_normal, Affine, Point, Real, Vector, MAX_COORDINATE,
};
use crate::mesh::{Displaced, PointsAt, Positions, Topology, PAR_MIN_SPARSE};
use crate::peaks::{par_find_peaks, Peak};
use crate::region::{grow_region, RegionScratch};
use crate::response::{par_solve_response, ResponseInputs, ResponseMemo};
use crate::springs::{RelaxScratch, RelaxSettings};
use crate::thickness::ThicknessProbe;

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
    /// smallest region radius in one substep, or of its own width if it is thinner than the
    /// faces (0 turns it off; `balanced`: 1/32): a fast tap is not missed between frames.
    pub substep_length_fraction: Real,
}

/// The longest time parameter accepted (a recovery, hold, fade or return time), seconds.
pub const MAX_SECONDS: Real = 1e9;

/// The largest `skintouch:intersectionScale` accepted (1 puts contacts on the surface).
pub const MAX_INTERSECTION_SCALE: Real = 10.0;

/// The most substeps a frame gets, whatever the collider speed.
pub const MAX_SUBSTEPS: u32 = 256;

/// A frame gets a substep of no length at its start when a collider's motion per substep
/// changes there by more than this share of what one substep may resolve (`Scene::step`).
pub const ONSET_SHARE: Real = 0.25;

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
        },
    ),
    (
        "balanced",
        SolverSettings {
            relax: RelaxSettings { iterations: 64, tolerance: 1e-5 },
            substeps: 1,
            substep_length_fraction: 1.0 / 32.0,
        },
    ),
    (
        "reference",
        SolverSettings {
            relax: RelaxSettings { iterations: 20_000, tolerance: 1e-6 },
            substeps: 16,
            substep_length_fraction: 1.0 / 32.0,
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

/// A displaced vertex: the displacement it was last held at (the contact response, or where
/// it was pushed out), when, and its normal then. What it shows at time `t` is that
/// displacement eased out over the recovery time and turned with its normal since. At the
/// end of a frame in which the input moved, the held displacement is turned to the normal
/// then (so a frame with a still input turns nothing).
#[derive(Debug, Clone, Copy)]
struct Recovering {
    vertex: u32,
    held_world: Vector,
    normal_at_hold_world: Vector,
    held_at_seconds: f64,
    /// The side a contact last dented it to (+1 along its inverse normal, -1 along its
    /// normal, 0 none: held by the region or a push-out only), kept while it recovers.
    side: i8,
}

/// State carried from (sub)step to (sub)step for one mesh; sparse, ascending by vertex.
#[derive(Debug, Clone)]
pub struct MeshState {
    /// Time of the current substep since the first frame, seconds.
    time_seconds: f64,
    /// Every displaced vertex (ascending): the whole memory of the dent.
    recovering: Vec<Recovering>,
    /// The largest held displacement in `recovering` (how far a dented vertex can be from
    /// its input point, for the cull).
    max_held_world: Real,
    /// The last substep's solved region (ascending), to warm-start the next solve.
    last_solved: Vec<(u32, Vector)>,
    /// The last substep's contact groups and their solutions (response.rs).
    response_memo: ResponseMemo,
    /// Per collider, the unit mean push of its contacts with this mesh in the last substep
    /// (None if it had none): the side it touches an open surface from (contact.rs).
    collider_push_world: Vec<Option<Vector>>,
}

impl Default for MeshState {
    fn default() -> Self {
        Self {
            time_seconds: 0.0,
            recovering: Vec::new(),
            max_held_world: 0.0,
            last_solved: Vec::new(),
            response_memo: ResponseMemo::default(),
            collider_push_world: Vec::new(),
        }
    }
}

impl MeshState {
    /// The vertices held now (ascending) replace or join the recovering ones.
    fn hold(&mut self, held_now: Vec<Recovering>) {
        if held_now.is_empty() {
            return;
        }
        let largest = held_now.iter().map(|r| r.held_world.norm()).fold(0.0, Real::max);
        self.max_held_world = self.max_held_world.max(largest);
        // In place while each vertex held now is one already remembered (a dent held again);
        // the first that is new falls back to the merge, which then writes the entries
        // replaced so far again with the same values.
        let mut k = 0;
        let mut in_place = true;
        for r in &held_now {
            while k < self.recovering.len() && self.recovering[k].vertex < r.vertex {
                k += 1;
            }
            match self.recovering.get_mut(k) {
                Some(kept) if kept.vertex == r.vertex => *kept = *r,
                _ => {
                    in_place = false;
                    break;
                }
            }
        }
        if in_place {
            return;
        }
        let old = std::mem::take(&mut self.recovering);
        let mut merged = Vec::with_capacity(old.len() + held_now.len());
        let (mut a, mut b) = (0, 0);
        while a < old.len() || b < held_now.len() {
            let va = old.get(a).map_or(u32::MAX, |r| r.vertex);
            let vb = held_now.get(b).map_or(u32::MAX, |r| r.vertex);
            if va < vb {
                merged.push(old[a]);
                a += 1;
            } else {
                merged.push(held_now[b]);
                a += usize::from(va == vb);
                b += 1;
            }
        }
        self.recovering = merged;
    }
}

/// Where a vertex's response and its recovering dent are this close in length (a share of the
/// longer), it shows a blend of the two rather than the longer ("Recovery").
pub const BLEND_BAND: Real = 0.02;

/// The share of the response in what a vertex shows, against its recovering dent `base`: 1
/// where the response is the longer by more than [`BLEND_BAND`], 0 where the dent is, and in
/// between a smoothstep of the difference in length, so that what it shows is continuous.
fn response_share(response: &Vector, base: &Vector) -> Real {
    let (r, b) = (response.norm(), base.norm());
    let longer = r.max(b);
    if longer.is_nan() || longer <= 0.0 {
        return 1.0;
    }
    let w = (0.5 + (r - b) / (2.0 * BLEND_BAND * longer)).clamp(0.0, 1.0);
    w * w * (3.0 - 2.0 * w)
}

/// One elastic mesh: topology, per-vertex elasticity and labels, parameters and state.
pub struct ElasticMesh {
    /// Prim path, for messages.
    pub name: String,
    topology: Topology,
    elasticity: Vec<Real>,
    /// One label per point, or None when every point has the same one.
    region_labels: Option<Vec<i32>>,
    params: ElasticParams,
    state: MeshState,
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
    edge_reach_world: Vec<Real>,
    longest_edge_world: Real,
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
    /// Deepest penetration of the input points along the inverse normal, world units.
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
        if let Some((i, k)) = elasticity.iter().enumerate().find(|(_, k)| !(0.0..=1.0).contains(*k)) {
            return Err(Error::parameter(
                name,
                format!("elasticity at point {i} is {k}; it must be in [0, 1]"),
            ));
        }
        let check = |v: Real, what: &str, most: Real| {
            if v.is_finite() && (0.0..=most).contains(&v) {
                Ok(())
            } else {
                Err(Error::parameter(
                    name,
                    format!("{what} is {v}; it must be between 0 and {}", limit(most)),
                ))
            }
        };
        check(params.region_radius_world, "skintouch:regionRadius", MAX_COORDINATE)?;
        check(params.recovery_time_seconds, "skintouch:recoveryTime", MAX_SECONDS)?;
        check(params.intersection_scale, "skintouch:intersectionScale", MAX_INTERSECTION_SCALE)?;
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
        })
    }

    /// Turn on the colour change for this mesh (`SkinTouchColorAPI`).
    pub fn set_color(&mut self, params: ColorParams) -> Result<()> {
        let checks = [
            (params.contact_radius_world, "skintouch:contactRadius", MAX_COORDINATE),
            (params.surround_radius_world, "skintouch:surroundRadius", MAX_COORDINATE),
            (params.peak_depth_world, "skintouch:peakDepth", MAX_COORDINATE),
            (params.hold_seconds, "skintouch:holdTime", MAX_SECONDS),
            (params.fade_seconds, "skintouch:fadeTime", MAX_SECONDS),
            (params.return_seconds, "skintouch:returnTime", MAX_SECONDS),
        ];
        for (value, what, most) in checks {
            if !(value.is_finite() && (0.0..=most).contains(&value)) {
                return Err(Error::parameter(
                    &self.name,
                    format!("{what} is {value}; it must be between 0 and {}", limit(most)),
                ));
            }
        }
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
        if let Some(d) = depth {
            if !(d.is_finite() && d > 0.0 && d <= MAX_COORDINATE) {
                return Err(Error::parameter(
                    &self.name,
                    format!("skintouch:maxDepth is {d}; use a positive value (or 0 for no cap)"),
                ));
            }
        }
        self.max_depth_world = depth;
        Ok(())
    }

    /// Number of points.
    pub fn num_points(&self) -> usize {
        self.topology.num_points
    }

    /// The mesh's topology.
    pub fn topology(&self) -> &Topology {
        &self.topology
    }

    /// Which edges a collider `width_world` wide (at most) is tested at (edge_contact.rs).
    fn edge_test(&self, width_world: Real) -> EdgeTest {
        EdgeTest::for_collider(width_world, self.longest_edge_world, self.params.region_radius_world)
    }

    /// Whether a substep with no candidate would change nothing: nothing displaced, nothing
    /// recovering, no colour memory.
    fn is_idle(&self) -> bool {
        self.state.recovering.is_empty() && self.color.as_ref().is_none_or(|c| c.memory.is_empty())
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

    /// One (sub)step of `dt_seconds` (its motion's length) that advances the clock by
    /// `advance_seconds` (the same, or 0 for the frame-start substep, `Scene::step_in_pool`).
    /// `at`: the input animation at this time; `before`: at the previous substep (None on the
    /// first frame); `candidates`: this frame's culled vertices (boxes
    /// grown by the largest held displacement, so a dented vertex near a collider is one);
    /// `input_static`: the input is the same as the previous frame's (nothing turns).
    ///
    /// Only the candidates and the region are visited: a vertex that is only recovering
    /// costs nothing here, since what it shows follows from when and where it was held.
    #[allow(clippy::too_many_arguments)]
    fn substep(
        &mut self,
        dt_seconds: Real,
        advance_seconds: Real,
        at: &Positions,
        before: Option<&Positions>,
        candidates: &[u32],
        input_static: bool,
        colliders: &[Collider],
        enabled: &[bool],
        settings: &SolverSettings,
        report: &mut MeshStep,
    ) {
        self.state.time_seconds += advance_seconds as f64;
        let t = self.state.time_seconds;
        let turn = !input_static;
        let topology = &self.topology;
        let normal_of = |i: usize| topology.vertex_normal(at, i);

        // Contacts, among the candidates.
        let motion_of = |i: usize| before.map_or_else(Vector::zeros, |b| at.point(i) - b.point(i));
        let recovering = &self.state.recovering;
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
            dt_seconds,
            mode: self.params.contact_mode,
            intersection_scale: self.params.intersection_scale,
        };
        let contacts = par_find_contacts(candidates, at, &skin, colliders, enabled);
        // Between vertices: the edges a thin collider crosses (edge_contact.rs).
        let tests: Vec<EdgeTest> = colliders
            .iter()
            .zip(enabled)
            .map(|(c, &e)| if e { self.edge_test(c.width_bound_world()) } else { EdgeTest::Never })
            .collect();
        let contacts = if tests.iter().any(|&t| t != EdgeTest::Never) {
            let shown_of = |i: usize| {
                recovering
                    .binary_search_by_key(&(i as u32), |r| r.vertex)
                    .map_or_else(|_| Vector::zeros(), |k| self.recovered(&recovering[k], t, at, turn))
            };
            let between = par_find_edge_contacts(
                topology, candidates, &contacts, at, &shown_of, &skin, colliders, &tests,
            );
            merge_by_vertex(contacts, between)
        } else {
            contacts
        };
        // Between the substep before and this one (peaks.rs): the deepest contact each
        // candidate had while a collider moved. Not in the frame-start substep (no length).
        let peaks = if advance_seconds > 0.0 {
            let point_at = |i: usize, fraction: Real| match before {
                Some(b) => {
                    let from = b.point(i);
                    from + (at.point(i) - from) * fraction
                }
                None => at.point(i),
            };
            par_find_peaks(candidates, &point_at, &skin, colliders, enabled)
        } else {
            Vec::new()
        };
        let mut push = vec![Vector::zeros(); colliders.len()];
        for contact in &contacts {
            push[contact.collider as usize] +=
                contact.displacement_world.try_normalize(0.0).unwrap_or_default();
        }
        self.state.collider_push_world = push.iter().map(|p| p.try_normalize(Real::EPSILON)).collect();
        report.contact_vertex_count = report.contact_vertex_count.max(contacts.len());
        report.max_depth_world =
            report.max_depth_world.max(contacts.iter().map(|c| c.depth_world).fold(0.0, Real::max));
        let max_depth = self.max_depth_world;
        let mut contacts: Vec<Contact> = match max_depth {
            None => contacts,
            Some(most) => contacts
                .into_iter()
                .map(|mut c| {
                    c.displacement_world = cap_length(c.displacement_world, most);
                    c
                })
                .collect(),
        };
        // No dent through the far side of a thin part; the push-out keeps to the same cap.
        let mut dented: Vec<u32> =
            contacts.iter().map(|c| c.vertex).chain(peaks.iter().map(|p| p.vertex)).collect();
        if !peaks.is_empty() {
            // In contact between the substeps counts as in contact (the report).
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
            .fold(self.state.max_held_world, Real::max);
        let probe = ThicknessProbe::near(topology, at, candidates, &dented, longest);
        if let Some(probe) = &probe {
            report.thickness_capped_count += probe.cap_contacts(topology, at, &mut contacts);
        }

        if !peaks.is_empty() {
            let thickness_cap = |v: u32, displacement: &Vector| {
                probe.as_ref().and_then(|probe| probe.cap_world(topology, at, v as usize, displacement))
            };
            let (held, thickness_capped) = held_peaks(
                &peaks,
                &contacts,
                &self.state.recovering,
                t - advance_seconds as f64,
                advance_seconds as f64,
                self.params.recovery_time_seconds,
                max_depth,
                &thickness_cap,
                &normal_of,
            );
            report.thickness_capped_count += thickness_capped;
            self.state.hold(held);
        }

        // Region and springs: the solved displacement of each soft region vertex, ascending.
        let inputs = ResponseInputs {
            topology,
            at,
            elasticity: &self.elasticity,
            labels: self.region_labels.as_deref(),
            radius_world: self.params.region_radius_world,
            relax: &settings.relax,
        };
        let response = par_solve_response(
            &inputs,
            &contacts,
            &self.state.last_solved,
            input_static,
            &mut self.state.response_memo,
            &mut self.region_scratch,
            &mut self.relax_scratch,
        );
        report.iterations += response.iterations;
        let solved = response.solved;

        // What each visited vertex shows: the larger of its recovery and the response (blended
        // where they are within `BLEND_BAND` of each other: `response_share`), for the region;
        // its recovery, for a recovering candidate outside the region (it may be dented into a
        // collider). (vertex, displacement, held now), ascending.
        let recovering = &self.state.recovering;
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
        for &v in candidates {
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
        self.state.last_solved = solved;

        // Push-out: no soft vertex ends inside a rigid collider. Only a visited vertex can be:
        // an undisplaced one inside a collider is a contact, and a dented one is a candidate.
        // An elastic body shares the overlap (it is dented too), so nothing is pushed out of it.
        let elasticity = &self.elasticity;
        let enabled_colliders: Vec<&Collider> =
            colliders.iter().zip(enabled).filter(|(c, &e)| e && !c.is_body()).map(|(c, _)| c).collect();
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
                for collider in &enabled_colliders {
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
                if let Some(probe) = &probe {
                    let length = displacement.norm();
                    if let Some(most) = probe.cap_world(topology, at, i, displacement) {
                        if length > most {
                            *displacement *= most / length;
                            capped = 1;
                        }
                    }
                }
                x = p + *displacement;
                let residual = enabled_colliders.iter().map(|c| c.penetration_world(&x)).fold(0.0, Real::max);
                (residual, capped)
            })
            .reduce(|| (0.0, 0), |a, b| (a.0.max(b.0), a.1 + b.1));
        let (residual, capped) = residual;
        report.thickness_capped_count += capped;
        report.max_residual_penetration_world = report.max_residual_penetration_world.max(residual);

        // Memory: the vertices held now replace or join the recovering ones.
        let held_now: Vec<Recovering> = visited
            .par_iter()
            .with_min_len(PAR_MIN_SPARSE)
            .filter(|e| e.2)
            .map(|&(v, displacement, _)| {
                let contact = contacts.binary_search_by_key(&v, |c| c.vertex).ok();
                let held = self.state.recovering.binary_search_by_key(&v, |r| r.vertex).ok();
                let side = match (contact, held) {
                    (Some(k), _) => contacts[k].side,
                    (None, Some(k)) => self.state.recovering[k].side,
                    (None, None) => 0,
                };
                // On a still input a held vertex's normal then is its normal now (the end of a
                // frame in which the input moved turns it to the input's normal).
                let normal = match held {
                    Some(k) if input_static => self.state.recovering[k].normal_at_hold_world,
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
        self.state.hold(held_now);
        self.update_color(advance_seconds, at, &contacts);
    }

    /// Fill the frame's sparse results after its last substep (`input_world`: this frame's
    /// input) and forget the vertices that have recovered.
    fn finish(&mut self, input_world: &[Point], input_static: bool, report: &mut MeshStep) {
        let t = self.state.time_seconds;
        let input = Positions::exact(input_world);
        let moving = !input_static;
        let topology = &self.topology;
        let updated: Vec<Option<(Recovering, Vector)>> = self
            .state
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
        self.state.recovering = kept;
        self.state.max_held_world = largest_held;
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

/// A collider's box for the cull (world min/max), and the length above which a vertex's
/// edges are tested against it (edge_contact.rs): such a vertex is a candidate within its
/// edge reach of the box.
struct ScanBox {
    lo: Point,
    hi: Point,
    edges_longer_than: Real,
}

/// What one pass over a mesh's points this frame found.
struct FrameScan {
    /// The vertices whose path over the frame (from `from`, or only `to` on the first frame)
    /// can meet one of the boxes: the only ones tested against exact shapes. Ascending.
    candidates: Vec<u32>,
    /// Whether any point differs from the previous frame's.
    moved: bool,
    /// The farthest a point moved since the previous frame (only measured when asked).
    max_motion_world: Real,
    /// The first point that is not finite or too large, if any.
    first_bad: Option<usize>,
}

/// Sanity, cull (against `boxes`, each grown by a vertex's `edge_reach` where its edges are
/// tested against that collider) and motion of one mesh's points, in one parallel pass (fixed
/// chunks, so the result does not depend on the thread count); with `measure_motion`, also how
/// far its points moved.
fn par_scan(
    from: Option<&[Point]>,
    to: &[Point],
    boxes: &[ScanBox],
    edge_reach: &[Real],
    measure_motion: bool,
) -> FrameScan {
    const CHUNK: usize = 16384;
    let any_edges = boxes.iter().any(|b| b.edges_longer_than.is_finite());
    let overlaps = |v: usize, lo: &Point, hi: &Point| {
        let reach = if any_edges { edge_reach.get(v).copied().unwrap_or(0.0) } else { 0.0 };
        boxes.iter().any(|b| {
            let g = if reach > b.edges_longer_than { reach } else { 0.0 };
            let (bl, bh) = (&b.lo, &b.hi);
            lo.x - g <= bh.x
                && hi.x + g >= bl.x
                && lo.y - g <= bh.y
                && hi.y + g >= bl.y
                && lo.z - g <= bh.z
                && hi.z + g >= bl.z
        })
    };
    // A block of consecutive points is tested as one box first (its points' paths, grown by
    // the longest edge reach): most blocks of a large skin are far from every collider.
    const BLOCK: usize = 64;
    let longest_reach = if any_edges { edge_reach.iter().copied().fold(0.0, Real::max) } else { 0.0 };
    let block_overlaps = |lo: &Point, hi: &Point| {
        boxes.iter().any(|b| {
            let g = if longest_reach > b.edges_longer_than { longest_reach } else { 0.0 };
            (0..3).all(|k| lo[k] - g <= b.hi[k] && hi[k] + g >= b.lo[k])
        })
    };
    let parts: Vec<FrameScan> = to
        .par_chunks(CHUNK)
        .enumerate()
        .map(|(k, chunk)| {
            let start = k * CHUNK;
            let mut part =
                FrameScan { candidates: Vec::new(), moved: false, max_motion_world: 0.0, first_bad: None };
            // Branch-free sanity over the chunk (NaN fails `<=`); the first bad point is looked
            // for only in a chunk that has one.
            let mut sane = true;
            for (b, block) in chunk.chunks(BLOCK).enumerate() {
                let first = start + b * BLOCK;
                let before = from.map(|f| &f[first..first + block.len()]);
                let summary = block_summary(block, before, measure_motion);
                sane &= summary.sane;
                part.moved |= summary.moved;
                part.max_motion_world = part.max_motion_world.max(summary.max_motion_world);
                let (lo, hi) = (summary.lo, summary.hi);
                // A box with a NaN corner is tested point by point (and the step fails anyway).
                if boxes.is_empty() || (sane && !block_overlaps(&lo, &hi)) {
                    continue;
                }
                for (j, q) in block.iter().enumerate() {
                    let (lo, hi) = match before {
                        Some(before) => {
                            let p = &before[j];
                            (
                                Point::new(p.x.min(q.x), p.y.min(q.y), p.z.min(q.z)),
                                Point::new(p.x.max(q.x), p.y.max(q.y), p.z.max(q.z)),
                            )
                        }
                        None => (*q, *q),
                    };
                    if overlaps(first + j, &lo, &hi) {
                        part.candidates.push((first + j) as u32);
                    }
                }
            }
            if !sane {
                part.first_bad = chunk.iter().position(|q| !is_sane_point(q)).map(|j| start + j);
            }
            part
        })
        .collect();
    let mut scan = FrameScan {
        candidates: Vec::with_capacity(parts.iter().map(|p| p.candidates.len()).sum()),
        moved: false,
        max_motion_world: 0.0,
        first_bad: None,
    };
    for part in parts {
        scan.candidates.extend(part.candidates);
        scan.moved |= part.moved;
        scan.max_motion_world = scan.max_motion_world.max(part.max_motion_world);
        scan.first_bad = scan.first_bad.or(part.first_bad);
    }
    scan
}

/// What [`par_scan`] needs of a block of points: the box of their paths, whether they are all
/// sane (finite, within [`MAX_COORDINATE`]) and whether any moved (and how far, if asked).
struct BlockSummary {
    lo: Point,
    hi: Point,
    sane: bool,
    moved: bool,
    max_motion_world: Real,
}

/// [`BlockSummary`] of `to` (and `from`, the same points a frame before), over the flat
/// coordinates four points (12 lanes) at a time so that it vectorises. The box of a block
/// that is not sane is meaningless (NaN), and the step fails on it.
fn block_summary(to: &[Point], from: Option<&[Point]>, measure_motion: bool) -> BlockSummary {
    const LANES: usize = 12;
    let flat_to: &[Real] = bytemuck::cast_slice(to);
    let flat_from: Option<&[Real]> = from.map(bytemuck::cast_slice);
    let mut lo = [Real::INFINITY; LANES];
    let mut hi = [Real::NEG_INFINITY; LANES];
    let mut sane = [true; LANES];
    let mut moved = [false; LANES];
    let whole = flat_to.len() / LANES * LANES;
    let mut add = |k: usize, q: Real, p: Option<Real>| {
        let lane = k % LANES;
        lo[lane] = if q < lo[lane] { q } else { lo[lane] };
        hi[lane] = if q > hi[lane] { q } else { hi[lane] };
        sane[lane] &= q.abs() <= MAX_COORDINATE;
        if let Some(p) = p {
            lo[lane] = if p < lo[lane] { p } else { lo[lane] };
            hi[lane] = if p > hi[lane] { p } else { hi[lane] };
            moved[lane] |= p != q;
        }
    };
    match flat_from {
        Some(flat_from) => {
            for (q, p) in flat_to[..whole].chunks_exact(LANES).zip(flat_from[..whole].chunks_exact(LANES)) {
                for (lane, (&q, &p)) in q.iter().zip(p).enumerate() {
                    add(lane, q, Some(p));
                }
            }
            for (k, (&q, &p)) in flat_to.iter().zip(flat_from).enumerate().skip(whole) {
                add(k, q, Some(p));
            }
        }
        None => {
            for q in flat_to[..whole].chunks_exact(LANES) {
                for (lane, &q) in q.iter().enumerate() {
                    add(lane, q, None);
                }
            }
            for (k, &q) in flat_to.iter().enumerate().skip(whole) {
                add(k, q, None);
            }
        }
    }
    let corner = |lanes: &[Real; LANES], pick: fn(Real, Real) -> Real| {
        let axis = |a: usize| (a..LANES).step_by(3).map(|l| lanes[l]).fold(lanes[a], pick);
        Point::new(axis(0), axis(1), axis(2))
    };
    let max_motion_world = match from {
        Some(from) if measure_motion => to.iter().zip(from).map(|(q, p)| (q - p).norm()).fold(0.0, Real::max),
        _ => 0.0,
    };
    BlockSummary {
        lo: corner(&lo, Real::min),
        hi: corner(&hi, Real::max),
        sane: sane.iter().all(|&s| s),
        moved: moved.iter().any(|&m| m),
        max_motion_world,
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

/// How far through a recovery of `recovery_seconds` `r` is at time `t` (1 and more: recovered).
#[inline]
fn recovery_fraction(r: &Recovering, t: f64, recovery_seconds: Real) -> Real {
    let since = t - r.held_at_seconds;
    let time = recovery_seconds as f64;
    if time > 0.0 {
        (since / time) as Real
    } else if since > 0.0 {
        1.0
    } else {
        0.0
    }
}

/// The peaks between the substep before (at `start_seconds`) and this one (`length_seconds`
/// later) that a vertex holds from then on (ascending): those deeper than its contact now
/// (else this substep holds that) and than what it shows then from `recovering`. Capped at
/// `max_depth` and at `thickness_cap(vertex, displacement)` (a length), as a contact is; with
/// how many of those held were shortened by the thickness cap (the step's report).
#[allow(clippy::too_many_arguments)]
fn held_peaks(
    peaks: &[Peak],
    contacts: &[Contact],
    recovering: &[Recovering],
    start_seconds: f64,
    length_seconds: f64,
    recovery_seconds: Real,
    max_depth: Option<Real>,
    thickness_cap: &impl Fn(u32, &Vector) -> Option<Real>,
    normal_of: &impl Fn(usize) -> Vector,
) -> (Vec<Recovering>, usize) {
    let mut thickness_capped = 0;
    let held = peaks
        .iter()
        .filter_map(|peak| {
            let v = peak.vertex;
            let mut held =
                max_depth.map_or(peak.displacement_world, |most| cap_length(peak.displacement_world, most));
            let mut capped = false;
            if let Some(most) = thickness_cap(v, &held) {
                capped = held.norm() > most;
                held = cap_length(held, most);
            }
            let length = held.norm();
            let contact = contacts.binary_search_by_key(&v, |c| c.vertex).ok();
            if contact.is_some_and(|k| contacts[k].displacement_world.norm() >= length) {
                return None;
            }
            let time = start_seconds + peak.fraction as f64 * length_seconds;
            let memory = recovering.binary_search_by_key(&v, |r| r.vertex).ok().map(|k| &recovering[k]);
            if memory.is_some_and(|r| {
                r.held_world.norm() * ease_out(recovery_fraction(r, time, recovery_seconds)) >= length
            }) {
                return None;
            }
            thickness_capped += usize::from(capped);
            Some(Recovering {
                vertex: v,
                held_world: held,
                normal_at_hold_world: normal_of(v as usize),
                held_at_seconds: time,
                side: peak.side,
            })
        })
        .collect();
    (held, thickness_capped)
}

/// `v`, shortened to `most` if it is longer.
fn cap_length(v: Vector, most: Real) -> Vector {
    let length = v.norm();
    if length > most {
        v * (most / length)
    } else {
        v
    }
}

/// Move `x` (inside `collider`) to where a ray along `inward` leaves it, or to the nearest
/// surface point if that ray does not leave. A point on the surface stays where it is
/// ([`Collider::is_past_surface_world`]).
fn push_out(collider: &Collider, x: &Point, inward: &Vector) -> Point {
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
fn nudged_out(q: &Point, from: &Point) -> Point {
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

/// One shot: elastic meshes, colliders, excluded pairs and solver settings.
pub struct Scene {
    /// Elastic meshes, in the order they were added.
    pub meshes: Vec<ElasticMesh>,
    /// Colliders, in the order they were added.
    pub colliders: Vec<Collider>,
    /// For each collider, the mesh whose input surface it is ([`Scene::add_body_collider`]).
    body_mesh: Vec<Option<usize>>,
    excluded: HashSet<(usize, usize)>,
    /// Solver settings (iterations, substeps).
    pub settings: SolverSettings,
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
    /// its own mesh. A contact with it moves the skin by `K_i / (K_i + K_j)` of the way out,
    /// `K_j` being its elasticity where the contact ray leaves it; the other mesh, touched by
    /// this one's body collider, takes the rest. No skin is pushed out of an elastic body.
    pub fn add_body_collider(&mut self, mesh: usize) -> Result<usize> {
        let Some(m) = self.meshes.get(mesh) else {
            return Err(Error::shape("add_body_collider", format!("no mesh {mesh}")));
        };
        let shape =
            ColliderShape::Mesh { num_points: m.num_points(), triangles: m.topology.triangles.clone() };
        let mut collider = Collider::new(&m.name, shape)?;
        collider.set_body_elasticity(m.elasticity.clone())?;
        self.colliders.push(collider);
        self.body_mesh.push(Some(mesh));
        let c = self.colliders.len() - 1;
        self.excluded.insert((mesh, c));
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
            self.step_in_pool(dt_seconds, mesh_points_world, collider_to_world, collider_points_local)
        })
    }

    fn step_in_pool(
        &mut self,
        dt_seconds: Real,
        mesh_points_world: &[impl AsRef<[Point]> + Sync],
        collider_to_world: &[Affine],
        collider_points_local: &[Option<Vec<Point>>],
    ) -> Result<Vec<MeshStep>> {
        self.check_inputs(dt_seconds, mesh_points_world, collider_to_world, collider_points_local)?;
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
                    let grow = Vector::repeat(mesh.state.max_held_world);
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
                        "point {i} is {:?}, not finite or beyond {}; fix the animation",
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
                    mesh.substep(
                        sub_dt,
                        0.0,
                        &at,
                        Some(&before),
                        &candidates[m],
                        input_static[m],
                        &self.colliders,
                        &enabled[m],
                        &self.settings,
                        &mut reports[m],
                    );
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
                mesh.substep(
                    sub_dt,
                    sub_dt,
                    &at,
                    before.as_ref(),
                    &candidates[m],
                    input_static[m],
                    &self.colliders,
                    &enabled[m],
                    &self.settings,
                    &mut reports[m],
                );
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

#[cfg(test)]
mod tests {
    use super::*;

    /// The longer of a response and a dent is shown outside the band; inside it the share moves
    /// smoothly, so what a vertex shows does not jump when two vectors that point different
    /// ways trade places by a hair of length (picking the longer jumped by 2 sin 15° of it).
    #[test]
    fn a_response_and_a_dent_of_nearly_one_length_blend_continuously() {
        let dent = Vector::new(0.0, 0.0, -1.0);
        let turned = |length: Real| Vector::new(0.0, 0.5_f32.sin(), -0.5_f32.cos()) * length;
        assert_eq!(response_share(&turned(1.0 + 2.0 * BLEND_BAND), &dent), 1.0);
        assert_eq!(response_share(&turned(1.0 - 2.0 * BLEND_BAND), &dent), 0.0);
        assert!((response_share(&turned(1.0), &dent) - 0.5).abs() < 1e-6);
        assert_eq!(response_share(&Vector::zeros(), &Vector::zeros()), 1.0);
        let shown = |length: Real| {
            let w = response_share(&turned(length), &dent);
            turned(length) * w + dent * (1.0 - w)
        };
        let (mut previous, mut share) = (shown(0.9), 0.0);
        for k in 1..=2000 {
            let length = 0.9 + 0.2 * k as Real / 2000.0;
            let now = shown(length);
            assert!((now - previous).norm() < 5e-3, "a jump of {} at {length}", (now - previous).norm());
            let w = response_share(&turned(length), &dent);
            assert!(w >= share, "the share grows with the response");
            (previous, share) = (now, w);
        }
    }
}
