//! Spatial lookups for the tetrahedral mesher: a k-d tree over the packed
//! nodes (kiddo, as the paper) and a bucket hash for the moving front.

use crate::geometry::Aabb;
use glam::DVec3;
use kiddo::{ImmutableKdTree, SquaredEuclidean};
use rayon::prelude::*;

/// A hint to the cache to load the line holding `p` (no read in the
/// program's sense: `p` may point anywhere). For loops whose next
/// addresses are known a few steps ahead (the flips' worst-first visits,
/// the kernel's cavity search).
#[inline(always)]
pub fn prefetch<T>(p: *const T) {
    #[cfg(target_arch = "x86_64")]
    // SAFETY: a prefetch never faults and changes no memory.
    unsafe {
        std::arch::x86_64::_mm_prefetch::<{ std::arch::x86_64::_MM_HINT_T0 }>(p.cast::<i8>())
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = p;
}

/// Nodes within a radius: the packed nodes in a k-d tree, plus nodes added
/// later (stall recovery; rare) scanned linearly.
pub struct NodeIndex {
    tree: ImmutableKdTree<f64, 3>,
    base: usize,
    extra: Vec<(u32, DVec3)>,
}

impl NodeIndex {
    /// Indexes `points` (ids `0..points.len()`).
    pub fn new(points: &[DVec3]) -> Self {
        let pts: Vec<[f64; 3]> = points.iter().map(|p| p.to_array()).collect();
        Self { tree: ImmutableKdTree::new_from_slice(&pts).expect("finite node positions"), base: points.len(), extra: Vec::new() }
    }

    /// Adds a node with the next id.
    pub fn push(&mut self, p: DVec3) -> u32 {
        let id = (self.base + self.extra.len()) as u32;
        self.extra.push((id, p));
        id
    }

    /// Ids of the nodes within `r` of `c` (inclusive), ascending.
    pub fn within(&self, c: DVec3, r: f64) -> Vec<u32> {
        let r2 = r * r;
        let mut out: Vec<u32> = if self.base == 0 {
            Vec::new()
        } else {
            self.tree.query(&c.to_array()).within::<SquaredEuclidean<f64>>(r2).unsorted().execute().into_iter().map(|h| h.item).collect()
        };
        out.extend(self.extra.iter().filter(|(_, p)| p.distance_squared(c) <= r2).map(|(i, _)| *i));
        out.sort_unstable();
        out
    }
}

/// Items bucketed on a grid of side `h` by a reference point (e.g. the
/// centroid of a face), with their largest extent from that point tracked,
/// so that a box query only visits the buckets that can hold an item
/// touching the box. Removal is eager: a query returns live items only, each
/// once, in a deterministic order.
pub struct BoxHash<K> {
    h: f64,
    reach: f64,
    cells: FastMap<[i64; 3], Vec<K>>,
}

impl<K: Copy + PartialEq> BoxHash<K> {
    /// An empty hash with bucket side `h`.
    pub fn new(h: f64) -> Self {
        Self { h: h.max(1e-300), reach: 0.0, cells: FastMap::default() }
    }

    fn cell(&self, p: DVec3) -> [i64; 3] {
        let c = (p / self.h).floor();
        [c.x as i64, c.y as i64, c.z as i64]
    }

    /// Adds `key` at reference point `at`; the item extends `reach` from it.
    pub fn insert(&mut self, at: DVec3, reach: f64, key: K) {
        self.reach = self.reach.max(reach);
        let c = self.cell(at);
        self.cells.entry(c).or_default().push(key);
    }

    /// Removes `key` inserted at `at`.
    pub fn remove(&mut self, at: DVec3, key: K) {
        let c = self.cell(at);
        if let Some(list) = self.cells.get_mut(&c) {
            if let Some(i) = list.iter().position(|k| *k == key) {
                list.swap_remove(i);
            }
        }
    }

    /// Every item that may touch the box `[lo, hi]`.
    pub fn query(&self, lo: DVec3, hi: DVec3, mut visit: impl FnMut(&K)) {
        let (a, b) = (self.cell(lo - DVec3::splat(self.reach)), self.cell(hi + DVec3::splat(self.reach)));
        for x in a[0]..=b[0] {
            for y in a[1]..=b[1] {
                for z in a[2]..=b[2] {
                    if let Some(list) = self.cells.get(&[x, y, z]) {
                        for k in list {
                            visit(k);
                        }
                    }
                }
            }
        }
    }
}

pub use crate::fasthash::{FastMap, FastSet};

/// The ids of `x` in Morton order of their position in the cube of side
/// the longest extent of `b` (ties by id); with `shift` (in `0..1`), in a
/// cube of twice that side holding the first one moved by `shift` of its
/// side in every axis. The shifted curve's cell walls then lie away from
/// the unshifted one's at every level, and a range of it is as compact as
/// a range of the unshifted one (a cyclic shift would wrap a range around
/// the box, into up to eight small pieces).
pub(crate) fn morton_order(x: &[DVec3], b: &Aabb, shift: Option<f64>) -> Vec<u32> {
    let side = b.extent().max_element().max(1e-300);
    let top = ((1u64 << 21) - 1) as f64;
    let mut keyed: Vec<(u64, u32)> = x
        .par_iter()
        .enumerate()
        .map(|(i, p)| {
            let q = match shift {
                None => (*p - b.min) * (top / side),
                Some(s) => ((*p - b.min) / side + s) * (0.5 * top),
            }
            .max(DVec3::ZERO);
            (morton3(q.x as u64, q.y as u64, q.z as u64), i as u32)
        })
        .collect();
    keyed.par_sort_unstable();
    keyed.into_iter().map(|(_, i)| i).collect()
}

/// Each node's place in [`morton_order`] (the inverse permutation).
pub(crate) fn morton_ranks(x: &[DVec3], b: &Aabb, shift: Option<f64>) -> Vec<u32> {
    inverse_permutation(&morton_order(x, b, shift))
}

/// The inverse of the permutation `order` (`order[new] = old` gives
/// `inverse[old] = new`), in parallel: each word is written once, so the
/// atomics only share the array safely.
pub(crate) fn inverse_permutation(order: &[u32]) -> Vec<u32> {
    use std::sync::atomic::{AtomicU32, Ordering};
    let inverse: Vec<AtomicU32> = (0..order.len()).into_par_iter().map(|_| AtomicU32::new(0)).collect();
    order.par_iter().enumerate().for_each(|(new, &old)| inverse[old as usize].store(new as u32, Ordering::Relaxed));
    inverse.into_par_iter().map(AtomicU32::into_inner).collect()
}

/// Interleaves the low 21 bits of three integers (Morton code).
pub(crate) fn morton3(x: u64, y: u64, z: u64) -> u64 {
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
