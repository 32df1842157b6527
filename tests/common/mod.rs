//! Meshes shared by the engine's integration tests (`engine.rs`, `properties.rs`, ...).

#![allow(dead_code)] // each test crate uses some of them

use _engine::math::{Point, Real, Vector};
use _engine::Topology;

/// A flat n x n sheet in the XZ plane, spacing `h`, centred on the origin, normal +Y.
pub fn sheet(n: usize, h: Real) -> (Topology, Vec<Point>) {
    let offset = (n - 1) as Real * h / 2.0;
    let points: Vec<Point> = (0..n * n)
        .map(|k| Point::new((k % n) as Real * h - offset, 0.0, (k / n) as Real * h - offset))
        .collect();
    let mut triangles = Vec::new();
    for j in 0..n - 1 {
        for i in 0..n - 1 {
            let a = (j * n + i) as u32;
            let (b, c, d) = (a + 1, a + n as u32, a + n as u32 + 1);
            triangles.push([a, c, b]);
            triangles.push([b, c, d]);
        }
    }
    (Topology::from_triangles(points.len(), triangles), points)
}

/// A closed UV ellipsoid (`rings` latitude bands, `segments` around, one point at each pole
/// on ±Y) with semi-axes `radii` about `centre`, outward normals.
pub fn ellipsoid(rings: usize, segments: usize, radii: Vector, centre: Point) -> (Topology, Vec<Point>) {
    let mut points = vec![centre + Vector::new(0.0, radii.y, 0.0)];
    for r in 1..rings {
        let theta = std::f32::consts::PI * r as Real / rings as Real;
        for s in 0..segments {
            let phi = 2.0 * std::f32::consts::PI * s as Real / segments as Real;
            let d = Vector::new(theta.sin() * phi.cos(), theta.cos(), theta.sin() * phi.sin());
            points.push(centre + d.component_mul(&radii));
        }
    }
    points.push(centre - Vector::new(0.0, radii.y, 0.0));
    let ring = |r: usize, s: usize| (1 + (r - 1) * segments + s % segments) as u32;
    let bottom = points.len() as u32 - 1;
    let mut triangles = Vec::new();
    for s in 0..segments {
        triangles.push([0, ring(1, s + 1), ring(1, s)]);
        triangles.push([bottom, ring(rings - 1, s), ring(rings - 1, s + 1)]);
        for r in 1..rings - 1 {
            let (a, b, c, d) = (ring(r, s), ring(r, s + 1), ring(r + 1, s), ring(r + 1, s + 1));
            triangles.push([a, b, d]);
            triangles.push([a, d, c]);
        }
    }
    (Topology::from_triangles(points.len(), triangles), points)
}

/// The least work at which the engine's parallel loops are split across threads, for the
/// tests that compare one thread with two: the engine's own thresholds ([`_engine::parallel`]);
/// a test that says a loop split asserts its count reaches [`par::split_min_len`] or
/// [`par::split_chunks`].
pub mod par {
    use _engine::math::{Real, Vector};
    use _engine::MeshStep;

    /// The `with_min_len` of the loops over a substep's candidates (contacts, edge contacts,
    /// peaks, the thickness probe), over its region (the solved, visited and held vertices),
    /// and over a frame's recovering and changed-normal vertices.
    pub const MIN_SPARSE: usize = _engine::parallel::PAR_MIN_SPARSE;
    /// A spring system (`src/springs.rs`, `Component::solve`) with fewer members than this is
    /// solved on one thread.
    pub const MIN_LEN: usize = _engine::parallel::PAR_MIN_LEN;
    /// The parallel conjugate gradients' chunks (and the `with_min_len` of their residual).
    pub const DOT_CHUNK: usize = _engine::parallel::DOT_CHUNK;
    /// `par_edge_reach`'s `with_min_len`, over a mesh's points.
    pub const EDGE_REACH_MIN_LEN: usize = _engine::parallel::EDGE_REACH_MIN_LEN;
    /// The frame's pass over a mesh's points (sanity, cull, motion) and building a `Topology`
    /// work in chunks of this many points.
    pub const SCAN_CHUNK: usize = max(_engine::parallel::SCAN_CHUNK, _engine::parallel::TOPOLOGY_BLOCK);

    /// The fewest items a `with_min_len(min)` loop splits at: two pieces of `min`.
    pub const fn split_min_len(min: usize) -> usize {
        2 * min
    }

    /// The fewest items a loop over `par_chunks(chunk)` splits at: two chunks.
    pub const fn split_chunks(chunk: usize) -> usize {
        chunk + 1
    }

    /// The fewest points for which every loop over a mesh's points splits.
    pub const SPLIT_POINTS: usize = max(split_chunks(SCAN_CHUNK), split_min_len(EDGE_REACH_MIN_LEN));
    /// The fewest members of a spring system for which its conjugate gradients run in
    /// parallel and every one of their loops splits.
    pub const SPLIT_MEMBERS: usize = max(MIN_LEN, max(split_chunks(DOT_CHUNK), split_min_len(DOT_CHUNK)));
    /// The fewest vertices for which the loops over candidates, regions and recovering
    /// vertices split.
    pub const SPLIT_SPARSE: usize = split_min_len(MIN_SPARSE);

    const fn max(a: usize, b: usize) -> usize {
        if a > b {
            a
        } else {
            b
        }
    }

    /// Asserts that `count` (what `what` counts) splits a loop that splits at `at`.
    pub fn assert_splits(what: &str, count: usize, at: usize) {
        assert!(
            count >= at,
            "{what} is {count}: the loop over it splits from {at}, so two threads are not tested"
        );
    }

    /// Asserts that two runs of the same frames gave the same bits: every field of every step.
    pub fn assert_same_bits(one: &[MeshStep], two: &[MeshStep]) {
        assert_eq!(one.len(), two.len(), "frames");
        let bits = |v: &[Vector]| -> Vec<[u32; 3]> {
            v.iter().map(|d| [d.x, d.y, d.z].map(Real::to_bits)).collect()
        };
        for (f, (a, b)) in one.iter().zip(two).enumerate() {
            assert_eq!(a.displaced_vertices, b.displaced_vertices, "frame {f}: displaced vertices");
            assert_eq!(bits(&a.displacement_world), bits(&b.displacement_world), "frame {f}: displacements");
            assert_eq!(a.normal_vertices, b.normal_vertices, "frame {f}: normal vertices");
            assert_eq!(bits(&a.normals_world), bits(&b.normals_world), "frame {f}: normals");
            assert_eq!(
                bits(&a.input_normals_world),
                bits(&b.input_normals_world),
                "frame {f}: input normals"
            );
            let color = |s: &MeshStep| {
                s.color.as_ref().map(|c| {
                    (c.vertices.clone(), c.weights.iter().map(|w| w.map(Real::to_bits)).collect::<Vec<_>>())
                })
            };
            assert_eq!(color(a), color(b), "frame {f}: colour");
            let counts = |s: &MeshStep| {
                (
                    s.contact_vertex_count,
                    s.candidate_count,
                    s.thickness_capped_count,
                    s.iterations,
                    s.substeps,
                )
            };
            assert_eq!(counts(a), counts(b), "frame {f}: counts");
            let worst = |s: &MeshStep| {
                [s.max_depth_world, s.max_residual_penetration_world, s.max_displacement_world]
                    .map(Real::to_bits)
            };
            assert_eq!(worst(a), worst(b), "frame {f}: max depth, residual, displacement");
        }
    }
}
