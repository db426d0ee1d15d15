//! Stall recovery, where the boundary is not Delaunay-conforming: take
//! out the tets around a stuck cavity and re-mesh it (backtracking), fill
//! a star-shaped stuck cavity from one new node, or insert a node at a
//! stuck face.

use super::*;

/// Backtracks allowed per mesh.
pub(super) const MAX_BACKTRACKS: usize = 8;

impl Front {
    /// Recovery: take out every tet with a corner within a ball around the
    /// first stuck cavity (radius 3 h, growing with each backtrack of the
    /// same spot) and let the front re-mesh the ball choosing by tet
    /// quality instead of the Delaunay criterion (which, from the same
    /// state, would rebuild the same dead end). At most [`MAX_BACKTRACKS`]
    /// per mesh. True when tets were removed.
    pub(super) fn backtrack(&mut self, waiting: &[[u32; 3]]) -> bool {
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
    pub(super) fn remove_tet(&mut self, t: usize) {
        self.removed[t] = true;
        let tet = self.tets[t];
        for k in 0..4 {
            let f = super::super::face_of(tet, k);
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

    /// Recovery: group the waiting faces into cavities (connected through
    /// shared edges); for the first cavity, put a new node at the candidate
    /// point (the mean of its corners, its face centroids moved inwards,
    /// midpoints towards its corners) that sees the most of its faces, and
    /// cone to it every face it sees whose tet is acceptable. A star-shaped
    /// cavity is filled at once; another is split, and the front goes on
    /// with the new node. True when a tet was made (the node is counted as
    /// inserted).
    pub(super) fn cone_fill(&mut self, waiting: &[[u32; 3]]) -> bool {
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
    pub(super) fn push_candidate(&mut self, s: DVec3, size: f64) -> u32 {
        let id = self.x.len() as u32;
        self.x.push(s);
        self.size.push(size);
        self.place.push(NodePlace::Interior);
        self.count.push(0);
        self.reached.push(false);
        id
    }

    /// Keeps the candidate node `id` (the last pushed): indexed, counted.
    pub(super) fn commit_candidate(&mut self, id: u32) {
        let pushed = self.index.push(self.x[id as usize]);
        debug_assert_eq!(pushed, id);
        self.stats.inserted_nodes += 1;
    }

    /// Drops the last candidate node.
    pub(super) fn pop_candidate(&mut self) {
        self.x.pop();
        self.size.pop();
        self.place.pop();
        self.count.pop();
        self.reached.pop();
    }

    /// Whether `s` is inside the closed cavity bounded by `faces` (front
    /// faces, unmeshed side positive): winding number by solid angles.
    pub(super) fn inside_cavity(&self, faces: &[[u32; 3]], s: DVec3) -> bool {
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
    pub(super) fn insert_for(&mut self, waiting: &[[u32; 3]]) -> bool {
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
