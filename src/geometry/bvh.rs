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
        };
        if boxes.is_empty() {
            return bvh;
        }
        let centroids: Vec<DVec3> = boxes.iter().map(|b| b.centre()).collect();
        bvh.nodes.push(Node {
            bounds: Aabb::EMPTY,
            first: 0,
            count: 0,
        });
        let mut stack = vec![(0usize, 0usize, boxes.len())];
        while let Some((node, lo, hi)) = stack.pop() {
            let ids = &mut bvh.prims[lo..hi];
            let bounds = ids.iter().fold(Aabb::EMPTY, |b, &i| b.union(&boxes[i as usize]));
            if hi - lo <= LEAF_SIZE {
                bvh.nodes[node] = Node {
                    bounds,
                    first: lo as u32,
                    count: (hi - lo) as u32,
                };
                continue;
            }
            let cb = Aabb::from_points(ids.iter().map(|&i| centroids[i as usize]));
            let axis = cb.longest_axis();
            let mid = (hi - lo) / 2;
            ids.select_nth_unstable_by(mid, |&a, &b| {
                let (ca, cb) = (centroids[a as usize][axis], centroids[b as usize][axis]);
                ca.total_cmp(&cb).then(a.cmp(&b))
            });
            let left = bvh.nodes.len();
            for _ in 0..2 {
                bvh.nodes.push(Node {
                    bounds: Aabb::EMPTY,
                    first: 0,
                    count: 0,
                });
            }
            bvh.nodes[node] = Node {
                bounds,
                first: left as u32,
                count: 0,
            };
            stack.push((left + 1, lo + mid, hi));
            stack.push((left, lo, lo + mid));
        }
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
    pub fn nearest<T: Copy>(
        &self,
        p: DVec3,
        max_dist2: f64,
        mut dist: impl FnMut(u32) -> Option<(f64, T)>,
    ) -> Option<Nearest<T>> {
        if self.nodes.is_empty() {
            return None;
        }
        let mut best: Option<Nearest<T>> = None;
        let mut best_d2 = max_dist2;
        let mut stack: Vec<(u32, f64)> = Vec::with_capacity(64);
        stack.push((0, self.nodes[0].bounds.distance2(p)));
        while let Some((n, d2)) = stack.pop() {
            if d2 >= best_d2 {
                continue;
            }
            let node = self.nodes[n as usize];
            if node.count > 0 {
                for &prim in &self.prims[node.first as usize..(node.first + node.count) as usize] {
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
            if dl <= dr {
                stack.push((r, dr));
                stack.push((l, dl));
            } else {
                stack.push((l, dl));
                stack.push((r, dr));
            }
        }
        best
    }

    /// Calls `visit` for every primitive whose box overlaps `query`.
    pub fn overlapping(&self, query: &Aabb, mut visit: impl FnMut(u32)) {
        if self.nodes.is_empty() {
            return;
        }
        let mut stack = vec![0u32];
        while let Some(n) = stack.pop() {
            let node = self.nodes[n as usize];
            if !node.bounds.overlaps(query) {
                continue;
            }
            if node.count > 0 {
                for &prim in &self.prims[node.first as usize..(node.first + node.count) as usize] {
                    visit(prim);
                }
            } else {
                stack.push(node.first + 1);
                stack.push(node.first);
            }
        }
    }
}
