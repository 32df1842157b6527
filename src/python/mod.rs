//! pyo3 bindings (`skintouch._engine`): thin wrappers that check shapes, dtypes and lengths,
//! copy inputs out of numpy, release the GIL in one place ([`detached`]; and in
//! [`PendingStep::wait`], while the engine's own thread steps, [`worker`]) and convert results.

#![cfg(feature = "python")]

mod exceptions;
mod worker;

use numpy::{
    IntoPyArray, PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2, PyReadonlyArray3,
    PyUntypedArrayMethods,
};
use pyo3::exceptions::{PyRuntimeError, PyTypeError, PyValueError};
use pyo3::prelude::*;

use crate::collider::{Axis, Collider, ColliderShape};
use crate::color::ColorParams;
use crate::contact::ContactMode;
use crate::elastic_mesh::{ElasticMesh, MeshStep as EngineStep};
use crate::math::{transform_point, turn_with_normal, Affine, Point, Vector, MAX_COORDINATE};
use crate::mesh::Topology;
use crate::params::{ElasticParams, MAX_INTERSECTION_SCALE, MAX_SECONDS};
use crate::quality::{SolverSettings, PRESETS};
use crate::scene::Scene as EngineScene;
use crate::springs::RelaxSettings;
use crate::subdivision::{Boundary, LimitStencils, Scheme, Tags, MAX_SUBDIVISION_LEVELS};
use crate::texture::{GreyImage, RgbImage};
use crate::weld::Weld;
use exceptions::*;
use worker::{Outcome, SharedScene, StepInputs};

/// Run `work` with the GIL released, then let Python handle a pending Ctrl-C.
fn detached<T: Send>(py: Python<'_>, work: impl Send + FnOnce() -> crate::Result<T>) -> PyResult<T> {
    let result = py.detach(work);
    py.check_signals()?;
    Ok(result?)
}

fn points_from(name: &str, array: &PyReadonlyArray2<'_, f32>) -> PyResult<Vec<Point>> {
    points_view(name, array).map(<[Point]>::to_vec)
}

/// A (N, 3) float32 array as points, without copying.
fn points_view<'a>(name: &str, array: &'a PyReadonlyArray2<'_, f32>) -> PyResult<&'a [Point]> {
    let shape = array.shape();
    if shape[1] != 3 {
        return Err(PyValueError::new_err(format!("{name}: points must have shape (N, 3), got {shape:?}")));
    }
    let slice = array
        .as_slice()
        .map_err(|_| PyValueError::new_err(format!("{name}: points must be C-contiguous")))?;
    Ok(bytemuck::cast_slice(slice))
}

fn slice_of<'a, T: numpy::Element>(
    name: &str,
    what: &str,
    array: &'a PyReadonlyArray1<'_, T>,
) -> PyResult<&'a [T]> {
    array
        .as_slice()
        .map_err(|_| PyValueError::new_err(format!("{name}: {what} must be a contiguous 1-D array")))
}

fn vectors_to_numpy<'py>(py: Python<'py>, vectors: &[Vector]) -> PyResult<Bound<'py, PyArray2<f32>>> {
    let flat: Vec<f32> = vectors.iter().flat_map(|v| [v.x, v.y, v.z]).collect();
    flat.into_pyarray(py).reshape([vectors.len(), 3])
}

fn contact_mode(name: &str, token: &str) -> PyResult<ContactMode> {
    match token {
        "push" => Ok(ContactMode::Push),
        "slide" => Ok(ContactMode::Slide),
        _ => Err(SchemaError::new_err(format!(
            "{name}: skintouch:contactMode is '{token}'; use 'push' or 'slide'"
        ))),
    }
}

fn st_from(uv: &PyReadonlyArray2<'_, f32>) -> PyResult<Vec<[f32; 2]>> {
    if uv.shape()[1] != 2 {
        return Err(PyValueError::new_err(format!("uv must have shape (M, 2), got {:?}", uv.shape())));
    }
    let flat = uv.as_slice().map_err(|_| PyValueError::new_err("uv must be C-contiguous"))?;
    Ok(flat.chunks_exact(2).map(|c| [c[0], c[1]]).collect())
}

/// What the decoder says of a texture file: `(width, height)` in texels and its colour space,
/// `"linear"` (a floating-point image: EXR, float TIFF) or `"sRGB"` (8- and 16-bit integers).
type TextureInfo = ((usize, usize), &'static str);

fn texture_info<const C: usize>(image: &crate::texture::Texture<C>) -> TextureInfo {
    (image.size(), if image.is_linear() { "linear" } else { "sRGB" })
}

/// Grey value in [0, 1] at each UV (shape (M, 2); (0, 0) = bottom-left), bilinear, clamped;
/// with the file's size and colour space ([`TextureInfo`]).
#[pyfunction]
fn sample_texture_bilinear<'py>(
    py: Python<'py>,
    path: &str,
    uv: PyReadonlyArray2<'py, f32>,
) -> PyResult<(Bound<'py, numpy::PyArray1<f32>>, TextureInfo)> {
    let st = st_from(&uv)?;
    let path = path.to_owned();
    let (values, info) = detached(py, move || {
        let image = GreyImage::open(&path)?;
        let mut out = vec![[0.0]; st.len()];
        image.par_sample_bilinear(&st, &mut out);
        Ok((out.into_iter().map(|[v]| v).collect::<Vec<f32>>(), texture_info(&image)))
    })?;
    Ok((values.into_pyarray(py), info))
}

/// RGB in [0, 1] (stored values) at each UV, shape (M, 3); bilinear, clamped; with the file's
/// size and colour space ([`TextureInfo`]).
#[pyfunction]
fn sample_texture_rgb_bilinear<'py>(
    py: Python<'py>,
    path: &str,
    uv: PyReadonlyArray2<'py, f32>,
) -> PyResult<(Bound<'py, PyArray2<f32>>, TextureInfo)> {
    let st = st_from(&uv)?;
    let path = path.to_owned();
    let (values, info) = detached(py, move || {
        let image = RgbImage::open(&path)?;
        let mut out = vec![[0.0; 3]; st.len()];
        image.par_sample_bilinear(&st, &mut out);
        Ok((out, texture_info(&image)))
    })?;
    let n = values.len();
    Ok((values.into_iter().flatten().collect::<Vec<f32>>().into_pyarray(py).reshape([n, 3])?, info))
}

/// Check a mesh's USD faces (`crate::check_faces`): GeometryError naming `name`, the attribute
/// and the fix, as the engine itself would report them.
#[pyfunction]
fn check_faces(
    name: &str,
    face_vertex_counts: PyReadonlyArray1<'_, i32>,
    face_vertex_indices: PyReadonlyArray1<'_, i32>,
    num_points: usize,
) -> PyResult<()> {
    let counts = slice_of(name, "face_vertex_counts", &face_vertex_counts)?;
    let indices = slice_of(name, "face_vertex_indices", &face_vertex_indices)?;
    Ok(crate::check_faces(name, counts, indices, num_points)?)
}

/// The winding of checked faces at `points` (N, 3) (`crate::check_winding`): the number of
/// edges shared by faces wound the same way round; GeometryError for a closed mesh whose
/// faces wind inward.
#[pyfunction]
fn check_winding(
    name: &str,
    face_vertex_counts: PyReadonlyArray1<'_, i32>,
    face_vertex_indices: PyReadonlyArray1<'_, i32>,
    points: PyReadonlyArray2<'_, f32>,
    left_handed: bool,
) -> PyResult<usize> {
    let counts = slice_of(name, "face_vertex_counts", &face_vertex_counts)?;
    let indices = slice_of(name, "face_vertex_indices", &face_vertex_indices)?;
    let points = points_view(name, &points)?;
    crate::check_faces(name, counts, indices, points.len())?;
    Ok(crate::check_winding(name, counts, indices, points, left_handed)?)
}

/// For each of `rest_points` (N, 3), the first point it coincides with (itself if none
/// before it): within `WELD_SHARE` of the points' bounding-box diagonal, and with the same
/// `keys` entry when keys (N,) are given (`crate::coincident_points`). Pass the result to
/// `Scene.add_mesh(first_copy=...)` to weld them into one engine vertex.
#[pyfunction]
#[pyo3(signature = (name, rest_points, keys = None))]
fn coincident_points<'py>(
    py: Python<'py>,
    name: &str,
    rest_points: PyReadonlyArray2<'py, f32>,
    keys: Option<PyReadonlyArray1<'py, i32>>,
) -> PyResult<Bound<'py, PyArray1<i32>>> {
    let points = points_view(name, &rest_points)?;
    let keys = keys.as_ref().map(|k| slice_of(name, "keys", k)).transpose()?;
    let first = py.detach(|| crate::coincident_points(name, points, keys))?;
    Ok(first.into_iter().map(|f| f as i32).collect::<Vec<i32>>().into_pyarray(py))
}

/// Turn each of `normals` (N, 3) by the rotation taking `from_normals[i]` to `to_normals[i]`:
/// authored normals follow the dent, and stay bit-identical where nothing moved.
#[pyfunction]
fn turn_normals<'py>(
    py: Python<'py>,
    normals: PyReadonlyArray2<'py, f32>,
    from_normals: PyReadonlyArray2<'py, f32>,
    to_normals: PyReadonlyArray2<'py, f32>,
) -> PyResult<Bound<'py, PyArray2<f32>>> {
    let n = points_from("normals", &normals)?;
    let from = points_from("from_normals", &from_normals)?;
    let to = points_from("to_normals", &to_normals)?;
    if from.len() != n.len() || to.len() != n.len() {
        return Err(PyValueError::new_err("normals, from_normals and to_normals must have the same shape"));
    }
    let turned: Vec<Vector> = py.detach(|| {
        n.iter()
            .zip(&from)
            .zip(&to)
            .map(|((v, a), b)| turn_with_normal(&v.coords, &a.coords, &b.coords))
            .collect()
    });
    vectors_to_numpy(py, &turned)
}

/// `[p, 1] @ matrix` for each row of `points` (N, 3): a mesh's points to world space by its
/// local-to-world `matrix` (4, 4, USD row vectors), in float64 and rounded once to float32
/// ([`transform_point`]), with no float64 copy of the points.
#[pyfunction]
fn transform_points<'py>(
    py: Python<'py>,
    points: PyReadonlyArray2<'py, f32>,
    matrix: PyReadonlyArray2<'py, f64>,
) -> PyResult<Bound<'py, PyArray2<f32>>> {
    let points = points_view("transform_points", &points)?;
    if matrix.shape() != [4, 4] {
        return Err(PyValueError::new_err(format!(
            "transform_points: matrix must have shape (4, 4), got {:?}",
            matrix.shape()
        )));
    }
    let row_vectors = matrix
        .as_slice()
        .map_err(|_| PyValueError::new_err("transform_points: matrix must be C-contiguous"))?;
    // USD row-vector matrices (translation in the last row) -> column-vector convention.
    let m = Affine::from_row_slice(row_vectors).transpose();
    let world: Vec<Vector> = py.detach(|| points.iter().map(|p| transform_point(&m, p).coords).collect());
    vectors_to_numpy(py, &world)
}

/// One elastic mesh's result for one frame, sparse: every vertex not listed equals the input.
#[pyclass(module = "skintouch._engine", frozen)]
struct MeshStep {
    /// This frame's input points (N, 3), kept to compose `points_world` on demand.
    input: Py<PyArray2<f32>>,
    #[pyo3(get)]
    displaced_vertices: Py<PyArray1<u32>>,
    #[pyo3(get)]
    displacement_world: Py<PyArray2<f32>>,
    #[pyo3(get)]
    normal_vertices: Py<PyArray1<u32>>,
    #[pyo3(get)]
    normals_world: Py<PyArray2<f32>>,
    #[pyo3(get)]
    input_normals_world: Py<PyArray2<f32>>,
    #[pyo3(get)]
    contact_vertex_count: usize,
    #[pyo3(get)]
    candidate_count: usize,
    #[pyo3(get)]
    thickness_capped_count: usize,
    #[pyo3(get)]
    max_depth_world: f32,
    #[pyo3(get)]
    max_residual_penetration_world: f32,
    #[pyo3(get)]
    max_displacement_world: f32,
    #[pyo3(get)]
    iterations: u32,
    #[pyo3(get)]
    moved: bool,
    #[pyo3(get)]
    colored: bool,
    #[pyo3(get)]
    colored_vertices: Option<Py<PyArray1<u32>>>,
    #[pyo3(get)]
    colored_weights: Option<Py<PyArray2<f32>>>,
    #[pyo3(get)]
    substeps: u32,
}

#[pymethods]
impl MeshStep {
    /// The dented points (N, 3), world space: the input plus the displacement.
    #[getter]
    fn points_world<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f32>>> {
        let input = self.input.bind(py).readonly();
        let mut flat = input.as_slice()?.to_vec();
        let vertices = self.displaced_vertices.bind(py).readonly();
        let displacement = self.displacement_world.bind(py).readonly();
        for (&v, d) in vertices.as_slice()?.iter().zip(displacement.as_slice()?.chunks_exact(3)) {
            let k = 3 * v as usize;
            flat[k] += d[0];
            flat[k + 1] += d[1];
            flat[k + 2] += d[2];
        }
        let n = flat.len() / 3;
        flat.into_pyarray(py).reshape([n, 3])
    }

    /// Every vertex's (base, contact, surround) weights (N, 3); None without colour.
    #[getter]
    fn blend_weights<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyArray2<f32>>>> {
        let (Some(vertices), Some(weights)) = (&self.colored_vertices, &self.colored_weights) else {
            return Ok(None);
        };
        let n = self.input.bind(py).shape()[0];
        let mut flat: Vec<f32> = [1.0, 0.0, 0.0].repeat(n);
        let (vertices, weights) = (vertices.bind(py).readonly(), weights.bind(py).readonly());
        for (&v, w) in vertices.as_slice()?.iter().zip(weights.as_slice()?.chunks_exact(3)) {
            flat[3 * v as usize..3 * v as usize + 3].copy_from_slice(w);
        }
        Ok(Some(flat.into_pyarray(py).reshape([n, 3])?))
    }
}

/// Collider-to-world matrices (C, 4, 4), USD row vectors, as column-vector transforms.
fn poses_from(collider_to_world: &PyReadonlyArray3<'_, f64>) -> PyResult<Vec<Affine>> {
    let shape = collider_to_world.shape();
    if shape.len() != 3 || shape[1] != 4 || shape[2] != 4 {
        return Err(PyValueError::new_err(format!(
            "collider_to_world must have shape (C, 4, 4), got {shape:?}"
        )));
    }
    let flat = collider_to_world
        .as_slice()
        .map_err(|_| PyTypeError::new_err("collider_to_world must be C-contiguous float64"))?;
    // USD row-vector matrices (translation in the last row) -> column-vector convention.
    Ok(flat.chunks_exact(16).map(|m| Affine::from_row_slice(m).transpose()).collect())
}

/// Each mesh's (N, 3) points, without copying.
fn mesh_views<'a>(arrays: &'a [PyReadonlyArray2<'_, f32>]) -> PyResult<Vec<&'a [Point]>> {
    arrays.iter().enumerate().map(|(m, a)| points_view(&format!("mesh {m}"), a)).collect()
}

/// References to the arrays, kept by each frame's results (`MeshStep.points_world`).
fn owned_arrays(py: Python<'_>, arrays: &[PyReadonlyArray2<'_, f32>]) -> Vec<Py<PyArray2<f32>>> {
    arrays.iter().map(|a| a.as_unbound().clone_ref(py)).collect()
}

/// Mesh colliders' local points (None for the others), copied.
fn collider_points_from(points: &[Option<PyReadonlyArray2<'_, f32>>]) -> PyResult<Vec<Option<Vec<Point>>>> {
    points
        .iter()
        .enumerate()
        .map(|(c, a)| a.as_ref().map(|a| points_from(&format!("collider {c}"), a)).transpose())
        .collect()
}

/// The engine's steps as Python sees them; `inputs`: each mesh's input points (N, 3).
fn mesh_steps(
    py: Python<'_>,
    steps: Vec<EngineStep>,
    inputs: Vec<Py<PyArray2<f32>>>,
) -> PyResult<Vec<MeshStep>> {
    steps
        .into_iter()
        .zip(inputs)
        .map(|(s, input)| {
            let color = s.color.as_ref();
            Ok(MeshStep {
                input,
                displaced_vertices: s.displaced_vertices.clone().into_pyarray(py).unbind(),
                displacement_world: vectors_to_numpy(py, &s.displacement_world)?.unbind(),
                normal_vertices: s.normal_vertices.clone().into_pyarray(py).unbind(),
                normals_world: vectors_to_numpy(py, &s.normals_world)?.unbind(),
                input_normals_world: vectors_to_numpy(py, &s.input_normals_world)?.unbind(),
                contact_vertex_count: s.contact_vertex_count,
                candidate_count: s.candidate_count,
                thickness_capped_count: s.thickness_capped_count,
                max_depth_world: s.max_depth_world,
                max_residual_penetration_world: s.max_residual_penetration_world,
                max_displacement_world: s.max_displacement_world,
                iterations: s.iterations,
                moved: s.moved(),
                colored: s.colored(),
                colored_vertices: color.map(|c| c.vertices.clone().into_pyarray(py).unbind()),
                colored_weights: match color {
                    Some(c) => Some(
                        c.weights
                            .iter()
                            .flatten()
                            .copied()
                            .collect::<Vec<f32>>()
                            .into_pyarray(py)
                            .reshape([c.weights.len(), 3])?
                            .unbind(),
                    ),
                    None => None,
                },
                substeps: s.substeps,
            })
        })
        .collect()
}

/// A step started by `Scene.step_async`.
#[pyclass(module = "skintouch._engine")]
struct PendingStep {
    /// Where its outcome comes from; None once taken (a mutex: a pyclass is shared).
    outcome: std::sync::Mutex<Option<std::sync::mpsc::Receiver<Outcome>>>,
    inputs: Vec<Py<PyArray2<f32>>>,
}

#[pymethods]
impl PendingStep {
    /// Wait for the step (the GIL released) and return what `Scene.step` would; once.
    fn wait(&mut self, py: Python<'_>) -> PyResult<Vec<MeshStep>> {
        let outcome = self
            .outcome
            .get_mut()
            .map_or(None, Option::take)
            .ok_or_else(|| PyRuntimeError::new_err("this step's results were already taken"))?;
        let received = py.detach(move || outcome.recv());
        py.check_signals()?;
        let steps = match received {
            Ok(Ok(steps)) => steps?,
            Ok(Err(panic)) => {
                return Err(PyRuntimeError::new_err(format!(
                    "internal error in the engine: {panic} (please report it, with the shot)"
                )))
            }
            Err(_) => return Err(PyRuntimeError::new_err("the engine thread stopped before the step ended")),
        };
        mesh_steps(py, steps, std::mem::take(&mut self.inputs))
    }
}

/// One shot: elastic meshes, colliders, and the state carried from frame to frame.
#[pyclass(module = "skintouch._engine")]
struct Scene {
    inner: SharedScene,
}

/// A subdivision surface as `Scene.add_mesh(subdivision=...)` takes it: (scheme,
/// interpolateBoundary, creaseIndices, creaseLengths, creaseSharpnesses, cornerIndices,
/// cornerSharpnesses), as USD names them.
type SubdivisionArgs<'py> = (
    String,
    String,
    PyReadonlyArray1<'py, i32>,
    PyReadonlyArray1<'py, i32>,
    PyReadonlyArray1<'py, f32>,
    PyReadonlyArray1<'py, i32>,
    PyReadonlyArray1<'py, f32>,
);

/// The scheme, boundary rule and sharpness tags of `args`, or None when the scheme draws the
/// cage (`none`, `bilinear`).
fn subdivision_of(name: &str, args: &SubdivisionArgs<'_>) -> PyResult<Option<(Scheme, Boundary, Tags)>> {
    let (
        scheme,
        boundary,
        crease_indices,
        crease_lengths,
        crease_sharpnesses,
        corner_indices,
        corner_sharpnesses,
    ) = args;
    let Some(scheme) = Scheme::parse(name, scheme)? else { return Ok(None) };
    let tags = Tags {
        crease_indices: slice_of(name, "creaseIndices", crease_indices)?.to_vec(),
        crease_lengths: slice_of(name, "creaseLengths", crease_lengths)?.to_vec(),
        crease_sharpnesses: slice_of(name, "creaseSharpnesses", crease_sharpnesses)?.to_vec(),
        corner_indices: slice_of(name, "cornerIndices", corner_indices)?.to_vec(),
        corner_sharpnesses: slice_of(name, "cornerSharpnesses", corner_sharpnesses)?.to_vec(),
    };
    Ok(Some((scheme, Boundary::parse(name, boundary)?, tags)))
}

#[pymethods]
impl Scene {
    #[new]
    /// Each setting not given is the `balanced` preset's (`quality.rs`).
    #[pyo3(signature = (iterations = None, substeps = None, tolerance = None, substep_length_fraction = None, subdivision_levels = None))]
    fn new(
        iterations: Option<u32>,
        substeps: Option<u32>,
        tolerance: Option<f32>,
        substep_length_fraction: Option<f32>,
        subdivision_levels: Option<u32>,
    ) -> PyResult<Self> {
        let balanced = SolverSettings::default();
        let iterations = iterations.unwrap_or(balanced.relax.iterations);
        let substeps = substeps.unwrap_or(balanced.substeps);
        let tolerance = tolerance.unwrap_or(balanced.relax.tolerance);
        let substep_length_fraction = substep_length_fraction.unwrap_or(balanced.substep_length_fraction);
        if !(substep_length_fraction.is_finite() && substep_length_fraction >= 0.0) {
            return Err(PyValueError::new_err(format!(
                "substep_length_fraction is {substep_length_fraction}; use 0 (off) or a positive fraction"
            )));
        }
        let subdivision_levels = subdivision_levels.unwrap_or(balanced.subdivision_levels);
        if subdivision_levels > MAX_SUBDIVISION_LEVELS {
            return Err(PyValueError::new_err(format!(
                "subdivision_levels is {subdivision_levels}; use 0 to {MAX_SUBDIVISION_LEVELS}"
            )));
        }
        let settings = SolverSettings {
            relax: RelaxSettings { iterations, tolerance },
            substeps,
            substep_length_fraction,
            subdivision_levels,
        };
        Ok(Self { inner: SharedScene::new(EngineScene::new(settings)?) })
    }

    /// The solver settings: (iterations, tolerance, substeps, substep_length_fraction,
    /// subdivision_levels).
    #[getter]
    fn settings(&self) -> PyResult<PresetTuple> {
        Ok(preset_tuple(self.inner.lock()?.settings()))
    }

    #[allow(clippy::too_many_arguments)]
    #[pyo3(signature = (name, face_vertex_counts, face_vertex_indices, num_points, elasticity, region_labels, region_radius_world, recovery_time_seconds, contact_mode, intersection_scale, left_handed, output_normals = true, max_depth_world = None, first_copy = None, subdivision = None))]
    fn add_mesh(
        &mut self,
        name: &str,
        face_vertex_counts: PyReadonlyArray1<'_, i32>,
        face_vertex_indices: PyReadonlyArray1<'_, i32>,
        num_points: usize,
        elasticity: PyReadonlyArray1<'_, f32>,
        region_labels: PyReadonlyArray1<'_, i32>,
        region_radius_world: f32,
        recovery_time_seconds: f32,
        contact_mode: &str,
        intersection_scale: f32,
        left_handed: bool,
        output_normals: bool,
        max_depth_world: Option<f32>,
        first_copy: Option<PyReadonlyArray1<'_, i32>>,
        subdivision: Option<SubdivisionArgs<'_>>,
    ) -> PyResult<usize> {
        let counts = slice_of(name, "faceVertexCounts", &face_vertex_counts)?;
        let indices = slice_of(name, "faceVertexIndices", &face_vertex_indices)?;
        crate::check_faces(name, counts, indices, num_points)?;
        let first: Option<Vec<u32>> = match &first_copy {
            Some(first) => {
                let first = slice_of(name, "first_copy", first)?;
                if first.len() != num_points || first.iter().any(|&f| f < 0) {
                    return Err(PyValueError::new_err(format!(
                        "{name}: first_copy needs {num_points} values >= 0 (coincident_points gives them)"
                    )));
                }
                Some(first.iter().map(|&f| f as u32).collect())
            }
            None => None,
        };
        let levels = self.inner.lock()?.settings().subdivision_levels;
        // The limit stencils, refined as many times as the scene's `subdivision_levels`.
        let stencils =
            match subdivision.as_ref().map(|args| subdivision_of(name, args)).transpose()?.flatten() {
                Some((scheme, boundary, tags)) => Some(LimitStencils::new(
                    name, counts, indices, num_points, scheme, boundary, &tags, levels,
                )?),
                None => None,
            };
        let params = ElasticParams {
            region_radius_world,
            recovery_time_seconds,
            contact_mode: self::contact_mode(name, contact_mode)?,
            intersection_scale,
        };
        let elasticity = slice_of(name, "elasticity", &elasticity)?;
        let region_labels = slice_of(name, "region labels", &region_labels)?;
        let weld = match (&stencils, &first) {
            (None, Some(first)) => Weld::from_first_copies(name, first)?,
            _ => None,
        };
        let mut mesh = match (stencils, weld) {
            (Some(stencils), _) => ElasticMesh::subdivided(
                name,
                stencils,
                first.as_deref(),
                elasticity,
                region_labels,
                params,
                left_handed,
            )?,
            (None, Some(weld)) => {
                let (counts, indices) = weld.weld_faces(counts, indices);
                let topology =
                    Topology::from_polygons(name, &counts, &indices, weld.num_vertices(), left_handed)?;
                ElasticMesh::welded(name, topology, weld, elasticity, region_labels, params)?
            }
            (None, None) => {
                let topology = Topology::from_polygons(name, counts, indices, num_points, left_handed)?;
                ElasticMesh::new(name, topology, elasticity.to_vec(), region_labels.to_vec(), params)?
            }
        };
        mesh.set_output_normals(output_normals);
        mesh.set_max_depth(max_depth_world)?;
        Ok(self.inner.lock()?.add_mesh(mesh))
    }

    fn add_sphere_collider(&mut self, name: &str, radius_local: f32) -> PyResult<usize> {
        self.add(name, ColliderShape::Sphere { radius_local })
    }

    fn add_cuboid_collider(&mut self, name: &str, half_extents_local: (f32, f32, f32)) -> PyResult<usize> {
        let (x, y, z) = half_extents_local;
        self.add(name, ColliderShape::Cuboid { half_extents_local: Vector::new(x, y, z) })
    }

    fn add_capsule_collider(
        &mut self,
        name: &str,
        radius_local: f32,
        half_height_local: f32,
        axis: &str,
    ) -> PyResult<usize> {
        let axis = Axis::parse(name, axis)?;
        self.add(name, ColliderShape::Capsule { radius_local, half_height_local, axis })
    }

    fn add_cylinder_collider(
        &mut self,
        name: &str,
        radius_local: f32,
        half_height_local: f32,
        axis: &str,
    ) -> PyResult<usize> {
        let axis = Axis::parse(name, axis)?;
        self.add(name, ColliderShape::Cylinder { radius_local, half_height_local, axis })
    }

    fn add_cone_collider(
        &mut self,
        name: &str,
        radius_local: f32,
        half_height_local: f32,
        axis: &str,
    ) -> PyResult<usize> {
        let axis = Axis::parse(name, axis)?;
        self.add(name, ColliderShape::Cone { radius_local, half_height_local, axis })
    }

    fn add_mesh_collider(
        &mut self,
        name: &str,
        face_vertex_counts: PyReadonlyArray1<'_, i32>,
        face_vertex_indices: PyReadonlyArray1<'_, i32>,
        num_points: usize,
        left_handed: bool,
    ) -> PyResult<usize> {
        let topology = Topology::from_polygons(
            name,
            slice_of(name, "faceVertexCounts", &face_vertex_counts)?,
            slice_of(name, "faceVertexIndices", &face_vertex_indices)?,
            num_points,
            left_handed,
        )?;
        self.add(name, ColliderShape::Mesh { num_points, triangles: topology.triangles })
    }

    fn add_body_collider(&mut self, mesh: usize) -> PyResult<usize> {
        Ok(self.inner.lock()?.add_body_collider(mesh)?)
    }

    #[allow(clippy::too_many_arguments)]
    fn set_mesh_color(
        &mut self,
        mesh: usize,
        contact_radius_world: f32,
        surround_radius_world: f32,
        peak_depth_world: f32,
        hold_seconds: f32,
        fade_seconds: f32,
        return_seconds: f32,
    ) -> PyResult<()> {
        let params = ColorParams {
            contact_radius_world,
            surround_radius_world,
            peak_depth_world,
            hold_seconds,
            fade_seconds,
            return_seconds,
        };
        Ok(self.inner.lock()?.set_mesh_color(mesh, params)?)
    }

    fn exclude_pair(&mut self, mesh: usize, collider: usize) -> PyResult<()> {
        Ok(self.inner.lock()?.exclude_pair(mesh, collider)?)
    }

    /// Advance one frame on this thread (the GIL released), after any step started by
    /// `step_async` that has not finished.
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        dt_seconds: f32,
        mesh_points_world: Vec<PyReadonlyArray2<'py, f32>>,
        collider_to_world: PyReadonlyArray3<'py, f64>,
        collider_points_local: Vec<Option<PyReadonlyArray2<'py, f32>>>,
    ) -> PyResult<Vec<MeshStep>> {
        if self.inner.busy() {
            // After the steps queued on the engine thread, so that steps run in order.
            return self
                .step_async(py, dt_seconds, mesh_points_world, collider_to_world, collider_points_local)?
                .wait(py);
        }
        let meshes = mesh_views(&mesh_points_world)?;
        let poses = poses_from(&collider_to_world)?;
        let collider_points = collider_points_from(&collider_points_local)?;
        let mut scene = self.inner.lock()?;
        let scene = &mut *scene;
        let steps = detached(py, || scene.step(dt_seconds, &meshes, &poses, &collider_points))?;
        mesh_steps(py, steps, owned_arrays(py, &mesh_points_world))
    }

    /// Start advancing one frame on the engine's own thread and return at once; `wait()` on
    /// the handle gives what `step` would. Steps run in the order they were started, and
    /// every other call on the scene waits for the step in flight.
    fn step_async<'py>(
        &mut self,
        py: Python<'py>,
        dt_seconds: f32,
        mesh_points_world: Vec<PyReadonlyArray2<'py, f32>>,
        collider_to_world: PyReadonlyArray3<'py, f64>,
        collider_points_local: Vec<Option<PyReadonlyArray2<'py, f32>>>,
    ) -> PyResult<PendingStep> {
        let inputs = StepInputs {
            dt_seconds,
            mesh_points_world: mesh_views(&mesh_points_world)?.into_iter().map(<[Point]>::to_vec).collect(),
            collider_to_world: poses_from(&collider_to_world)?,
            collider_points_local: collider_points_from(&collider_points_local)?,
        };
        let outcome = self.inner.start(inputs)?;
        let inputs = owned_arrays(py, &mesh_points_world);
        Ok(PendingStep { outcome: std::sync::Mutex::new(Some(outcome)), inputs })
    }

    /// Area-weighted unit vertex normals (N, 3) of mesh `mesh` at `points_world` (N, 3).
    fn vertex_normals<'py>(
        &self,
        py: Python<'py>,
        mesh: usize,
        points_world: PyReadonlyArray2<'py, f32>,
    ) -> PyResult<Bound<'py, PyArray2<f32>>> {
        let scene = self.inner.lock()?;
        let m = scene.meshes().get(mesh).ok_or_else(|| PyValueError::new_err(format!("no mesh {mesh}")))?;
        let points = points_view("points_world", &points_world)?;
        if points.len() != m.num_points() {
            return Err(PyValueError::new_err(format!(
                "{}: points_world has {} points, expected {}",
                m.name,
                points.len(),
                m.num_points()
            )));
        }
        let normals = py.detach(|| m.input_vertex_normals(points))?;
        vectors_to_numpy(py, &normals)
    }
}

impl Scene {
    fn add(&mut self, name: &str, shape: ColliderShape) -> PyResult<usize> {
        Ok(self.inner.lock()?.add_collider(Collider::new(name, shape)?))
    }
}

/// One preset as Python sees it: (iterations, tolerance, substeps, substep_length_fraction,
/// subdivision_levels).
type PresetTuple = (u32, f32, u32, f32, u32);

fn preset_tuple(s: &SolverSettings) -> PresetTuple {
    (s.relax.iterations, s.relax.tolerance, s.substeps, s.substep_length_fraction, s.subdivision_levels)
}

/// The quality presets, by name.
#[pyfunction]
fn quality_presets() -> Vec<(&'static str, PresetTuple)> {
    PRESETS.iter().map(|(name, s)| (*name, preset_tuple(s))).collect()
}

#[pymodule]
fn _engine(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("MAX_INTERSECTION_SCALE", MAX_INTERSECTION_SCALE)?;
    m.add("MAX_SECONDS", MAX_SECONDS)?;
    m.add("MAX_COORDINATE", MAX_COORDINATE)?;
    m.add("SkinTouchError", py.get_type::<SkinTouchError>())?;
    m.add("StageError", py.get_type::<StageError>())?;
    m.add("SchemaError", py.get_type::<SchemaError>())?;
    m.add("GeometryError", py.get_type::<GeometryError>())?;
    m.add("TextureError", py.get_type::<TextureError>())?;
    m.add("OutputError", py.get_type::<OutputError>())?;
    m.add("InternalError", py.get_type::<InternalError>())?;
    m.add_function(wrap_pyfunction!(sample_texture_bilinear, m)?)?;
    m.add_function(wrap_pyfunction!(turn_normals, m)?)?;
    m.add_function(wrap_pyfunction!(transform_points, m)?)?;
    m.add_function(wrap_pyfunction!(quality_presets, m)?)?;
    m.add_function(wrap_pyfunction!(sample_texture_rgb_bilinear, m)?)?;
    m.add_function(wrap_pyfunction!(check_faces, m)?)?;
    m.add_function(wrap_pyfunction!(check_winding, m)?)?;
    m.add_function(wrap_pyfunction!(coincident_points, m)?)?;
    m.add("WELD_SHARE", crate::WELD_SHARE)?;
    m.add_class::<Scene>()?;
    m.add_class::<MeshStep>()?;
    m.add_class::<PendingStep>()?;
    Ok(())
}
