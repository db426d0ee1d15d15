//! A bounding-volume hierarchy over axis-aligned boxes, with a best-first
//! nearest-primitive query.
//!
//! Used for closest-point queries on the surface triangles and for the
//! filtered nearest feature-edge query of the boundary directionality rule
//! (paper Section 5). Built by median splits on the longest axis of the
//! primitive centroids; leaves hold up to [`LEAF_SIZE`] primitives.

use super::Aabb;
use glam::DVec3;

/// Maximum primitives per leaf.
pub const LEAF_SIZE: usize = 4;

#[derive(Clone, Copy, Debug)]
struct Node {
    bounds: Aabb,
    /// Leaf: first index into `prims`; inner: index of the left child (the
    /// right child is `first + 1`).
    first: u32,
    /// Number of primitives for a leaf, 0 for an inner node.
    count: u32,
}

/// The hierarchy: nodes in depth-first order and a permutation of primitives.
#[derive(Clone, Debug, Default)]
pub struct Bvh {
    nodes: Vec<Node>,
    prims: Vec<u32>,
    /// Box of each entry of `prims`, in the same order (leaf-local culling).
    prim_boxes: Vec<Aabb>,
}

/// Result of a nearest query.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Nearest<T> {
    /// The primitive found.
    pub prim: u32,
    /// Its squared distance to the query point.
    pub dist2: f64,
    /// What the distance callback returned with it.
    pub data: T,
}

impl Bvh {
    /// Builds the hierarchy over the given primitive boxes.
    pub fn build(boxes: &[Aabb]) -> Self {
        let mut bvh = Bvh {
            nodes: Vec::with_capacity(2 * boxes.len() / LEAF_SIZE + 1),
            prims: (0..boxes.len() as u32).collect(),
            prim_boxes: Vec::new(),
        };
        if boxes.is_empty() {
            return bvh;
        }
        let centroids: Vec<DVec3> = boxes.iter().map(|b| b.centre()).collect();
        bvh.nodes.push(Node { bounds: Aabb::EMPTY, first: 0, count: 0 });
        let mut stack = vec![(0usize, 0usize, boxes.len())];
        while let Some((node, lo, hi)) = stack.pop() {
            let ids = &mut bvh.prims[lo..hi];
            let bounds = ids.iter().fold(Aabb::EMPTY, |b, &i| b.union(&boxes[i as usize]));
            if hi - lo <= LEAF_SIZE {
                bvh.nodes[node] = Node { bounds, first: lo as u32, count: (hi - lo) as u32 };
                continue;
            }
            let cb = Aabb::from_points(ids.iter().map(|&i| centroids[i as usize]));
            let axis = cb.longest_axis();
            let mid = sah_split(ids, boxes, &centroids, &cb, axis);
            ids.select_nth_unstable_by(mid, |&a, &b| {
                let (ca, cb) = (centroids[a as usize][axis], centroids[b as usize][axis]);
                ca.total_cmp(&cb).then(a.cmp(&b))
            });
            let left = bvh.nodes.len();
            for _ in 0..2 {
                bvh.nodes.push(Node { bounds: Aabb::EMPTY, first: 0, count: 0 });
            }
            bvh.nodes[node] = Node { bounds, first: left as u32, count: 0 };
            stack.push((left + 1, lo + mid, hi));
            stack.push((left, lo, lo + mid));
        }
        bvh.prim_boxes = bvh.prims.iter().map(|&i| boxes[i as usize]).collect();
        bvh
    }

    /// Number of primitives.
    pub fn len(&self) -> usize {
        self.prims.len()
    }

    /// True when the hierarchy holds no primitive.
    pub fn is_empty(&self) -> bool {
        self.prims.is_empty()
    }

    /// Finds the primitive minimising `dist(prim)`, a squared distance from
    /// `p` that must be at least the squared distance from `p` to the
    /// primitive's box. `dist` returns `None` to skip a primitive (a filter);
    /// with it, it may return data about the closest point. Only primitives
    /// closer than `max_dist2` are considered.
    pub fn nearest<T: Copy>(&self, p: DVec3, max_dist2: f64, mut dist: impl FnMut(u32) -> Option<(f64, T)>) -> Option<Nearest<T>> {
        if self.nodes.is_empty() {
            return None;
        }
        let mut best: Option<Nearest<T>> = None;
        let mut best_d2 = max_dist2;
        // Depth is at most log2(n / LEAF_SIZE) + 1 for median-bounded splits;
        // 64 entries hold any tree this build makes.
        let mut stack = [(0u32, 0.0f64); 64];
        let mut top = 1;
        stack[0] = (0, self.nodes[0].bounds.distance2(p));
        while top > 0 {
            top -= 1;
            let (n, d2) = stack[top];
            if d2 >= best_d2 {
                continue;
            }
            let node = self.nodes[n as usize];
            if node.count > 0 {
                let range = node.first as usize..(node.first + node.count) as usize;
                for (&prim, bounds) in self.prims[range.clone()].iter().zip(&self.prim_boxes[range]) {
                    if bounds.distance2(p) >= best_d2 {
                        continue;
                    }
                    if let Some((d2, data)) = dist(prim) {
                        let better = match best {
                            None => d2 < best_d2,
                            Some(b) => d2 < b.dist2 || (d2 == b.dist2 && prim < b.prim),
                        };
                        if better {
                            best_d2 = d2;
                            best = Some(Nearest { prim, dist2: d2, data });
                        }
                    }
                }
                continue;
            }
            let (l, r) = (node.first, node.first + 1);
            let dl = self.nodes[l as usize].bounds.distance2(p);
            let dr = self.nodes[r as usize].bounds.distance2(p);
            // Push the farther child first so the nearer is visited first.
            let (near, far) = if dl <= dr { ((l, dl), (r, dr)) } else { ((r, dr), (l, dl)) };
            if far.1 < best_d2 {
                stack[top] = far;
                top += 1;
            }
            if near.1 < best_d2 {
                stack[top] = near;
                top += 1;
            }
        }
        best
    }

    /// Calls `visit` for every primitive whose box overlaps `query`.
    pub fn overlapping(&self, query: &Aabb, mut visit: impl FnMut(u32)) {
        if self.nodes.is_empty() {
            return;
        }
        // As in `nearest`: 64 entries hold any tree this build makes.
        let mut stack = [0u32; 64];
        let mut top = 1;
        while top > 0 {
            top -= 1;
            let node = self.nodes[stack[top] as usize];
            if !node.bounds.overlaps(query) {
                continue;
            }
            if node.count > 0 {
                let range = node.first as usize..(node.first + node.count) as usize;
                for (&prim, bounds) in self.prims[range.clone()].iter().zip(&self.prim_boxes[range]) {
                    if bounds.overlaps(query) {
                        visit(prim);
                    }
                }
            } else {
                stack[top] = node.first + 1;
                stack[top + 1] = node.first;
                top += 2;
            }
        }
    }
}

/// Number of bins of the surface-area-heuristic split.
const SAH_BINS: usize = 16;

/// Chooses how many of `ids` (ordered by centroid along `axis`) go to the
/// left child: the binned surface-area heuristic, bounded to keep every child
/// at least a quarter of its parent so the depth stays logarithmic.
fn sah_split(ids: &[u32], boxes: &[Aabb], centroids: &[DVec3], cb: &Aabb, axis: usize) -> usize {
    let n = ids.len();
    let (lo, hi) = (cb.min[axis], cb.max[axis]);
    if hi <= lo {
        return n / 2;
    }
    let mut counts = [0usize; SAH_BINS];
    let mut bounds = [Aabb::EMPTY; SAH_BINS];
    let bin = |c: f64| (((c - lo) / (hi - lo) * SAH_BINS as f64) as usize).min(SAH_BINS - 1);
    for &i in ids {
        let b = bin(centroids[i as usize][axis]);
        counts[b] += 1;
        bounds[b] = bounds[b].union(&boxes[i as usize]);
    }
    let area = |b: &Aabb| {
        let e = b.extent().max(DVec3::ZERO);
        e.x * e.y + e.y * e.z + e.z * e.x
    };
    let mut best = (f64::INFINITY, n / 2);
    let mut left = (0usize, Aabb::EMPTY);
    for split in 1..SAH_BINS {
        left.0 += counts[split - 1];
        left.1 = left.1.union(&bounds[split - 1]);
        let (mut rc, mut rb) = (0usize, Aabb::EMPTY);
        for k in split..SAH_BINS {
            rc += counts[k];
            rb = rb.union(&bounds[k]);
        }
        if left.0 < n / 4 || rc < n / 4 {
            continue;
        }
        let cost = area(&left.1) * left.0 as f64 + area(&rb) * rc as f64;
        if cost < best.0 {
            best = (cost, left.0);
        }
    }
    best.1
}

#[cfg(test)]
mod tests {
    use super::*;

    fn boxes(n: usize, seed: u64) -> Vec<Aabb> {
        let mut s = seed;
        let mut rnd = || {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64
        };
        (0..n)
            .map(|_| {
                let c = DVec3::new(rnd(), rnd(), rnd()) * 10.0;
                let h = DVec3::new(rnd(), rnd(), rnd()) * 0.3;
                Aabb { min: c - h, max: c + h }
            })
            .collect()
    }

    #[test]
    fn nearest_and_overlap_match_brute_force() {
        let b = boxes(2000, 5);
        let bvh = Bvh::build(&b);
        let probes = boxes(200, 17);
        for q in &probes {
            let p = q.centre();
            let got = bvh.nearest(p, f64::INFINITY, |i| Some((b[i as usize].distance2(p), ()))).unwrap();
            let want = (0..b.len()).map(|i| b[i].distance2(p)).fold(f64::INFINITY, f64::min);
            assert_eq!(got.dist2, want);
            let mut hits = Vec::new();
            bvh.overlapping(q, |i| hits.push(i));
            hits.sort_unstable();
            let brute: Vec<u32> = (0..b.len() as u32).filter(|&i| b[i as usize].overlaps(q)).collect();
            assert_eq!(hits, brute);
        }
        // A filter that rejects everything finds nothing.
        assert!(bvh.nearest(DVec3::ZERO, f64::INFINITY, |_| None::<(f64, ())>).is_none());
    }
}
