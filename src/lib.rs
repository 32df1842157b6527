//! skintouch's engine: the visible reaction of skin to touch (Ishiguro & Kikuchi 2005, and
//! beyond). Python reads the USD stage and writes the layer; this crate owns every per-vertex
//! and per-frame loop. The public surface is re-exported here; the modules are internal.
//!
//! Rooms, in the order data flows through a frame:
//!
//! - `params`: a mesh's parameters, the largest values accepted, their range checks.
//! - `quality`: the solver settings and the quality presets (the only place they are written).
//! - `faces`: a mesh's USD faces and their winding, checked once. `weld`: input points that
//!   coincide in the rest pose (UV seams, split shells) as one engine vertex. `subdivision`:
//!   the limit points of a `catmullClark` or `loop` mesh, and the cage displacement that puts
//!   its limit surface where the dent wants it. `mesh`: topology,
//!   triangulation, normals. `texture`: channel images sampled at UVs.
//! - `collider`: exact primitives and triangle meshes, posed by affine transforms;
//!   `deforming_mesh`: a mesh collider's triangles, pseudo-normals and tree, refitted.
//! - `scene`: one shot, stepped frame by frame: `cull` (the per-frame box cull), then per
//!   substep `elastic_mesh` (a mesh's substep, in phases), which uses `contact` (vertices inside
//!   a collider, eqs. 1-2), `edge_contact` (colliders thinner than the faces), `peaks` (a
//!   moving collider's contacts between substeps), `thickness` (no dent through a thin part),
//!   `response` (region and springs per contact group) over `region` (geodesic region,
//!   attenuation `D`) and `springs` (eq. 3), `recovery` (the memory of a dent), `push_out`
//!   and `color` (the colour weights and their timers, paper 3.4).
//! - `error`: the one error type. `math`: the geometry types and small helpers.
//! - `python` (feature `python`): the pyo3 bindings.

mod collider;
mod color;
mod contact;
mod cull;
mod deforming_mesh;
mod edge_contact;
mod elastic_mesh;
mod error;
mod faces;
pub mod math;
mod mesh;
mod params;
mod peaks;
mod push_out;
mod quality;
mod recovery;
mod region;
mod response;
mod scene;
mod springs;
mod subdivision;
mod texture;
mod thickness;
mod weld;

#[cfg(feature = "python")]
mod python;

pub use collider::{Axis, Collider, ColliderShape, MeshUpdates};
pub use color::ColorParams;
pub use contact::ContactMode;
pub use deforming_mesh::{DeformingMesh, Update};
pub use edge_contact::EDGE_MIN_COS;
pub use elastic_mesh::{ColorWeights, ElasticMesh, MeshStep};
pub use error::{Error, Result};
pub use faces::{check_faces, check_winding};
pub use mesh::{Topology, PAR_MIN_LEN, PAR_MIN_SPARSE};

/// Where the engine's parallel loops split across threads (the least work a thread takes at a
/// time), for the tests that compare one thread with two on work big enough to split.
pub mod parallel {
    pub use crate::cull::SCAN_CHUNK;
    pub use crate::edge_contact::EDGE_REACH_MIN_LEN;
    pub use crate::mesh::{PAR_MIN_LEN, PAR_MIN_SPARSE, TOPOLOGY_BLOCK};
    pub use crate::springs::DOT_CHUNK;
}
pub use params::{ElasticParams, MAX_INTERSECTION_SCALE, MAX_SECONDS};
pub use quality::{SolverSettings, MAX_SUBSTEPS, PRESETS};
pub use recovery::BLEND_BAND;
pub use response::MAX_CONTACT_ROUNDS;
pub use scene::{Scene, ONSET_SHARE};
pub use springs::RelaxSettings;
pub use subdivision::{Boundary, LimitStencils, Scheme, Tags, SHARP, SOLVE_RINGS};
pub use texture::{GreyImage, RgbImage};
pub use thickness::THICKNESS_SHARE;
pub use weld::{coincident_points, Weld, WELD_SHARE};
