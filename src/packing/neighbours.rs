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

/// Verlet pair lists in which every pair is stored once, at one of its
/// moving ("active") cells: at the lower-indexed one when both move, at the
/// moving one otherwise; pairs of two fixed cells are not stored. The pair
/// force is antisymmetric in the reciprocal model (Newton's third law), so
/// one evaluation serves both cells: half the arithmetic of per-cell lists.
/// Each cell also has the positions of the pairs stored at other cells
/// (`incoming`), so its force is gathered without shared accumulators.
#[derive(Clone, Debug)]
pub struct NeighbourLists {
    /// `start[i]..start[i + 1]` indexes `items`: cell i's stored partners,
    /// ascending (empty for a fixed cell).
    start: Vec<u32>,
    items: Vec<u32>,
    /// `in_start[i]..in_start[i + 1]` indexes `in_pos`: the positions in
    /// `items` of the pairs stored at another (lower, moving) cell with i as
    /// partner, ascending.
    in_start: Vec<u32>,
    in_pos: Vec<u32>,
    /// The cell each incoming pair is stored at, beside `in_pos`.
    in_from: Vec<u32>,
    /// Positions at build time, for staleness.
    anchor: Vec<DVec3>,
    skin: f64,
    /// Built for these cells only ([`Self::build_for`]), or for every
    /// active cell.
    only: Option<Vec<u32>>,
    /// Which cells were active (moving) at the build.
    active: Vec<bool>,
    /// The anchors bucketed (none for the k-d tree's lists), for
    /// [`Self::complete`]'s check around the cells that moved far.
    grid: Option<UniformGrid>,
}

/// The largest share of cells past half the skin that
/// [`NeighbourLists::complete`] checks one by one; beyond it the lists are
/// rebuilt.
const ESCAPED_SHARE: usize = 50;

impl NeighbourLists {
    /// Builds the pairs with |xi - xj| < (REACH + skin) max(di, dj) and at
    /// least one cell `active`.
    pub fn build(x: &[DVec3], size: &[f64], active: &[bool], search: NeighbourSearch, skin: f64) -> Self {
        let n = x.len();
        debug_assert_eq!(active.len(), n);
        let factor = REACH + skin;
        let within = |i: usize, j: usize| x[i].distance_squared(x[j]) < (factor * size[i].max(size[j])).powi(2);
        // Where the pair (i, j) is stored: at i when i moves and j is fixed
        // or higher.
        let stored_at_i = |i: usize, j: usize| active[i] && (!active[j] || j > i);
        let mut kept_grid = None;
        let mut lists: Vec<Vec<u32>> = match search.resolve(size) {
            NeighbourSearch::Grid => {
                let dmax = size.iter().copied().fold(0.0, f64::max);
                // Buckets of the reach, taken a bucket at a time: the cells
                // of the 27 buckets around it, sorted once and copied
                // together, serve every cell of the bucket, and a row is
                // those that pass, already in ascending order. (A cell at a
                // time, the candidates' centres were loaded from all over
                // memory for each cell and every row sorted.)
                let grid = kept_grid.insert(UniformGrid::build(x, factor * dmax));
                let rows: Vec<Vec<(u32, Vec<u32>)>> = (0..grid.bucket_count())
                    .into_par_iter()
                    .map_init(
                        || (Vec::new(), Vec::new()),
                        |(around, near): &mut (Vec<u32>, Vec<(u32, DVec3)>), b| {
                            let cells = grid.bucket(b);
                            if !cells.iter().any(|&i| active[i as usize]) {
                                return Vec::new();
                            }
                            around.clear();
                            grid.around_bucket(b, around);
                            around.sort_unstable();
                            near.clear();
                            near.extend(around.iter().map(|&j| (j, x[j as usize])));
                            cells
                                .iter()
                                .filter(|&&i| active[i as usize])
                                .map(|&i| {
                                    let iu = i as usize;
                                    let (xi, di) = (x[iu], size[iu]);
                                    let mut l = Vec::with_capacity(48);
                                    for &(j, xj) in near.iter() {
                                        let ju = j as usize;
                                        if ju != iu && stored_at_i(iu, ju) && xi.distance_squared(xj) < (factor * di.max(size[ju])).powi(2)
                                        {
                                            l.push(j);
                                        }
                                    }
                                    (i, l)
                                })
                                .collect()
                        },
                    )
                    .collect();
                let mut lists: Vec<Vec<u32>> = vec![Vec::new(); n];
                for (i, l) in rows.into_iter().flatten() {
                    lists[i as usize] = l;
                }
                lists
            }
            NeighbourSearch::KdTree | NeighbourSearch::Auto => {
                let pts: Vec<[f64; 3]> = x.iter().map(|p| p.to_array()).collect();
                let tree: ImmutableKdTree<f64, 3> = ImmutableKdTree::new_from_slice(&pts).expect("finite cell positions");
                // Each cell finds the cells within its own reach; a pair
                // where the other cell is the larger is found from that side.
                let found: Vec<Vec<u32>> = (0..n)
                    .into_par_iter()
                    .map(|i| {
                        let r = factor * size[i];
                        let hits = tree.query(&pts[i]).within::<SquaredEuclidean<f64>>(r * r).unsorted().execute();
                        hits.into_iter().map(|h| h.item).filter(|&j| j as usize != i && within(i, j as usize)).collect()
                    })
                    .collect();
                let mut lists: Vec<Vec<u32>> = vec![Vec::new(); n];
                for (i, l) in found.iter().enumerate() {
                    for &j in l {
                        let j = j as usize;
                        if stored_at_i(i, j) {
                            lists[i].push(j as u32);
                        }
                        if stored_at_i(j, i) && size[j] < size[i] {
                            lists[j].push(i as u32);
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
        // The transpose, by a counting sort over the stored pairs in order:
        // each cell's incoming pairs come out ascending.
        let mut in_start = vec![0u32; n + 1];
        for &j in &items {
            if active[j as usize] {
                in_start[j as usize + 1] += 1;
            }
        }
        for i in 0..n {
            in_start[i + 1] += in_start[i];
        }
        let mut fill = in_start.clone();
        let mut in_pos = vec![0u32; in_start[n] as usize];
        let mut in_from = vec![0u32; in_start[n] as usize];
        for i in 0..n {
            let (lo, hi) = (start[i] as usize, start[i + 1] as usize);
            for (k, &j) in items[lo..hi].iter().enumerate().map(|(k, j)| (lo + k, j)) {
                let j = j as usize;
                if active[j] {
                    in_pos[fill[j] as usize] = k as u32;
                    in_from[fill[j] as usize] = i as u32;
                    fill[j] += 1;
                }
            }
        }
        NeighbourLists {
            start,
            items,
            in_start,
            in_pos,
            in_from,
            anchor: x.to_vec(),
            skin,
            only: None,
            active: active.to_vec(),
            grid: kept_grid,
        }
    }

    /// The lists [`Self::build`] gives, as far as `cells` (active, in
    /// ascending order) see them: each one's stored partners and the cells
    /// whose stored pairs name it, without the pairs of the other cells.
    /// For a local relaxation, where the other cells are held still: the
    /// cost follows `cells`, and [`Self::pair_forces`] on `cells` gives the
    /// same bits as with the whole lists. Found with a uniform grid of the
    /// largest reach whatever `build` would use (the same pairs either way).
    pub fn build_for(x: &[DVec3], size: &[f64], active: &[bool], cells: &[u32], skin: f64) -> Self {
        let n = x.len();
        let factor = REACH + skin;
        let dmax = size.iter().copied().fold(0.0, f64::max);
        let grid = UniformGrid::build(x, 0.5 * factor * dmax);
        let found: Vec<(Vec<u32>, Vec<u32>)> = cells
            .par_iter()
            .map(|&i| {
                let i = i as usize;
                let (mut own, mut from) = (Vec::with_capacity(48), Vec::with_capacity(48));
                grid.for_each_candidate_within(x[i], factor * dmax, |j| {
                    let j = j as usize;
                    if j != i && x[i].distance_squared(x[j]) < (factor * size[i].max(size[j])).powi(2) {
                        if !active[j] || j > i {
                            own.push(j as u32);
                        } else {
                            from.push(j as u32);
                        }
                    }
                });
                own.sort_unstable();
                from.sort_unstable();
                (own, from)
            })
            .collect();
        let (mut start, mut in_start) = (vec![0u32; n + 1], vec![0u32; n + 1]);
        for (&i, (own, from)) in cells.iter().zip(&found) {
            start[i as usize + 1] = own.len() as u32;
            in_start[i as usize + 1] = from.len() as u32;
        }
        for i in 0..n {
            start[i + 1] += start[i];
            in_start[i + 1] += in_start[i];
        }
        let (mut items, mut in_from) = (Vec::with_capacity(start[n] as usize), Vec::with_capacity(in_start[n] as usize));
        for (own, from) in found {
            items.extend(own);
            in_from.extend(from);
        }
        NeighbourLists {
            start,
            items,
            in_start,
            in_pos: Vec::new(),
            in_from,
            anchor: x.to_vec(),
            skin,
            only: Some(cells.to_vec()),
            active: active.to_vec(),
            grid: Some(grid),
        }
    }

    /// The cells the lists were built for by [`Self::build_for`], if so.
    pub fn built_for(&self) -> Option<&[u32]> {
        self.only.as_deref()
    }

    /// The partners of the pairs stored at cell `i`, ascending.
    pub fn of(&self, i: usize) -> &[u32] {
        &self.items[self.start[i] as usize..self.start[i + 1] as usize]
    }

    /// Every cell paired with `i` (stored at `i` or at the partner),
    /// ascending: the per-cell list of a full-list formulation (what the
    /// tests compare against brute force).
    #[cfg(test)]
    fn neighbours(&self, i: usize) -> Vec<u32> {
        let stored = &self.start;
        let owner_of = |k: u32| stored.partition_point(|&s| s <= k) as u32 - 1;
        let from = &self.in_from[self.in_start[i] as usize..self.in_start[i + 1] as usize];
        // (Lists built for a few cells keep no positions.)
        assert!(self.only.is_some() || self.incoming(i).iter().map(|&k| owner_of(k)).eq(from.iter().copied()));
        let mut all: Vec<u32> = from.iter().copied().chain(self.of(i).iter().copied()).collect();
        all.sort_unstable();
        all
    }

    /// Positions (into the stored pairs, see [`Self::pair_forces`]) of the
    /// pairs stored at other cells with partner `i`, ascending.
    fn incoming(&self, i: usize) -> &[u32] {
        &self.in_pos[self.in_start[i] as usize..self.in_start[i + 1] as usize]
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

    /// True when the lists hold every pair that can interact now (centres
    /// closer than [`REACH`] max(di, dj)): the pairs of two cells that
    /// moved less than half the skin are held by the skin's argument
    /// ([`Self::stale`]), and the pairs of each of the few cells that moved
    /// farther are checked one by one. Lists built for the same cells hold
    /// the same pairs within reach whenever they hold them all, so keeping
    /// them gives the same forces to the bit as rebuilding (the pairs
    /// beyond reach add nothing); what it saves is the build, which late in
    /// a stage a few fast cells (new ones settling) would trigger every few
    /// iterations. A cell that did not move by more than half the skin has
    /// its anchor within that of its centre, so the cells near an escaped
    /// one are found by the build's grid of anchors, and the escaped ones
    /// among themselves.
    pub fn complete(&self, x: &[DVec3], size: &[f64]) -> bool {
        let n = self.anchor.len();
        if x.len() != n || size.len() != n {
            return false;
        }
        let half = 0.5 * self.skin;
        let escaped: Vec<u32> = (0..n as u32)
            .into_par_iter()
            .filter(|&i| x[i as usize].distance_squared(self.anchor[i as usize]) >= (half * size[i as usize]).powi(2))
            .collect();
        if escaped.is_empty() {
            return true;
        }
        let Some(grid) = &self.grid else { return false };
        if escaped.len() * ESCAPED_SHARE > n {
            return false;
        }
        // Only moving cells move, and lists built for a few cells hold
        // only their pairs.
        if escaped.iter().any(|&e| !self.active[e as usize] || self.only.as_ref().is_some_and(|o| o.binary_search(&e).is_err())) {
            return false;
        }
        let dmax = size.par_iter().copied().reduce(|| 0.0, f64::max);
        let radius = (REACH + half) * dmax * (1.0 + 1e-9);
        let needed = |e: usize, j: usize| j != e && x[e].distance_squared(x[j]) < (REACH * (1.0 + 1e-9) * size[e].max(size[j])).powi(2);
        escaped.par_iter().all(|&e| {
            let e = e as usize;
            let mut held = true;
            grid.for_each_candidate_within(x[e], radius, |j| {
                let j = j as usize;
                if held && needed(e, j) && !self.holds(e, j) {
                    held = false;
                }
            });
            held && escaped.iter().all(|&f| !needed(e, f as usize) || self.holds(e, f as usize))
        })
    }

    /// Whether the pair of moving cell `e` and cell `j` is in the lists.
    fn holds(&self, e: usize, j: usize) -> bool {
        let mine = !self.active[j] || j > e;
        match &self.only {
            None if mine => self.of(e).binary_search(&(j as u32)).is_ok(),
            None => self.of(j).binary_search(&(e as u32)).is_ok(),
            Some(_) if mine => self.of(e).binary_search(&(j as u32)).is_ok(),
            Some(_) => self.in_from[self.in_start[e] as usize..self.in_start[e + 1] as usize].binary_search(&(j as u32)).is_ok(),
        }
    }

    /// Number of stored pairs.
    pub fn pairs(&self) -> usize {
        self.items.len()
    }

    /// Evaluates the force on i from j once for every stored pair, in
    /// parallel (`eval`'s rows: a cell and its stored partners), then
    /// gathers the total force on each cell of `cells` into `out`: its own
    /// pairs in ascending partner order, then the pairs stored at other
    /// cells, ascending. With `antisymmetric` (Newton's third law: the
    /// force on j from i is minus that on i from j) the other side is the
    /// negated evaluation; without, it is evaluated too. The order is
    /// fixed, so the result does not depend on the threads.
    pub fn pair_forces(&self, cells: &[u32], antisymmetric: bool, eval: &impl PairEval, scratch: &mut PairScratch, out: &mut Vec<DVec3>) {
        /// Cells per parallel work item of the evaluation.
        const BLOCK: usize = 256;
        let n = self.anchor.len();
        if 2 * cells.len() < n || self.only.is_some() {
            debug_assert!(self.only.as_ref().is_none_or(|o| cells.iter().all(|c| o.binary_search(c).is_ok())));
            // A few cells (a local relaxation): their pairs evaluated where
            // they are summed, without the all-pairs pass. The same pairs,
            // evaluated the same way and summed in the same order as below,
            // so the same bits.
            cells
                .par_iter()
                .map_init(Vec::new, |buf, &i| {
                    let i = i as usize;
                    let mut f = DVec3::ZERO;
                    let own = self.of(i);
                    buf.resize(own.len(), DVec3::ZERO);
                    eval.row(i, own, buf);
                    for p in buf.iter() {
                        f += *p;
                    }
                    let from = &self.in_from[self.in_start[i] as usize..self.in_start[i + 1] as usize];
                    buf.resize(from.len(), DVec3::ZERO);
                    if antisymmetric {
                        eval.column(from, i, buf);
                        for p in buf.iter() {
                            f -= *p;
                        }
                    } else {
                        eval.row(i, from, buf);
                        for p in buf.iter() {
                            f += *p;
                        }
                    }
                    f
                })
                .collect_into_vec(out);
            return;
        }
        let pairs = self.items.len();
        let back_len = if antisymmetric { 0 } else { pairs };
        for (buf, len) in [(&mut scratch.forward, pairs), (&mut scratch.back, back_len)] {
            buf.clear();
            buf.resize(len, DVec3::ZERO);
        }
        let mut blocks: Vec<(usize, &mut [DVec3], &mut [DVec3])> = Vec::with_capacity(n.div_ceil(BLOCK));
        let (mut rest, mut rest_back): (&mut [DVec3], &mut [DVec3]) = (&mut scratch.forward, &mut scratch.back);
        for b in (0..n).step_by(BLOCK) {
            let len = (self.start[(b + BLOCK).min(n)] - self.start[b]) as usize;
            let (head, tail) = rest.split_at_mut(len);
            let (head_back, tail_back) = rest_back.split_at_mut(if antisymmetric { 0 } else { len });
            blocks.push((b, head, head_back));
            (rest, rest_back) = (tail, tail_back);
        }
        blocks.into_par_iter().for_each(|(b, forward, back)| {
            let base = self.start[b] as usize;
            for i in b..(b + BLOCK).min(n) {
                let (lo, hi) = (self.start[i] as usize - base, self.start[i + 1] as usize - base);
                eval.row(i, self.of(i), &mut forward[lo..hi]);
                if !antisymmetric {
                    eval.column(self.of(i), i, &mut back[lo..hi]);
                }
            }
        });
        let (forward, back) = (&scratch.forward, &scratch.back);
        cells
            .par_iter()
            .map(|&i| {
                let i = i as usize;
                let mut f = DVec3::ZERO;
                for &p in &forward[self.start[i] as usize..self.start[i + 1] as usize] {
                    f += p;
                }
                for &k in self.incoming(i) {
                    if antisymmetric {
                        f -= forward[k as usize];
                    } else {
                        f += back[k as usize];
                    }
                }
                f
            })
            .collect_into_vec(out);
    }
}

/// Pair forces evaluated a row at a time, for
/// [`NeighbourLists::pair_forces`]: a plain `Fn(i, j)` (the force on i
/// from j) is one, pair by pair.
pub trait PairEval: Sync {
    /// The force on cell `i` from each cell of `js`, into `out` (one each).
    fn row(&self, i: usize, js: &[u32], out: &mut [DVec3]);
    /// The force on each cell of `from` from cell `j`, into `out`.
    fn column(&self, from: &[u32], j: usize, out: &mut [DVec3]);
}

impl<F: Fn(usize, usize) -> DVec3 + Sync> PairEval for F {
    fn row(&self, i: usize, js: &[u32], out: &mut [DVec3]) {
        for (o, &j) in out.iter_mut().zip(js) {
            *o = self(i, j as usize);
        }
    }

    fn column(&self, from: &[u32], j: usize, out: &mut [DVec3]) {
        for (o, &i) in out.iter_mut().zip(from) {
            *o = self(i as usize, j);
        }
    }
}

/// Buffers of [`NeighbourLists::pair_forces`], kept between calls.
#[derive(Clone, Debug, Default)]
pub struct PairScratch {
    forward: Vec<DVec3>,
    back: Vec<DVec3>,
}

#[cfg(test)]
mod tests {
    use super::super::grid::unit_random;
    use super::*;

    #[test]
    fn grid_and_kd_tree_give_the_same_pairs_as_brute_force() {
        let mut rnd = unit_random(11);
        let x: Vec<DVec3> = (0..1500).map(|_| DVec3::new(rnd(), rnd(), rnd()) * 12.0).collect();
        // Strongly graded sizes: 0.4 .. 1.6 along x; a third of the cells fixed.
        let size: Vec<f64> = x.iter().map(|p| 0.4 + 0.1 * p.x).collect();
        let active: Vec<bool> = (0..x.len()).map(|i| i % 3 != 1).collect();
        let skin = 0.3;
        let g = NeighbourLists::build(&x, &size, &active, NeighbourSearch::Grid, skin);
        let k = NeighbourLists::build(&x, &size, &active, NeighbourSearch::KdTree, skin);
        let mut stored = 0;
        for i in 0..x.len() {
            let brute: Vec<u32> =
                (0..x.len()).filter(|&j| j != i && x[i].distance(x[j]) < (REACH + skin) * size[i].max(size[j])).map(|j| j as u32).collect();
            if active[i] {
                assert_eq!(g.neighbours(i), brute, "grid, cell {i}");
                assert_eq!(k.neighbours(i), brute, "kd-tree, cell {i}");
                stored += brute.iter().filter(|&&j| !active[j as usize] || j as usize > i).count();
            } else {
                assert!(g.of(i).is_empty() && k.of(i).is_empty());
            }
            assert_eq!(g.of(i), k.of(i));
        }
        assert_eq!(g.pairs(), stored, "every pair with a moving cell once");
        assert!(!g.stale(&x, &size));
        let mut moved = x.clone();
        moved[7].x += 0.2 * size[7];
        assert!(g.stale(&moved, &size));
    }

    /// `complete` never keeps lists that miss a pair within reach, and it
    /// keeps them where a few cells moved past half the skin without
    /// meeting a new partner; for whole lists and for lists built for a
    /// few cells.
    #[test]
    fn complete_lists_hold_every_pair_within_reach() {
        let mut rnd = unit_random(5);
        // A jittered lattice of spacing 1, sizes 1, a quarter of the cells fixed.
        let x: Vec<DVec3> = (0..1000).map(|i| DVec3::new((i % 10) as f64, ((i / 10) % 10) as f64, (i / 100) as f64)).collect();
        let x: Vec<DVec3> = x.into_iter().map(|p| p + DVec3::new(rnd(), rnd(), rnd()) * 0.2).collect();
        let size = vec![1.0; x.len()];
        let active: Vec<bool> = (0..x.len()).map(|i| i % 4 != 0).collect();
        let skin = 0.6;
        let few: Vec<u32> = (0..x.len() as u32).filter(|&i| active[i as usize] && i % 3 == 0).collect();
        let whole = NeighbourLists::build(&x, &size, &active, NeighbourSearch::Grid, skin);
        let partial = NeighbourLists::build_for(&x, &size, &active, &few, skin);
        let (mut kept, mut refused) = (0, 0);
        for trial in 0..200 {
            // Move 1-5 moving cells of `few` by up to 0.9 (half the skin is 0.3).
            let mut moved = x.clone();
            for _ in 0..1 + trial % 5 {
                let i = few[(rnd() * few.len() as f64) as usize] as usize;
                let dir = DVec3::new(rnd() - 0.5, rnd() - 0.5, rnd() - 0.5).normalize_or_zero();
                moved[i] += dir * (0.9 * rnd());
            }
            for lists in [&whole, &partial] {
                let cells: &[u32] = lists.built_for().unwrap_or(&[]);
                let complete = lists.complete(&moved, &size);
                let missing =
                    (0..x.len()).filter(|&i| active[i] && (cells.is_empty() || cells.binary_search(&(i as u32)).is_ok())).any(|i| {
                        let held = lists.neighbours(i);
                        (0..x.len()).any(|j| j != i && moved[i].distance(moved[j]) < REACH && held.binary_search(&(j as u32)).is_err())
                    });
                assert!(!(complete && missing), "trial {trial}: kept lists that miss a pair");
                if complete && lists.stale(&moved, &size) {
                    kept += 1;
                } else if !complete {
                    refused += 1;
                }
            }
        }
        assert!(kept > 50 && refused > 5, "kept {kept} stale lists, refused {refused}");
        // Too many cells moved: rebuilt without a check.
        let all_moved: Vec<DVec3> = x.iter().map(|p| *p + DVec3::X * 0.35).collect();
        assert!(!whole.complete(&all_moved, &size));
    }

    #[test]
    fn pair_forces_gather_both_sides_of_each_pair() {
        let x: Vec<DVec3> = (0..200).map(|i| DVec3::new((i % 7) as f64, ((i / 7) % 6) as f64, (i / 42) as f64) * 0.9).collect();
        let size = vec![1.0; x.len()];
        let active: Vec<bool> = (0..x.len()).map(|i| i % 5 != 0).collect();
        let lists = NeighbourLists::build(&x, &size, &active, NeighbourSearch::Grid, 0.4);
        // An antisymmetric test force: f(i, j) = x_i - x_j, scaled by the pair's index sum.
        let pair = |i: usize, j: usize| (x[i] - x[j]) * (1.0 + (i + j) as f64);
        let cells: Vec<u32> = (0..x.len() as u32).filter(|&i| active[i as usize]).collect();
        let (mut scratch, mut out) = (PairScratch::default(), Vec::new());
        lists.pair_forces(&cells, true, &pair, &mut scratch, &mut out);
        for (&i, f) in cells.iter().zip(&out) {
            let i = i as usize;
            let want: DVec3 = lists.neighbours(i).iter().map(|&j| pair(i, j as usize)).sum();
            assert!((*f - want).length() < 1e-9 * (1.0 + want.length()), "cell {i}: {f} against {want}");
        }
        // Not antisymmetric: both sides evaluated.
        let skew = |i: usize, j: usize| x[j] * (1.0 + i as f64) - x[i];
        lists.pair_forces(&cells, false, &skew, &mut scratch, &mut out);
        for (&i, f) in cells.iter().zip(&out) {
            let i = i as usize;
            let want: DVec3 = lists.neighbours(i).iter().map(|&j| skew(i, j as usize)).sum();
            assert!((*f - want).length() < 1e-9 * (1.0 + want.length()), "cell {i}: {f} against {want}");
        }
        // A few cells get the same bits as all of them: by the direct
        // gather from the whole lists, and from lists built for them only.
        let few: Vec<u32> = cells.iter().copied().filter(|&i| i % 7 == 3).collect();
        let partial = NeighbourLists::build_for(&x, &size, &active, &few, 0.4);
        assert_eq!(partial.built_for(), Some(few.as_slice()));
        for (antisymmetric, f) in [(true, &pair as &(dyn Fn(usize, usize) -> DVec3 + Sync)), (false, &skew)] {
            lists.pair_forces(&cells, antisymmetric, &f, &mut scratch, &mut out);
            let all = out.clone();
            for l in [&lists, &partial] {
                l.pair_forces(&few, antisymmetric, &f, &mut scratch, &mut out);
                for (&i, got) in few.iter().zip(&out) {
                    let want = all[cells.iter().position(|&c| c == i).unwrap()];
                    assert_eq!(got.to_array().map(f64::to_bits), want.to_array().map(f64::to_bits), "cell {i}");
                }
            }
        }
        for &i in &few {
            assert_eq!(partial.neighbours(i as usize), lists.neighbours(i as usize), "cell {i}");
        }
    }
}
