//! Boundary triangulation (paper Section 7, first step): each surface patch
//! is triangulated with exactly its packed nodes (face nodes, the curve
//! nodes and corners around it), conforming along the feature curves, so
//! the union is a closed, outward-oriented 2-manifold.
//!
//! A 2D advancing front per patch: the initial front is the patch's
//! boundary, the curve node chains directed so the patch lies on their left
//! seen from outside (a patch without curves, a sphere or a torus, starts
//! from its first node's nearest-neighbour edge taken both ways). Each front
//! edge a -> b is advanced in the tangent plane at its midpoint (normal =
//! the mean of the patch normals at a and b, so curved patches work): among
//! the patch's live nodes on its left the Delaunay one (empty circumcircle,
//! exact in-circle with the symbolic tie-break of [`super::predicates`]) is
//! taken unless the triangle would contain a live node or cross a front
//! edge, in which case the next one is. Patches are independent and run in
//! parallel; each is deterministic.

use super::predicates::{incircle, orient2d, Ranked};
use super::spatial::{BoxHash, FastSet, NodeIndex};
use super::{MeshNodes, NodePlace, TetError};
use crate::geometry::Geometry;
use glam::DVec3;
use rayon::prelude::*;
use std::collections::{HashMap, VecDeque};

/// The boundary triangulation.
#[derive(Clone, Debug, Default)]
pub struct BoundaryMesh {
    /// Triangles as node ids, counter-clockwise seen from outside.
    pub triangles: Vec<[u32; 3]>,
    /// Patch id of each triangle.
    pub patch: Vec<u32>,
    /// Front edges that had to wait for a wider search (counted per patch,
    /// summed).
    pub relaxed: usize,
}

/// Node chains along each feature curve, ordered by arc length (corners at
/// the ends of open curves).
fn curve_chains(geometry: &Geometry, nodes: &MeshNodes) -> Result<Vec<Vec<u32>>, TetError> {
    let surface = &geometry.surface;
    let curves = &geometry.features.curves;
    let mut on_curve: Vec<Vec<(f64, u32)>> = vec![Vec::new(); curves.len()];
    let mut corner_node: HashMap<u32, u32> = HashMap::new();
    for (i, place) in nodes.place.iter().enumerate() {
        match *place {
            NodePlace::Curve(c) => {
                let curve = &curves[c as usize];
                let s = arc_param(surface.vertices.as_slice(), &curve.vertices, curve.closed, nodes.x[i]);
                on_curve[c as usize].push((s, i as u32));
            }
            NodePlace::Corner(v) => {
                corner_node.insert(v, i as u32);
            }
            _ => {}
        }
    }
    let mut chains = Vec::with_capacity(curves.len());
    for (c, curve) in curves.iter().enumerate() {
        let mut list = std::mem::take(&mut on_curve[c]);
        list.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        let mut chain: Vec<u32> = Vec::with_capacity(list.len() + 2);
        if !curve.closed {
            let first = curve.vertices[0];
            let last = curve.vertices[curve.vertices.len() - 1];
            let start = *corner_node.get(&first).ok_or(TetError::MissingCorner { at: surface.vertices[first as usize] })?;
            let end = *corner_node.get(&last).ok_or(TetError::MissingCorner { at: surface.vertices[last as usize] })?;
            chain.push(start);
            chain.extend(list.iter().map(|e| e.1));
            chain.push(end);
        } else {
            chain.extend(list.iter().map(|e| e.1));
            if chain.len() < 3 {
                return Err(TetError::ShortLoop { curve: c as u32, nodes: chain.len(), length: curve.length });
            }
        }
        chains.push(chain);
    }
    Ok(chains)
}

/// Arc-length parameter of the point of a polyline closest to `x`.
fn arc_param(vertices: &[DVec3], ids: &[u32], closed: bool, x: DVec3) -> f64 {
    let n = ids.len();
    let segs = if closed { n } else { n - 1 };
    let (mut best, mut best_s, mut acc) = (f64::INFINITY, 0.0, 0.0);
    for k in 0..segs {
        let a = vertices[ids[k] as usize];
        let b = vertices[ids[(k + 1) % n] as usize];
        let ab = b - a;
        let len2 = ab.length_squared();
        let t = if len2 > 0.0 { ((x - a).dot(ab) / len2).clamp(0.0, 1.0) } else { 0.0 };
        let d = (a + ab * t).distance_squared(x);
        if d < best {
            best = d;
            best_s = acc + t * len2.sqrt();
        }
        acc += len2.sqrt();
    }
    best_s
}

/// Triangulates every patch.
pub fn triangulate_boundary(geometry: &Geometry, nodes: &MeshNodes) -> Result<BoundaryMesh, TetError> {
    let surface = &geometry.surface;
    let features = &geometry.features;
    let chains = curve_chains(geometry, nodes)?;
    let npatch = features.patches.len();
    // Nodes of each patch.
    let mut members: Vec<Vec<u32>> = vec![Vec::new(); npatch];
    let mut corner_patches: HashMap<u32, Vec<u32>> = HashMap::new();
    for (t, tri) in surface.triangles.iter().enumerate() {
        for v in tri {
            if features.corners.binary_search(v).is_ok() {
                let list = corner_patches.entry(*v).or_default();
                let p = features.patch_of[t];
                if !list.contains(&p) {
                    list.push(p);
                }
            }
        }
    }
    for (i, place) in nodes.place.iter().enumerate() {
        match *place {
            NodePlace::Face(p) => members[p as usize].push(i as u32),
            NodePlace::Curve(c) => {
                let [p, q] = features.curves[c as usize].patches;
                members[p as usize].push(i as u32);
                if q != p {
                    members[q as usize].push(i as u32);
                }
            }
            NodePlace::Corner(v) => {
                for &p in corner_patches.get(&v).map(Vec::as_slice).unwrap_or(&[]) {
                    members[p as usize].push(i as u32);
                }
            }
            NodePlace::Interior => {}
        }
    }
    // Directed boundary edges of each patch (patch on the left).
    let mut boundary: Vec<Vec<(u32, u32)>> = vec![Vec::new(); npatch];
    for (c, curve) in features.curves.iter().enumerate() {
        let chain = &chains[c];
        let e = &surface.edges[curve.edges[0] as usize];
        let forward_tri = if curve.vertices[0] == e.v[0] { e.tris[0] } else { e.tris[1] };
        let left = features.patch_of[forward_tri as usize];
        let right = if forward_tri == e.tris[0] { e.tris[1] } else { e.tris[0] };
        let right = features.patch_of[right as usize];
        let segs = if curve.closed { chain.len() } else { chain.len() - 1 };
        for k in 0..segs {
            let (a, b) = (chain[k], chain[(k + 1) % chain.len()]);
            boundary[left as usize].push((a, b));
            boundary[right as usize].push((b, a));
        }
    }
    let query = geometry.query();
    let results: Vec<Result<PatchTriangles, TetError>> = (0..npatch)
        .into_par_iter()
        .map(|p| {
            let normals: Vec<DVec3> = members[p]
                .iter()
                .map(|&i| {
                    let sp = query.closest_in_patch(nodes.x[i as usize], p as u32);
                    query.normal(&sp)
                })
                .collect();
            PatchFront::new(nodes, p as u32, &members[p], normals, &boundary[p]).run()
        })
        .collect();
    let mut out = BoundaryMesh::default();
    for (p, r) in results.into_iter().enumerate() {
        let (tris, relaxed) = r?;
        out.patch.extend(std::iter::repeat_n(p as u32, tris.len()));
        out.triangles.extend(tris);
        out.relaxed += relaxed;
    }
    Ok(out)
}

/// One patch's triangles and its count of relaxed front edges.
type PatchTriangles = (Vec<[u32; 3]>, usize);

/// The advancing front on one patch (local node ids `0..n`).
struct PatchFront {
    patch: u32,
    global: Vec<u32>,
    x: Vec<DVec3>,
    size: Vec<f64>,
    normal: Vec<DVec3>,
    index: NodeIndex,
    front: FastSet<(u32, u32)>,
    count: Vec<u32>,
    reached: Vec<bool>,
    hash: BoxHash<(u32, u32)>,
    queue: VecDeque<(u32, u32)>,
    tris: Vec<[u32; 3]>,
}

/// Candidates must face the same way as the edge (thin parts and tubes have
/// other sheets close by).
const SAME_SHEET: f64 = 0.2;

impl PatchFront {
    fn new(nodes: &MeshNodes, patch: u32, members: &[u32], normal: Vec<DVec3>, boundary: &[(u32, u32)]) -> Self {
        let x: Vec<DVec3> = members.iter().map(|&i| nodes.x[i as usize]).collect();
        let size: Vec<f64> = members.iter().map(|&i| nodes.size[i as usize]).collect();
        let hmax = size.iter().cloned().fold(0.0, f64::max).max(1e-300);
        let local: HashMap<u32, u32> = members.iter().enumerate().map(|(k, &g)| (g, k as u32)).collect();
        let mut f = PatchFront {
            patch,
            global: members.to_vec(),
            index: NodeIndex::new(&x),
            count: vec![0; x.len()],
            reached: vec![false; x.len()],
            x,
            size,
            normal,
            front: FastSet::default(),
            hash: BoxHash::new(hmax),
            queue: VecDeque::new(),
            tris: Vec::new(),
        };
        let edges: Vec<(u32, u32)> = boundary.iter().map(|&(a, b)| (local[&a], local[&b])).collect();
        if edges.is_empty() && f.x.len() >= 3 {
            // A closed patch: seed with the first node's nearest neighbour,
            // both ways (the nearest-neighbour edge is always Delaunay).
            let near = f.index.within(f.x[0], 3.0 * f.size[0]);
            let b = near.into_iter().filter(|&j| j != 0).min_by(|&i, &j| {
                f.x[0].distance_squared(f.x[i as usize]).total_cmp(&f.x[0].distance_squared(f.x[j as usize])).then(i.cmp(&j))
            });
            if let Some(b) = b {
                f.add_edge(0, b);
                f.add_edge(b, 0);
            }
        }
        for (a, b) in edges {
            f.add_edge(a, b);
        }
        f
    }

    fn add_edge(&mut self, a: u32, b: u32) {
        if self.front.insert((a, b)) {
            self.count[a as usize] += 1;
            self.count[b as usize] += 1;
            self.reached[a as usize] = true;
            self.reached[b as usize] = true;
            let (pa, pb) = (self.x[a as usize], self.x[b as usize]);
            self.hash.insert((pa + pb) * 0.5, 0.5 * pa.distance(pb), (a, b));
            self.queue.push_back((a, b));
        }
    }

    fn remove_edge(&mut self, a: u32, b: u32) {
        if self.front.remove(&(a, b)) {
            self.count[a as usize] -= 1;
            self.count[b as usize] -= 1;
            let (pa, pb) = (self.x[a as usize], self.x[b as usize]);
            self.hash.remove((pa + pb) * 0.5, (a, b));
        }
    }

    fn alive(&self, i: u32) -> bool {
        !self.reached[i as usize] || self.count[i as usize] > 0
    }

    fn run(mut self) -> Result<PatchTriangles, TetError> {
        let mut relaxed = 0;
        let mut waiting: Vec<(u32, u32)> = Vec::new();
        let mut progress = false;
        let mut relax = false;
        loop {
            let Some((a, b)) = self.queue.pop_front() else {
                if waiting.is_empty() {
                    break;
                }
                if !progress {
                    if relax {
                        let (a, b) = waiting[0];
                        return Err(TetError::SurfaceStalled {
                            patch: self.patch,
                            at: (self.x[a as usize] + self.x[b as usize]) * 0.5,
                            open_edges: waiting.len(),
                        });
                    }
                    relax = true;
                }
                progress = false;
                self.queue.extend(waiting.drain(..));
                continue;
            };
            if !self.front.contains(&(a, b)) {
                continue;
            }
            match self.advance(a, b, relax) {
                Some(p) => {
                    if relax {
                        relaxed += 1;
                    }
                    self.remove_edge(a, b);
                    for (u, v) in [(a, p), (p, b)] {
                        if self.front.contains(&(v, u)) {
                            self.remove_edge(v, u);
                        } else {
                            self.add_edge(u, v);
                        }
                    }
                    self.reached[p as usize] = true;
                    self.tris.push([self.global[a as usize], self.global[b as usize], self.global[p as usize]]);
                    progress = true;
                    relax = false;
                }
                None => waiting.push((a, b)),
            }
        }
        Ok((self.tris, relaxed))
    }

    /// The node that closes a triangle on the left of `a -> b`, if any.
    fn advance(&self, a: u32, b: u32, relax: bool) -> Option<u32> {
        let (xa, xb) = (self.x[a as usize], self.x[b as usize]);
        let mut n = self.normal[a as usize] + self.normal[b as usize];
        if n.length_squared() < 1e-12 {
            n = self.normal[a as usize];
        }
        let n = n.normalize();
        let d = xb - xa;
        let t1 = (d - n * n.dot(d)).try_normalize()?;
        let t2 = n.cross(t1);
        let proj = |p: DVec3| -> [f64; 2] { [(p - xa).dot(t1), (p - xa).dot(t2)] };
        let (pa, pb) = (proj(xa), proj(xb));
        let m = (xa + xb) * 0.5;
        let h = self.size[a as usize].max(self.size[b as usize]).max(d.length());
        let (radius, slope) = if relax { (3.5 * h, 0.9) } else { (1.8 * h, 0.6) };
        let sheet = |j: u32| self.normal[j as usize].dot(n) > SAME_SHEET;
        let eligible = |j: u32| {
            j != a && j != b && self.alive(j) && sheet(j) && {
                let q = self.x[j as usize];
                (q - m).dot(n).abs() <= slope * (q - m).length() && orient2d(pa, pb, proj(q)) > 0
            }
        };
        let mut cands: Vec<u32> = self.index.within(m, radius).into_iter().filter(|&j| eligible(j)).collect();
        let rank = |j: u32| Ranked { p: proj(self.x[j as usize]), id: self.global[j as usize] };
        let (ra, rb) = (rank(a), rank(b));
        let mut first = true;
        while !cands.is_empty() {
            let mut best = cands[0];
            for &q in &cands[1..] {
                if incircle([ra, rb, rank(best)], rank(q)) > 0 {
                    best = q;
                }
            }
            if first {
                // Verify the pick against every eligible node of its
                // circumcircle, which may reach past the search ball (a
                // nearly collinear pick has a huge one). Only the part on
                // the edge's left matters; when the centre is on the right,
                // that part lies within the edge's diametral circle.
                if let Some((c, r)) = circumcircle_2d(pa, pb, proj(self.x[best as usize])) {
                    let half = 0.5 * d.length();
                    let (qc, qr) = if orient2d(pa, pb, c) < 0 && half < r { (m, half) } else { (xa + t1 * c[0] + t2 * c[1], r) };
                    let sphere = [ra, rb, rank(best)];
                    let more: Vec<u32> = self
                        .index
                        .within(qc, qr * (1.0 + 1e-9) + 1e-12 * h)
                        .into_iter()
                        .filter(|&j| !cands.contains(&j) && eligible(j) && incircle(sphere, rank(j)) > 0)
                        .collect();
                    if !more.is_empty() {
                        cands.extend(more);
                        continue;
                    }
                }
                first = false;
            }
            if self.valid(a, b, best, &proj, n, radius) {
                return Some(best);
            }
            cands.retain(|&q| q != best);
        }
        None
    }

    /// Whether triangle (a, b, p) contains no live node and crosses no front
    /// edge, in the projection `proj`.
    fn valid(&self, a: u32, b: u32, p: u32, proj: &impl Fn(DVec3) -> [f64; 2], n: DVec3, radius: f64) -> bool {
        let t = [a, b, p].map(|i| proj(self.x[i as usize]));
        let (xa, xb, xp) = (self.x[a as usize], self.x[b as usize], self.x[p as usize]);
        let c = (xa + xb + xp) / 3.0;
        let reach = xa.distance(c).max(xb.distance(c)).max(xp.distance(c));
        for j in self.index.within(c, reach.min(radius)) {
            if j == a || j == b || j == p || !self.alive(j) || self.normal[j as usize].dot(n) <= SAME_SHEET {
                continue;
            }
            let q = proj(self.x[j as usize]);
            let o = [orient2d(t[0], t[1], q), orient2d(t[1], t[2], q), orient2d(t[2], t[0], q)];
            if o.iter().all(|&s| s >= 0) {
                return false;
            }
        }
        let lo = xa.min(xb).min(xp);
        let hi = xa.max(xb).max(xp);
        let mut conflict = false;
        self.hash.query(lo, hi, |&(u, v)| {
            if conflict || (u, v) == (a, b) || (u, v) == (p, a) || (u, v) == (b, p) {
                return;
            }
            if self.normal[u as usize].dot(n) <= SAME_SHEET && self.normal[v as usize].dot(n) <= SAME_SHEET {
                return;
            }
            let (pu, pv) = (proj(self.x[u as usize]), proj(self.x[v as usize]));
            for (s, e) in [(a, p), (p, b)] {
                if segments_conflict((s, t_of(s, a, b, &t)), (e, t_of(e, a, b, &t)), (u, pu), (v, pv)) {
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
}

/// Centre and radius of the circle through three points of the plane
/// (None when they are collinear).
fn circumcircle_2d(a: [f64; 2], b: [f64; 2], c: [f64; 2]) -> Option<([f64; 2], f64)> {
    let (bx, by) = (b[0] - a[0], b[1] - a[1]);
    let (cx, cy) = (c[0] - a[0], c[1] - a[1]);
    let det = 2.0 * (bx * cy - by * cx);
    if det.abs() < 1e-300 {
        return None;
    }
    let (b2, c2) = (bx * bx + by * by, cx * cx + cy * cy);
    let ox = (cy * b2 - by * c2) / det;
    let oy = (bx * c2 - cx * b2) / det;
    let r = (ox * ox + oy * oy).sqrt();
    r.is_finite().then_some(([a[0] + ox, a[1] + oy], r))
}

/// The projected position of `i`, one of the triangle's three nodes.
fn t_of(i: u32, a: u32, b: u32, t: &[[f64; 2]; 3]) -> [f64; 2] {
    if i == a {
        t[0]
    } else if i == b {
        t[1]
    } else {
        t[2]
    }
}

/// Whether two segments (node id, projected point) meet anywhere other than
/// at a shared end node.
fn segments_conflict(s0: (u32, [f64; 2]), s1: (u32, [f64; 2]), e0: (u32, [f64; 2]), e1: (u32, [f64; 2])) -> bool {
    let shared = [s0.0 == e0.0, s0.0 == e1.0, s1.0 == e0.0, s1.0 == e1.0];
    let nshared = shared.iter().filter(|&&x| x).count();
    if nshared == 2 {
        return false; // the same edge
    }
    let (a, b, c, d) = (s0.1, s1.1, e0.1, e1.1);
    if nshared == 1 {
        // Meeting at the shared node is fine; overlapping along a line is not.
        let (o, p, q) = if shared[0] {
            (a, b, d)
        } else if shared[1] {
            (a, b, c)
        } else if shared[2] {
            (b, a, d)
        } else {
            (b, a, c)
        };
        return orient2d(o, p, q) == 0 && (p[0] - o[0]) * (q[0] - o[0]) + (p[1] - o[1]) * (q[1] - o[1]) > 0.0;
    }
    crate::geometry::predicates::segments_meet_2d(a, b, c, d)
}
