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
//! which gives the same node for less work. A live node is one not yet
//! reached by the front, or one with front faces left.
//!
//! A pick is taken only if the tet crosses no front face (exact
//! triangle-triangle tests against the front faces near it) and, when it is
//! not the Delaunay pick, contains no live node. Otherwise the next-best
//! node is tried. A face with no acceptable node waits for a later pass; a
//! pass without progress repeats with a wider search; only then is a node
//! inserted (inside the face's unmeshed side, counted), and if even that
//! fails the stage returns an error. The front's faces are processed
//! first-in first-out, which advances it layer by layer.

use super::predicates::{insphere, orient3d, Ranked};
use super::spatial::{BoxHash, FastMap, NodeIndex};
use super::{BoundaryFace, BoundaryMesh, MeshNodes, NodePlace, TetError, TetMesh, TetStats};
use crate::geometry::predicates::{triangles_cross_at_vertex, triangles_intersect};
use glam::DVec3;
use std::collections::VecDeque;

fn key(f: [u32; 3]) -> [u32; 3] {
    let mut k = f;
    k.sort_unstable();
    k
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
    hash: BoxHash<[u32; 3]>,
    queue: VecDeque<[u32; 3]>,
    tets: Vec<[u32; 4]>,
    stats: TetStats,
}

/// Meshes the volume bounded by `boundary`.
pub fn advance(nodes: &MeshNodes, boundary: &BoundaryMesh) -> Result<TetMesh, TetError> {
    let hmax = nodes.size.iter().cloned().fold(0.0, f64::max).max(1e-300);
    let mut f = Front {
        index: NodeIndex::new(&nodes.x),
        x: nodes.x.clone(),
        size: nodes.size.clone(),
        place: nodes.place.clone(),
        faces: FastMap::default(),
        count: vec![0; nodes.x.len()],
        reached: vec![false; nodes.x.len()],
        hash: BoxHash::new(2.0 * hmax),
        queue: VecDeque::new(),
        tets: Vec::new(),
        stats: TetStats {
            boundary_triangles: boundary.triangles.len(),
            ..TetStats::default()
        },
    };
    for t in &boundary.triangles {
        f.add_face(*t);
    }
    f.run()?;
    Ok(TetMesh {
        nodes: f.x,
        place: f.place,
        size: f.size,
        tets: f.tets,
        neighbours: Vec::new(),
        boundary: boundary
            .triangles
            .iter()
            .zip(&boundary.patch)
            .map(|(t, p)| BoundaryFace { nodes: *t, patch: *p })
            .collect(),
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
                self.reached[v as usize] = true;
            }
            let (c, r) = self.centre_reach(f);
            self.hash.insert(c, r, k);
            self.queue.push_back(k);
        }
    }

    fn remove_face(&mut self, k: [u32; 3]) {
        if let Some(f) = self.faces.remove(&k) {
            for v in f {
                self.count[v as usize] -= 1;
            }
            let (c, _) = self.centre_reach(f);
            self.hash.remove(c, k);
        }
    }

    /// Centroid of a face and its largest distance to a corner.
    fn centre_reach(&self, f: [u32; 3]) -> (DVec3, f64) {
        let p = f.map(|i| self.x[i as usize]);
        let c = (p[0] + p[1] + p[2]) / 3.0;
        (c, p.iter().map(|q| q.distance(c)).fold(0.0, f64::max))
    }

    fn alive(&self, i: u32) -> bool {
        !self.reached[i as usize] || self.count[i as usize] > 0
    }

    fn rank(&self, i: u32) -> Ranked<DVec3> {
        Ranked {
            p: self.x[i as usize],
            id: i,
        }
    }

    fn run(&mut self) -> Result<(), TetError> {
        let mut waiting: Vec<[u32; 3]> = Vec::new();
        let mut progress = false;
        let mut effort = Effort::Normal;
        loop {
            let Some(k) = self.queue.pop_front() else {
                if waiting.is_empty() {
                    return Ok(());
                }
                if !progress {
                    match effort {
                        Effort::Normal => effort = Effort::Wide,
                        Effort::Wide => {
                            // Last resort: insert a node for one waiting face.
                            if !self.insert_for(&waiting) {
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
                self.queue.extend(waiting.drain(..));
                continue;
            };
            let Some(&f) = self.faces.get(&k) else { continue };
            match self.pick(f, effort) {
                Some(p) => {
                    if effort == Effort::Wide {
                        self.stats.relaxed += 1;
                    }
                    self.make_tet(f, p);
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

    fn make_tet(&mut self, f: [u32; 3], p: u32) {
        let [a, b, c] = f;
        self.remove_face(key(f));
        self.reached[p as usize] = true;
        for nf in [[a, b, p], [b, c, p], [c, a, p]] {
            let k = key(nf);
            if self.faces.contains_key(&k) {
                self.remove_face(k);
            } else {
                self.add_face(nf);
            }
        }
        self.tets.push([a, b, c, p]);
    }

    /// The node to advance face `f` with, if any is acceptable.
    fn pick(&self, f: [u32; 3], effort: Effort) -> Option<u32> {
        let [a, b, c] = f;
        let p = f.map(|i| self.x[i as usize]);
        let centre = (p[0] + p[1] + p[2]) / 3.0;
        let longest = p[0].distance(p[1]).max(p[1].distance(p[2])).max(p[2].distance(p[0]));
        let h = f.iter().map(|&i| self.size[i as usize]).fold(longest, f64::max);
        let radius = match effort {
            Effort::Normal => 1.5 * h,
            Effort::Wide => 2.0 * 3f64.sqrt() * h * 1.5,
        };
        let on_side = |q: u32| q != a && q != b && q != c && self.alive(q) && orient3d(p[0], p[1], p[2], self.x[q as usize]) > 0;
        let mut cands: Vec<u32> = self.index.within(centre, radius).into_iter().filter(|&q| on_side(q)).collect();
        let tri = [self.rank(a), self.rank(b), self.rank(c)];
        let mut first = true;
        while !cands.is_empty() {
            let mut best = cands[0];
            for &q in &cands[1..] {
                if insphere([tri[0], tri[1], tri[2], self.rank(best)], self.rank(q)) > 0 {
                    best = q;
                }
            }
            if first {
                // Verify against every live node inside the pick's
                // circumsphere (it may reach past the search ball).
                if let Some((cc, r)) = circumsphere(p[0], p[1], p[2], self.x[best as usize]) {
                    if r < 4.0 * radius {
                        let sphere = [tri[0], tri[1], tri[2], self.rank(best)];
                        let more: Vec<u32> = self
                            .index
                            .within(cc, r * (1.0 + 1e-9) + 1e-12 * h)
                            .into_iter()
                            .filter(|&q| !cands.contains(&q) && on_side(q) && insphere(sphere, self.rank(q)) > 0)
                            .collect();
                        if !more.is_empty() {
                            cands.extend(more);
                            continue;
                        }
                    }
                }
            }
            if self.acceptable(f, best, !first) {
                return Some(best);
            }
            first = false;
            cands.retain(|&q| q != best);
        }
        None
    }

    /// Whether tet (f, p) crosses no front face and, if `check_nodes`,
    /// contains no live node.
    fn acceptable(&self, f: [u32; 3], p: u32, check_nodes: bool) -> bool {
        let [a, b, c] = f;
        let v = [a, b, c, p];
        let x = v.map(|i| self.x[i as usize]);
        let lo = x[0].min(x[1]).min(x[2]).min(x[3]);
        let hi = x[0].max(x[1]).max(x[2]).max(x[3]);
        if check_nodes {
            let centre = (x[0] + x[1] + x[2] + x[3]) * 0.25;
            let r = x.iter().map(|q| q.distance(centre)).fold(0.0, f64::max);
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
        self.hash.query(lo, hi, |k| {
            if conflict || k == fk {
                return;
            }
            let Some(&g) = self.faces.get(&k) else { return };
            let gx = g.map(|i| self.x[i as usize]);
            let glo = gx[0].min(gx[1]).min(gx[2]);
            let ghi = gx[0].max(gx[1]).max(gx[2]);
            if glo.cmpgt(hi).any() || ghi.cmplt(lo).any() || separated(&g, &gx) {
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

    /// Last-resort recovery: for one of the waiting faces, insert a node on
    /// its unmeshed side such that the new tet is acceptable. True on
    /// success.
    fn insert_for(&mut self, waiting: &[[u32; 3]]) -> bool {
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
                let id = self.x.len() as u32;
                self.x.push(s);
                self.size.push(f.iter().map(|&i| self.size[i as usize]).sum::<f64>() / 3.0);
                self.place.push(NodePlace::Interior);
                self.count.push(0);
                self.reached.push(false);
                if self.acceptable(f, id, true) {
                    let pushed = self.index.push(s);
                    debug_assert_eq!(pushed, id);
                    self.stats.inserted_nodes += 1;
                    self.make_tet(f, id);
                    return true;
                }
                self.x.pop();
                self.size.pop();
                self.place.pop();
                self.count.pop();
                self.reached.pop();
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
    let shared: Vec<(usize, usize)> = (0..3)
        .flat_map(|i| (0..3).map(move |j| (i, j)))
        .filter(|&(i, j)| s[i] == t[j])
        .collect();
    match shared.len() {
        0 => triangles_intersect(&sx, &tx),
        1 => {
            let (i, j) = shared[0];
            if triangles_cross_at_vertex(&sx, i, &tx, j) {
                return true;
            }
            // Coplanar fans around the shared vertex overlap when an edge of
            // one lies inside the other's angle.
            let coplanar = (0..3).all(|k| orient3d(sx[0], sx[1], sx[2], tx[k]) == 0);
            coplanar && coplanar_overlap_at_vertex(&sx, i, &tx, j)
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

/// Coplanar triangles sharing vertex `s[i] == t[j]`: do they overlap?
fn coplanar_overlap_at_vertex(s: &[DVec3; 3], i: usize, t: &[DVec3; 3], j: usize) -> bool {
    let normal = (s[1] - s[0]).cross(s[2] - s[0]);
    let inside_angle = |tri: &[DVec3; 3], k: usize, q: DVec3| {
        let a = tri[(k + 1) % 3] - tri[k];
        let b = tri[(k + 2) % 3] - tri[k];
        let d = q - tri[k];
        let side = |u: DVec3, v: DVec3| u.cross(v).dot(normal);
        let ab = side(a, b);
        ab != 0.0 && side(a, d) * ab > 0.0 && side(d, b) * ab > 0.0
    };
    (1..3).any(|m| inside_angle(s, i, t[(j + m) % 3])) || (1..3).any(|m| inside_angle(t, j, s[(i + m) % 3]))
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
