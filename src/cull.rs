//! The per-frame cull: one parallel pass over a mesh's points that checks they are sane,
//! finds the candidates (the vertices whose path over the frame can meet the box a collider
//! sweeps, [`crate::collider::Collider::swept_aabb_world`]) and whether, and how far, the
//! points moved.
//!
//! Only the candidates are tested against the exact shapes; a frame with no candidate, no
//! recovery and no colour memory does nothing more for that mesh (`scene.rs`). The pass works
//! in fixed chunks, so its result does not depend on the thread count, and tests blocks of 64
//! points as one box first: most blocks of a large skin are far from every collider.

use rayon::prelude::*;

use crate::math::{is_sane_point, Point, Real, MAX_COORDINATE};

/// The points one thread scans at a time (fixed, so the result does not depend on the
/// thread count).
pub const SCAN_CHUNK: usize = 16384;

/// A collider's box for the cull (world min/max), and the length above which a vertex's
/// edges are tested against it (edge_contact.rs): such a vertex is a candidate within its
/// edge reach of the box.
pub(crate) struct ScanBox {
    pub(crate) lo: Point,
    pub(crate) hi: Point,
    pub(crate) edges_longer_than: Real,
}

/// What one pass over a mesh's points this frame found.
pub(crate) struct FrameScan {
    /// The vertices whose path over the frame (from `from`, or only `to` on the first frame)
    /// can meet one of the boxes: the only ones tested against exact shapes. Ascending.
    pub(crate) candidates: Vec<u32>,
    /// Whether any point differs from the previous frame's.
    pub(crate) moved: bool,
    /// The farthest a point moved since the previous frame (only measured when asked).
    pub(crate) max_motion_world: Real,
    /// The first point that is not finite or too large, if any.
    pub(crate) first_bad: Option<usize>,
}

/// Sanity, cull (against `boxes`, each grown by a vertex's `edge_reach` where its edges are
/// tested against that collider) and motion of one mesh's points, in one parallel pass (fixed
/// chunks, so the result does not depend on the thread count); with `measure_motion`, also how
/// far its points moved.
pub(crate) fn par_scan(
    from: Option<&[Point]>,
    to: &[Point],
    boxes: &[ScanBox],
    edge_reach: &[Real],
    measure_motion: bool,
) -> FrameScan {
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
        .par_chunks(SCAN_CHUNK)
        .enumerate()
        .map(|(k, chunk)| {
            let start = k * SCAN_CHUNK;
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
