//! skintouch's engine: the visible reaction of skin to touch (Ishiguro & Kikuchi 2005, and
//! beyond). Python reads the USD stage and writes the layer; this crate owns every per-vertex
//! and per-frame loop.
//!
//! - [`mesh`]: topology, triangulation, normals.
//! - [`texture`]: channel images sampled at UVs (elasticity maps).
//! - [`collider`]: exact primitives and triangle meshes, posed by affine transforms.
//! - [`deforming_mesh`]: a mesh collider's triangles, pseudo-normals and tree, refitted as it deforms.
//! - [`contact`]: which vertices are inside a collider and where they go (eqs. 1-2).
//! - [`edge_contact`]: contacts between vertices, with colliders thinner than the faces.
//! - [`peaks`]: a moving collider's contacts between substeps.
//! - [`region`]: geodesic region and attenuation `D`.
//! - [`springs`]: spring relaxation (eq. 3).
//! - [`response`]: region and springs per contact group, a still group not solved again.
//! - [`color`]: contact colour weights and their timers (paper 3.4).
//! - [`sim`]: the scene, its state and the per-frame step (recovery included).
//! - `python` (feature `python`): the pyo3 bindings.

pub mod collider;
pub mod color;
pub mod contact;
pub mod deforming_mesh;
pub mod edge_contact;
pub mod error;
pub mod math;
pub mod mesh;
pub mod peaks;
pub mod region;
pub mod response;
pub mod sim;
pub mod springs;
pub mod texture;
pub mod thickness;

#[cfg(feature = "python")]
mod python;

pub use error::{Error, Result};
