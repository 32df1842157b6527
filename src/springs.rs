//! Spring relaxation over a contact region (paper 3.2, eq. 3).
//!
//! Each region vertex is joined to its mesh neighbours by springs whose natural length (and
//! direction) is the edge of the input animation at this frame, so a spring's force is
//! `(d_j - d_i)` for displacements `d`, scaled by `K_i D_i` as in eq. 3. Against it acts the
//! restoring force towards the input shape. Written as a screening length `ℓ_i = K_i D_i R`
//! (`R` = region radius), the equilibrium of one vertex is
//!
//! ```text
//! d_i = ω_i · mean_j d_j,   ω_i = 4ℓ_i² / (4ℓ_i² + h_i²)
//! ```
//!
//! with `h_i` the mean edge length at `i`: a discrete screened Laplace equation whose response
//! does not depend on the mesh resolution. `K = 0` or `D = 0` gives `ω = 0` (the vertex stays on
//! the input), contact vertices are held at their contact displacement, and vertices outside the
//! region are held at zero.
//!
//! Multiplied by `deg_i / ω_i` the equations are symmetric and diagonally dominant (ω ≤ 1), so
//! they are solved by conjugate gradients with the diagonal as preconditioner: stable for any K,
//! region size and step, converging in about as many iterations as the region has rings of
//! vertices, where Jacobi sweeps need their square. Reductions are summed in fixed chunks, so
//! the result does not depend on the thread count.

use rayon::prelude::*;

use crate::math::{Real, Vector};
use crate::mesh::{Topology, PAR_MIN_LEN};

/// Solver knobs: the speed-for-accuracy trade (`quality.rs` has the presets' values).
#[derive(Debug, Clone, Copy)]
pub struct RelaxSettings {
    /// Maximum conjugate-gradient iterations per (sub)step.
    pub iterations: u32,
    /// Stop once the preconditioned residual (what a Jacobi sweep would still move a vertex)
    /// is below this fraction of the largest held displacement.
    pub tolerance: Real,
}

/// What one solve did.
#[derive(Debug, Clone, Default)]
pub struct RelaxReport {
    /// Iterations run (the most of any system).
    pub iterations: u32,
    /// Largest preconditioned residual when it stopped, world units.
    pub last_change_world: Real,
    /// Per independent system: a vertex of it (its first member, see [`RegionSystem`]) and the
    /// largest preconditioned residual it stopped at, world units.
    pub systems: Vec<(u32, Real)>,
}

/// Dense per-mesh scratch reused across frames.
#[derive(Debug, Default)]
pub struct RelaxScratch {
    local_of: Vec<u32>,
    offsets: Vec<u32>,
    neighbors: Vec<u32>,
    degree: Vec<Real>,
}

impl RelaxScratch {
    /// The neighbour lists of `vertices` (ascending), by position, for the solves over them.
    pub fn prepare(&mut self, topology: &Topology, vertices: &[u32]) {
        if self.local_of.len() != topology.num_points {
            self.local_of = vec![u32::MAX; topology.num_points];
        }
        for (k, &v) in vertices.iter().enumerate() {
            self.local_of[v as usize] = k as u32;
        }
        self.offsets.clear();
        self.neighbors.clear();
        self.degree.clear();
        self.offsets.push(0);
        for &v in vertices {
            let nb = topology.neighbors(v as usize);
            for &w in nb {
                let local = self.local_of[w as usize];
                if local != u32::MAX {
                    self.neighbors.push(local);
                }
            }
            self.offsets.push(self.neighbors.len() as u32);
            self.degree.push(nb.len().max(1) as Real);
        }
        for &v in vertices {
            self.local_of[v as usize] = u32::MAX;
        }
    }

    /// What the vertex at position `k` of the prepared vertices would take from its neighbours
    /// alone, `ω · mean_j d_j` with `displacement` by position (0 outside the vertices).
    pub fn free_value(&self, k: usize, displacement: &[Vector], weight: Real) -> Vector {
        let neighbours = &self.neighbors[self.offsets[k] as usize..self.offsets[k + 1] as usize];
        let sum = neighbours.iter().fold(Vector::zeros(), |sum, &j| sum + displacement[j as usize]);
        sum * (weight / self.degree[k])
    }

    /// The positions of the prepared vertex `k`'s neighbours among the prepared vertices.
    pub fn neighbours(&self, k: usize) -> &[u32] {
        &self.neighbors[self.offsets[k] as usize..self.offsets[k + 1] as usize]
    }
}

/// Relax `displacement` (one entry per `vertices`, ascending) in place, over the `vertices`
/// this `scratch` was last prepared for ([`RelaxScratch::prepare`]): one
/// [`RegionSystem::new`] and one [`RegionSystem::par_relax`].
///
/// `held[k]` is `Some(d)` for vertices held at `d` (contacts, rigid vertices); `weight[k]` is
/// `ω_k` for the others. The initial `displacement` is the first guess. The tolerance is
/// relative to `scale_world`: the largest held displacement (of these vertices, or of every
/// system solved this substep, `response.rs`). The solver's own tests use it; the engine
/// solves through [`RegionSystem`] (`response.rs`).
#[cfg(test)]
pub fn par_relax(
    vertices: &[u32],
    held: &[Option<Vector>],
    weight: &[Real],
    settings: &RelaxSettings,
    scale_world: Real,
    displacement: &mut [Vector],
    scratch: &RelaxScratch,
) -> RelaxReport {
    RegionSystem::new(scratch, weight, held).par_relax(vertices, held, settings, scale_world, displacement)
}

/// The spring systems over the vertices a [`RelaxScratch`] was prepared for, built once and
/// solved as often as the vertices held change (`response.rs` lets contacts go and solves
/// again): which vertices are held is a mask, not a new system.
///
/// The *members* are the vertices that may be solved for: those with `ω > 0` not held for
/// good. Members joined by members form independent systems (one per contact group,
/// usually), each solved on its own, so one that is already converged (a held press,
/// warm-started) costs nothing while another still iterates. A member held in a solve keeps
/// its held value, and is left out of the conjugate gradients by zeroing its residual and
/// search direction; every other vertex is fixed at its value for good and only pulls.
pub struct RegionSystem {
    /// Per component, its members (positions among the prepared vertices, ascending).
    members: Vec<Vec<u32>>,
    systems: Vec<Component>,
    /// The value of each vertex held for good, by position (members: unused, zero).
    fixed_value: Vec<Vector>,
    is_member: Vec<bool>,
}

impl RegionSystem {
    /// The systems over the prepared vertices with weights `weight`, with the vertices
    /// `fixed[k] = Some(d)` held at `d` for good (so are those with `ω ≤ 0`, at zero).
    pub fn new(scratch: &RelaxScratch, weight: &[Real], fixed: &[Option<Vector>]) -> Self {
        let m = weight.len();
        debug_assert_eq!(scratch.offsets.len(), m + 1, "prepare the scratch first");
        let is_member: Vec<bool> = fixed.iter().zip(weight).map(|(f, &w)| f.is_none() && w > 0.0).collect();
        let fixed_value: Vec<Vector> = fixed.iter().map(|f| f.unwrap_or_else(Vector::zeros)).collect();
        let (offsets, neighbors, degree) = (&scratch.offsets, &scratch.neighbors, &scratch.degree);
        let neighbours_of = |k: usize| &neighbors[offsets[k] as usize..offsets[k + 1] as usize];
        // Components by a flood fill, then their members in ascending order by one scan.
        let mut label = vec![u32::MAX; m];
        let mut sizes: Vec<usize> = Vec::new();
        let mut stack = Vec::new();
        for start in 0..m {
            if !is_member[start] || label[start] != u32::MAX {
                continue;
            }
            let c = sizes.len() as u32;
            label[start] = c;
            let mut size = 1;
            stack.push(start);
            while let Some(k) = stack.pop() {
                for &j in neighbours_of(k) {
                    let j = j as usize;
                    if is_member[j] && label[j] == u32::MAX {
                        label[j] = c;
                        size += 1;
                        stack.push(j);
                    }
                }
            }
            sizes.push(size);
        }
        let mut members: Vec<Vec<u32>> = sizes.iter().map(|&n| Vec::with_capacity(n)).collect();
        let mut position = vec![u32::MAX; m];
        for k in 0..m {
            if let Some(c) = members.get_mut(label[k] as usize) {
                position[k] = c.len() as u32;
                c.push(k as u32);
            }
        }
        let systems = members
            .par_iter()
            .map(|component| {
                // The component's own compact system: member neighbours by position, and the
                // pull of the vertices held for good.
                let mut offsets = Vec::with_capacity(component.len() + 1);
                let mut free = Vec::with_capacity(component.len() * 6);
                let mut pull = Vec::with_capacity(component.len());
                offsets.push(0u32);
                for &k in component.iter() {
                    let mut b = Vector::zeros();
                    for &j in neighbours_of(k as usize) {
                        if is_member[j as usize] {
                            free.push(position[j as usize]);
                        } else {
                            b += fixed_value[j as usize];
                        }
                    }
                    offsets.push(free.len() as u32);
                    pull.push(V4::from(b));
                }
                Component {
                    offsets,
                    free,
                    pull,
                    diagonal: component.iter().map(|&k| degree[k as usize] / weight[k as usize]).collect(),
                    held: vec![false; component.len()],
                }
            })
            .collect();
        Self { members, systems, fixed_value, is_member }
    }

    /// Solve with the members `held[k] = Some(d)` held at `d`, from `displacement` (one entry
    /// per prepared vertex; the first guess of the others), in place. The tolerance is
    /// relative to `scale_world`.
    pub fn par_relax(
        &mut self,
        vertices: &[u32],
        held: &[Option<Vector>],
        settings: &RelaxSettings,
        scale_world: Real,
        displacement: &mut [Vector],
    ) -> RelaxReport {
        let mut report = RelaxReport::default();
        for (k, d) in displacement.iter_mut().enumerate() {
            if !self.is_member[k] {
                *d = self.fixed_value[k];
            } else if let Some(h) = held[k] {
                *d = h;
            }
        }
        if scale_world == 0.0 {
            for (k, d) in displacement.iter_mut().enumerate() {
                if self.is_member[k] {
                    *d = held[k].unwrap_or_else(Vector::zeros);
                }
            }
            return report;
        }
        let threshold = settings.tolerance * scale_world;
        let start: &[Vector] = displacement;
        let solved: Vec<(Vec<V4>, u32, Real)> = self
            .members
            .par_iter()
            .zip(self.systems.par_iter_mut())
            .map(|(component, system)| {
                for (h, &k) in system.held.iter_mut().zip(component) {
                    *h = held[k as usize].is_some();
                }
                let x: Vec<V4> = component.iter().map(|&k| V4::from(start[k as usize])).collect();
                system.solve(x, settings.iterations, threshold)
            })
            .collect();
        for (component, (x, iterations, change)) in self.members.iter().zip(solved) {
            for (&k, x) in component.iter().zip(x) {
                displacement[k as usize] = Vector::from(x);
            }
            report.iterations = report.iterations.max(iterations);
            report.last_change_world = report.last_change_world.max(change);
            report.systems.push((vertices[component[0] as usize], change));
        }
        report
    }
}

/// A displacement in four lanes (the fourth always 0), 16-byte aligned: the conjugate
/// gradients' vectors, so that each operation is one SSE instruction rather than three. Every
/// lane does the same arithmetic in the same order as [`Vector`] would.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
#[repr(C, align(16))]
struct V4([Real; 4]);

impl From<Vector> for V4 {
    #[inline(always)]
    fn from(v: Vector) -> Self {
        Self([v.x, v.y, v.z, 0.0])
    }
}

impl From<V4> for Vector {
    #[inline(always)]
    fn from(v: V4) -> Self {
        Vector::new(v.0[0], v.0[1], v.0[2])
    }
}

impl V4 {
    #[inline(always)]
    fn map2(self, other: Self, f: impl Fn(Real, Real) -> Real) -> Self {
        Self([
            f(self.0[0], other.0[0]),
            f(self.0[1], other.0[1]),
            f(self.0[2], other.0[2]),
            f(self.0[3], other.0[3]),
        ])
    }

    #[inline(always)]
    fn add(self, other: Self) -> Self {
        self.map2(other, |a, b| a + b)
    }

    #[inline(always)]
    fn sub(self, other: Self) -> Self {
        self.map2(other, |a, b| a - b)
    }

    #[inline(always)]
    fn mul(self, other: Self) -> Self {
        self.map2(other, |a, b| a * b)
    }

    #[inline(always)]
    fn scale(self, k: Real) -> Self {
        self.mul(Self([k; 4]))
    }

    #[inline(always)]
    fn div(self, k: Real) -> Self {
        self.map2(Self([k; 4]), |a, b| a / b)
    }

    /// `a / b` lane by lane, 0 where `b` is not positive.
    #[inline(always)]
    fn ratio(self, other: Self) -> Self {
        self.map2(other, |a, b| if b > 0.0 { a / b } else { 0.0 })
    }

    /// `x² + y² + z²`, summed in that order.
    #[inline(always)]
    fn norm_squared(self) -> Real {
        let [x, y, z, _] = self.0;
        x * x + y * y + z * z
    }
}

/// One connected system of members, `(deg_k / ω_k) d_k - Σ_members d_j = Σ_fixed d_j`, in
/// compressed rows over the component's own positions. The members held in a solve keep
/// their value: their residual, search direction and product are zero, so the conjugate
/// gradients run on the free members' system alone.
struct Component {
    offsets: Vec<u32>,
    /// Member neighbours, by position in the component.
    free: Vec<u32>,
    /// `Σ_fixed d_j` per member: the pull of the vertices held for good.
    pull: Vec<V4>,
    /// `deg_k / ω_k` per member.
    diagonal: Vec<Real>,
    /// Whether each member is held in this solve.
    held: Vec<bool>,
}

impl Component {
    /// Row `i` of the system applied to `v`; zero for a held member.
    #[inline(always)]
    fn apply(&self, v: &[V4], i: usize) -> V4 {
        if self.held[i] {
            return V4::default();
        }
        let mut off = V4::default();
        for &j in &self.free[self.offsets[i] as usize..self.offsets[i + 1] as usize] {
            off = off.add(v[j as usize]);
        }
        v[i].scale(self.diagonal[i]).sub(off)
    }

    /// `q = A p` over the rows `base..base + q.len()`, and their `Σ p_i ⊙ q_i` summed in row
    /// order: [`Component::apply`] row by row, with the rows' slices taken once.
    #[inline(always)]
    fn apply_rows(&self, p: &[V4], q: &mut [V4], base: usize) -> V4 {
        let rows = base..base + q.len();
        let bounds = self.offsets[rows.start..rows.end + 1].windows(2);
        let own = p[rows.clone()].iter().zip(&self.diagonal[rows.clone()]).zip(&self.held[rows]);
        let mut pq = V4::default();
        for ((q, bound), ((&p_i, &diagonal), &held)) in q.iter_mut().zip(bounds).zip(own) {
            let q_i = if held {
                V4::default()
            } else {
                let neighbours = &self.free[bound[0] as usize..bound[1] as usize];
                // The same sum in the same order; a row of six (most rows of a triangle
                // mesh) without the loop.
                let off = if let &[a, b, c, d, e, f] = neighbours {
                    let at = |j: u32| p[j as usize];
                    V4::default().add(at(a)).add(at(b)).add(at(c)).add(at(d)).add(at(e)).add(at(f))
                } else {
                    neighbours.iter().fold(V4::default(), |off, &j| off.add(p[j as usize]))
                };
                p_i.scale(diagonal).sub(off)
            };
            *q = q_i;
            pq = pq.add(p_i.mul(q_i));
        }
        pq
    }

    /// The residual of row `i` at `x`; zero for a held member.
    #[inline(always)]
    fn residual(&self, x: &[V4], i: usize) -> V4 {
        if self.held[i] {
            V4::default()
        } else {
            self.pull[i].sub(self.apply(x, i))
        }
    }

    /// The largest preconditioned residual `|r_i / diag_i|`.
    fn largest_change(&self, r: &[V4]) -> Real {
        r.iter().zip(&self.diagonal).map(|(r, d)| r.norm_squared() / (d * d)).fold(0.0, Real::max).sqrt()
    }

    /// Whether nothing pulls on the free members: nothing fixed pulls, and every held member
    /// is at zero (the solution is then exactly zero).
    fn unpulled(&self, x: &[V4]) -> bool {
        self.pull.iter().all(|b| *b == V4::default())
            && self.held.iter().zip(x).all(|(&h, x)| !h || *x == V4::default())
    }

    /// Preconditioned conjugate gradients from `x` (the held members at their values): the
    /// solution, the iterations run and the largest preconditioned residual left.
    fn solve(&self, mut x: Vec<V4>, iterations: u32, threshold: Real) -> (Vec<V4>, u32, Real) {
        let n = x.len();
        let diagonal = &self.diagonal;
        if self.unpulled(&x) {
            return (vec![V4::default(); n], 0, 0.0);
        }
        if n < PAR_MIN_LEN {
            return self.solve_serial(x, iterations, threshold);
        }
        // Each iteration is three parallel passes over fixed chunks (the chunks the dot
        // products are summed in, so the bits do not depend on the thread count).
        let x_read = &x;
        let mut r: Vec<V4> =
            (0..n).into_par_iter().with_min_len(DOT_CHUNK).map(|i| self.residual(x_read, i)).collect();
        let mut z: Vec<V4> = r.iter().zip(diagonal).map(|(r, d)| r.div(*d)).collect();
        let mut p = z.clone();
        let mut rz = deterministic_dot(&r, &z);
        let mut q = vec![V4::default(); n];
        let mut change = self.largest_change(&r);
        let mut run = 0;
        while run < iterations && change > threshold {
            let p_read = &p;
            let pq = sum_in_order(
                q.par_chunks_mut(DOT_CHUNK)
                    .enumerate()
                    .map(|(c, q)| (self.apply_rows(p_read, q, c * DOT_CHUNK), 0.0))
                    .collect(),
            )
            .0;
            let alpha = rz.ratio(pq);
            let q_read = &q;
            let (rz_next, largest) = sum_in_order(
                x.par_chunks_mut(DOT_CHUNK)
                    .zip(r.par_chunks_mut(DOT_CHUNK))
                    .zip(z.par_chunks_mut(DOT_CHUNK))
                    .enumerate()
                    .map(|(c, ((x, r), z))| {
                        let rows = c * DOT_CHUNK..c * DOT_CHUNK + x.len();
                        let own = (&p_read[rows.clone()], &q_read[rows.clone()], &diagonal[rows]);
                        update_rows(alpha, own, x, r, z)
                    })
                    .collect(),
            );
            let beta = rz_next.ratio(rz);
            p.par_chunks_mut(DOT_CHUNK).zip(z.par_chunks(DOT_CHUNK)).for_each(|(p, z)| {
                for (p, z) in p.iter_mut().zip(z) {
                    *p = z.add(beta.mul(*p));
                }
            });
            rz = rz_next;
            run += 1;
            change = largest.sqrt();
        }
        (x, run, change)
    }

    /// [`Component::solve`] on one thread, for a component smaller than one parallel chunk:
    /// the same arithmetic in the same order (so the same bits), with each iteration's loops
    /// fused into two passes.
    fn solve_serial(&self, mut x: Vec<V4>, iterations: u32, threshold: Real) -> (Vec<V4>, u32, Real) {
        let n = x.len();
        let diagonal = &self.diagonal;
        let mut r: Vec<V4> = (0..n).map(|i| self.residual(&x, i)).collect();
        let mut z: Vec<V4> = r.iter().zip(diagonal).map(|(r, d)| r.div(*d)).collect();
        let mut p = z.clone();
        let mut rz = r.iter().zip(&z).fold(V4::default(), |s, (a, b)| s.add(a.mul(*b)));
        let mut q = vec![V4::default(); n];
        let mut change = self.largest_change(&r);
        let mut run = 0;
        while run < iterations && change > threshold {
            let pq = self.apply_rows(&p, &mut q, 0);
            let alpha = rz.ratio(pq);
            let (rz_next, largest) = update_rows(alpha, (&p, &q, diagonal), &mut x, &mut r, &mut z);
            let beta = rz_next.ratio(rz);
            for (p, z) in p.iter_mut().zip(&z) {
                *p = z.add(beta.mul(*p));
            }
            rz = rz_next;
            run += 1;
            change = largest.sqrt();
        }
        (x, run, change)
    }
}

/// One conjugate-gradient update over some rows: `x += α p`, `r -= α q`, `z = r / diag`,
/// with `Σ r_i ⊙ z_i` summed in row order and the largest `|r_i / diag_i|²`.
#[inline(always)]
fn update_rows(
    alpha: V4,
    (p, q, diagonal): (&[V4], &[V4], &[Real]),
    x: &mut [V4],
    r: &mut [V4],
    z: &mut [V4],
) -> (V4, Real) {
    let (mut rz, mut largest) = (V4::default(), 0.0 as Real);
    let own = p.iter().zip(q).zip(diagonal);
    for (((x, r), z), ((&p, &q), &d)) in x.iter_mut().zip(r.iter_mut()).zip(z.iter_mut()).zip(own) {
        *x = x.add(alpha.mul(p));
        *r = r.sub(alpha.mul(q));
        *z = r.div(d);
        rz = rz.add(r.mul(*z));
        // `Real::max` without its NaN branch: a NaN change is passed over either way.
        let change = r.norm_squared() / (d * d);
        if change > largest {
            largest = change;
        }
    }
    (rz, largest)
}

/// The chunk length dot products are summed in (fixed, whatever the thread count).
pub const DOT_CHUNK: usize = 4096;

/// Lane-wise `Σ a_k ⊙ b_k`, summed in fixed chunks and then in order, so the result is the
/// same bits whatever the number of threads.
fn deterministic_dot(a: &[V4], b: &[V4]) -> V4 {
    let partial: Vec<(V4, Real)> = a
        .par_chunks(DOT_CHUNK)
        .zip(b.par_chunks(DOT_CHUNK))
        .map(|(a, b)| (a.iter().zip(b).fold(V4::default(), |s, (x, y)| s.add(x.mul(*y))), 0.0))
        .collect();
    sum_in_order(partial).0
}

/// Per-chunk (sum, largest) results, summed in chunk order and their largest taken.
fn sum_in_order(parts: Vec<(V4, Real)>) -> (V4, Real) {
    parts.iter().fold((V4::default(), 0.0), |(s, m), (x, l)| (s.add(*x), Real::max(m, *l)))
}

/// `ω` for a vertex with elasticity `k`, attenuation `d`, mean edge length `h`, region radius `r`.
#[inline]
pub fn spring_weight(k: Real, d: Real, h: Real, r: Real) -> Real {
    let ell = k.clamp(0.0, 1.0) * d.clamp(0.0, 1.0) * r.max(0.0);
    let e2 = 4.0 * ell * ell;
    if e2 <= 0.0 {
        return 0.0;
    }
    if h.is_nan() || h <= 0.0 {
        return MAX_WEIGHT;
    }
    (e2 / (e2 + h * h)).min(MAX_WEIGHT)
}

/// The largest `ω`: below 1, so that every system stays strictly diagonally dominant (a
/// component with no held neighbour, a zero-length edge or a huge `ℓ / h` would otherwise
/// make it singular).
pub const MAX_WEIGHT: Real = 1.0 - 1.0 / (1 << 20) as Real;

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::Point;

    /// A strip of quads along x, 1 unit apart, two vertices wide.
    fn strip(n: usize) -> Topology {
        let mut tris = Vec::new();
        for i in 0..n as u32 - 1 {
            let (a, b, c, d) = (2 * i, 2 * i + 2, 2 * i + 3, 2 * i + 1);
            tris.push([a, b, c]);
            tris.push([a, c, d]);
        }
        Topology::from_triangles(2 * n, tris)
    }

    /// `ω` at every point for K = 1, attenuated linearly from `centre` to `radius`.
    fn weights_about(topology: &Topology, points: &[Point], centre: usize, radius: Real) -> Vec<Real> {
        let at = crate::mesh::Positions::exact(points);
        (0..points.len())
            .map(|v| {
                let distance = (points[v] - points[centre]).norm();
                spring_weight(1.0, 1.0 - distance / radius, topology.mean_edge_length(&at, v), radius)
            })
            .collect()
    }

    /// A system larger than one parallel chunk (the fused parallel passes) gives the same
    /// bits on one thread and on two, and satisfies its equations.
    #[test]
    fn a_large_system_is_the_same_bits_on_one_and_two_threads() {
        let side = 70;
        let n = side * side;
        let (topology, points) = crate::mesh::unit_grid(side);
        let centre = (side / 2 * side + side / 2) as u32;
        let vertices: Vec<u32> = (0..n as u32).collect();
        let mut held = vec![None; n];
        held[centre as usize] = Some(Vector::new(0.1, 0.0, -1.0));
        let weight = weights_about(&topology, &points, centre as usize, side as Real);
        let settings = RelaxSettings { iterations: 2000, tolerance: 1e-6 };
        let solve = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            pool.install(|| {
                let mut d = vec![Vector::zeros(); n];
                let mut scratch = RelaxScratch::default();
                scratch.prepare(&topology, &vertices);
                let report = par_relax(&vertices, &held, &weight, &settings, 1.0, &mut d, &scratch);
                (d, report)
            })
        };
        let (one, report) = solve(1);
        let (two, _) = solve(2);
        assert!(report.systems.len() == 1 && report.iterations > 10, "{report:?}");
        assert!(one.iter().zip(&two).all(|(a, b)| a.map(f32::to_bits) == b.map(f32::to_bits)));
        for v in (0..n).filter(|&v| v != centre as usize) {
            let nb = topology.neighbors(v);
            let mean = nb.iter().map(|&j| one[j as usize]).sum::<Vector>() / nb.len() as Real;
            assert!((one[v] - mean * weight[v]).norm() < 1e-4, "vertex {v}");
        }
        assert!(one[centre as usize + 1].z < -0.01, "the press spreads: {:?}", one[centre as usize + 1]);
    }

    /// A system built once and solved with a different set of members held each time gives
    /// what a system built for that held set gives (what `response.rs` relies on when it
    /// lets contacts go), and the members held keep their values exactly.
    #[test]
    fn holding_members_by_mask_is_the_system_of_the_members_left_free() {
        let side = 30;
        let n = side * side;
        let (topology, points) = crate::mesh::unit_grid(side);
        let vertices: Vec<u32> = (0..n as u32).collect();
        let centre = side / 2 * side + side / 2;
        // A 4 x 4 press, deeper in its middle; its rim may be let go.
        let press: Vec<(usize, Vector)> = (0..16)
            .map(|b| {
                let (i, j) = (b % 4, b / 4);
                let k = centre + j * side + i;
                let inner = (1..3).contains(&i) && (1..3).contains(&j);
                (k, Vector::new(0.0, 0.0, if inner { -1.0 } else { -0.6 }))
            })
            .collect();
        let weight = weights_about(&topology, &points, centre, 12.0);
        let mut scratch = RelaxScratch::default();
        scratch.prepare(&topology, &vertices);
        // A vertex held for good next to the press (a rigid one): it pulls on the press too.
        let mut fixed = vec![None; n];
        fixed[centre - 1] = Some(Vector::new(0.2, 0.0, -0.3));
        let mut system = RegionSystem::new(&scratch, &weight, &fixed);
        let settings = RelaxSettings { iterations: 2000, tolerance: 1e-7 };
        let rims = [0usize, 3, 12, 15, 1, 4];
        for released in 0..=rims.len() {
            let mut held = fixed.clone();
            for (b, &(k, d)) in press.iter().enumerate() {
                if !rims[..released].contains(&b) {
                    held[k] = Some(d);
                }
            }
            let mut masked = vec![Vector::zeros(); n];
            let report = system.par_relax(&vertices, &held, &settings, 1.0, &mut masked);
            let mut built = vec![Vector::zeros(); n];
            par_relax(&vertices, &held, &weight, &settings, 1.0, &mut built, &scratch);
            assert!(report.iterations > 5, "{report:?}");
            for k in 0..n {
                assert!((masked[k] - built[k]).norm() < 1e-5, "{released} let go, vertex {k}");
                if let Some(d) = held[k] {
                    assert_eq!(masked[k], d);
                }
            }
        }
    }

    #[test]
    fn the_solution_satisfies_every_spring_equation_in_few_iterations() {
        let n = 60;
        let topology = strip(n);
        let vertices: Vec<u32> = (0..2 * n as u32).collect();
        let mut held = vec![None; 2 * n];
        held[0] = Some(Vector::new(0.0, 0.0, -1.0));
        held[1] = Some(Vector::new(0.0, 0.0, -1.0));
        let points: Vec<Point> =
            (0..2 * n).map(|v| Point::new((v / 2) as Real, (v % 2) as Real, 0.0)).collect();
        let weight: Vec<Real> = (0..2 * n)
            .map(|v| {
                spring_weight(
                    1.0,
                    1.0 - (v / 2) as Real / n as Real,
                    topology.mean_edge_length(&crate::mesh::Positions::exact(&points), v),
                    n as Real,
                )
            })
            .collect();
        let settings = RelaxSettings { iterations: 1000, tolerance: 1e-7 };
        let mut d = vec![Vector::zeros(); 2 * n];
        let mut scratch = RelaxScratch::default();
        scratch.prepare(&topology, &vertices);
        let report = par_relax(&vertices, &held, &weight, &settings, 1.0, &mut d, &scratch);
        assert!(report.iterations < 2 * n as u32, "{} iterations", report.iterations);
        for v in 2..2 * n {
            let nb = topology.neighbors(v);
            let mean = nb.iter().map(|&j| d[j as usize]).sum::<Vector>() / nb.len() as Real;
            assert!(
                (d[v] - mean * weight[v]).norm() < 1e-5,
                "vertex {v}: {:?} vs {:?}",
                d[v],
                mean * weight[v]
            );
        }
        assert!(d[2].z < 0.0 && d[2].z > d[0].z && d[2 * n - 1].z.abs() < d[2].z.abs());
    }
}
