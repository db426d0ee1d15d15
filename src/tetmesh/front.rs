//! The 3D advancing front of paper Section 7.
//!
//! The front is the set of faces between the meshed and the unmeshed part
//! of the domain, each oriented so that the unmeshed side is where
//! `orient3d(face, p) > 0`; it starts as the boundary triangulation. A face
//! `abc` is advanced by the node `p` that makes `abcp` Delaunay among the
//! live nodes on its unmeshed side: no live node strictly inside the
//! circumsphere, ties broken symbolically ([`super::predicates`]). The
//! paper searches the candidates within 2 sqrt(3) d with a k-d tree; here
//! the first pick comes from a smaller ball and is then verified against
//! every live node inside its own circumsphere (also a k-d tree query),
//! which gives the same node for less work. The verification has no size
//! cap: only the part of the circumsphere on the unmeshed side matters, and
//! when the sphere's centre is on the meshed side that part lies inside the
//! face's circumcircle ball, so even a huge sphere (a flat tet of nearly
//! co-spherical boundary nodes) costs one small query. A live node is one
//! not yet reached by the front, or one with front faces left.
//!
//! A pick is taken only if the tet crosses no front face (exact
//! triangle-triangle tests against the front faces near it) and, when it is
//! not the Delaunay pick, contains no live node. Otherwise the next-best
//! node is tried. A face with no acceptable node waits for a later pass; a
//! pass without progress repeats with a wider search; only then is a node
//! inserted (inside the face's unmeshed side, counted), and if even that
//! fails the stage returns an error. The front's faces are processed
//! in Morton order of their centroids by default ([`FrontOrder`]), which
//! sweeps the domain with a compact front.
//!
//! Parallel rounds: the Morton curve is cut into blocks of about
//! `block_nodes` nodes, each with its own queue, and a round takes the
//! smallest face of every block, picks their nodes in parallel from one
//! state (a pick only reads), then makes the tets in block order. Each pick
//! records the box it read (its node balls, its face boxes); one whose box
//! meets a tet made earlier in the round is picked again, so every tet is
//! what the sequential front would make at that point. The mesh depends on
//! the blocks (the order), never on the number of threads.

use super::predicates::{insphere, orient3d, Ranked};
use super::spatial::{BoxHash, FastMap, NodeIndex};
use super::team::Team;
use super::{BoundaryFace, BoundaryMesh, MeshNodes, NodePlace, TetError, TetMesh, TetProgress, TetStats};
use crate::geometry::predicates::{triangles_cross_at_vertex, triangles_intersect};
use glam::DVec3;

/// The front reports its progress every this many rounds.
const PROGRESS_ROUNDS: usize = 4096;

/// Backtracks allowed per mesh.
const MAX_BACKTRACKS: usize = 8;

/// Radius ratio above which an all-boundary tet counts as a sliver.
const BOUNDARY_SLIVER: f64 = 12.0;

fn key(f: [u32; 3]) -> [u32; 3] {
    let mut k = f;
    k.sort_unstable();
    k
}

/// A front face in the bucket hash, with its bounding box, so that a
/// conflict query rejects far faces without a lookup in the face map (the
/// hash holds live faces only: removal is eager).
#[derive(Clone, Copy, Debug)]
struct FrontEntry {
    key: [u32; 3],
    face: [u32; 3],
    lo: DVec3,
    hi: DVec3,
}

/// Entries are the same face when their keys are (removal matches by key).
impl PartialEq for FrontEntry {
    fn eq(&self, other: &Self) -> bool {
        self.key == other.key
    }
}

struct Front {
    x: Vec<DVec3>,
    size: Vec<f64>,
    place: Vec<NodePlace>,
    index: NodeIndex,
    /// Oriented face by sorted key.
    faces: FastMap<[u32; 3], [u32; 3]>,
    count: Vec<u32>,
    reached: Vec<bool>,
    /// How many of `reached` are true (for progress reports).
    reached_count: usize,
    hash: BoxHash<FrontEntry>,
    /// The faces to advance, one queue per block of the domain (a range of
    /// Morton codes, [`Front::splits`]); each pops its smallest priority.
    queues: Vec<Queue>,
    /// Upper priorities of the blocks but the last, ascending.
    splits: Vec<u64>,
    tets: Vec<[u32; 4]>,
    /// Tets taken out again by backtracking.
    removed: Vec<bool>,
    /// Balls re-meshed with quality picks after a backtrack.
    zones: Vec<(DVec3, f64)>,
    stats: TetStats,
    /// The boundary triangles at each boundary node.
    boundary_at: FastMap<u32, Vec<[u32; 3]>>,
    /// Faces queued so far (queue order).
    seq: u64,
    order: FrontOrder,
    /// Bounding box of the nodes.
    lo: DVec3,
    hi: DVec3,
}

/// Front faces by priority, smallest first.
type Queue = std::collections::BinaryHeap<(std::cmp::Reverse<u64>, std::cmp::Reverse<[u32; 3]>)>;

/// Default nodes per block of the parallel front: a block is a range of
/// Morton codes holding about this many nodes, and each round advances the
/// smallest face of every block. Blocks this large keep the fronts of one
/// round far enough apart that almost no pick reads what another one's tet
/// writes; a mesh of fewer nodes is one block (one face per round, the
/// sequential order).
pub const DEFAULT_BLOCK_NODES: usize = 25_000;

/// Default most blocks of the parallel front. Interleaving blocks costs each
/// thread its cache locality (consecutive picks of one block read the same
/// buckets and nodes): on 2 cores at 1M nodes of a jittered lattice, 40
/// blocks made the picks 1.75x dearer each and ate the whole gain, 8 kept
/// a small one, and at 300k nodes 4 to 12 blocks all gave about a quarter
/// off the front.
pub const DEFAULT_MAX_BLOCKS: usize = 8;

/// How the parallel front cuts the Morton curve: blocks of about `nodes`
/// nodes, at most `max` of them (0 or 1 either way: one block).
#[derive(Clone, Copy, Debug)]
pub struct Blocks {
    pub nodes: usize,
    pub max: usize,
}

/// The region a pick read (node balls, face boxes), as a box: a tet made
/// outside it cannot change the pick.
#[derive(Clone, Copy, Debug)]
struct Reads {
    lo: DVec3,
    hi: DVec3,
}

impl Default for Reads {
    fn default() -> Self {
        Self { lo: DVec3::splat(f64::INFINITY), hi: DVec3::splat(f64::NEG_INFINITY) }
    }
}

impl Reads {
    /// Adds the box `[lo, hi]`, widened by a margin far above the rounding
    /// of the queries' own distance tests.
    fn boxed(&mut self, lo: DVec3, hi: DVec3) {
        let pad = DVec3::splat(1e-9 * (hi - lo).max_element().max(0.0)) + (lo.abs().max(hi.abs())) * 1e-12;
        self.lo = self.lo.min(lo - pad);
        self.hi = self.hi.max(hi + pad);
    }

    /// Adds the ball of radius `r` around `c`.
    fn ball(&mut self, c: DVec3, r: f64) {
        self.boxed(c - DVec3::splat(r), c + DVec3::splat(r));
    }

    /// Whether the two boxes meet (closed).
    fn meets(&self, other: &Reads) -> bool {
        self.lo.cmple(other.hi).all() && other.lo.cmple(self.hi).all()
    }
}

/// Bounding box of a tet's corners.
fn tet_box(x: &[DVec3; 4]) -> (DVec3, DVec3) {
    (x[0].min(x[1]).min(x[2]).min(x[3]), x[0].max(x[1]).max(x[2]).max(x[3]))
}

/// Interleaves the low 21 bits of three integers (Morton code).
fn morton3(x: u64, y: u64, z: u64) -> u64 {
    fn spread(mut v: u64) -> u64 {
        v &= 0x1f_ffff;
        v = (v | v << 32) & 0x1f00000000ffff;
        v = (v | v << 16) & 0x1f0000ff0000ff;
        v = (v | v << 8) & 0x100f00f00f00f00f;
        v = (v | v << 4) & 0x10c30c30c30c30c3;
        (v | v << 2) & 0x1249249249249249
    }
    spread(x) | spread(y) << 1 | spread(z) << 2
}

/// Meshes the volume bounded by `boundary`.
pub fn advance(
    nodes: &MeshNodes,
    boundary: &BoundaryMesh,
    order: FrontOrder,
    blocks: Blocks,
    progress: &mut dyn FnMut(TetProgress),
) -> Result<TetMesh, TetError> {
    let hmax = nodes.size.iter().cloned().fold(0.0, f64::max).max(1e-300);
    let mut f = Front {
        index: NodeIndex::new(&nodes.x),
        x: nodes.x.clone(),
        size: nodes.size.clone(),
        place: nodes.place.clone(),
        faces: FastMap::default(),
        count: vec![0; nodes.x.len()],
        reached: vec![false; nodes.x.len()],
        reached_count: 0,
        hash: BoxHash::new(2.0 * hmax),
        queues: vec![Queue::new()],
        splits: Vec::new(),
        tets: Vec::new(),
        removed: Vec::new(),
        zones: Vec::new(),
        boundary_at: FastMap::default(),
        seq: 0,
        order,
        lo: nodes.x.iter().fold(DVec3::splat(f64::INFINITY), |a, b| a.min(*b)),
        hi: nodes.x.iter().fold(DVec3::splat(f64::NEG_INFINITY), |a, b| a.max(*b)),
        stats: TetStats { boundary_triangles: boundary.triangles.len(), ..TetStats::default() },
    };
    f.split_blocks(blocks);
    for t in &boundary.triangles {
        f.add_face(*t);
        for v in t {
            f.boundary_at.entry(*v).or_default().push(*t);
        }
    }
    // A team of as many threads as the pool has (one per block at most)
    // for the rounds' picks; one block runs alone.
    let workers = if f.splits.is_empty() { 0 } else { rayon::current_num_threads().min(f.queues.len()) - 1 };
    Team::with(workers, |team| f.run(team, progress))?;
    let tets = f.kept_tets();
    Ok(TetMesh {
        nodes: f.x,
        place: f.place,
        size: f.size,
        tets,
        neighbours: Vec::new(),
        boundary: boundary.triangles.iter().zip(&boundary.patch).map(|(t, p)| BoundaryFace { nodes: *t, patch: *p }).collect(),
        stats: f.stats,
    })
}

/// The order in which front faces are advanced. With a Delaunay-conforming
/// boundary the mesh is the same in any order (up to ties); the order sets
/// the front's memory locality.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum FrontOrder {
    /// By the Morton code of the face centroid: the front sweeps the domain
    /// and stays compact in memory (2.5x faster than `SmallestFirst` at
    /// 100k nodes).
    #[default]
    Morton,
    /// Smallest face first (the classic advancing-front order).
    SmallestFirst,
    /// Newest face first (depth first).
    NewestFirst,
}

/// How hard a face is tried.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Effort {
    Normal,
    Wide,
}

impl Front {
    fn add_face(&mut self, f: [u32; 3]) {
        let k = key(f);
        if self.faces.insert(k, f).is_none() {
            for v in f {
                self.count[v as usize] += 1;
                self.reach(v);
            }
            let (c, r) = self.centre_reach(f);
            self.hash.insert(c, r, self.entry(k, f));
            self.enqueue(k, f);
        }
    }

    /// The tets made and not taken out again, grouped by the block of their
    /// centroid, each group in the order made (one block: the order made).
    /// The rounds interleave the blocks; grouped, neighbouring tets stay
    /// near each other in memory for the flips and the stages after.
    fn kept_tets(&self) -> Vec<[u32; 4]> {
        let kept = self.tets.iter().zip(&self.removed).filter(|(_, &r)| !r).map(|(t, _)| *t);
        if self.splits.is_empty() {
            return kept.collect();
        }
        let block = |t: &[u32; 4]| self.block_of(self.morton(t.iter().map(|&i| self.x[i as usize]).sum::<DVec3>() * 0.25));
        let tagged: Vec<(usize, [u32; 4])> = kept.map(|t| (block(&t), t)).collect();
        let mut start = vec![0usize; self.splits.len() + 2];
        for (b, _) in &tagged {
            start[b + 1] += 1;
        }
        for b in 1..start.len() {
            start[b] += start[b - 1];
        }
        let mut out = vec![[0u32; 4]; tagged.len()];
        for (b, t) in tagged {
            out[start[b]] = t;
            start[b] += 1;
        }
        out
    }

    /// Queues face `f` (key `k`) in its block.
    fn enqueue(&mut self, k: [u32; 3], f: [u32; 3]) {
        let prio = self.priority(f);
        let b = self.block_of(prio);
        self.queues[b].push((std::cmp::Reverse(prio), std::cmp::Reverse(k)));
    }

    /// The block holding Morton code (or face priority) `code`.
    fn block_of(&self, code: u64) -> usize {
        self.splits.partition_point(|&s| s <= code)
    }

    /// Cuts the Morton curve into blocks of about `blocks.nodes` nodes, at
    /// most `blocks.max` (Morton order only; other orders stay one queue).
    fn split_blocks(&mut self, blocks: Blocks) {
        let n = self.x.len();
        let blocks = n.checked_div(blocks.nodes).unwrap_or(1).clamp(1, blocks.max.max(1));
        if self.order != FrontOrder::Morton || blocks == 1 {
            return;
        }
        let mut codes: Vec<u64> = (0..n).map(|i| self.morton(self.x[i])).collect();
        codes.sort_unstable();
        self.splits = (1..blocks).map(|b| codes[b * n / blocks]).collect();
        self.splits.dedup();
        self.queues = vec![Queue::new(); self.splits.len() + 1];
    }

    /// Morton code of a point in the nodes' bounding box.
    fn morton(&self, c: DVec3) -> u64 {
        let t = ((c - self.lo) / (self.hi - self.lo).max(DVec3::splat(1e-300))).clamp(DVec3::ZERO, DVec3::ONE) * 2097151.0;
        morton3(t.x as u64, t.y as u64, t.z as u64)
    }

    /// Queue key of a face (smallest first).
    fn priority(&mut self, f: [u32; 3]) -> u64 {
        let p = f.map(|i| self.x[i as usize]);
        match self.order {
            FrontOrder::NewestFirst => {
                self.seq += 1;
                u64::MAX - self.seq
            }
            FrontOrder::Morton => self.morton((p[0] + p[1] + p[2]) / 3.0),
            FrontOrder::SmallestFirst => (p[1] - p[0]).cross(p[2] - p[0]).length().to_bits(),
        }
    }

    fn remove_face(&mut self, k: [u32; 3]) {
        if let Some(f) = self.faces.remove(&k) {
            for v in f {
                self.count[v as usize] -= 1;
            }
            let (c, _) = self.centre_reach(f);
            self.hash.remove(c, self.entry(k, f));
        }
    }

    /// The bucket-hash entry of face `f` (key `k`).
    fn entry(&self, k: [u32; 3], f: [u32; 3]) -> FrontEntry {
        let p = f.map(|i| self.x[i as usize]);
        FrontEntry { key: k, face: f, lo: p[0].min(p[1]).min(p[2]), hi: p[0].max(p[1]).max(p[2]) }
    }

    /// Centroid of a face and its largest distance to a corner.
    fn centre_reach(&self, f: [u32; 3]) -> (DVec3, f64) {
        let p = f.map(|i| self.x[i as usize]);
        let c = (p[0] + p[1] + p[2]) / 3.0;
        (c, p.iter().map(|q| q.distance(c)).fold(0.0, f64::max))
    }

    /// Marks node `v` reached by the front.
    fn reach(&mut self, v: u32) {
        if !std::mem::replace(&mut self.reached[v as usize], true) {
            self.reached_count += 1;
        }
    }

    fn alive(&self, i: u32) -> bool {
        !self.reached[i as usize] || self.count[i as usize] > 0
    }

    fn rank(&self, i: u32) -> Ranked<DVec3> {
        Ranked { p: self.x[i as usize], id: i }
    }

    /// Advances the front in rounds. A round takes the smallest live face
    /// of every block (only the first block's while the wider search is
    /// on), picks a node for each in parallel from the same state, then
    /// makes the tets in block order. A pick whose read region
    /// ([`Reads`]) meets a tet made earlier in the round is redone first,
    /// so every tet is the one the sequential front would make from that
    /// state: the mesh depends on the blocks, never on the threads.
    fn run(&mut self, team: &mut Team<'_>, report: &mut dyn FnMut(TetProgress)) -> Result<(), TetError> {
        let mut waiting: Vec<[u32; 3]> = Vec::new();
        let mut progress = false;
        let mut effort = Effort::Normal;
        let mut batch: Vec<([u32; 3], [u32; 3])> = Vec::new();
        let mut made: Vec<Reads> = Vec::new();
        loop {
            self.gather(&mut batch, effort);
            if batch.is_empty() {
                if waiting.is_empty() {
                    return Ok(());
                }
                if !progress {
                    match effort {
                        Effort::Normal => effort = Effort::Wide,
                        Effort::Wide => {
                            // Last resort: fill a stuck cavity from a new
                            // node at its centre, or insert a node for one
                            // waiting face.
                            if !self.cone_fill(&waiting) && !self.backtrack(&waiting) && !self.insert_for(&waiting) {
                                let f = self.faces.get(&waiting[0]).copied().unwrap_or(waiting[0]);
                                let at = f.iter().map(|&i| self.x[i as usize]).sum::<DVec3>() / 3.0;
                                return Err(TetError::FrontStalled {
                                    at,
                                    open_faces: self.faces.len(),
                                    inserted: self.stats.inserted_nodes,
                                });
                            }
                        }
                    }
                }
                progress = false;
                for k in std::mem::take(&mut waiting) {
                    if let Some(&f) = self.faces.get(&k) {
                        self.enqueue(k, f);
                    }
                }
                continue;
            }
            self.stats.front_rounds += 1;
            if self.stats.front_rounds % PROGRESS_ROUNDS == 0 {
                report(TetProgress::Front {
                    reached: self.reached_count,
                    nodes: self.x.len(),
                    tets: self.tets.len(),
                    open_faces: self.faces.len(),
                });
            }
            let this = &*self;
            let picks: Vec<(Option<u32>, Reads)> = team.map(batch.len(), |i| {
                let mut r = Reads::default();
                (this.pick(batch[i].1, effort, &mut r), r)
            });
            made.clear();
            for (&(k, f), (pick, reads)) in batch.iter().zip(picks) {
                let Some(&now) = self.faces.get(&k) else { continue };
                let pick = if now != f || made.iter().any(|m| m.meets(&reads)) {
                    self.stats.repicked += 1;
                    self.pick(now, effort, &mut Reads::default())
                } else {
                    pick
                };
                match pick {
                    Some(p) => {
                        if effort == Effort::Wide {
                            self.stats.relaxed += 1;
                        }
                        let mut m = Reads::default();
                        let (lo, hi) = tet_box(&[now[0], now[1], now[2], p].map(|i| self.x[i as usize]));
                        m.boxed(lo, hi);
                        made.push(m);
                        self.make_tet(now, p);
                        progress = true;
                        effort = Effort::Normal;
                    }
                    None => {
                        self.stats.postponed += 1;
                        waiting.push(k);
                    }
                }
            }
        }
    }

    /// This round's faces: the smallest live face of each block in block
    /// order, or of the first block that has one when `effort` is wide.
    fn gather(&mut self, batch: &mut Vec<([u32; 3], [u32; 3])>, effort: Effort) {
        batch.clear();
        for q in &mut self.queues {
            while let Some((_, std::cmp::Reverse(k))) = q.pop() {
                if let Some(&f) = self.faces.get(&k) {
                    batch.push((k, f));
                    break;
                }
            }
            if effort == Effort::Wide && !batch.is_empty() {
                return;
            }
        }
    }

    fn make_tet(&mut self, f: [u32; 3], p: u32) {
        let [a, b, c] = f;
        self.remove_face(key(f));
        self.reach(p);
        for nf in [[a, b, p], [b, c, p], [c, a, p]] {
            let k = key(nf);
            if self.faces.contains_key(&k) {
                self.remove_face(k);
            } else {
                self.add_face(nf);
            }
        }
        self.tets.push([a, b, c, p]);
        self.removed.push(false);
    }

    /// The node to advance face `f` with, if any is acceptable.
    fn pick(&self, f: [u32; 3], effort: Effort, reads: &mut Reads) -> Option<u32> {
        let [a, b, c] = f;
        let p = f.map(|i| self.x[i as usize]);
        let centre = (p[0] + p[1] + p[2]) / 3.0;
        if self.zones.iter().any(|(z, r)| z.distance(centre) < *r) {
            return self.pick_by_quality(f, effort, reads);
        }
        let longest = p[0].distance(p[1]).max(p[1].distance(p[2])).max(p[2].distance(p[0]));
        let h = f.iter().map(|&i| self.size[i as usize]).fold(longest, f64::max);
        let radius = match effort {
            Effort::Normal => 1.5 * h,
            Effort::Wide => 2.0 * 3f64.sqrt() * h * 1.5,
        };
        let on_side = |q: u32| q != a && q != b && q != c && self.alive(q) && orient3d(p[0], p[1], p[2], self.x[q as usize]) > 0;
        reads.ball(centre, radius);
        let mut cands: Vec<u32> = self.index.within(centre, radius).into_iter().filter(|&q| on_side(q)).collect();
        let tri = [self.rank(a), self.rank(b), self.rank(c)];
        // `verified`: the pick is Delaunay among all live nodes (its whole
        // circumsphere was searched), so no live node can lie in the tet;
        // any other pick has the tet searched for nodes explicitly.
        let mut first = true;
        let mut verified = false;
        // Picks tried per face: the Delaunay one and its next-best
        // successors (a face that needs more waits for its neighbours).
        let mut tries = match effort {
            Effort::Normal => 12,
            Effort::Wide => 40,
        };
        while !cands.is_empty() && tries > 0 {
            let mut best = cands[0];
            for &q in &cands[1..] {
                if insphere([tri[0], tri[1], tri[2], self.rank(best)], self.rank(q)) > 0 {
                    best = q;
                }
            }
            if first {
                // Verify against every live node of the pick's circumsphere
                // on the unmeshed side (it may reach past the search ball).
                // That part of the ball lies within the face's circumcircle
                // ball when the sphere's centre is on the meshed side.
                verified = false;
                if let Some((cc, r)) = circumsphere(p[0], p[1], p[2], self.x[best as usize]) {
                    verified = true;
                    let (fc, fr) = face_circumcircle(p[0], p[1], p[2]);
                    let normal = (p[1] - p[0]).cross(p[2] - p[0]);
                    let (qc, qr) = if (cc - fc).dot(normal) > 0.0 && fr < r { (fc, fr) } else { (cc, r) };
                    let sphere = [tri[0], tri[1], tri[2], self.rank(best)];
                    let qr = qr * (1.0 + 1e-9) + 1e-12 * h;
                    reads.ball(qc, qr);
                    let more: Vec<u32> = self
                        .index
                        .within(qc, qr)
                        .into_iter()
                        .filter(|&q| !cands.contains(&q) && on_side(q) && insphere(sphere, self.rank(q)) > 0)
                        .collect();
                    if !more.is_empty() {
                        cands.extend(more);
                        continue;
                    }
                }
            }
            // A verified pick is the Delaunay tet: taken even when flat
            // (flips improve it later); an unverified one may not be.
            let sliver = !(first && verified) && effort == Effort::Normal && self.boundary_sliver(f, best);
            if !sliver && self.acceptable(f, best, !(first && verified), reads) {
                return Some(best);
            }
            first = false;
            tries -= 1;
            cands.retain(|&q| q != best);
        }
        None
    }

    /// Inside a backtracked zone: the acceptable node giving the best tet
    /// (smallest radius ratio), ties to the lower id.
    fn pick_by_quality(&self, f: [u32; 3], effort: Effort, reads: &mut Reads) -> Option<u32> {
        let p = f.map(|i| self.x[i as usize]);
        let centre = (p[0] + p[1] + p[2]) / 3.0;
        let longest = p[0].distance(p[1]).max(p[1].distance(p[2])).max(p[2].distance(p[0]));
        let h = f.iter().map(|&i| self.size[i as usize]).fold(longest, f64::max);
        let radius = if effort == Effort::Normal { 2.0 * h } else { 4.0 * h };
        reads.ball(centre, radius);
        let mut scored: Vec<(f64, u32)> = self
            .index
            .within(centre, radius)
            .into_iter()
            .filter(|&q| !f.contains(&q) && self.alive(q) && orient3d(p[0], p[1], p[2], self.x[q as usize]) > 0)
            .map(|q| (super::radius_ratio([p[0], p[1], p[2], self.x[q as usize]]), q))
            .collect();
        scored.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        scored.into_iter().take(40).map(|(_, q)| q).find(|&q| self.acceptable(f, q, true, reads))
    }

    /// Recovery: take out every tet with a corner within a ball around the
    /// first stuck cavity (radius 3 h, growing with each backtrack of the
    /// same spot) and let the front re-mesh the ball choosing by tet
    /// quality instead of the Delaunay criterion (which, from the same
    /// state, would rebuild the same dead end). At most [`MAX_BACKTRACKS`]
    /// per mesh. True when tets were removed.
    fn backtrack(&mut self, waiting: &[[u32; 3]]) -> bool {
        if self.zones.len() >= MAX_BACKTRACKS {
            return false;
        }
        let Some(f) = waiting.iter().find_map(|k| self.faces.get(k).copied()) else { return false };
        let centre = f.iter().map(|&i| self.x[i as usize]).sum::<DVec3>() / 3.0;
        let h = f.iter().map(|&i| self.size[i as usize]).fold(0.0, f64::max);
        let again = self.zones.iter().filter(|(z, r)| z.distance(centre) < *r).count();
        let r = 3.0 * h * (1.0 + again as f64);
        let victims: Vec<usize> = (0..self.tets.len())
            .filter(|&t| !self.removed[t] && self.tets[t].iter().any(|&v| self.x[v as usize].distance(centre) < r))
            .collect();
        if victims.is_empty() {
            return false;
        }
        self.stats.backtracked_tets += victims.len();
        for t in victims {
            self.remove_tet(t);
        }
        self.zones.push((centre, r + 2.0 * h));
        true
    }

    /// Takes tet `t` out: each of its faces leaves the front if it was on
    /// it, else joins it facing the freed space.
    fn remove_tet(&mut self, t: usize) {
        self.removed[t] = true;
        let tet = self.tets[t];
        for k in 0..4 {
            let f = super::face_of(tet, k);
            let fk = key(f);
            if self.faces.contains_key(&fk) {
                self.remove_face(fk);
            } else {
                // Outward from the removed tet: the freed space is on its
                // positive side.
                self.add_face(f);
            }
        }
        for v in tet {
            if self.count[v as usize] == 0 {
                // No front face left at v: every tet around it is gone.
                if std::mem::replace(&mut self.reached[v as usize], false) {
                    self.reached_count -= 1;
                }
            }
        }
    }

    /// Whether tet (f, p) crosses no front face and, if `check_nodes`,
    /// contains no live node. What it reads is added to `reads`.
    fn acceptable(&self, f: [u32; 3], p: u32, check_nodes: bool, reads: &mut Reads) -> bool {
        let [a, b, c] = f;
        let v = [a, b, c, p];
        let x = v.map(|i| self.x[i as usize]);
        let (lo, hi) = tet_box(&x);
        // The face map and front hash are read within the tet's box.
        reads.boxed(lo, hi);
        if check_nodes {
            let centre = (x[0] + x[1] + x[2] + x[3]) * 0.25;
            let r = x.iter().map(|q| q.distance(centre)).fold(0.0, f64::max);
            reads.ball(centre, r);
            for q in self.index.within(centre, r) {
                if v.contains(&q) || !self.alive(q) {
                    continue;
                }
                let y = self.x[q as usize];
                let inside = orient3d(x[0], x[1], x[2], y) >= 0
                    && orient3d(x[0], x[3], x[1], y) >= 0
                    && orient3d(x[1], x[3], x[2], y) >= 0
                    && orient3d(x[0], x[2], x[3], y) >= 0;
                if inside {
                    return false;
                }
            }
        }
        let new_faces = [[a, b, p], [b, c, p], [c, a, p]];
        let fk = key(f);
        if new_faces.iter().any(|nf| !self.faces.contains_key(&key(*nf)) && self.lies_on_boundary(*nf)) {
            return false;
        }
        // Float pre-filter (never decides a conflict, only skips exact
        // tests): a front face whose vertices other than those it shares
        // with the tet lie clearly outside one face plane of the tet that
        // holds all the shared ones can touch the tet only in what they
        // share. The margin is far above the rounding error of the plane
        // test.
        let tet = [a, b, c, p];
        let planes: Vec<([u32; 3], DVec3, f64)> = (0..4)
            .map(|k| {
                let fv = super::face_of(tet, k);
                let q = fv.map(|i| self.x[i as usize]);
                let n = (q[1] - q[0]).cross(q[2] - q[0]);
                let scale = (hi - lo).max_element().max(1e-300);
                (fv, n, n.dot(q[0]) + 1e-9 * n.length() * scale)
            })
            .collect();
        let separated = |g: &[u32; 3], gx: &[DVec3; 3]| {
            planes.iter().any(|(fv, n, limit)| {
                let mut any_free = false;
                for (i, &v) in g.iter().enumerate() {
                    if tet.contains(&v) {
                        if !fv.contains(&v) {
                            return false;
                        }
                    } else {
                        any_free = true;
                        if n.dot(gx[i]) <= *limit {
                            return false;
                        }
                    }
                }
                any_free
            })
        };
        let mut conflict = false;
        self.hash.query(lo, hi, |e| {
            if conflict || e.key == fk || e.lo.cmpgt(hi).any() || e.hi.cmplt(lo).any() {
                return;
            }
            let (k, g) = (e.key, e.face);
            let gx = g.map(|i| self.x[i as usize]);
            if separated(&g, &gx) {
                return;
            }
            for nf in new_faces {
                if key(nf) != k && faces_conflict(nf, g, &self.x) {
                    conflict = true;
                    return;
                }
            }
        });
        if conflict {
            return false;
        }
        true
    }

    /// A flat tet whose four corners are all boundary nodes: on a curved
    /// patch such tets cut chords just under the surface and leave thin
    /// lens-shaped gaps between the chord faces and the boundary triangles
    /// that no tet can fill (seen on spheres, whose boundary nodes are all
    /// nearly co-spherical). Skipped unless the front is stuck.
    fn boundary_sliver(&self, f: [u32; 3], p: u32) -> bool {
        if self.place[p as usize] == NodePlace::Interior || f.iter().any(|&v| self.place[v as usize] == NodePlace::Interior) {
            return false;
        }
        let x = [f[0], f[1], f[2], p].map(|i| self.x[i as usize]);
        super::radius_ratio(x) > BOUNDARY_SLIVER
    }

    /// Whether a face that is not a boundary triangle would lie on the
    /// boundary: all three corners are boundary nodes and, at one of them,
    /// the face is in the plane of a boundary triangle and overlaps it
    /// there (exact). Such a face would leave a flat, unfillable gap
    /// between itself and the boundary triangles (seen on faceted spheres,
    /// where the nodes of one STL facet are exactly coplanar). A face in
    /// the plane but beside the boundary triangles is inside the domain:
    /// where a planar patch meets a curve at a concave edge (a boss on a
    /// plate), faces of three rim nodes cross the boss on the plate's
    /// plane.
    fn lies_on_boundary(&self, f: [u32; 3]) -> bool {
        if f.iter().any(|&v| self.place[v as usize] == NodePlace::Interior) {
            return false;
        }
        let x = f.map(|i| self.x[i as usize]);
        for (k, v) in f.iter().enumerate() {
            let (o1, o2) = (x[(k + 1) % 3], x[(k + 2) % 3]);
            for t in self.boundary_at.get(v).map(Vec::as_slice).unwrap_or(&[]) {
                let q = t.map(|i| self.x[i as usize]);
                if orient3d(q[0], q[1], q[2], o1) != 0 || orient3d(q[0], q[1], q[2], o2) != 0 {
                    continue;
                }
                let j = t.iter().position(|u| u == v).unwrap_or(0);
                if sectors_overlap(x[k], [o1, o2], [q[(j + 1) % 3], q[(j + 2) % 3]]) {
                    return true;
                }
            }
        }
        false
    }

    /// Recovery: group the waiting faces into cavities (connected through
    /// shared edges); for the first cavity, put a new node at the candidate
    /// point (the mean of its corners, its face centroids moved inwards,
    /// midpoints towards its corners) that sees the most of its faces, and
    /// cone to it every face it sees whose tet is acceptable. A star-shaped
    /// cavity is filled at once; another is split, and the front goes on
    /// with the new node. True when a tet was made (the node is counted as
    /// inserted).
    fn cone_fill(&mut self, waiting: &[[u32; 3]]) -> bool {
        let live: Vec<[u32; 3]> = waiting.iter().filter_map(|k| self.faces.get(k).copied()).collect();
        // Components by shared edges (union-find over face indices).
        let mut parent: Vec<usize> = (0..live.len()).collect();
        fn find(p: &mut [usize], mut i: usize) -> usize {
            while p[i] != i {
                p[i] = p[p[i]];
                i = p[i];
            }
            i
        }
        let mut by_edge: FastMap<(u32, u32), usize> = FastMap::default();
        for (i, f) in live.iter().enumerate() {
            for k in 0..3 {
                let (a, b) = (f[k], f[(k + 1) % 3]);
                let e = (a.min(b), a.max(b));
                if let Some(&j) = by_edge.get(&e) {
                    let (ri, rj) = (find(&mut parent, i), find(&mut parent, j));
                    if ri != rj {
                        parent[ri.max(rj)] = ri.min(rj);
                    }
                } else {
                    by_edge.insert(e, i);
                }
            }
        }
        let mut comps: FastMap<usize, Vec<[u32; 3]>> = FastMap::default();
        for (i, f) in live.iter().enumerate() {
            let r = find(&mut parent, i);
            comps.entry(r).or_default().push(*f);
        }
        let mut order: Vec<usize> = comps.keys().copied().collect();
        order.sort_unstable();
        for r in order {
            let comp = &comps[&r];
            let mut verts: Vec<u32> = comp.iter().flatten().copied().collect();
            verts.sort_unstable();
            verts.dedup();
            // Try the mean of the corners, then each face's centroid moved
            // into the cavity: the first point that sees every face.
            let mean = verts.iter().map(|&v| self.x[v as usize]).sum::<DVec3>() / verts.len() as f64;
            let mut centres = vec![mean];
            for f in comp {
                let p = f.map(|i| self.x[i as usize]);
                let c = (p[0] + p[1] + p[2]) / 3.0;
                let n = (p[1] - p[0]).cross(p[2] - p[0]);
                let l = p[0].distance(p[1]).max(p[1].distance(p[2])).max(p[2].distance(p[0]));
                if let Some(n) = n.try_normalize() {
                    for t in [0.3, 0.15] {
                        centres.push(c - n * (t * l));
                    }
                }
            }
            for &v in &verts {
                centres.push((mean + self.x[v as usize]) * 0.5);
            }
            // The point that sees the most faces of the cavity (all of them
            // when it is star-shaped); ties to the earliest candidate.
            let seen = |s: DVec3| -> usize {
                comp.iter()
                    .filter(|f| {
                        let p = f.map(|i| self.x[i as usize]);
                        orient3d(p[0], p[1], p[2], s) > 0
                    })
                    .count()
            };
            let mut best: Option<(usize, DVec3)> = None;
            for c in centres {
                let n = seen(c);
                if best.is_none_or(|(bn, _)| n > bn) {
                    best = Some((n, c));
                }
            }
            let Some((n, s)) = best else { continue };
            if n < comp.len() || !self.inside_cavity(comp, s) {
                continue;
            }
            let size = verts.iter().map(|&v| self.size[v as usize]).sum::<f64>() / verts.len() as f64;
            let id = self.push_candidate(s, size);
            if comp.iter().all(|f| self.acceptable(*f, id, true, &mut Reads::default())) {
                self.commit_candidate(id);
                for f in comp {
                    if let Some(&g) = self.faces.get(&key(*f)) {
                        self.make_tet(g, id);
                    }
                }
                return true;
            }
            self.pop_candidate();
        }
        false
    }

    /// Appends a node that recovery may insert at `s`; it is not indexed
    /// until [`Self::commit_candidate`]. Returns its id.
    fn push_candidate(&mut self, s: DVec3, size: f64) -> u32 {
        let id = self.x.len() as u32;
        self.x.push(s);
        self.size.push(size);
        self.place.push(NodePlace::Interior);
        self.count.push(0);
        self.reached.push(false);
        id
    }

    /// Keeps the candidate node `id` (the last pushed): indexed, counted.
    fn commit_candidate(&mut self, id: u32) {
        let pushed = self.index.push(self.x[id as usize]);
        debug_assert_eq!(pushed, id);
        self.stats.inserted_nodes += 1;
    }

    /// Drops the last candidate node.
    fn pop_candidate(&mut self) {
        self.x.pop();
        self.size.pop();
        self.place.pop();
        self.count.pop();
        self.reached.pop();
    }

    /// Whether `s` is inside the closed cavity bounded by `faces` (front
    /// faces, unmeshed side positive): winding number by solid angles.
    fn inside_cavity(&self, faces: &[[u32; 3]], s: DVec3) -> bool {
        let mut omega = 0.0;
        for f in faces {
            let [a, b, c] = f.map(|i| self.x[i as usize] - s);
            let (la, lb, lc) = (a.length(), b.length(), c.length());
            let num = a.dot(b.cross(c));
            let den = la * lb * lc + a.dot(b) * lc + a.dot(c) * lb + b.dot(c) * la;
            omega += 2.0 * num.atan2(den);
        }
        // The unmeshed side is orient3d > 0, against the right-hand
        // normals: they point out of the cavity, and a point inside sees a
        // winding of +4 pi.
        omega > 2.0 * std::f64::consts::PI
    }

    /// Last-resort recovery: for one of the waiting faces, insert a node on
    /// its unmeshed side such that the new tet is acceptable. True on
    /// success.
    fn insert_for(&mut self, waiting: &[[u32; 3]]) -> bool {
        if self.stats.inserted_nodes >= 16 + self.count.len() / 100 {
            return false;
        }
        for k in waiting {
            let Some(&f) = self.faces.get(k) else { continue };
            let p = f.map(|i| self.x[i as usize]);
            let n = (p[1] - p[0]).cross(p[2] - p[0]);
            let Some(n) = n.try_normalize() else { continue };
            // The unmeshed side is where orient3d > 0, opposite to n.
            let inward = -n;
            let centre = (p[0] + p[1] + p[2]) / 3.0;
            let longest = p[0].distance(p[1]).max(p[1].distance(p[2])).max(p[2].distance(p[0]));
            for scale in [0.5, 0.3, 0.15, 0.05] {
                let s = centre + inward * (scale * longest);
                if orient3d(p[0], p[1], p[2], s) <= 0 {
                    continue;
                }
                let size = f.iter().map(|&i| self.size[i as usize]).sum::<f64>() / 3.0;
                let id = self.push_candidate(s, size);
                if self.acceptable(f, id, true, &mut Reads::default()) {
                    self.commit_candidate(id);
                    self.make_tet(f, id);
                    return true;
                }
                self.pop_candidate();
            }
        }
        false
    }
}

/// Whether two triangles (node ids) meet anywhere other than in the
/// vertices and edges they share.
fn faces_conflict(s: [u32; 3], t: [u32; 3], x: &[DVec3]) -> bool {
    let sx = s.map(|i| x[i as usize]);
    let tx = t.map(|i| x[i as usize]);
    let shared: Vec<(usize, usize)> = (0..3).flat_map(|i| (0..3).map(move |j| (i, j))).filter(|&(i, j)| s[i] == t[j]).collect();
    match shared.len() {
        0 => triangles_intersect(&sx, &tx),
        1 => {
            let (i, j) = shared[0];
            if triangles_cross_at_vertex(&sx, i, &tx, j) {
                return true;
            }
            // Coplanar triangles around the shared vertex overlap where
            // their angles there do.
            let coplanar = (0..3).all(|k| orient3d(sx[0], sx[1], sx[2], tx[k]) == 0);
            coplanar && sectors_overlap(sx[i], [sx[(i + 1) % 3], sx[(i + 2) % 3]], [tx[(j + 1) % 3], tx[(j + 2) % 3]])
        }
        2 => {
            // Sharing an edge: they overlap only if coplanar with the third
            // vertices on the same side of the edge.
            let si = (0..3).find(|&i| !shared.iter().any(|&(a, _)| a == i)).unwrap_or(0);
            let tj = (0..3).find(|&j| !shared.iter().any(|&(_, b)| b == j)).unwrap_or(0);
            if orient3d(sx[0], sx[1], sx[2], tx[tj]) != 0 {
                return false;
            }
            let (e0, e1) = (sx[shared[0].0], sx[shared[1].0]);
            // Same side of the edge within the common plane: the normals of
            // (e0, e1, s_third) and (e0, e1, t_third) point the same way.
            let ns = (e1 - e0).cross(sx[si] - e0);
            let nt = (e1 - e0).cross(tx[tj] - e0);
            ns.dot(nt) > 0.0
        }
        _ => false,
    }
}

/// Whether the angles at apex `v` of two coplanar triangles (v, a0, a1) and
/// (v, b0, b1) share an open piece of the plane. Exact sides (orient3d
/// against a point off the plane): they do exactly when a side ray of one
/// is strictly inside the other's angle, or, for angles with the same two
/// rays, when one angle's interior direction is inside the other.
fn sectors_overlap(v: DVec3, a: [DVec3; 2], b: [DVec3; 2]) -> bool {
    let n = (a[0] - v).cross(a[1] - v);
    let n = if n.length_squared() > 0.0 { n } else { (b[0] - v).cross(b[1] - v) };
    let up = v + n.normalize_or_zero() * (a[0] - v).length().max((b[0] - v).length());
    // Strictly inside the angle (v; r0, r1), r0 to r1 counter-clockwise
    // about n or the other way.
    let inside = |r: [DVec3; 2], d: DVec3| {
        let turn = orient3d(v, r[0], r[1], up);
        turn != 0 && orient3d(v, r[0], d, up) == turn && orient3d(v, d, r[1], up) == turn
    };
    let mid = |r: [DVec3; 2]| v + (r[0] - v).normalize_or_zero() + (r[1] - v).normalize_or_zero();
    a.iter().any(|&d| inside(b, d)) || b.iter().any(|&d| inside(a, d)) || inside(b, mid(a)) || inside(a, mid(b))
}

/// Centre and radius of the circle through a triangle's corners (in its
/// plane).
fn face_circumcircle(a: DVec3, b: DVec3, c: DVec3) -> (DVec3, f64) {
    let (u, v) = (b - a, c - a);
    let w = u.cross(v);
    let o = a + (v.length_squared() * w.cross(u) + u.length_squared() * v.cross(w)) / (2.0 * w.length_squared());
    (o, o.distance(a).max(o.distance(b)).max(o.distance(c)))
}

/// Centre and radius of the sphere through four points (None when flat).
fn circumsphere(a: DVec3, b: DVec3, c: DVec3, d: DVec3) -> Option<(DVec3, f64)> {
    let (ba, ca, da) = (b - a, c - a, d - a);
    let det = 2.0 * ba.dot(ca.cross(da));
    if det.abs() < 1e-300 {
        return None;
    }
    let off = (ca.cross(da) * ba.length_squared() + da.cross(ba) * ca.length_squared() + ba.cross(ca) * da.length_squared()) / det;
    let r = off.length();
    r.is_finite().then_some((a + off, r))
}

#[cfg(test)]
mod tests {
    use super::sectors_overlap;
    use glam::DVec3;

    /// The angle cases at one apex in the plane z = 0: crossing, nested,
    /// equal, sharing one ray on the same or the other side, apart.
    #[test]
    fn sectors_overlap_in_every_case() {
        let v = DVec3::new(0.5, 0.25, 0.0);
        let at = |deg: f64| v + DVec3::new(deg.to_radians().cos(), deg.to_radians().sin(), 0.0) * 2.0;
        let cases = [
            ((0.0, 60.0), (30.0, 90.0), true),
            ((0.0, 90.0), (20.0, 40.0), true),
            ((0.0, 90.0), (0.0, 90.0), true),
            ((0.0, 90.0), (90.0, 0.0), true),
            ((0.0, 40.0), (0.0, 80.0), true),
            ((0.0, 40.0), (-40.0, 0.0), false),
            ((0.0, 40.0), (40.0, 80.0), false),
            ((0.0, 40.0), (100.0, 170.0), false),
            ((0.0, 40.0), (180.0, 220.0), false),
        ];
        for ((a0, a1), (b0, b1), want) in cases {
            let (a, b) = ([at(a0), at(a1)], [at(b0), at(b1)]);
            assert_eq!(sectors_overlap(v, a, b), want, "({a0}, {a1}) and ({b0}, {b1})");
            assert_eq!(sectors_overlap(v, b, a), want, "({b0}, {b1}) and ({a0}, {a1})");
        }
    }
}
