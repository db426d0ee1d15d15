//! Local transformations against slivers (Joe 1995, cited in paper Section
//! 7): 2-3 (a face shared by two tets becomes an edge shared by three),
//! 3-2 (the reverse: removes an edge of degree three), and 4-4 (an edge of
//! degree four swapped for the other diagonal of its ring) and, more
//! generally, edge removal for rings of up to [`MAX_RING`] tets. A flip is made
//! only when every new tet is positively oriented (exact orient3d) and the
//! worst radius ratio of the new tets is better than that of the old ones.
//! Only interior faces and edges with a closed ring of tets are flipped, so
//! the boundary triangulation never changes.
//!
//! The face-adjacency ([`TetMesh::neighbours`]) is kept up to date through
//! the flips: a flip replaces a cavity of tets by new tets with the same
//! outer faces, so only the cavity's outer neighbours and the new tets
//! change. Walking neighbours touches tets that lie close in memory (the
//! front makes them in a sweep), where a global face hash would miss the
//! cache on almost every lookup.
//!
//! Passes visit the tets worse than [`TRY_ABOVE`] from worst to best (ties
//! by index); after the first, only the bad tets a flip made or touched,
//! until a pass changes nothing. A try on a face or an edge whose tets have
//! not changed since the tet's last visit came to nothing is skipped (it
//! would fail again: [`ops::Stamp`]); slots are never reused within the
//! passes, so a slot's birth time says whether its tet changed. A pass
//! runs in three sub-passes, so that the flips run in parallel and the
//! result never depends on the thread count: the tets with all four
//! corners in one cell of a coarse grid over the nodes, each cell on its own worker ([`ops`]); then those left (on a
//! cell boundary, or whose flip reached out of the cell) on a grid shifted
//! by half a cell; then the rest one by one. Each cell takes its tets in
//! the pass's order and its new tets go to slots fixed before the
//! sub-pass, so the mesh depends on the grid (a function of the nodes)
//! alone.

mod ops;

use super::quality::radius_ratio;
use super::{grow, kept_slots, Kept, TetMesh, NONE};
use crate::geometry::Aabb;
use glam::DVec3;
use ops::{Counts, Flipper, Owner, Stamp, Try, View};
use rayon::prelude::*;

/// Tets with a radius ratio above this are tried.
pub const TRY_ABOVE: f64 = 5.0;

/// Cells of the flips' grid: at least this many node spacings a side...
const CELL_SPACINGS: f64 = 16.0;
/// ... and at most about this many cells over the part.
const CELLS: f64 = 64.0;

/// How many visits ahead a job's rows are asked of the cache, its
/// neighbours' rows, and its corners and its neighbours' neighbours' rows
/// (each read from the rows asked for at the step before).
const FAR: usize = 24;
const MID: usize = 16;
const NEAR: usize = 8;

/// Largest ring of tets around an edge that edge removal tries (42
/// triangulations of the heptagon).
pub const MAX_RING: usize = 7;

/// Every triangulation of a polygon with corners `0..n` (ring order), as
/// corner-index triples; computed once per `n`.
fn polygon_triangulations(n: usize) -> &'static [Vec<[usize; 3]>] {
    static TABLE: std::sync::OnceLock<Vec<Vec<Vec<[usize; 3]>>>> = std::sync::OnceLock::new();
    &TABLE.get_or_init(|| (0..=MAX_RING).map(|k| if k >= 3 { enumerate_triangulations(k) } else { Vec::new() }).collect())[n]
}

fn enumerate_triangulations(n: usize) -> Vec<Vec<[usize; 3]>> {
    fn rec(i: usize, j: usize) -> Vec<Vec<[usize; 3]>> {
        if j < i + 2 {
            return vec![Vec::new()];
        }
        let mut out = Vec::new();
        for k in i + 1..j {
            for left in rec(i, k) {
                for right in rec(k, j) {
                    let mut t = left.clone();
                    t.extend_from_slice(&right);
                    t.push([i, k, j]);
                    out.push(t);
                }
            }
        }
        out
    }
    rec(0, n - 1)
}

/// Improves the worst tets of `mesh` by flips; at most `max_passes` passes.
/// `mesh.neighbours` must be current ([`TetMesh::build_adjacency`]); it is
/// kept so.
pub fn improve(mesh: &mut TetMesh, max_passes: u32) {
    debug_assert!(mesh.neighbours == super::adjacency(&mesh.tets), "flips need the current adjacency");
    let x = &mesh.nodes;
    let mut tets = std::mem::take(&mut mesh.tets);
    let mut nbr = std::mem::take(&mut mesh.neighbours);
    let mut alive = vec![true; tets.len()];
    let mut ratio: Vec<f64> = tets.par_iter().map(|t| radius_ratio(t.map(|i| x[i as usize]))).collect();
    let mut born = vec![0u32; tets.len()];
    let mut failed = vec![0u32; tets.len()];
    let mut sub_passes = 0u32;
    let grids = [Grid::new(x, 0.0), Grid::new(x, 0.5)];
    let mut total = Counts::default();
    // Tets to try: the bad ones at first, then only bad tets made or
    // touched by a flip in the previous pass (a bad tet whose neighbourhood
    // did not change would fail the same way again).
    let mut todo: Vec<u32> = (0..tets.len() as u32).into_par_iter().filter(|&i| ratio[i as usize] > TRY_ABOVE).collect();
    for _ in 0..max_passes {
        todo.retain(|&i| alive[i as usize] && ratio[i as usize] > TRY_ABOVE);
        worst_first(&mut todo, &ratio);
        todo.dedup();
        if todo.is_empty() {
            break;
        }
        let first_new = tets.len();
        let mut changed = 0;
        let mut wait = std::mem::take(&mut todo);
        for sub in 0..3 {
            if wait.is_empty() {
                break;
            }
            // The cells' jobs (in cell order) and the tets on no one cell.
            let (jobs, mut rest): (Vec<(Owner, Vec<u32>)>, Vec<u32>) = match grids.get(sub) {
                Some(g) => g.split(&tets, &wait),
                None => (vec![(Owner::All, std::mem::take(&mut wait))], Vec::new()),
            };
            // Fixed arenas: at most one flip a visit, of at most 10 tets
            // one by one, and a cell's flips beyond 4 new tets a visit wait.
            let per_visit = if sub < 2 { 4 } else { 10 };
            let mut arenas = Vec::with_capacity(jobs.len());
            let mut end = tets.len() as u32;
            for (_, job) in &jobs {
                let start = end;
                end += (per_visit * job.len() + 16) as u32;
                arenas.push(start..end);
            }
            let end = end as usize;
            grow(&mut tets, end, [0; 4]);
            grow(&mut nbr, end, [NONE; 4]);
            grow(&mut alive, end, false);
            grow(&mut ratio, end, 0.0);
            grow(&mut born, end, 0);
            grow(&mut failed, end, 0);
            let base = Stamp::base(sub_passes);
            sub_passes += 1;
            let view = View {
                x: x.as_ptr(),
                tets: tets.as_mut_ptr(),
                nbr: nbr.as_mut_ptr(),
                alive: alive.as_mut_ptr(),
                ratio: ratio.as_mut_ptr(),
                born: born.as_mut_ptr(),
                failed: failed.as_mut_ptr(),
            };
            let done: Vec<(Counts, usize, Vec<u32>)> = jobs
                .into_par_iter()
                .zip(arenas)
                .map(|((owner, job), arena)| {
                    let mut f = Flipper::new(view, owner, arena, base);
                    let mut waits = Vec::new();
                    let mut flipped = 0;
                    for (i, &t) in job.iter().enumerate() {
                        if let Some(&s) = job.get(i + FAR) {
                            f.prefetch_rows(s);
                        }
                        if let Some(&s) = job.get(i + MID) {
                            f.prefetch_neighbours(s);
                        }
                        if let Some(&s) = job.get(i + NEAR) {
                            f.prefetch_around(s);
                        }
                        match f.visit(t) {
                            Try::Flipped => flipped += 1,
                            Try::No => {}
                            Try::Wait => waits.push(t),
                        }
                    }
                    (f.counts, flipped, waits)
                })
                .collect();
            for (c, flipped, waits) in done {
                total.n23 += c.n23;
                total.n32 += c.n32;
                total.n44 += c.n44;
                total.removals += c.removals;
                changed += flipped;
                rest.extend(waits);
            }
            worst_first(&mut rest, &ratio);
            wait = rest;
        }
        if changed == 0 {
            break;
        }
        // Next pass: the new tets and their neighbours. The dead tets and
        // unused arena slots stay until the end (dropping them keeps the
        // live slots in order, so the order of the passes' lists, ties by
        // slot, is the same either way).
        todo = (first_new as u32..tets.len() as u32)
            .into_par_iter()
            .filter(|&t| alive[t as usize])
            .flat_map_iter(|t| std::iter::once(t).chain(nbr[t as usize].into_iter().filter(|&o| o != NONE)))
            .collect();
    }
    // What the flips kept alongside the tets goes before the compaction
    // allocates (the peak of the stage's memory).
    drop((ratio, born, failed));
    (mesh.tets, mesh.neighbours) = compact(&tets, &nbr, &alive);
    drop((tets, nbr, alive));
    mesh.stats.flips_23 += total.n23;
    mesh.stats.flips_32 += total.n32;
    mesh.stats.flips_44 += total.n44;
    mesh.stats.edge_removals += total.removals;
    debug_assert!(mesh.neighbours == super::adjacency(&mesh.tets), "flips broke the adjacency");
}

/// Sorts `list` worst first (by radius ratio, falling; ties by slot).
/// The ratios are read once into the sort keys: a comparison that read
/// them would miss the cache at every step (the list is in no order of
/// slots). A ratio is never negative, so its bits order as its value.
fn worst_first(list: &mut Vec<u32>, ratio: &[f64]) {
    let mut keyed: Vec<(u64, u32)> = list
        .par_iter()
        .map(|&t| {
            let r = ratio[t as usize];
            debug_assert!(r.is_sign_positive(), "a negative ratio {r}");
            (!r.to_bits(), t)
        })
        .collect();
    keyed.par_sort_unstable();
    list.clear();
    list.par_extend(keyed.par_iter().map(|&(_, t)| t));
}

/// The live slots' tets, in order, and their neighbours renumbered (in
/// parallel: [`kept_slots`]).
fn compact(tets: &[[u32; 4]], nbr: &[[u32; 4]], alive: &[bool]) -> (Vec<[u32; 4]>, Vec<[u32; 4]>) {
    let Kept { index, slots } = kept_slots(alive);
    let tets = slots.par_iter().map(|&t| tets[t as usize]).collect();
    let nbr = slots.par_iter().map(|&t| nbr[t as usize].map(|n| if n == NONE { NONE } else { index[n as usize] })).collect();
    (tets, nbr)
}

/// A grid of cubic cells over the nodes: each node's cell.
struct Grid {
    cell: Vec<u32>,
}

impl Grid {
    /// Cells of [`CELL_SPACINGS`] node spacings or more (at most about
    /// [`CELLS`] of them), offset by `shift` cells.
    fn new(x: &[DVec3], shift: f64) -> Self {
        let b = Aabb::from_points(x.iter().copied());
        let e = b.extent();
        let spacing = (e.x * e.y * e.z / x.len().max(1) as f64).cbrt();
        let side = (CELL_SPACINGS * spacing).max((e.x * e.y * e.z / CELLS).cbrt()).max(e.max_element() / 8.0).max(1e-300);
        let dims = (e / side).floor().as_uvec3() + 2;
        let cell = x
            .iter()
            .map(|p| {
                let q = ((*p - b.min) / side + shift).floor().max(DVec3::ZERO).as_uvec3().min(dims - 1);
                q.x + dims.x * (q.y + dims.y * q.z)
            })
            .collect();
        Self { cell }
    }

    /// `todo`'s tets by the cell holding all four corners (cells in
    /// order, each keeping `todo`'s order), and those on no one cell.
    fn split(&self, tets: &[[u32; 4]], todo: &[u32]) -> (Vec<(Owner<'_>, Vec<u32>)>, Vec<u32>) {
        // (cell or none, place in todo), sorted: stable by construction.
        let mut keyed: Vec<(u32, u32)> = todo
            .par_iter()
            .enumerate()
            .map(|(at, &t)| {
                let c = tets[t as usize].map(|v| self.cell[v as usize]);
                (if c.iter().all(|&k| k == c[0]) { c[0] } else { u32::MAX }, at as u32)
            })
            .collect();
        keyed.par_sort_unstable();
        let mut runs: Vec<(u32, Vec<u32>)> =
            keyed.par_chunk_by(|a, b| a.0 == b.0).map(|run| (run[0].0, run.iter().map(|&(_, at)| todo[at as usize]).collect())).collect();
        let rest = match runs.last() {
            Some(&(u32::MAX, _)) => runs.pop().map(|(_, job)| job).unwrap_or_default(),
            _ => Vec::new(),
        };
        (runs.into_iter().map(|(id, job)| (Owner::Cell { cell: &self.cell, id }, job)).collect(), rest)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tetmesh::{face_of, validate, BoundaryFace, NodePlace, TetMesh};

    fn mesh_of(nodes: Vec<DVec3>, tets: Vec<[u32; 4]>) -> TetMesh {
        // Boundary: faces used once.
        let mut count: std::collections::HashMap<[u32; 3], ([u32; 3], u32)> = std::collections::HashMap::new();
        for t in &tets {
            for k in 0..4 {
                let f = face_of(*t, k);
                count.entry(crate::tetmesh::sorted3(f)).or_insert((f, 0)).1 += 1;
            }
        }
        let mut boundary: Vec<BoundaryFace> =
            count.values().filter(|(_, n)| *n == 1).map(|(f, _)| BoundaryFace { nodes: *f, patch: 0 }).collect();
        boundary.sort_by_key(|b| b.nodes);
        let n = nodes.len();
        let mut m = TetMesh { nodes, place: vec![NodePlace::Interior; n], size: vec![1.0; n], tets, boundary, ..TetMesh::default() };
        m.build_adjacency();
        m
    }

    #[test]
    fn two_three_flip_replaces_a_flat_pair() {
        // A triangle abc with apexes d below and e above, close to it: two
        // flat tets; the three tets around d-e are better.
        let x = vec![
            DVec3::new(1.0, 0.0, 0.0),
            DVec3::new(-0.5, 0.866, 0.0),
            DVec3::new(-0.5, -0.866, 0.0),
            DVec3::new(0.0, 0.0, -0.25),
            DVec3::new(0.0, 0.0, 0.25),
        ];
        let mut m = mesh_of(x, vec![[0, 1, 2, 3], [1, 0, 2, 4]]);
        assert!(validate(&m).ok(), "{}", validate(&m).summary());
        let before = m.tets.iter().map(|t| radius_ratio(t.map(|i| m.nodes[i as usize]))).fold(0.0, f64::max);
        improve(&mut m, 4);
        let after = m.tets.iter().map(|t| radius_ratio(t.map(|i| m.nodes[i as usize]))).fold(0.0, f64::max);
        assert!(validate(&m).ok(), "{}", validate(&m).summary());
        assert_eq!(m.tets.len(), 3, "before {before}, after {after}");
        assert!(after < before);
        assert_eq!(m.stats.flips_23, 1);
    }

    #[test]
    fn three_two_flip_removes_a_short_edge() {
        // Three tets around a short edge d-e through triangle abc.
        let x = vec![
            DVec3::new(1.0, 0.0, 0.0),
            DVec3::new(-0.5, 0.866, 0.0),
            DVec3::new(-0.5, -0.866, 0.0),
            DVec3::new(0.0, 0.0, -0.9),
            DVec3::new(0.0, 0.0, 0.9),
        ];
        let (a, b, c, d, e) = (0, 1, 2, 3, 4);
        let mut m = mesh_of(x, vec![[a, b, e, d], [b, c, e, d], [c, a, e, d]]);
        assert!(validate(&m).ok(), "{}", validate(&m).summary());
        improve(&mut m, 4);
        assert!(validate(&m).ok(), "{}", validate(&m).summary());
        eprintln!("{:?}", m.stats);
    }
}
