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

mod accept;
mod order;
mod pick;
mod recover;

use super::predicates::{insphere, orient3d, Ranked};
use super::spatial::{morton3, BoxHash, FastMap, NodeIndex};
use super::team::Team;
use super::{BoundaryFace, BoundaryMesh, MeshNodes, NodePlace, TetError, TetMesh, TetProgress, TetStats};
use crate::geometry::predicates::{triangles_cross_at_vertex, triangles_intersect};
use accept::tet_box;
use glam::DVec3;
pub use order::{Blocks, FrontOrder, DEFAULT_BLOCK_NODES, DEFAULT_MAX_BLOCKS};
use pick::Reads;

/// The front reports its progress every this many rounds.
const PROGRESS_ROUNDS: usize = 4096;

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
}
