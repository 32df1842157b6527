//! A mesh's USD faces (`faceVertexCounts`, `faceVertexIndices`) checked once, here, for
//! everything that reads them: [`Topology::from_polygons`](crate::Topology::from_polygons)
//! relies on [`check_faces`], and the Python stage reader calls both checks (through the
//! bindings) when it opens a shot, so `skintouch check` reports what the engine would.
//!
//! [`check_winding`] is the orientation check. Every contact pushes skin along its inverse
//! normal, so a closed mesh whose faces wind inward (its normals point in) would be pushed the
//! wrong way everywhere: an error. Faces wound against their neighbours (an edge both faces
//! run the same way round) are counted, for a warning: skin there can be pushed the wrong way.

use crate::error::{Error, Result};
use crate::math::Point;

/// `face_vertex_counts` and `face_vertex_indices` describe faces of at least three vertices
/// whose indices are points of a mesh of `num_points`; errors name the mesh (`name`), the
/// attribute and how to fix it.
pub fn check_faces(
    name: &str,
    face_vertex_counts: &[i32],
    face_vertex_indices: &[i32],
    num_points: usize,
) -> Result<()> {
    if num_points == 0 || face_vertex_counts.is_empty() {
        return Err(Error::geometry(
            name,
            format!(
                "the mesh is empty ({num_points} points, {} faces); author points, faceVertexCounts \
                 and faceVertexIndices",
                face_vertex_counts.len()
            ),
        ));
    }
    let total: i64 = face_vertex_counts.iter().map(|&c| i64::from(c)).sum();
    let smallest = face_vertex_counts.iter().copied().min().unwrap_or(0);
    if smallest < 3 || total != face_vertex_indices.len() as i64 {
        return Err(Error::geometry(
            name,
            format!(
                "faceVertexCounts (sum {total}, smallest {smallest}) does not match faceVertexIndices \
                 ({} entries); every face needs at least 3 vertices and the counts must sum to the \
                 number of indices",
                face_vertex_indices.len()
            ),
        ));
    }
    let (low, high) =
        face_vertex_indices.iter().fold((i32::MAX, i32::MIN), |(low, high), &i| (low.min(i), high.max(i)));
    if low < 0 || high as i64 >= num_points as i64 {
        return Err(Error::geometry(
            name,
            format!(
                "faceVertexIndices has values in [{low}, {high}] but the mesh has {num_points} points; \
                 indices must be in [0, {}]",
                num_points - 1
            ),
        ));
    }
    Ok(())
}

/// The winding of faces that passed [`check_faces`], at `points` (one per point; the rest
/// pose): how many edges are shared by faces wound the same way round (flipped against their
/// neighbours; 0 for a consistently wound mesh), or an error for a closed, consistently wound
/// mesh whose faces wind inward for its orientation (`left_handed`: `leftHanded`).
pub fn check_winding(
    name: &str,
    face_vertex_counts: &[i32],
    face_vertex_indices: &[i32],
    points: &[Point],
    left_handed: bool,
) -> Result<usize> {
    let n = points.len() as u64;
    // Each face's directed edges: a corner to the next one round the face.
    let mut directed: Vec<u64> = Vec::with_capacity(face_vertex_indices.len());
    let mut start = 0usize;
    for &count in face_vertex_counts {
        let face = &face_vertex_indices[start..start + count as usize];
        for (k, &a) in face.iter().enumerate() {
            let b = face[(k + 1) % face.len()];
            directed.push(a as u64 * n + b as u64);
        }
        start += count as usize;
    }
    directed.sort_unstable();
    let mut against = 0;
    let mut unique: Vec<u64> = Vec::with_capacity(directed.len());
    for run in directed.chunk_by(|a, b| a == b) {
        against += usize::from(run.len() > 1);
        unique.push(run[0]);
    }
    if against > 0 {
        return Ok(against);
    }
    // Closed: every edge is run once each way.
    let mut undirected: Vec<u64> = unique
        .iter()
        .map(|&e| {
            let (a, b) = (e / n, e % n);
            a.min(b) * n + a.max(b)
        })
        .collect();
    undirected.sort_unstable();
    if !undirected.chunk_by(|a, b| a == b).all(|run| run.len() == 2) {
        return Ok(0); // open: no inside to check
    }
    // Six times the signed volume the faces enclose (fans from each face's first corner), f64.
    let point = |i: i32| points[i as usize].cast::<f64>().coords;
    let mut volume = 0.0f64;
    let mut start = 0usize;
    for &count in face_vertex_counts {
        let face = &face_vertex_indices[start..start + count as usize];
        let a = point(face[0]);
        for k in 1..face.len() - 1 {
            volume += a.dot(&point(face[k]).cross(&point(face[k + 1])));
        }
        start += count as usize;
    }
    if left_handed {
        volume = -volume;
    }
    if volume < 0.0 {
        let (orientation, other) =
            if left_handed { ("leftHanded", "rightHanded") } else { ("rightHanded", "leftHanded") };
        return Err(Error::geometry(
            name,
            format!(
                "it is closed but its faces wind inward for orientation = \"{orientation}\" (its normals \
                 point in, so contacts would push it the wrong way); set orientation to \"{other}\" or \
                 reverse its faces"
            ),
        ));
    }
    Ok(0)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A unit cube's six quads, wound outward for a right-handed mesh.
    fn cube() -> (Vec<i32>, Vec<i32>, Vec<Point>) {
        let points = (0..8)
            .map(|i| Point::new((i & 1) as f32, ((i >> 1) & 1) as f32, ((i >> 2) & 1) as f32))
            .collect();
        let faces = [[0, 2, 3, 1], [4, 5, 7, 6], [0, 1, 5, 4], [2, 6, 7, 3], [0, 4, 6, 2], [1, 3, 7, 5]];
        (vec![4; 6], faces.concat(), points)
    }

    #[test]
    fn a_cube_wound_outward_passes_and_inward_fails_for_its_orientation() {
        let (counts, indices, points) = cube();
        check_faces("/Cube", &counts, &indices, points.len()).unwrap();
        assert_eq!(check_winding("/Cube", &counts, &indices, &points, false).unwrap(), 0);
        let error = check_winding("/Cube", &counts, &indices, &points, true).unwrap_err().to_string();
        assert!(error.starts_with("/Cube: it is closed but its faces wind inward"), "{error}");
        assert!(error.contains("orientation = \"leftHanded\""), "{error}");
        let reversed: Vec<i32> = indices.chunks(4).flat_map(|f| f.iter().rev().copied()).collect();
        assert!(check_winding("/Cube", &counts, &reversed, &points, false).is_err());
        assert_eq!(check_winding("/Cube", &counts, &reversed, &points, true).unwrap(), 0);
    }

    #[test]
    fn a_flipped_face_counts_its_edges_and_an_open_mesh_has_no_inside() {
        let (counts, mut indices, points) = cube();
        indices[..4].reverse();
        assert_eq!(check_winding("/Cube", &counts, &indices, &points, false).unwrap(), 4);
        let (counts, indices, points) = cube();
        assert_eq!(check_winding("/Open", &counts[1..], &indices[4..], &points, true).unwrap(), 0);
    }

    #[test]
    fn bad_faces_name_the_attribute_and_the_fix() {
        let message = |counts: &[i32], indices: &[i32], n: usize| {
            check_faces("/M", counts, indices, n).unwrap_err().to_string()
        };
        assert!(message(&[], &[], 3).contains("the mesh is empty (3 points, 0 faces)"));
        assert!(message(&[3], &[0, 1, 2], 0).contains("the mesh is empty (0 points, 1 faces)"));
        assert!(message(&[2], &[0, 1], 3).contains("(sum 2, smallest 2) does not match"));
        assert!(message(&[3], &[0, 1], 3).contains("faceVertexIndices (2 entries)"));
        assert!(message(&[3], &[0, 1, 3], 3).contains("values in [0, 3] but the mesh has 3 points"));
        assert!(message(&[3], &[-1, 1, 2], 3).contains("indices must be in [0, 2]"));
    }
}
