//! The skin's response around its contacts in one substep (paper 3.2): the region each
//! contact spreads over ([`crate::region`]) and the spring relaxation there
//! ([`crate::springs`]), as the displacement of each soft region vertex.
//!
//! **Groups.** The contacts of one collider form a group. Two groups are *apart* when their
//! regions share no vertex and no edge joins them: their boxes, each grown by the longest edge
//! at its region's vertices, do not meet. Apart groups are independent: a vertex's distance and
//! nearest seed come from its own group's seeds only (a seed of the other group that reached it
//! would have put it in that group's region too), and the spring systems share no vertex. So
//! growing and solving each apart group alone gives the same bits as growing and solving all
//! the contacts together; groups that are not apart are grown and solved together.
//!
//! **Contacts only push.** A contact holds its vertex where the collider puts it, on the
//! collider's surface. But near the rim of a contact the springs of the deeper contacts can
//! already pull a vertex further than that: the skin sags below the collider there and does
//! not touch it, so holding it at the surface would pull it back up against its neighbours
//! (and a vertex would jump from the springs' deeper pull to the shallower contact the
//! substep it first came inside the collider). So a contact is one-sided (Signorini): after a
//! solve, each contact whose free value (what its neighbours alone give it, `ω · mean_j d_j`)
//! reaches at least as far along its push as the contact is let go, and the solve is run
//! again; one let go that comes back shallower than its contact is held again, for good. A
//! let-go contact's neighbours are looked at again in the same pass, so a rim lets go ring by
//! ring. The rounds stop at a hundredth of the precision asked for until the contacts held
//! settle, then at a tenth until they settle again, then at the precision asked for until
//! none changes (at most [`MAX_CONTACT_ROUNDS`] in all; [`ROUND_PRECISION_FACTORS`]): the
//! rounds that only tell which contacts to let go cost few iterations, and each level starts
//! from the last one's solution.
//!
//! **A still group is not solved again.** When the input is still (the same points as the
//! substep before), an apart group whose contacts are exactly those of the substep before has
//! the same region and the same spring system, and its last solution is reused if it met the
//! tolerance this substep asks for (a sliding ball does not make the two pressing still pay
//! again). The memory ([`ResponseMemo`]) only ever holds the substep before: it is forgotten
//! when the input moves, when a substep has no contact, or when one is skipped.

use crate::contact::Contact;
use crate::math::{Point, Real, Vector};
use crate::mesh::{PointsAt, Topology};
use crate::region::{attenuation, grow_region, Region, RegionScratch};
use crate::springs::{spring_weight, RegionSystem, RelaxScratch, RelaxSettings};

/// What the response of one substep depends on besides the contacts.
pub struct ResponseInputs<'a, P: PointsAt> {
    /// The mesh.
    pub topology: &'a Topology,
    /// The input points at this substep.
    pub at: &'a P,
    /// Elasticity `K` per point.
    pub elasticity: &'a [Real],
    /// Region labels per point (None: one region).
    pub labels: Option<&'a [i32]>,
    /// `skintouch:regionRadius`, world units.
    pub radius_world: Real,
    /// Solver iterations and tolerance.
    pub relax: &'a RelaxSettings,
}

/// The response: each soft region vertex's displacement (ascending), and the iterations its
/// spring solve took (the most of any system, summed over the contact rounds).
#[derive(Debug, Default)]
pub struct Response {
    /// (vertex, displacement), ascending by vertex.
    pub solved: Vec<(u32, Vector)>,
    /// The most relaxation iterations one system took, summed over the contact rounds.
    pub iterations: u32,
}

/// The groups of the substep before (see the module docs).
#[derive(Debug, Default, Clone)]
pub struct ResponseMemo {
    groups: Vec<GroupMemo>,
}

impl ResponseMemo {
    /// Forget everything (the input moved, or a substep was skipped).
    pub fn clear(&mut self) {
        self.groups.clear();
    }
}

/// One group's contacts, region box and solution.
#[derive(Debug, Clone)]
struct GroupMemo {
    collider: u32,
    /// (vertex, displacement) of its contacts, ascending.
    contacts: Vec<(u32, Vector)>,
    bounds: RegionBounds,
    solved: Vec<(u32, Vector)>,
    /// The largest preconditioned residual its solve stopped at, world units.
    change_world: Real,
}

/// A region's box (world) and the longest edge at its vertices.
#[derive(Debug, Clone, Copy)]
struct RegionBounds {
    lo: Point,
    hi: Point,
    longest_edge_world: Real,
}

impl RegionBounds {
    fn of(region: &Region, at: &impl PointsAt) -> Self {
        let mut lo = Point::from(Vector::repeat(Real::INFINITY));
        let mut hi = Point::from(Vector::repeat(Real::NEG_INFINITY));
        for &v in &region.vertices {
            let p = at.point(v as usize);
            lo = lo.inf(&p);
            hi = hi.sup(&p);
        }
        Self { lo, hi, longest_edge_world: region.longest_edge_world }
    }

    /// Whether the two regions are apart: no shared vertex, no edge between them. An edge
    /// from a vertex of one region is at most its longest edge long, so it ends in that box.
    fn apart(&self, other: &Self) -> bool {
        let grow = self.longest_edge_world.max(other.longest_edge_world);
        // NaN-safe: an unmeasurable box is never apart.
        !(0..3).all(|k| self.lo[k] - grow <= other.hi[k] && other.lo[k] - grow <= self.hi[k])
            && grow.is_finite()
    }
}

/// The response of `contacts` (ascending by vertex) at this substep.
///
/// `previous_solved`: the last substep's solution (ascending), the warm start.
/// `still_input`: the input points are those of the substep before (so `memo` applies).
pub fn par_solve_response<P: PointsAt>(
    inputs: &ResponseInputs<'_, P>,
    contacts: &[Contact],
    previous_solved: &[(u32, Vector)],
    still_input: bool,
    memo: &mut ResponseMemo,
    region_scratch: &mut RegionScratch,
    relax_scratch: &mut RelaxScratch,
) -> Response {
    if contacts.is_empty() {
        memo.clear();
        return Response::default();
    }
    if !still_input {
        memo.clear();
    }
    // The tolerance is relative to the largest held displacement of all the contacts, as if
    // they were solved together.
    let scale = contacts
        .iter()
        .filter(|c| inputs.elasticity[c.vertex as usize] > 0.0)
        .map(|c| c.displacement_world.norm())
        .fold(0.0, Real::max);
    let threshold = inputs.relax.tolerance * scale;

    let mut colliders: Vec<u32> = contacts.iter().map(|c| c.collider).collect();
    colliders.sort_unstable();
    colliders.dedup();
    let groups: Vec<(u32, Vec<Contact>)> = colliders
        .iter()
        .map(|&c| (c, contacts.iter().filter(|k| k.collider == c).copied().collect()))
        .collect();

    // Each group: reused from the memo, or grown now.
    enum Part {
        Reused(GroupMemo),
        Grown(Region, RegionBounds),
    }
    let mut parts: Vec<Part> = Vec::with_capacity(groups.len());
    for (collider, group) in &groups {
        let reused = memo.groups.iter().position(|g| {
            g.collider == *collider
                && g.change_world <= threshold
                && g.contacts.len() == group.len()
                && g.contacts.iter().zip(group).all(|(a, b)| a.0 == b.vertex && a.1 == b.displacement_world)
        });
        parts.push(match reused {
            Some(k) => Part::Reused(memo.groups.swap_remove(k)),
            None => {
                let region = grow(inputs, group, region_scratch);
                let bounds = RegionBounds::of(&region, inputs.at);
                Part::Grown(region, bounds)
            }
        });
    }
    let bounds: Vec<RegionBounds> = parts
        .iter()
        .map(|p| match p {
            Part::Reused(g) => g.bounds,
            Part::Grown(_, b) => *b,
        })
        .collect();
    let apart = (0..bounds.len()).all(|a| (a + 1..bounds.len()).all(|b| bounds[a].apart(&bounds[b])));
    memo.clear();
    if !apart {
        // Together, as one system (nothing to remember: the groups are not independent).
        let region = grow(inputs, contacts, region_scratch);
        let (solved, iterations, _) = solve(inputs, contacts, &region, previous_solved, scale, relax_scratch);
        return Response { solved, iterations };
    }
    // The groups grown now are solved in one call, as one system each: their systems run in
    // parallel, and apart groups share none, so it is the same as solving each alone.
    let fresh: Vec<usize> =
        parts.iter().enumerate().filter(|(_, p)| matches!(p, Part::Grown(..))).map(|(g, _)| g).collect();
    let mut union = Region::default();
    let mut solved_of: Vec<Vec<(u32, Vector)>> = vec![Vec::new(); parts.len()];
    let mut change_of: Vec<Real> = vec![0.0; parts.len()];
    let mut iterations = 0;
    if !fresh.is_empty() {
        // The union region, ascending (apart regions share no vertex).
        let mut order: Vec<(u32, usize, usize)> = Vec::new();
        for &g in &fresh {
            if let Part::Grown(region, _) = &parts[g] {
                order.extend(region.vertices.iter().enumerate().map(|(k, &v)| (v, g, k)));
            }
        }
        order.sort_unstable_by_key(|e| e.0);
        for &(v, g, k) in &order {
            if let Part::Grown(region, _) = &parts[g] {
                union.vertices.push(v);
                union.distance_world.push(region.distance_world[k]);
                union.nearest_seed.push(region.nearest_seed[k]);
            }
        }
        let owner = |v: u32| order.binary_search_by_key(&v, |e| e.0).ok().map(|i| order[i].1);
        let fresh_contacts: Vec<Contact> =
            contacts.iter().filter(|c| owner(c.vertex).is_some()).copied().collect();
        let (solved, its, systems) =
            solve(inputs, &fresh_contacts, &union, previous_solved, scale, relax_scratch);
        iterations = its;
        for (v, change) in systems {
            if let Some(g) = owner(v) {
                change_of[g] = change_of[g].max(change);
            }
        }
        for (v, d) in solved {
            if let Some(g) = owner(v) {
                solved_of[g].push((v, d));
            }
        }
    }
    let mut response = Response { solved: Vec::new(), iterations };
    for (g, ((collider, group), part)) in groups.into_iter().zip(parts).enumerate() {
        let memo_of = match part {
            Part::Reused(memo_of) => memo_of,
            Part::Grown(_, bounds) => GroupMemo {
                collider,
                contacts: group.iter().map(|c| (c.vertex, c.displacement_world)).collect(),
                bounds,
                solved: std::mem::take(&mut solved_of[g]),
                change_world: change_of[g],
            },
        };
        response.solved.extend_from_slice(&memo_of.solved);
        memo.groups.push(memo_of);
    }
    // Apart groups share no vertex: a sort of distinct keys.
    if memo.groups.len() > 1 {
        response.solved.sort_unstable_by_key(|e| e.0);
    }
    response
}

/// The region of `contacts` (its seeds).
fn grow<P: PointsAt>(
    inputs: &ResponseInputs<'_, P>,
    contacts: &[Contact],
    scratch: &mut RegionScratch,
) -> Region {
    let seeds: Vec<u32> = contacts.iter().map(|c| c.vertex).collect();
    grow_region(inputs.topology, inputs.at, &seeds, inputs.labels, inputs.radius_world, scratch)
}

/// A solve's soft displacements (ascending), iterations, and per independent system a vertex
/// of it and the residual it stopped at.
type Solved = (Vec<(u32, Vector)>, u32, Vec<(u32, Real)>);

/// The spring solve over `region` with `contacts` (ascending) held, warm-started from
/// `previous` where it has a value: the soft vertices' displacements (ascending), the
/// iterations and, per independent system, a vertex of it and the residual it stopped at.
fn solve<P: PointsAt>(
    inputs: &ResponseInputs<'_, P>,
    contacts: &[Contact],
    region: &Region,
    previous: &[(u32, Vector)],
    scale_world: Real,
    scratch: &mut RelaxScratch,
) -> Solved {
    let (topology, at, radius) = (inputs.topology, inputs.at, inputs.radius_world);
    let contact_at = |v: u32| -> Option<Vector> {
        contacts.binary_search_by_key(&v, |c| c.vertex).ok().map(|k| contacts[k].displacement_world)
    };
    let m = region.vertices.len();
    let mut p = 0;
    let mut held: Vec<Option<Vector>> = Vec::with_capacity(m);
    let mut weight = Vec::with_capacity(m);
    let mut guess = Vec::with_capacity(m);
    for k in 0..m {
        let v = region.vertices[k] as usize;
        let kv = inputs.elasticity[v];
        let d = attenuation(region.distance_world[k], radius);
        let h = match (kv > 0.0, contact_at(v as u32)) {
            (false, _) => Some(Vector::zeros()),
            (true, Some(c)) => Some(c),
            (true, None) => None,
        };
        held.push(h);
        weight.push(spring_weight(kv, d, topology.mean_edge_length(at, v), radius));
        while p < previous.len() && previous[p].0 < v as u32 {
            p += 1;
        }
        let warm = (p < previous.len() && previous[p].0 == v as u32).then(|| previous[p].1);
        let seed_displacement = contact_at(region.nearest_seed[k]).unwrap_or_else(Vector::zeros);
        guess.push(h.or(warm).unwrap_or(seed_displacement * (kv * d * d)));
    }
    // Contacts only push (module docs, "Contacts only push"): a contact whose neighbours pull
    // it at least as deep along its push as the collider needs is let go, and one let go that
    // comes back shallower is held again, for good. The first pass runs on the warm start (the
    // free vertices start where the substep before left them), so a contact the substep before
    // let go can be let go before the first solve.
    let contacts_local: Vec<(usize, Vector)> = region
        .vertices
        .iter()
        .enumerate()
        .filter(|&(k, &v)| inputs.elasticity[v as usize] > 0.0 && weight[k] > 0.0)
        .filter_map(|(k, &v)| contact_at(v).filter(|c| c.norm() > 0.0).map(|c| (k, c)))
        .collect();
    let mut locked = vec![false; contacts_local.len()];
    let mut queue: std::collections::VecDeque<usize> = std::collections::VecDeque::new();
    let mut queued = vec![false; contacts_local.len()];
    scratch.prepare(topology, &region.vertices);
    // One system for every round: the contacts that may be let go are its members, held or
    // not by the round; the other held vertices are held for good.
    let mut fixed = held.clone();
    for &(k, _) in &contacts_local {
        fixed[k] = None;
    }
    let mut system = RegionSystem::new(scratch, &weight, &fixed);
    let mut let_go = |held: &mut [Option<Vector>], guess: &mut [Vector], lists: &RelaxScratch| {
        let mut changed = false;
        // A contact let go with its free value deepens its neighbours' free values: the
        // contacts next to it are looked at again, so a rim lets go ring by ring in one pass.
        queue.clear();
        queue.extend(0..contacts_local.len());
        queued.iter_mut().for_each(|q| *q = true);
        while let Some(n) = queue.pop_front() {
            queued[n] = false;
            let (k, c) = contacts_local[n];
            let length = c.norm();
            let along = c / length;
            if held[k].is_some() {
                if locked[n] {
                    continue;
                }
                let free = lists.free_value(k, guess, weight[k]);
                if free.dot(&along) > length {
                    held[k] = None;
                    guess[k] = free;
                    changed = true;
                    for &j in lists.neighbours(k) {
                        let j = j as usize;
                        if let Ok(m) = contacts_local.binary_search_by_key(&j, |e| e.0) {
                            if !queued[m] && held[j].is_some() {
                                queued[m] = true;
                                queue.push_back(m);
                            }
                        }
                    }
                }
            } else if guess[k].dot(&along) < length {
                held[k] = Some(c);
                guess[k] = c;
                locked[n] = true;
                changed = true;
            }
        }
        changed
    };
    let_go(&mut held, &mut guess, scratch);
    // Each round may take the iterations of one solve. The contacts held settle at a hundredth
    // of the precision asked for (enough to tell which to let go), then at a tenth, then at
    // the precision asked for: a level ends with a round that lets none go, or one that already
    // met the precision asked for.
    let threshold = inputs.relax.tolerance * scale_world;
    let mut iterations = 0;
    let mut rounds = 1;
    let mut level = 0;
    let last = ROUND_PRECISION_FACTORS.len() - 1;
    let relax = loop {
        if rounds == MAX_CONTACT_ROUNDS {
            level = last;
        }
        let tolerance = inputs.relax.tolerance * ROUND_PRECISION_FACTORS[level];
        let settings = RelaxSettings { tolerance, ..*inputs.relax };
        let relax = system.par_relax(&region.vertices, &held, &settings, scale_world, &mut guess);
        iterations += relax.iterations;
        // A round that ran out of iterations short of its level's precision tells too little
        // to let more contacts go by: it is the last.
        if rounds == MAX_CONTACT_ROUNDS || relax.last_change_world > tolerance * scale_world {
            break relax;
        }
        if !let_go(&mut held, &mut guess, scratch) {
            if level == last || relax.last_change_world <= threshold {
                break relax;
            }
            level += 1;
        }
        rounds += 1;
    };
    let solved = region
        .vertices
        .iter()
        .zip(guess)
        .filter(|(&v, _)| inputs.elasticity[v as usize] > 0.0)
        .map(|(&v, d)| (v, d))
        .collect();
    (solved, iterations, relax.systems)
}

/// The most spring solves one substep's response runs while it lets go of the contacts that
/// the springs already hold deeper than the collider does (module docs, "Contacts only push").
/// A bound, not a setting: on the bench scenes `balanced` takes 6 to 8 rounds a substep on the
/// 100k skins (10 at most) and 11 to 15 on the 1M one, `reference` 5 to 9 and 9 to 13 (counted
/// with a temporary print of each substep's rounds, `engine_frames`); `reference` with a cap
/// of 3 moved 4 % of the dent from itself at half the step.
pub const MAX_CONTACT_ROUNDS: u32 = 16;

/// How much coarser than the precision asked for the rounds stop, level by level, while the
/// contacts held settle (module docs, "Contacts only push"). With one level between the
/// hundredth and the precision asked for, the bench scenes take 13 % (100k, three balls), 16 %
/// (fast ball) and 37 % (1M) fewer iterations than with none.
pub const ROUND_PRECISION_FACTORS: [Real; 3] = [100.0, 10.0, 1.0];

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::Positions;

    use crate::mesh::unit_grid as grid;

    /// The inputs of a unit grid with radius `radius_world` (and `labels`).
    fn inputs<'a>(
        topology: &'a Topology,
        at: &'a Positions<'a>,
        elasticity: &'a [Real],
        labels: Option<&'a [i32]>,
        radius_world: Real,
    ) -> ResponseInputs<'a, Positions<'a>> {
        ResponseInputs { topology, at, elasticity, labels, radius_world, relax: &RELAX }
    }

    /// A press of `depth` at the vertices of the 2 x 2 block at (`i`, `j`), by `collider`.
    fn press(n: usize, i: usize, j: usize, depth: Real, collider: u32) -> Vec<Contact> {
        let mut contacts: Vec<Contact> = [(0, 0), (1, 0), (0, 1), (1, 1)]
            .iter()
            .map(|(di, dj)| Contact {
                vertex: ((j + dj) * n + i + di) as u32,
                collider,
                depth_world: depth,
                displacement_world: Vector::new(0.0, 0.0, -depth),
                side: 1,
            })
            .collect();
        contacts.sort_by_key(|c| c.vertex);
        contacts
    }

    fn merged(mut a: Vec<Contact>, b: Vec<Contact>) -> Vec<Contact> {
        a.extend(b);
        a.sort_by_key(|c| c.vertex);
        a
    }

    struct Solver {
        memo: ResponseMemo,
        region: RegionScratch,
        relax: RelaxScratch,
    }

    impl Solver {
        fn new() -> Self {
            Self {
                memo: ResponseMemo::default(),
                region: RegionScratch::default(),
                relax: RelaxScratch::default(),
            }
        }

        fn solve(
            &mut self,
            inputs: &ResponseInputs<'_, Positions<'_>>,
            contacts: &[Contact],
            previous: &[(u32, Vector)],
            still: bool,
        ) -> Response {
            par_solve_response(
                inputs,
                contacts,
                previous,
                still,
                &mut self.memo,
                &mut self.region,
                &mut self.relax,
            )
        }
    }

    const RELAX: RelaxSettings = RelaxSettings { iterations: 500, tolerance: 1e-6 };

    #[test]
    fn apart_groups_solved_alone_are_the_same_bits_as_solved_together() {
        let n = 40;
        let (topology, points) = grid(n);
        let at = Positions::exact(&points);
        let elasticity = vec![1.0; n * n];
        let inputs = inputs(&topology, &at, &elasticity, None, 6.0);
        // Two presses 25 cells apart with a radius of 6: apart.
        let (a, b) = (press(n, 5, 5, 1.0, 0), press(n, 30, 30, 0.5, 1));
        let apart = merged(a.clone(), b.clone());
        let together: Vec<Contact> = apart.iter().map(|c| Contact { collider: 0, ..*c }).collect();
        let alone = Solver::new().solve(&inputs, &apart, &[], true);
        let joint = Solver::new().solve(&inputs, &together, &[], true);
        assert!(alone.solved.len() > 100 && alone.iterations > 0);
        assert_eq!(alone.solved.len(), joint.solved.len());
        for (x, y) in alone.solved.iter().zip(&joint.solved) {
            assert_eq!(x.0, y.0);
            assert_eq!(x.1.map(f32::to_bits), y.1.map(f32::to_bits), "vertex {}", x.0);
        }
        assert_eq!(alone.iterations, joint.iterations);
    }

    #[test]
    fn groups_that_touch_are_solved_together() {
        let n = 40;
        let (topology, points) = grid(n);
        let at = Positions::exact(&points);
        let elasticity = vec![1.0; n * n];
        let inputs = inputs(&topology, &at, &elasticity, None, 6.0);
        // Ten cells apart with a radius of 6: the regions overlap.
        let near = merged(press(n, 10, 10, 1.0, 0), press(n, 20, 10, 1.0, 1));
        let together: Vec<Contact> = near.iter().map(|c| Contact { collider: 0, ..*c }).collect();
        let groups = Solver::new().solve(&inputs, &near, &[], true);
        let joint = Solver::new().solve(&inputs, &together, &[], true);
        assert_eq!(groups.solved.len(), joint.solved.len());
        assert!(groups.solved.iter().zip(&joint.solved).all(|(x, y)| x.0 == y.0 && x.1 == y.1));
        // Between the two presses, both pull: more than either alone.
        let alone = Solver::new().solve(&inputs, &press(n, 10, 10, 1.0, 0), &[], true);
        let mid = (10 * n + 15) as u32;
        let depth_of = |r: &Response| r.solved.iter().find(|e| e.0 == mid).map_or(0.0, |e| -e.1.z);
        assert!(depth_of(&groups) > depth_of(&alone) + 1e-3, "{} {}", depth_of(&groups), depth_of(&alone));
    }

    #[test]
    fn groups_of_two_labels_joined_by_an_edge_are_not_apart() {
        let n = 30;
        let (topology, points) = grid(n);
        // A gap at the split: the edges across it (3 long) are longer than any within a label,
        // so only they join the two regions.
        let points: Vec<Point> =
            points.iter().map(|p| if p.x >= 15.0 { p + Vector::new(3.0, 0.0, 0.0) } else { *p }).collect();
        let at = Positions::exact(&points);
        let elasticity = vec![1.0; n * n];
        // Two labels split at column 15; each press spreads to the split, in its own label.
        let labels: Vec<i32> = (0..n * n).map(|k| i32::from(k % n >= 15)).collect();
        let inputs = inputs(&topology, &at, &elasticity, Some(&labels), 10.0);
        let two = merged(press(n, 8, 10, 1.0, 0), press(n, 20, 10, 1.0, 1));
        let together: Vec<Contact> = two.iter().map(|c| Contact { collider: 0, ..*c }).collect();
        let groups = Solver::new().solve(&inputs, &two, &[], true);
        let joint = Solver::new().solve(&inputs, &together, &[], true);
        assert!(groups.solved.iter().zip(&joint.solved).all(|(x, y)| x.0 == y.0 && x.1 == y.1));
        // The solve couples across the split: solved alone, the left press gives a different
        // displacement at the last column of its label.
        let alone = Solver::new().solve(&inputs, &press(n, 8, 10, 1.0, 0), &[], true);
        let edge = (10 * n + 14) as u32;
        let at_edge = |r: &Response| r.solved.iter().find(|e| e.0 == edge).map(|e| e.1.z);
        assert_ne!(at_edge(&groups), at_edge(&alone));
    }

    #[test]
    fn a_still_group_is_reused_and_a_moved_one_solved_again() {
        let n = 40;
        let (topology, points) = grid(n);
        let at = Positions::exact(&points);
        let elasticity = vec![1.0; n * n];
        let inputs = inputs(&topology, &at, &elasticity, None, 6.0);
        let mut solver = Solver::new();
        let still = press(n, 5, 5, 1.0, 0);
        let first = solver.solve(&inputs, &merged(still.clone(), press(n, 30, 30, 0.5, 1)), &[], true);
        // The second press deepens: only its group iterates; the still one is the memo's.
        let contacts = merged(still.clone(), press(n, 30, 30, 0.8, 1));
        let second = solver.solve(&inputs, &contacts, &first.solved, true);
        assert!(second.iterations > 0);
        let fresh = Solver::new().solve(&inputs, &contacts, &first.solved, true);
        for (x, y) in second.solved.iter().zip(&fresh.solved) {
            assert_eq!(x.0, y.0);
            assert!((x.1 - y.1).norm() <= 1e-5, "vertex {}: {:?} against {:?}", x.0, x.1, y.1);
        }
        // Nothing changes: nothing iterates, the same bits come back, whatever the warm start
        // (a solve from a warm start this far off would iterate and land elsewhere).
        let off: Vec<(u32, Vector)> = second.solved.iter().map(|&(v, d)| (v, d * 0.5)).collect();
        let third = solver.solve(&inputs, &contacts, &off, true);
        assert_eq!(third.iterations, 0);
        assert!(third.solved.iter().zip(&second.solved).all(|(x, y)| x == y));
        assert!(Solver::new().solve(&inputs, &contacts, &off, true).iterations > 0);
        // The input moved: the memo is not used (the skin is twice as large now).
        let scaled: Vec<Point> = points.iter().map(|p| Point::from(p.coords * 2.0)).collect();
        let at2 = Positions::exact(&scaled);
        let moved = ResponseInputs { at: &at2, ..inputs };
        let fourth = solver.solve(&moved, &contacts, &third.solved, false);
        let fresh = Solver::new().solve(&moved, &contacts, &third.solved, false);
        assert_eq!(fourth.solved.len(), fresh.solved.len());
        assert!(fourth.solved.len() < third.solved.len(), "a region of half the cells");
        assert!(fourth.solved.iter().zip(&fresh.solved).all(|(x, y)| x == y));
    }
}
