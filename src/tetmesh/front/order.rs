//! The front's order: faces queued by the Morton code of their centroids
//! (or by size, or newest first), the Morton curve cut into blocks for
//! the parallel rounds, and the kept tets grouped by block.

use super::*;

/// Default nodes per block of the parallel front: a block is a range of
/// Morton codes holding about this many nodes, and each round advances the
/// smallest face of every block. Blocks this large keep the fronts of one
/// round far enough apart that almost no pick reads what another one's tet
/// writes; a mesh of fewer nodes is one block (one face per round, the
/// sequential order).
pub const DEFAULT_BLOCK_NODES: usize = 25_000;

/// Default most blocks of the parallel front. Interleaving blocks costs each
/// thread its cache locality (consecutive picks of one block read the same
/// buckets and nodes), so many blocks eat what the parallel picks gain;
/// eight keep most of it (benches/RESULTS.md, "Design figures").
pub const DEFAULT_MAX_BLOCKS: usize = 8;

/// How the parallel front cuts the Morton curve: blocks of about `nodes`
/// nodes, at most `max` of them (0 or 1 either way: one block).
#[derive(Clone, Copy, Debug)]
pub struct Blocks {
    pub nodes: usize,
    pub max: usize,
}

/// The order in which front faces are advanced. With a Delaunay-conforming
/// boundary the mesh is the same in any order (up to ties); the order sets
/// the front's memory locality.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum FrontOrder {
    /// By the Morton code of the face centroid: the front sweeps the domain
    /// and stays compact in memory (the fastest order; benches/RESULTS.md).
    #[default]
    Morton,
    /// Smallest face first (the classic advancing-front order).
    SmallestFirst,
    /// Newest face first (depth first).
    NewestFirst,
}

impl Front {
    /// The tets made and not taken out again, grouped by the block of their
    /// centroid, each group in the order made (one block: the order made).
    /// The rounds interleave the blocks; grouped, neighbouring tets stay
    /// near each other in memory for the flips and the stages after.
    pub(super) fn kept_tets(&self) -> Vec<[u32; 4]> {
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
    pub(super) fn enqueue(&mut self, k: [u32; 3], f: [u32; 3]) {
        let prio = self.priority(f);
        let b = self.block_of(prio);
        self.queues[b].push((std::cmp::Reverse(prio), std::cmp::Reverse(k)));
    }

    /// The block holding Morton code (or face priority) `code`.
    pub(super) fn block_of(&self, code: u64) -> usize {
        self.splits.partition_point(|&s| s <= code)
    }

    /// Cuts the Morton curve into blocks of about `blocks.nodes` nodes, at
    /// most `blocks.max` (Morton order only; other orders stay one queue).
    pub(super) fn split_blocks(&mut self, blocks: Blocks) {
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
    pub(super) fn morton(&self, c: DVec3) -> u64 {
        let t = ((c - self.lo) / (self.hi - self.lo).max(DVec3::splat(1e-300))).clamp(DVec3::ZERO, DVec3::ONE) * 2097151.0;
        morton3(t.x as u64, t.y as u64, t.z as u64)
    }

    /// Queue key of a face (smallest first).
    pub(super) fn priority(&mut self, f: [u32; 3]) -> u64 {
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
}
