//! The Delaunay kernel: Bowyer-Watson insertion of the nodes into one tet
//! mesh, with the front's exact predicates and the **same** symbolic
//! tie-break ([`super::predicates::insphere`]: the lifting perturbed by node
//! id), so the result is the regular triangulation the front builds one
//! pick at a time; then the tets inside the domain are kept (a flood from
//! the boundary triangles).
//!
//! The nodes are renumbered in Morton order and inserted in BRIO rounds
//! (biased randomized insertion order, Amenta, Choi and Rote 2003: round r
//! holds a random half of what is left after the later rounds, each round
//! in Morton order), so each walk is short and the first round spreads
//! over the whole part. On several threads the rounds after the first few
//! thousand nodes are inserted in parallel passes ([`insert`]: each worker
//! owns a range of Morton ids, a region of space); insertions near a range
//! boundary wait for the next pass, whose ranges lie along a curve of the
//! positions shifted by a third of the box (then two thirds, then none
//! again), and what is left at the end goes in one by one. Each round
//! starts on the curve after the one the last round started on: the
//! nodes a round leaves for the next lie on its curves' range boundaries,
//! and would wait again on the same curve (and the gaps they leave in the
//! mesh would stack up on the same sheets round after round). The Delaunay
//! mesh under the perturbation is unique, so the tets do not depend on the
//! thread count (their storage order does; the caller puts them in
//! canonical order).
//!
//! Tet storage is compact: four corners, four neighbour words (`4 * tet +
//! face` across the face opposite each corner, [`super::face_of`]) and a
//! mark, 36 bytes a slot, no pointers; a tet is positively oriented
//! (`orient3d > 0`). Four far vertices (a tet a thousand bounding-box
//! diagonals across) hold every node inside; the tets on them are dropped
//! at the end.
//!
//! Where the boundary is not a set of Delaunay faces (a triangle missing
//! from the mesh), the tets that meet the missing triangles are cut out
//! and the kernel returns the rest with the cavities' surface ([`Holes`])
//! for the front to fill. Where a cavity is not star-shaped from its node
//! (a degeneracy the symbolic rule does not settle), or the cavities
//! cannot be told apart from the rest, the kernel says so and the caller
//! meshes the whole part with the front: never a wrong mesh.

mod cavity;
mod insert;
mod restrict;

use super::predicates::orient3d;
use super::spatial::{morton_order, morton_ranks};
use super::{filled, grow, BoundaryFace, BoundaryMesh, MeshNodes, TetMesh, TetStats, NONE};
use crate::geometry::Aabb;
use glam::DVec3;
use insert::{Outcome, Range, View, Worker, DEAD};
use rayon::prelude::*;
use serde::Serialize;
use std::sync::atomic::AtomicU32;

/// Why the kernel handed the mesh back to the front.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Fallback {
    /// A cavity face was not visible from its node (a degenerate case).
    NotStarShaped { node: u32 },
    /// A node coincides with another.
    Duplicate { node: u32 },
    /// Boundary triangles that are no faces of the Delaunay mesh.
    MissingBoundary { triangles: usize },
}

/// How the kernel's insertions went.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct KernelStats {
    /// Nodes inserted in parallel passes.
    pub parallel_nodes: usize,
    /// Parallel passes run.
    pub passes: usize,
    /// Nodes inserted one by one (the head, small rounds, and what waited
    /// at the end).
    pub sequential_nodes: usize,
}

/// What the kernel leaves for the front where boundary triangles are
/// missing from the Delaunay mesh: the cavities of the domain that its
/// kept tets do not fill.
#[derive(Clone, Debug, Default)]
pub struct Holes {
    /// The cavities' surface in the caller's numbering, oriented with the
    /// cavity on the positive side (the front's convention): kept tets'
    /// faces turned over, and the boundary triangles no kept tet holds. A
    /// closed 2-manifold: every directed edge used once, and its reverse
    /// once.
    pub faces: Vec<[u32; 3]>,
    /// For each face, the kept tet's word `4 * tet + corner` (the face
    /// opposite that corner), or [`NONE`] for a boundary triangle.
    pub owner: Vec<u32>,
    /// The nodes a cavity may use (sorted): the corners of the faces and
    /// of the tets cut out.
    pub nodes: Vec<u32>,
    /// Boundary triangles missing from the Delaunay mesh.
    pub missing: usize,
    /// Tets cut out of the Delaunay mesh (every tet meeting a missing
    /// triangle, inside the domain or not).
    pub cut: usize,
}

/// The kernel's mesh of the domain: its tets inside (with their face
/// neighbours), and the cavities left for the front, if any.
#[derive(Clone, Debug, Default)]
pub struct KernelMesh {
    pub mesh: TetMesh,
    pub holes: Option<Holes>,
}

/// The Delaunay tetrahedralization of a point set.
#[derive(Clone, Debug, Default)]
pub struct Tetrahedralization {
    /// Every tet positively oriented, the convex hull filled.
    pub tets: Vec<[u32; 4]>,
    pub stats: KernelStats,
}

/// The tet mesh of `nodes` inside `boundary`: the Delaunay mesh of every
/// node restricted to the domain (with its face neighbours), less the
/// cavities around missing boundary triangles; or why the front must make
/// it all.
pub fn mesh(nodes: &MeshNodes, boundary: &BoundaryMesh) -> Result<KernelMesh, Fallback> {
    let kernel = Kernel::build(&nodes.x)?;
    let inside = kernel.inside(&boundary.triangles)?;
    let mesh = TetMesh {
        nodes: nodes.x.clone(),
        place: nodes.place.clone(),
        size: nodes.size.clone(),
        tets: inside.tets,
        neighbours: inside.neighbours,
        boundary: boundary.triangles.iter().zip(&boundary.patch).map(|(t, p)| BoundaryFace { nodes: *t, patch: *p }).collect(),
        stats: TetStats { boundary_triangles: boundary.triangles.len(), kernel: Some(kernel.stats), ..TetStats::default() },
    };
    Ok(KernelMesh { mesh, holes: inside.holes })
}

/// The Delaunay tetrahedralization of `x` (every tet positively oriented,
/// the convex hull filled), or why it could not be made.
pub fn tetrahedralize(x: &[DVec3]) -> Result<Tetrahedralization, Fallback> {
    let k = Kernel::build(x)?;
    Ok(Tetrahedralization { tets: k.finite_tets(), stats: k.stats })
}

/// Nodes inserted one by one before the parallel passes start, per thread
/// (up to [`HEAD_THREADS`]).
const SEQUENTIAL_HEAD: usize = 4096;

/// ... for at most this many threads: beyond, the head stays (16 384
/// nodes), so that many threads do not wait on a long serial start.
const HEAD_THREADS: usize = 4;

/// Nodes of the first BRIO round, about.
const FIRST_ROUND: usize = 1024;

/// Passes of one round at most before what is left joins the next round.
const PASSES_PER_ROUND: usize = 2;

/// The mesh under construction, in the kernel's own numbering (Morton
/// order; the far vertices last).
struct Kernel {
    /// The nodes in Morton order, then the four far vertices.
    x: Vec<DVec3>,
    /// Each vertex's id in the caller's numbering (the far vertices: `n` to
    /// `n + 3`), which ranks it in the tie-break.
    rank: Vec<u32>,
    n: u32,
    tets: Vec<[u32; 4]>,
    nb: Vec<[u32; 4]>,
    mark: Vec<u32>,
    /// A live tet on each inserted node ([`View::vtet`]).
    vtet: Vec<u32>,
    /// The nodes' bounding box.
    bbox: Aabb,
    /// Each node's rank on the Morton curves shifted by one and two thirds
    /// of the box (each made at its first pass).
    shifted: [Option<Vec<u32>>; 2],
    /// Slots handed out (`top..` are fresh).
    top: u32,
    /// A live tet (where a sequential walk may start).
    hint: u32,
    stats: KernelStats,
}

/// One job of a parallel pass: a range, its nodes, and the owned tet its
/// walk starts from (none found: the nodes wait).
struct Job<'a> {
    range: Range<'a>,
    nodes: &'a [u32],
    start: Option<u32>,
}

/// What a job did.
#[derive(Default)]
struct JobResult {
    waiting: Vec<u32>,
    full: bool,
    last: Option<u32>,
}

impl Kernel {
    /// The Delaunay mesh of `x`.
    fn build(x: &[DVec3]) -> Result<Self, Fallback> {
        let mut k = Kernel::new(x);
        let threads = rayon::current_num_threads();
        let mut workers: Vec<Worker> = vec![Worker::new()];
        let mut done = 0usize;
        let mut carried: Vec<u32> = Vec::new();
        let rounds = k.brio_rounds();
        let last_round = rounds.len().saturating_sub(1);
        for (r, round) in rounds.into_iter().enumerate() {
            let mut pending = round;
            if !carried.is_empty() {
                pending.append(&mut carried);
                pending.par_sort_unstable();
            }
            if threads == 1 || done < SEQUENTIAL_HEAD * threads.min(HEAD_THREADS) || pending.len() < SEQUENTIAL_HEAD {
                done += pending.len();
                k.sequential(&mut workers[0], &pending)?;
                continue;
            }
            let mut parts = threads;
            let mut tried: Vec<(usize, usize)> = Vec::new();
            for pass in 0.. {
                let before = pending.len();
                let curve = (r + pass) % 3;
                // A curve and count already cut this round: the cuts move.
                let stagger = tried.contains(&(curve, parts));
                tried.push((curve, parts));
                pending = k.parallel_pass(&mut workers, parts, pending, curve, stagger)?;
                let progress = before - pending.len();
                k.stats.passes += 1;
                k.stats.parallel_nodes += progress;
                done += progress;
                if pending.is_empty() || (r < last_round && pass + 1 >= PASSES_PER_ROUND) || pending.len() < SEQUENTIAL_HEAD / 4 {
                    break;
                }
                if progress * 4 < before {
                    // Stuck at the range boundaries: in the last round, half
                    // as many ranges (half the boundaries gone) before what
                    // is left goes in one by one.
                    if r == last_round && parts > 2 {
                        parts /= 2;
                    } else {
                        break;
                    }
                }
            }
            if r < last_round {
                carried = pending;
            } else {
                done += pending.len();
                k.sequential(&mut workers[0], &pending)?;
            }
        }
        debug_assert_eq!(done, k.n as usize);
        Ok(k)
    }

    fn new(x: &[DVec3]) -> Self {
        let n = x.len() as u32;
        let bbox = Aabb::from_points(x.iter().copied());
        let (c, r) = if x.is_empty() { (DVec3::ZERO, 1.0) } else { (bbox.centre(), bbox.diagonal().max(1e-300)) };
        // The nodes in Morton order of their position (ties by id).
        let mut rank = morton_order(x, &bbox, None);
        let mut all: Vec<DVec3> = rank.iter().map(|&i| x[i as usize]).collect();
        // A regular tet around the box: it holds the ball of radius s / 3.
        let s = 1e3 * r;
        for (j, d) in [DVec3::new(1.0, 1.0, 1.0), DVec3::new(1.0, -1.0, -1.0), DVec3::new(-1.0, 1.0, -1.0), DVec3::new(-1.0, -1.0, 1.0)]
            .into_iter()
            .enumerate()
        {
            all.push(c + s * d);
            rank.push(n + j as u32);
        }
        let mut t = [n, n + 1, n + 2, n + 3];
        if orient3d(all[t[0] as usize], all[t[1] as usize], all[t[2] as usize], all[t[3] as usize]) < 0 {
            t.swap(0, 1);
        }
        let cap = 7 * n as usize + 1024;
        let mut k = Self {
            x: all,
            rank,
            n,
            tets: vec![[0; 4]; cap],
            nb: filled(cap, [NONE; 4]),
            mark: filled(cap, DEAD),
            vtet: filled(n as usize, NONE),
            bbox,
            shifted: [None, None],
            top: 1,
            hint: 0,
            stats: KernelStats::default(),
        };
        k.tets[0] = t;
        k.mark[0] = 0;
        k
    }

    /// The BRIO rounds, first to last, each in Morton order: a node is in
    /// the last round with probability 1/2, the one before with 1/4, ...,
    /// the first round taking what is left (about [`FIRST_ROUND`] nodes).
    fn brio_rounds(&self) -> Vec<Vec<u32>> {
        let n = self.n as usize;
        let levels = ((n / FIRST_ROUND).max(1).ilog2() + 1) as usize;
        let mut rounds = vec![Vec::new(); levels];
        for i in 0..self.n {
            let level = (mix(i as u64).trailing_zeros() as usize).min(levels - 1);
            rounds[levels - 1 - level].push(i);
        }
        rounds
    }

    fn view(&mut self) -> View {
        View {
            x: self.x.as_ptr(),
            rank: self.rank.as_ptr(),
            tets: self.tets.as_mut_ptr(),
            nb: self.nb.as_mut_ptr(),
            mark: self.mark.as_mut_ptr(),
            vtet: self.vtet.as_mut_ptr(),
            cap: self.tets.len() as u32,
        }
    }

    /// A view for walks alone (nothing is written through it).
    fn walk_view(&self) -> View {
        View {
            x: self.x.as_ptr(),
            rank: self.rank.as_ptr(),
            tets: self.tets.as_ptr() as *mut _,
            nb: self.nb.as_ptr() as *mut _,
            mark: self.mark.as_ptr() as *mut _,
            vtet: self.vtet.as_ptr() as *mut _,
            cap: self.tets.len() as u32,
        }
    }

    /// Half as many slots again (a job ran out).
    fn grow(&mut self, workers: &mut [Worker]) {
        let old = self.tets.len();
        let cap = old + old / 2 + 1024;
        assert!(cap < (1 << 30), "the Delaunay kernel holds at most 2^30 tets");
        grow(&mut self.tets, cap, [0; 4]);
        grow(&mut self.nb, cap, [NONE; 4]);
        grow(&mut self.mark, cap, DEAD);
        // Every block handed out lies below the old end.
        self.top = self.top.min(old as u32);
        for w in workers {
            w.drop_block();
        }
    }

    /// Inserts `nodes` one by one.
    fn sequential(&mut self, w: &mut Worker, nodes: &[u32]) -> Result<(), Fallback> {
        let all = Range::all(self.n);
        w.last = self.hint;
        let mut view = self.view();
        let mut top = AtomicU32::new(self.top);
        self.stats.sequential_nodes += nodes.len();
        for &i in nodes {
            loop {
                match w.insert(&view, all, &top, i)? {
                    Outcome::Inserted => break,
                    Outcome::Full => {
                        self.top = *top.get_mut();
                        self.grow(std::slice::from_mut(w));
                        view = self.view();
                        top = AtomicU32::new(self.top);
                    }
                    Outcome::Postponed => unreachable!("one range owns every tet"),
                }
            }
        }
        self.top = *top.get_mut();
        self.hint = w.last;
        Ok(())
    }

    /// One parallel pass: the Morton curve (or, `curve` 1 or 2, the curve
    /// of the coordinates shifted by one or two thirds of the box, whose
    /// range boundaries lie away from the others' at every level) split
    /// into `parts` ranges holding equal counts of all the nodes, each
    /// range's `pending` nodes inserted by its own worker; returns the
    /// nodes that must wait, in id order. The ranges are cut by all the
    /// nodes, not by those pending: nodes left waiting by a pass lie along
    /// its range boundaries, and ranges of equal counts of those would be
    /// slivers across the same sheets. With `stagger` the cuts move by
    /// half a range (`parts + 1` ranges, the end ones half as long), for a
    /// pass on a curve and count its round has cut before: the nodes left
    /// waiting on those boundaries would wait again.
    fn parallel_pass(
        &mut self,
        workers: &mut Vec<Worker>,
        parts: usize,
        mut pending: Vec<u32>,
        curve: usize,
        stagger: bool,
    ) -> Result<Vec<u32>, Fallback> {
        let n = self.n;
        let keys = match curve {
            0 => None,
            c => Some(self.shifted[c - 1].take().unwrap_or_else(|| self.shifted_ranks(c as f64 / 3.0))),
        };
        let key = |i: u32| keys.as_ref().map_or(i, |k| k[i as usize]);
        if keys.is_some() {
            pending.par_sort_unstable_by_key(|&i| key(i));
        }
        let cuts: Vec<u32> = if stagger {
            std::iter::once(0)
                .chain((0..parts as u64).map(|p| ((2 * p + 1) * n as u64 / (2 * parts as u64)) as u32))
                .chain(std::iter::once(n))
                .collect()
        } else {
            (0..=parts as u64).map(|p| (p * n as u64 / parts as u64) as u32).collect()
        };
        let mut jobs: Vec<Job> = Vec::with_capacity(cuts.len() - 1);
        for w in cuts.windows(2) {
            let (lo, hi) = (w[0], w[1]);
            let (a, b) = (pending.partition_point(|&i| key(i) < lo), pending.partition_point(|&i| key(i) < hi));
            let range = Range { lo, hi, n, key: keys.as_deref() };
            let nodes = &pending[a..b];
            let start = (!nodes.is_empty()).then(|| self.owned_start(range, nodes[nodes.len() / 2])).flatten();
            jobs.push(Job { range, nodes, start });
        }
        while workers.len() < jobs.len() {
            workers.push(Worker::new());
        }
        let view = self.view();
        let top = AtomicU32::new(self.top);
        let results: Vec<Result<JobResult, Fallback>> = workers[..jobs.len()]
            .par_iter_mut()
            .zip(jobs.par_iter())
            .map(|(w, job)| {
                let mut out = JobResult::default();
                let Some(s) = job.start else {
                    out.waiting = job.nodes.to_vec();
                    return Ok(out);
                };
                w.last = s;
                for &i in job.nodes {
                    match w.insert(&view, job.range, &top, i)? {
                        Outcome::Inserted => out.last = Some(w.last),
                        Outcome::Postponed => out.waiting.push(i),
                        Outcome::Full => {
                            out.full = true;
                            out.waiting.push(i);
                        }
                    }
                }
                Ok(out)
            })
            .collect();
        self.top = top.into_inner();
        let mut waiting = Vec::new();
        let mut full = false;
        for r in results {
            let r = r?;
            waiting.extend(r.waiting);
            full |= r.full;
            if let Some(t) = r.last {
                self.hint = t;
            }
        }
        drop(jobs);
        if keys.is_some() {
            // Kept for the curve's next pass.
            self.shifted[curve - 1] = keys;
        }
        if full {
            self.grow(workers);
        }
        waiting.par_sort_unstable();
        Ok(waiting)
    }

    /// A tet `range` owns near node `i`: a walk to it through any tets
    /// (no job runs), then the nearest owned tet among a few around it.
    fn owned_start(&self, range: Range<'_>, i: u32) -> Option<u32> {
        let all = Range::all(self.n);
        let mut w = Worker::new();
        w.last = self.hint;
        let view = self.walk_view();
        let t = w.locate(&view, all, self.x[i as usize])?;
        let mut seen = vec![t];
        let mut at = 0;
        while at < seen.len() && seen.len() < 64 {
            let s = seen[at];
            at += 1;
            if range.owns(self.tets[s as usize]) {
                return Some(s);
            }
            for w in self.nb[s as usize] {
                if w != NONE && !seen.contains(&(w >> 2)) {
                    seen.push(w >> 2);
                }
            }
        }
        None
    }

    /// Each node's rank along the Morton curve of its position shifted by
    /// `shift` of the box in every axis ([`morton_ranks`]).
    fn shifted_ranks(&self, shift: f64) -> Vec<u32> {
        morton_ranks(&self.x[..self.n as usize], &self.bbox, Some(shift))
    }

    /// The live tets with no far vertex, in the caller's numbering.
    fn finite_tets(&self) -> Vec<[u32; 4]> {
        (0..self.top as usize)
            .filter(|&t| self.mark[t] != DEAD && self.tets[t].iter().all(|&v| v < self.n))
            .map(|t| self.tets[t].map(|v| self.rank[v as usize]))
            .collect()
    }
}

/// A fixed 64-bit mix (splitmix64's finaliser): the BRIO round's coin.
fn mix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}
