//! A validated, closed, consistently oriented triangulated surface.
//!
//! [`Surface::from_soup`] welds duplicate vertices, rejects degenerate
//! triangles, checks that every edge is shared by exactly two triangles
//! traversing it in opposite directions and that every vertex has a single fan,
//! splits the surface into shells (several shells bound one domain: a part with
//! internal voids), and orients every shell so the domain is on the inside
//! (outer shells outward, voids inward), flipping and warning where needed.

use super::bvh::Bvh;
use super::error::{DegenerateReport, EdgeReport, Pt, SurfaceError, TriSource};
use super::io::TriangleSoup;
use super::predicates::{triangles_cross_at_vertex, triangles_intersect};
use super::Aabb;
use crate::fasthash::FastMap;
use glam::DVec3;
use std::collections::HashMap;

/// Options of surface validation.
#[derive(Clone, Copy, Debug)]
pub struct SurfaceOptions {
    /// Vertices closer than this fraction of the bounding-box diagonal are
    /// welded into one (1e-7 catches float32 round-off of exporters).
    pub weld_tolerance: f64,
}

impl Default for SurfaceOptions {
    fn default() -> Self {
        Self { weld_tolerance: 1e-7 }
    }
}

/// An undirected edge of the surface with its two triangles.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Edge {
    /// End vertices, `v[0] < v[1]`.
    pub v: [u32; 2],
    /// The two triangles sharing the edge; `tris[0]` traverses it from
    /// `v[0]` to `v[1]`.
    pub tris: [u32; 2],
}

/// One connected closed component of the surface.
#[derive(Clone, Debug)]
pub struct Shell {
    /// Triangle ids of the shell, ascending.
    pub triangles: Vec<u32>,
    /// Enclosed volume, positive for an outer shell, negative for a void.
    pub volume: f64,
    /// Surface area.
    pub area: f64,
    /// How many other shells enclose this one (odd: the shell bounds a void).
    pub depth: u32,
}

impl Shell {
    /// True when the shell bounds an internal void.
    pub fn is_void(&self) -> bool {
        self.depth % 2 == 1
    }
}

/// A closed, oriented, 2-manifold triangulated surface bounding one domain.
#[derive(Clone, Debug)]
pub struct Surface {
    /// Name for messages (the input path).
    pub name: String,
    /// Welded vertex positions.
    pub vertices: Vec<DVec3>,
    /// Triangles as vertex ids, counter-clockwise seen from outside the domain.
    pub triangles: Vec<[u32; 3]>,
    /// Where each triangle came from in the input file.
    pub sources: Vec<TriSource>,
    /// Undirected edges, sorted by end vertices.
    pub edges: Vec<Edge>,
    /// For each triangle, the edge id of its local edge `k`, which runs from
    /// corner `k` to corner `(k + 1) % 3`.
    pub tri_edges: Vec<[u32; 3]>,
    /// Shells (connected components), ordered by their first triangle.
    pub shells: Vec<Shell>,
    /// Shell id of each triangle.
    pub shell_of: Vec<u32>,
    /// Things the user should know that did not stop the load.
    pub warnings: Vec<String>,
}

/// Union-find over `0..n` with path halving; roots are the smallest member so
/// results do not depend on union order.
#[derive(Clone, Debug)]
pub(crate) struct UnionFind {
    parent: Vec<u32>,
}

impl UnionFind {
    pub(crate) fn new(n: usize) -> Self {
        Self { parent: (0..n as u32).collect() }
    }

    pub(crate) fn find(&mut self, mut x: u32) -> u32 {
        while self.parent[x as usize] != x {
            let p = self.parent[x as usize];
            self.parent[x as usize] = self.parent[p as usize];
            x = p;
        }
        x
    }

    pub(crate) fn union(&mut self, a: u32, b: u32) {
        let (ra, rb) = (self.find(a), self.find(b));
        if ra != rb {
            let (lo, hi) = if ra < rb { (ra, rb) } else { (rb, ra) };
            self.parent[hi as usize] = lo;
        }
    }
}

/// Half-edge record used while checking topology.
#[derive(Clone, Copy)]
struct HalfEdge {
    key: [u32; 2],
    tri: u32,
    forward: bool,
}

const MAX_EXAMPLES: usize = 5;

impl Surface {
    /// Welds, validates and orients a triangle soup.
    pub fn from_soup(soup: &TriangleSoup, opts: &SurfaceOptions) -> Result<Self, SurfaceError> {
        if soup.is_empty() {
            return Err(SurfaceError::NoTriangles { path: soup.name.clone() });
        }
        let bbox = Aabb::from_points(soup.corners.iter().flatten().copied());
        let tol = opts.weld_tolerance.max(0.0) * bbox.diagonal();
        let (vertices, triangles, inexact) = weld(&soup.corners, tol);
        let mut warnings = Vec::new();
        if inexact > 0 {
            warnings.push(format!("welded {inexact} vertices that were within {tol:.3e} of another but not identical"));
        }
        let mut s = Surface {
            name: soup.name.clone(),
            vertices,
            triangles,
            sources: soup.sources.clone(),
            edges: Vec::new(),
            tri_edges: Vec::new(),
            shells: Vec::new(),
            shell_of: Vec::new(),
            warnings,
        };
        s.check_degenerate()?;
        s.build_topology()?;
        s.check_vertex_fans()?;
        s.check_self_intersections()?;
        s.build_shells();
        s.orient_shells();
        Ok(s)
    }

    /// Bounding box of the vertices.
    pub fn bbox(&self) -> Aabb {
        Aabb::from_points(self.vertices.iter().copied())
    }

    /// Volume of the domain (outer shells minus voids).
    pub fn volume(&self) -> f64 {
        self.shells.iter().map(|s| s.volume).sum()
    }

    /// Total surface area.
    pub fn area(&self) -> f64 {
        self.shells.iter().map(|s| s.area).sum()
    }

    /// The three corner positions of a triangle.
    pub fn corners(&self, t: u32) -> [DVec3; 3] {
        let [a, b, c] = self.triangles[t as usize];
        [self.vertices[a as usize], self.vertices[b as usize], self.vertices[c as usize]]
    }

    /// Unit normal of a triangle (outward from the domain).
    pub fn face_normal(&self, t: u32) -> DVec3 {
        let [a, b, c] = self.corners(t);
        (b - a).cross(c - a).normalize_or_zero()
    }

    /// Interior angle of triangle `t` at its corner `k`, in radians (the
    /// weight of angle-weighted vertex normals).
    pub fn corner_angle(&self, t: u32, k: usize) -> f64 {
        let pts = self.corners(t);
        let e1 = (pts[(k + 1) % 3] - pts[k]).normalize_or_zero();
        let e2 = (pts[(k + 2) % 3] - pts[k]).normalize_or_zero();
        e1.dot(e2).clamp(-1.0, 1.0).acos()
    }

    fn pt(&self, v: u32) -> Pt {
        Pt(self.vertices[v as usize].to_array())
    }

    fn check_degenerate(&self) -> Result<(), SurfaceError> {
        let mut examples = Vec::new();
        let mut count = 0;
        for (t, tri) in self.triangles.iter().enumerate() {
            let reason = if tri[0] == tri[1] || tri[1] == tri[2] || tri[0] == tri[2] {
                Some("has two coinciding corners")
            } else {
                let [a, b, c] = self.corners(t as u32);
                let longest = (b - a).length_squared().max((c - b).length_squared()).max((a - c).length_squared());
                let cross = (b - a).cross(c - a).length();
                (cross <= 1e-12 * longest).then_some("has collinear corners (zero area)")
            };
            if let Some(reason) = reason {
                count += 1;
                if examples.len() < MAX_EXAMPLES {
                    examples.push(DegenerateReport { tri: self.sources[t], reason });
                }
            }
        }
        if count > 0 {
            return Err(SurfaceError::Degenerate { path: self.name.clone(), count, examples });
        }
        Ok(())
    }

    fn edge_report(&self, key: [u32; 2], halves: &[HalfEdge]) -> EdgeReport {
        EdgeReport { ends: [self.pt(key[0]), self.pt(key[1])], triangles: halves.iter().map(|h| self.sources[h.tri as usize]).collect() }
    }

    /// Builds `edges` and `tri_edges`, rejecting open, non-manifold and
    /// inconsistently oriented surfaces.
    fn build_topology(&mut self) -> Result<(), SurfaceError> {
        let mut halves: Vec<HalfEdge> = Vec::with_capacity(self.triangles.len() * 3);
        for (t, tri) in self.triangles.iter().enumerate() {
            for k in 0..3 {
                let (a, b) = (tri[k], tri[(k + 1) % 3]);
                halves.push(HalfEdge { key: [a.min(b), a.max(b)], tri: t as u32, forward: a < b });
            }
        }
        halves.sort_by_key(|h| (h.key, h.tri));
        let mut groups: Vec<(usize, usize)> = Vec::new();
        let mut i = 0;
        while i < halves.len() {
            let mut j = i + 1;
            while j < halves.len() && halves[j].key == halves[i].key {
                j += 1;
            }
            groups.push((i, j));
            i = j;
        }
        let mut open = (0usize, Vec::new());
        let mut nonmanifold = (0usize, Vec::new());
        for &(i, j) in &groups {
            let target = match j - i {
                1 => &mut open,
                2 => continue,
                _ => &mut nonmanifold,
            };
            target.0 += 1;
            if target.1.len() < MAX_EXAMPLES {
                target.1.push(self.edge_report(halves[i].key, &halves[i..j]));
            }
        }
        if open.0 > 0 {
            return Err(SurfaceError::NotClosed { path: self.name.clone(), count: open.0, examples: open.1 });
        }
        if nonmanifold.0 > 0 {
            return Err(SurfaceError::NonManifoldEdge { path: self.name.clone(), count: nonmanifold.0, examples: nonmanifold.1 });
        }
        let mut edges = Vec::with_capacity(groups.len());
        for &(i, _) in &groups {
            let (h0, h1) = (halves[i], halves[i + 1]);
            if h0.forward == h1.forward {
                return Err(SurfaceError::InconsistentOrientation {
                    path: self.name.clone(),
                    first: self.sources[h0.tri as usize],
                    second: self.sources[h1.tri as usize],
                    ends: [self.pt(h0.key[0]), self.pt(h0.key[1])],
                });
            }
            let tris = if h0.forward { [h0.tri, h1.tri] } else { [h1.tri, h0.tri] };
            edges.push(Edge { v: h0.key, tris });
        }
        let index: FastMap<[u32; 2], u32> = edges.iter().enumerate().map(|(i, e)| (e.v, i as u32)).collect();
        self.tri_edges = self
            .triangles
            .iter()
            .map(|tri| {
                let mut te = [0u32; 3];
                for k in 0..3 {
                    let (a, b) = (tri[k], tri[(k + 1) % 3]);
                    te[k] = index[&[a.min(b), a.max(b)]];
                }
                te
            })
            .collect();
        self.edges = edges;
        Ok(())
    }

    /// Groups the triangle corners around each vertex into fans connected
    /// through edges for which `joins(edge)` is true. Returns, per corner
    /// (`3 * t + k`), the representative corner of its fan.
    pub(crate) fn corner_fans(&self, joins: impl Fn(u32) -> bool) -> Vec<u32> {
        let mut uf = UnionFind::new(self.triangles.len() * 3);
        for (e, edge) in self.edges.iter().enumerate() {
            if !joins(e as u32) {
                continue;
            }
            let [t0, t1] = edge.tris;
            for v in edge.v {
                let c0 = self.corner_of(t0, v);
                let c1 = self.corner_of(t1, v);
                uf.union(c0, c1);
            }
        }
        (0..self.triangles.len() as u32 * 3).map(|c| uf.find(c)).collect()
    }

    /// Corner id (`3 * t + k`) of vertex `v` in triangle `t`.
    pub(crate) fn corner_of(&self, t: u32, v: u32) -> u32 {
        let tri = self.triangles[t as usize];
        let k = tri.iter().position(|&x| x == v).expect("vertex belongs to triangle");
        3 * t + k as u32
    }

    fn check_vertex_fans(&self) -> Result<(), SurfaceError> {
        let fans = self.corner_fans(|_| true);
        // Per vertex, the distinct fan roots and one triangle of each.
        let mut first: Vec<Option<(u32, u32)>> = vec![None; self.vertices.len()];
        let mut bad: Option<(u32, u32, u32)> = None;
        let mut fan_count: HashMap<u32, Vec<u32>> = HashMap::new();
        for (c, &root) in fans.iter().enumerate() {
            let t = c as u32 / 3;
            let v = self.triangles[t as usize][c % 3];
            match first[v as usize] {
                None => first[v as usize] = Some((root, t)),
                Some((r0, t0)) if r0 != root => {
                    let roots = fan_count.entry(v).or_insert_with(|| vec![r0]);
                    if !roots.contains(&root) {
                        roots.push(root);
                    }
                    if bad.is_none() {
                        bad = Some((v, t0, t));
                    }
                }
                _ => {}
            }
        }
        if let Some((v, t0, t1)) = bad {
            return Err(SurfaceError::NonManifoldVertex {
                path: self.name.clone(),
                at: self.pt(v),
                fans: fan_count[&v].len(),
                first: self.sources[t0 as usize],
                second: self.sources[t1 as usize],
            });
        }
        Ok(())
    }

    /// Rejects triangles that meet away from their shared vertices and
    /// edges, with exact predicates (candidates from a BVH of the triangle
    /// boxes).
    fn check_self_intersections(&self) -> Result<(), SurfaceError> {
        use rayon::prelude::*;
        let boxes: Vec<Aabb> = (0..self.triangles.len() as u32).map(|t| Aabb::from_points(self.corners(t))).collect();
        let bvh = Bvh::build(&boxes);
        let mut pairs: Vec<(u32, u32)> = (0..self.triangles.len() as u32)
            .into_par_iter()
            .flat_map_iter(|i| {
                let mut hits = Vec::new();
                let ti = self.triangles[i as usize];
                let ci = self.corners(i);
                bvh.overlapping(&boxes[i as usize], |j| {
                    if j <= i {
                        return;
                    }
                    let tj = self.triangles[j as usize];
                    // The shared corners (at most three): (index in i, in j).
                    let mut shared = [(0usize, 0usize); 3];
                    let mut count = 0;
                    for (a, va) in ti.iter().enumerate() {
                        for (b, vb) in tj.iter().enumerate() {
                            if va == vb && count < 3 {
                                shared[count] = (a, b);
                                count += 1;
                            }
                        }
                    }
                    let cj = self.corners(j);
                    let meet = match &shared[..count] {
                        [] => triangles_intersect(&ci, &cj),
                        [(ka, kb)] => triangles_cross_at_vertex(&ci, *ka, &cj, *kb),
                        _ => false,
                    };
                    if meet {
                        hits.push((i, j));
                    }
                });
                hits
            })
            .collect();
        if pairs.is_empty() {
            return Ok(());
        }
        pairs.sort_unstable();
        Err(SurfaceError::SelfIntersection {
            path: self.name.clone(),
            count: pairs.len(),
            first: self.sources[pairs[0].0 as usize],
            second: self.sources[pairs[0].1 as usize],
        })
    }

    fn build_shells(&mut self) {
        let n = self.triangles.len();
        let mut uf = UnionFind::new(n);
        for e in &self.edges {
            uf.union(e.tris[0], e.tris[1]);
        }
        let mut id_of_root: HashMap<u32, u32> = HashMap::new();
        let mut shells: Vec<Shell> = Vec::new();
        self.shell_of = vec![0; n];
        for t in 0..n as u32 {
            let root = uf.find(t);
            let id = *id_of_root.entry(root).or_insert_with(|| {
                shells.push(Shell { triangles: Vec::new(), volume: 0.0, area: 0.0, depth: 0 });
                shells.len() as u32 - 1
            });
            self.shell_of[t as usize] = id;
            shells[id as usize].triangles.push(t);
        }
        let centre = self.bbox().centre();
        for shell in &mut shells {
            let (mut vol, mut area) = (0.0, 0.0);
            for &t in &shell.triangles {
                let [a, b, c] = self.corners(t);
                let (a, b, c) = (a - centre, b - centre, c - centre);
                vol += a.dot(b.cross(c)) / 6.0;
                area += 0.5 * (b - a).cross(c - a).length();
            }
            shell.volume = vol;
            shell.area = area;
        }
        self.shells = shells;
    }

    /// Generalised winding number of shell `s` at point `p` (sum of signed
    /// solid angles over 4 pi; Van Oosterom and Strackee's formula).
    pub fn shell_winding(&self, s: usize, p: DVec3) -> f64 {
        let mut total = 0.0;
        for &t in &self.shells[s].triangles {
            let [a, b, c] = self.corners(t);
            let (a, b, c) = (a - p, b - p, c - p);
            let (la, lb, lc) = (a.length(), b.length(), c.length());
            let num = a.dot(b.cross(c));
            let den = la * lb * lc + a.dot(b) * lc + b.dot(c) * la + c.dot(a) * lb;
            total += 2.0 * num.atan2(den);
        }
        total / (4.0 * std::f64::consts::PI)
    }

    /// Computes shell nesting depth and flips shells whose orientation does
    /// not match it (outer shells must enclose positive volume, voids negative).
    fn orient_shells(&mut self) {
        let ns = self.shells.len();
        for i in 0..ns {
            let probe = self.vertices[self.triangles[self.shells[i].triangles[0] as usize][0] as usize];
            let depth = (0..ns).filter(|&j| j != i && self.shell_winding(j, probe).abs() > 0.5).count() as u32;
            self.shells[i].depth = depth;
        }
        let wrong: Vec<usize> = (0..ns).filter(|&i| (self.shells[i].volume > 0.0) == self.shells[i].is_void()).collect();
        if wrong.is_empty() {
            return;
        }
        if wrong.len() == ns {
            self.warnings.push(if ns == 1 {
                "the surface was inside-out (its normals pointed inwards); flipped it".to_string()
            } else {
                format!("all {ns} shells were inside-out (normals pointed into the material); flipped them")
            });
        } else {
            for &i in &wrong {
                let what = if self.shells[i].is_void() { "void" } else { "outer" };
                self.warnings.push(format!(
                    "shell {} ({what} shell, {} triangles) was oriented the wrong way; flipped it",
                    i + 1,
                    self.shells[i].triangles.len()
                ));
            }
        }
        for &i in &wrong {
            for &t in &self.shells[i].triangles {
                self.triangles[t as usize].swap(1, 2);
            }
            self.shells[i].volume = -self.shells[i].volume;
        }
        let mut flipped = vec![false; ns];
        for &i in &wrong {
            flipped[i] = true;
        }
        for e in &mut self.edges {
            if flipped[self.shell_of[e.tris[0] as usize] as usize] {
                e.tris.swap(0, 1);
            }
        }
        for &i in &wrong {
            for &t in &self.shells[i].triangles {
                let te = &mut self.tri_edges[t as usize];
                // Corners 1 and 2 swapped: new local edges (0,2),(2,1),(1,0)
                // are the old edges 2, 1 and 0.
                *te = [te[2], te[1], te[0]];
            }
        }
    }
}

/// Welds corners closer than `tol` (exactly equal ones when `tol == 0`).
/// Returns vertices, triangles and the number of welds that were not exact.
fn weld(corners: &[[DVec3; 3]], tol: f64) -> (Vec<DVec3>, Vec<[u32; 3]>, usize) {
    let mut exact: FastMap<[u64; 3], u32> = FastMap::default();
    let mut grid: FastMap<[i64; 3], Vec<u32>> = FastMap::default();
    let mut vertices: Vec<DVec3> = Vec::new();
    let mut inexact = 0;
    let key = |p: DVec3| {
        let z = |x: f64| if x == 0.0 { 0.0f64.to_bits() } else { x.to_bits() };
        [z(p.x), z(p.y), z(p.z)]
    };
    let cell = |p: DVec3| [(p.x / tol).floor() as i64, (p.y / tol).floor() as i64, (p.z / tol).floor() as i64];
    let mut triangles = Vec::with_capacity(corners.len());
    for tri in corners {
        let mut ids = [0u32; 3];
        for (k, &p) in tri.iter().enumerate() {
            if let Some(&id) = exact.get(&key(p)) {
                ids[k] = id;
                continue;
            }
            let mut found = None;
            if tol > 0.0 {
                let c = cell(p);
                'search: for dx in -1..=1 {
                    for dy in -1..=1 {
                        for dz in -1..=1 {
                            if let Some(list) = grid.get(&[c[0] + dx, c[1] + dy, c[2] + dz]) {
                                for &id in list {
                                    if vertices[id as usize].distance(p) <= tol {
                                        found = Some(id);
                                        break 'search;
                                    }
                                }
                            }
                        }
                    }
                }
            }
            let id = match found {
                Some(id) => {
                    inexact += 1;
                    id
                }
                None => {
                    let id = vertices.len() as u32;
                    vertices.push(p);
                    if tol > 0.0 {
                        grid.entry(cell(p)).or_default().push(id);
                    }
                    id
                }
            };
            exact.insert(key(p), id);
            ids[k] = id;
        }
        triangles.push(ids);
    }
    (vertices, triangles, inexact)
}
