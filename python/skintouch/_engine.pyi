"""Type stubs for the Rust engine (``src/python/``). Arrays are numpy, C-contiguous.

Matrices use USD's row-vector convention (translation in the last row), exactly as
``numpy.asarray(Gf.Matrix4d)`` gives them: a point p maps to ``[p, 1] @ M``.
"""

from typing import final

import numpy as np
from numpy.typing import NDArray
from typing_extensions import Self

__all__ = [
    "MAX_COORDINATE",
    "MAX_INTERSECTION_SCALE",
    "MAX_SECONDS",
    "WELD_SHARE",
    "GeometryError",
    "InternalError",
    "MeshStep",
    "OutputError",
    "PendingStep",
    "Scene",
    "SchemaError",
    "SkinTouchError",
    "StageError",
    "TextureError",
    "__version__",
    "check_faces",
    "check_winding",
    "coincident_points",
    "quality_presets",
    "sample_texture_bilinear",
    "sample_texture_rgb_bilinear",
    "transform_points",
    "turn_normals",
]

__version__: str
MAX_INTERSECTION_SCALE: float  # the largest skintouch:intersectionScale the engine accepts
MAX_SECONDS: float  # the longest recovery, hold, fade or return time the engine accepts, seconds
MAX_COORDINATE: float  # the largest coordinate or length the engine accepts, stage units
WELD_SHARE: float  # points closer than this share of the mesh's box diagonal are copies

class SkinTouchError(Exception): ...
class StageError(SkinTouchError): ...
class SchemaError(SkinTouchError): ...
class GeometryError(SkinTouchError): ...
class TextureError(SkinTouchError): ...
class OutputError(SkinTouchError): ...
class InternalError(SkinTouchError): ...

def coincident_points(
    name: str, rest_points: NDArray[np.float32], keys: NDArray[np.int32] | None = None
) -> NDArray[np.int32]:
    """For each of ``rest_points`` (N, 3) the first point it coincides with (itself if none
    before it): within :data:`WELD_SHARE` of the points' bounding-box diagonal, and with the
    same ``keys`` (N,) entry when given. Pass it to ``Scene.add_mesh(first_copy=...)``."""

_TextureInfo = tuple[tuple[int, int], str]
"""What the decoder says of a texture file: ``(width, height)`` in texels and its colour space,
``"linear"`` (a floating-point image: EXR, float TIFF) or ``"sRGB"`` (8- and 16-bit)."""

def sample_texture_bilinear(
    path: str, uv: NDArray[np.float32]
) -> tuple[NDArray[np.float32], _TextureInfo]:
    """Grey value (Rec. 709 luma of RGB, alpha ignored) in [0, 1] at each UV, shape (M,), and
    the file's :data:`_TextureInfo`.

    ``uv`` has shape (M, 2); (0, 0) is the image's bottom-left corner (USD ``st``).
    Bilinear, clamped to the edge. Raises TextureError naming ``path``.
    """

def sample_texture_rgb_bilinear(
    path: str, uv: NDArray[np.float32]
) -> tuple[NDArray[np.float32], _TextureInfo]:
    """RGB in [0, 1] (the stored values, alpha ignored) at each UV, shape (M, 3), and the
    file's :data:`_TextureInfo`; bilinear, clamped to the edge, (0, 0) = bottom-left. Raises
    TextureError naming ``path``."""

def check_faces(
    name: str,
    face_vertex_counts: NDArray[np.int32],
    face_vertex_indices: NDArray[np.int32],
    num_points: int,
) -> None:
    """Check a mesh's USD faces as the engine uses them: at least 3 vertices each, the counts
    summing to the number of indices, indices in [0, num_points). Raises GeometryError naming
    ``name``, the attribute and the fix."""

def check_winding(
    name: str,
    face_vertex_counts: NDArray[np.int32],
    face_vertex_indices: NDArray[np.int32],
    points: NDArray[np.float32],
    left_handed: bool,
) -> int:
    """The number of edges shared by faces wound the same way round (0: consistent), at
    ``points`` (N, 3). Raises GeometryError for a closed mesh whose faces wind inward for its
    orientation, and as :func:`check_faces` does."""

def turn_normals(
    normals: NDArray[np.float32],
    from_normals: NDArray[np.float32],
    to_normals: NDArray[np.float32],
) -> NDArray[np.float32]:
    """Turn each normal (N, 3) by the rotation taking ``from_normals[i]`` to ``to_normals[i]``
    (unchanged, bit for bit, where the two are equal)."""

def transform_points(
    points: NDArray[np.float32], matrix: NDArray[np.float64]
) -> NDArray[np.float32]:
    """``[p, 1] @ matrix`` for each row of ``points`` (N, 3) by a row-vector ``matrix`` (4, 4),
    in float64, rounded once to float32."""

def quality_presets() -> list[tuple[str, tuple[int, float, int, float, int]]]:
    """The quality presets: (name, (iterations, tolerance, substeps, substep_length_fraction,
    subdivision_levels))."""

@final
class PendingStep:
    """A step started by :meth:`Scene.step_async`."""

    def wait(self) -> list[MeshStep]:
        """Wait for the step (the GIL released) and return what :meth:`Scene.step` would:
        its results, or its error. Once: a second call raises RuntimeError."""

@final
class MeshStep:
    """One elastic mesh's result for one frame, sparse: every vertex not listed equals the
    input. ``points_world`` and ``blend_weights`` compose the full arrays on demand."""

    displaced_vertices: NDArray[np.uint32]  # (M,) ascending: the vertices the dent moves
    displacement_world: NDArray[np.float32]  # (M, 3): their displacement from the input
    normal_vertices: NDArray[np.uint32]  # (K,) ascending: vertices whose normal the dent changes
    normals_world: NDArray[np.float32]  # (K, 3): unit vertex normals of the dented points there
    input_normals_world: NDArray[np.float32]  # (K, 3): the same, of the input points
    contact_vertex_count: int  # vertices inside a collider this frame (most in one substep)
    candidate_count: int  # vertices that passed the bounding-box cull this frame
    thickness_capped_count: int  # dents (also between substeps) held at half the thickness
    max_depth_world: float  # deepest penetration of the input points, stage units
    max_residual_penetration_world: float  # deepest soft vertex left inside, after relaxation
    max_displacement_world: float  # largest |displacement| this frame
    iterations: int  # relaxation sweeps run (summed over substeps)
    moved: bool  # any vertex differs from the input
    colored: bool  # any vertex is not pure base
    colored_vertices: NDArray[np.uint32] | None  # (C,) ascending: not pure base; None: no colour
    colored_weights: NDArray[np.float32] | None  # (C, 3): their (base, contact, surround)
    substeps: int  # substeps this frame took (more than the setting for fast colliders)
    @property
    def points_world(self) -> NDArray[np.float32]:
        """(N, 3): the input points plus the displacement, world space."""
    @property
    def blend_weights(self) -> NDArray[np.float32] | None:
        """(N, 3) (base, contact, surround) for every vertex; None without colour."""

@final
class Scene:
    """One shot: elastic meshes, colliders, and the state carried from frame to frame."""

    def __new__(
        cls,
        iterations: int | None = None,
        substeps: int | None = None,
        tolerance: float | None = None,
        substep_length_fraction: float | None = None,
        subdivision_levels: int | None = None,
    ) -> Self:
        """Each setting not given is the ``balanced`` preset's. ``iterations``:
        conjugate-gradient iterations per (sub)step at most; ``substeps``
        per frame at least; ``tolerance``: stop once the preconditioned residual is below this
        fraction of the largest contact displacement; ``substep_length_fraction``: add
        substeps so that no collider moves more than this fraction of the smallest region
        radius in one (0: off); ``subdivision_levels`` (0 or 1): refinements of a subdivision
        surface's cage for the samples contact is solved at."""
    @property
    def settings(self) -> tuple[int, float, int, float, int]:
        """(iterations, tolerance, substeps, substep_length_fraction, subdivision_levels)."""
    def add_mesh(
        self,
        name: str,
        face_vertex_counts: NDArray[np.int32],
        face_vertex_indices: NDArray[np.int32],
        num_points: int,
        elasticity: NDArray[np.float32],
        region_labels: NDArray[np.int32],
        region_radius_world: float,
        recovery_time_seconds: float,
        contact_mode: str,
        intersection_scale: float,
        left_handed: bool,
        output_normals: bool = True,
        max_depth_world: float | None = None,
        first_copy: NDArray[np.int32] | None = None,
        subdivision: tuple[
            str,
            str,
            NDArray[np.int32],
            NDArray[np.int32],
            NDArray[np.float32],
            NDArray[np.int32],
            NDArray[np.float32],
        ]
        | None = None,
    ) -> int:
        """Add an elastic mesh; returns its index. Polygons are fan-triangulated.
        ``first_copy`` (N,) (:func:`coincident_points`): the copies of a point are one engine
        vertex (their elasticity the mean, their label the lowest); each step's lists name
        every copy, with the same displacement, normals and colour. ``subdivision``: (scheme,
        interpolateBoundary, creaseIndices, creaseLengths, creaseSharpnesses, cornerIndices,
        cornerSharpnesses) as USD names them: a ``catmullClark`` or ``loop`` mesh is stepped
        on samples of its limit surface (the limit points of the cage refined
        ``subdivision_levels`` times) and each step's
        displacement is the cage displacement that puts them where the dent wants them
        (``none`` and ``bilinear``: the cage).
        ``output_normals``: each step lists the normals the dent changes (off saves their cost
        when the input authors no normals). ``max_depth_world``: cap every dent at this depth
        (``skintouch:maxDepth``); the skin then stays inside a deeper collider, reported as
        residual penetration.

        ``region_labels`` (N,): the spread from a contact vertex stays among vertices with
        its label (all zeros for ``geodesic``; dominant joint for ``joint``; subset for
        ``subset``).
        """
    def add_sphere_collider(self, name: str, radius_local: float) -> int: ...
    def add_cuboid_collider(
        self, name: str, half_extents_local: tuple[float, float, float]
    ) -> int: ...
    def add_capsule_collider(
        self, name: str, radius_local: float, half_height_local: float, axis: str
    ) -> int:
        """``half_height_local`` is half the cylinder part (USD ``height`` / 2)."""
    def add_cylinder_collider(
        self, name: str, radius_local: float, half_height_local: float, axis: str
    ) -> int: ...
    def add_cone_collider(
        self, name: str, radius_local: float, half_height_local: float, axis: str
    ) -> int: ...
    def add_mesh_collider(
        self,
        name: str,
        face_vertex_counts: NDArray[np.int32],
        face_vertex_indices: NDArray[np.int32],
        num_points: int,
        left_handed: bool,
    ) -> int:
        """A closed triangle mesh; its points come with every step (collider-local)."""
    def add_body_collider(self, mesh: int) -> int:
        """Mesh ``mesh``'s input surface as a collider with its elasticity (two elastic
        bodies): contacts with it are shared by K_i / (K_i + K_j). It follows the mesh's
        input (pass the identity and None for it to :meth:`step`) and never touches its own
        mesh."""
    def set_mesh_color(
        self,
        mesh: int,
        contact_radius_world: float,
        surround_radius_world: float,
        peak_depth_world: float,
        hold_seconds: float,
        fade_seconds: float,
        return_seconds: float,
    ) -> None:
        """Turn on the colour change (SkinTouchColorAPI) for mesh ``mesh``."""
    def exclude_pair(self, mesh: int, collider: int) -> None:
        """This collider never touches this mesh (PhysicsFilteredPairsAPI, self)."""
    def step(
        self,
        dt_seconds: float,
        mesh_points_world: list[NDArray[np.float32]],
        collider_to_world: NDArray[np.float64],
        collider_points_local: list[NDArray[np.float32] | None],
    ) -> list[MeshStep]:
        """Advance one frame. ``collider_to_world`` has shape (C, 4, 4);
        ``collider_points_local[c]`` is given for mesh colliders, None for primitives and
        body colliders.
        The first step has no previous frame: motion is taken as zero.
        Releases the GIL; raises KeyboardInterrupt on Ctrl-C. Runs after the steps started
        by :meth:`step_async` that have not finished.
        """
    def step_async(
        self,
        dt_seconds: float,
        mesh_points_world: list[NDArray[np.float32]],
        collider_to_world: NDArray[np.float64],
        collider_points_local: list[NDArray[np.float32] | None],
    ) -> PendingStep:
        """Start :meth:`step` on the engine's own thread (which never takes the GIL) and
        return at once; :meth:`PendingStep.wait` gives its result. Steps run in the order
        they were started; every other call on the scene waits for the step in flight. As
        with :meth:`step`, the results' ``points_world`` is composed from the mesh arrays
        given here: leave them unchanged."""
    def vertex_normals(self, mesh: int, points_world: NDArray[np.float32]) -> NDArray[np.float32]:
        """Area-weighted unit vertex normals (N, 3) of mesh ``mesh`` at ``points_world`` (on
        engine vertices: the copies of a welded point get the same normal)."""
