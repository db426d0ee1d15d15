//! Neighbour lists with a Verlet skin, built by a uniform grid or a k-d tree
//! (kiddo); both give the same lists, so the choice changes speed only.
//!
//! Two cells interact only within [`REACH`] max(dA, dB). A list built with
//! the margin `skin` max(dA, dB) stays valid until some cell has moved more
//! than `skin` d / 2 since the build (two cells approaching each other close
//! the gap at most twice as fast), so lists are rebuilt only when cells have
//! moved enough, not every iteration. Lists are sorted by cell index, so force
//! sums are in a fixed order.

use super::grid::UniformGrid;
use super::model::REACH;
use glam::DVec3;
use kiddo::{ImmutableKdTree, SquaredEuclidean};
use rayon::prelude::*;

/// How candidate pairs are found.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
pub enum NeighbourSearch {
    /// Uniform grid of buckets of the largest interaction reach: O(n), best
    /// for uniform sizes.
    Grid,
    /// k-d tree with a per-cell query radius, then made symmetric: best for
    /// strongly graded sizes (the paper's finding, Section 11).
    KdTree,
    /// The grid unless the largest cell is more than `AUTO_KD_RATIO` (4) times
    /// the smallest: the grid builds faster at mild grades, the k-d tree at
    /// strong ones (benches/RESULTS.md).
    Auto,
}

/// Size ratio above which [`NeighbourSearch::Auto`] takes the k-d tree.
pub const AUTO_KD_RATIO: f64 = 4.0;

impl NeighbourSearch {
    /// The concrete search for cells of these sizes.
    pub fn resolve(self, size: &[f64]) -> NeighbourSearch {
        match self {
            NeighbourSearch::Auto => {
                let (lo, hi) = size.iter().fold((f64::INFINITY, 0.0f64), |(lo, hi), &d| (lo.min(d), hi.max(d)));
                if hi > AUTO_KD_RATIO * lo {
                    NeighbourSearch::KdTree
                } else {
                    NeighbourSearch::Grid
                }
            }
            s => s,
        }
    }
}

/// Per-cell neighbour lists.
#[derive(Clone, Debug)]
pub struct NeighbourLists {
    start: Vec<u32>,
    items: Vec<u32>,
    /// Positions at build time, for staleness.
    anchor: Vec<DVec3>,
    skin: f64,
}

impl NeighbourLists {
    /// Builds the lists of every cell: all j with
    /// |xi - xj| < (REACH + skin) max(di, dj).
    pub fn build(x: &[DVec3], size: &[f64], search: NeighbourSearch, skin: f64) -> Self {
        let n = x.len();
        let factor = REACH + skin;
        let within = |i: usize, j: usize| x[i].distance_squared(x[j]) < (factor * size[i].max(size[j])).powi(2);
        let mut lists: Vec<Vec<u32>> = match search.resolve(size) {
            NeighbourSearch::Grid => {
                let dmax = size.iter().copied().fold(0.0, f64::max);
                let grid = UniformGrid::build(x, factor * dmax);
                (0..n)
                    .into_par_iter()
                    .map(|i| {
                        let mut l = Vec::with_capacity(64);
                        grid.for_each_candidate(x[i], |j| {
                            let j = j as usize;
                            if j != i && within(i, j) {
                                l.push(j as u32);
                            }
                        });
                        l.sort_unstable();
                        l
                    })
                    .collect()
            }
            NeighbourSearch::KdTree | NeighbourSearch::Auto => {
                let pts: Vec<[f64; 3]> = x.iter().map(|p| p.to_array()).collect();
                let tree: ImmutableKdTree<f64, 3> = ImmutableKdTree::new_from_slice(&pts).expect("finite cell positions");
                // Each cell finds the cells within its own reach; pairs where
                // the other cell is the larger are found from that side.
                let found: Vec<Vec<u32>> = (0..n)
                    .into_par_iter()
                    .map(|i| {
                        let r = factor * size[i];
                        let hits = tree.query(&pts[i]).within::<SquaredEuclidean<f64>>(r * r).unsorted().execute();
                        hits.into_iter().map(|h| h.item).filter(|&j| j as usize != i && within(i, j as usize)).collect()
                    })
                    .collect();
                let mut lists = found.clone();
                for (i, l) in found.iter().enumerate() {
                    for &j in l {
                        if size[j as usize] < size[i] {
                            lists[j as usize].push(i as u32);
                        }
                    }
                }
                lists.par_iter_mut().for_each(|l| {
                    l.sort_unstable();
                    l.dedup();
                });
                lists
            }
        };
        let mut start = Vec::with_capacity(n + 1);
        start.push(0u32);
        let mut items = Vec::with_capacity(lists.iter().map(Vec::len).sum());
        for l in lists.iter_mut() {
            items.append(l);
            start.push(items.len() as u32);
        }
        NeighbourLists { start, items, anchor: x.to_vec(), skin }
    }

    /// Neighbours of cell `i`, ascending.
    pub fn of(&self, i: usize) -> &[u32] {
        &self.items[self.start[i] as usize..self.start[i + 1] as usize]
    }

    /// Number of cells the lists were built for.
    pub fn len(&self) -> usize {
        self.anchor.len()
    }

    /// True when built for no cell.
    pub fn is_empty(&self) -> bool {
        self.anchor.is_empty()
    }

    /// True when some cell has moved too far for the lists to be complete.
    pub fn stale(&self, x: &[DVec3], size: &[f64]) -> bool {
        if x.len() != self.anchor.len() {
            return true;
        }
        x.par_iter().zip(&self.anchor).zip(size).any(|((p, a), d)| p.distance_squared(*a) >= (0.5 * self.skin * d).powi(2))
    }

    /// Total number of list entries.
    pub fn pairs(&self) -> usize {
        self.items.len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grid_and_kd_tree_give_the_same_lists_as_brute_force() {
        let mut s = 11u64;
        let mut rnd = || {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64
        };
        let x: Vec<DVec3> = (0..1500).map(|_| DVec3::new(rnd(), rnd(), rnd()) * 12.0).collect();
        // Strongly graded sizes: 0.4 .. 1.6 along x.
        let size: Vec<f64> = x.iter().map(|p| 0.4 + 0.1 * p.x).collect();
        let skin = 0.3;
        let g = NeighbourLists::build(&x, &size, NeighbourSearch::Grid, skin);
        let k = NeighbourLists::build(&x, &size, NeighbourSearch::KdTree, skin);
        for i in 0..x.len() {
            let brute: Vec<u32> =
                (0..x.len()).filter(|&j| j != i && x[i].distance(x[j]) < (REACH + skin) * size[i].max(size[j])).map(|j| j as u32).collect();
            assert_eq!(g.of(i), &brute[..], "grid, cell {i}");
            assert_eq!(k.of(i), &brute[..], "kd-tree, cell {i}");
        }
        assert!(!g.stale(&x, &size));
        let mut moved = x.clone();
        moved[7].x += 0.2 * size[7];
        assert!(g.stale(&moved, &size));
    }
}
