//! The Delaunay kernel: Bowyer-Watson insertion of the nodes in Morton
//! order into one tet mesh, with the front's exact predicates and the
//! **same** symbolic tie-break ([`super::predicates::insphere`]: the
//! lifting perturbed by node id), so the result is the regular
//! triangulation the front builds one pick at a time; then the tets inside
//! the domain are kept (a flood from the boundary triangles).
//!
//! Tet storage is compact: four corners and four neighbours a tet (the
//! neighbour across the face opposite corner k, [`super::face_of`]), no
//! pointers; a tet is positively oriented (`orient3d > 0`). Four far
//! vertices (a tet a thousand bounding-box diagonals across) hold every
//! node inside; the tets on them are dropped at the end.
//!
//! Where the boundary is not a set of Delaunay faces (a triangle missing
//! from the mesh) or a cavity is not star-shaped from its node (a
//! degeneracy the symbolic rule does not settle), the kernel says so and
//! the caller meshes with the front instead: never a wrong mesh.

mod restrict;

use super::predicates::{insphere, orient3d, Ranked};
use super::spatial::{morton3, FastMap};
use super::{face_of, BoundaryFace, BoundaryMesh, MeshNodes, TetMesh, TetStats, NONE};
use crate::geometry::Aabb;
use glam::DVec3;

/// Why the kernel handed the mesh back to the front.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Fallback {
    /// A cavity face was not visible from its node (a degenerate case).
    NotStarShaped { node: u32 },
    /// A node coincides with another.
    Duplicate { node: u32 },
    /// Boundary triangles that are no faces of the Delaunay mesh.
    MissingBoundary { triangles: usize },
}

/// The tet mesh of `nodes` inside `boundary`: the Delaunay mesh of every
/// node restricted to the domain, or why the front must make it.
pub fn mesh(nodes: &MeshNodes, boundary: &BoundaryMesh) -> Result<TetMesh, Fallback> {
    let tets = Kernel::build(&nodes.x)?.inside(&boundary.triangles)?;
    Ok(TetMesh {
        nodes: nodes.x.clone(),
        place: nodes.place.clone(),
        size: nodes.size.clone(),
        tets,
        neighbours: Vec::new(),
        boundary: boundary.triangles.iter().zip(&boundary.patch).map(|(t, p)| BoundaryFace { nodes: *t, patch: *p }).collect(),
        stats: TetStats { boundary_triangles: boundary.triangles.len(), ..TetStats::default() },
    })
}

/// The Delaunay tetrahedralization of `x` (every tet positively oriented,
/// the convex hull filled), or why it could not be made.
pub fn tetrahedralize(x: &[DVec3]) -> Result<Vec<[u32; 4]>, Fallback> {
    Ok(Kernel::build(x)?.finite_tets())
}

/// The mesh under construction.
struct Kernel {
    /// The nodes, then the four far vertices.
    x: Vec<DVec3>,
    /// The nodes' bounding box.
    bbox: Aabb,
    n: u32,
    tets: Vec<[u32; 4]>,
    nb: Vec<[u32; 4]>,
    dead: Vec<bool>,
    /// Dead tets' slots, for reuse.
    free: Vec<u32>,
    /// The cavity search's visit marks (`mark[t] == epoch`: seen this
    /// insertion).
    mark: Vec<u32>,
    epoch: u32,
    /// Where the last insertion ended (the walk starts there).
    last: u32,
    /// Turns the walk's first face, so that it never cycles.
    turn: usize,
    /// Scratch of one insertion, kept for the next (no allocation a
    /// node): the cavity's tets, its rim faces (tet inside, corner), the
    /// new tets, and the new tets' faces by their edge off the rim.
    cavity: Vec<u32>,
    rim: Vec<(u32, usize)>,
    made: Vec<Made>,
    by_edge: FastMap<(u32, u32), (u32, usize)>,
}

/// A new tet of an insertion: its slot, corners, the tet across its rim
/// face and which of that tet's faces it is.
#[derive(Clone, Copy)]
struct Made {
    slot: u32,
    tet: [u32; 4],
    out: u32,
    back: Option<usize>,
}

impl Kernel {
    /// The Delaunay mesh of `x`: every node inserted in Morton order.
    fn build(x: &[DVec3]) -> Result<Self, Fallback> {
        let mut k = Kernel::new(x);
        for i in k.insertion_order() {
            k.insert(i)?;
        }
        Ok(k)
    }

    fn new(x: &[DVec3]) -> Self {
        let n = x.len() as u32;
        let bbox = Aabb::from_points(x.iter().copied());
        let (c, r) = if x.is_empty() { (DVec3::ZERO, 1.0) } else { (bbox.centre(), bbox.diagonal().max(1e-300)) };
        let s = 1e3 * r;
        let mut all = x.to_vec();
        // A regular tet around the box: it holds the ball of radius s / 3.
        for d in [DVec3::new(1.0, 1.0, 1.0), DVec3::new(1.0, -1.0, -1.0), DVec3::new(-1.0, 1.0, -1.0), DVec3::new(-1.0, -1.0, 1.0)] {
            all.push(c + s * d);
        }
        let mut t = [n, n + 1, n + 2, n + 3];
        if orient3d(all[t[0] as usize], all[t[1] as usize], all[t[2] as usize], all[t[3] as usize]) < 0 {
            t.swap(0, 1);
        }
        Self {
            x: all,
            bbox,
            n,
            tets: vec![t],
            nb: vec![[NONE; 4]],
            dead: vec![false],
            free: Vec::new(),
            mark: vec![0],
            epoch: 0,
            last: 0,
            turn: 0,
            cavity: Vec::new(),
            rim: Vec::new(),
            made: Vec::new(),
            by_edge: FastMap::default(),
        }
    }

    /// The nodes in Morton order of their position (ties by id).
    fn insertion_order(&self) -> Vec<u32> {
        let n = self.n as usize;
        let lo = self.bbox.min;
        let scale = ((1u64 << 21) - 1) as f64 / self.bbox.extent().max_element().max(1e-300);
        let mut keyed: Vec<(u64, u32)> = (0..n)
            .map(|i| {
                let q = ((self.x[i] - lo) * scale).max(DVec3::ZERO);
                (morton3(q.x as u64, q.y as u64, q.z as u64), i as u32)
            })
            .collect();
        keyed.sort_unstable();
        keyed.into_iter().map(|(_, i)| i).collect()
    }

    fn point(&self, i: u32) -> Ranked<DVec3> {
        Ranked { p: self.x[i as usize], id: i }
    }

    fn corners(&self, t: u32) -> [Ranked<DVec3>; 4] {
        self.tets[t as usize].map(|v| self.point(v))
    }

    /// The tet holding node `i` (on its closure): a walk from the last
    /// insertion towards the node, face by face.
    fn locate(&mut self, i: u32) -> u32 {
        let p = self.x[i as usize];
        let mut t = self.last;
        let mut steps = 0usize;
        'walk: loop {
            steps += 1;
            if steps > 4 * self.tets.len() + 16 {
                return self.scan(p);
            }
            self.turn = (self.turn + 1) % 4;
            for j in 0..4 {
                let k = (j + self.turn) % 4;
                let f = face_of(self.tets[t as usize], k).map(|v| self.x[v as usize]);
                if orient3d(f[0], f[1], f[2], p) < 0 {
                    let next = self.nb[t as usize][k];
                    if next != NONE {
                        t = next;
                        continue 'walk;
                    }
                }
            }
            return t;
        }
    }

    /// The first live tet whose closure holds `p` (the walk's backstop).
    fn scan(&self, p: DVec3) -> u32 {
        (0..self.tets.len() as u32)
            .find(|&t| {
                !self.dead[t as usize]
                    && (0..4).all(|k| {
                        let f = face_of(self.tets[t as usize], k).map(|v| self.x[v as usize]);
                        orient3d(f[0], f[1], f[2], p) >= 0
                    })
            })
            .unwrap_or(self.last)
    }

    /// Inserts node `i`: the tets whose circumsphere holds it (by the
    /// perturbed test) are replaced by the cone of their boundary to it.
    fn insert(&mut self, i: u32) -> Result<(), Fallback> {
        let start = self.locate(i);
        let e = self.point(i);
        if self.tets[start as usize].iter().any(|&v| self.x[v as usize] == e.p) {
            return Err(Fallback::Duplicate { node: i });
        }
        self.epoch += 1;
        let epoch = self.epoch;
        let mut cavity = std::mem::take(&mut self.cavity);
        let mut rim = std::mem::take(&mut self.rim);
        let mut made = std::mem::take(&mut self.made);
        let mut by_edge = std::mem::take(&mut self.by_edge);
        cavity.clear();
        rim.clear();
        made.clear();
        by_edge.clear();
        cavity.push(start);
        self.mark[start as usize] = epoch;
        // Boundary faces of the cavity: (tet inside, corner) with the tet
        // across (outside, or none).
        let mut at = 0;
        while at < cavity.len() {
            let t = cavity[at];
            at += 1;
            for k in 0..4 {
                let o = self.nb[t as usize][k];
                if o == NONE {
                    rim.push((t, k));
                    continue;
                }
                if self.mark[o as usize] == epoch {
                    continue;
                }
                if insphere(self.corners(o), e) > 0 {
                    self.mark[o as usize] = epoch;
                    cavity.push(o);
                } else {
                    rim.push((t, k));
                }
            }
        }
        // Every rim face must see the node on its inner side.
        let star = rim.iter().all(|&(t, k)| {
            let f = face_of(self.tets[t as usize], k).map(|v| self.x[v as usize]);
            orient3d(f[0], f[1], f[2], e.p) > 0
        });
        if !star {
            return Err(Fallback::NotStarShaped { node: i });
        }
        for &t in &cavity {
            self.dead[t as usize] = true;
        }
        // New tets: rim face f and the node; the face opposite the node
        // keeps its outside neighbour, the other three pair up by edge.
        // The cavity's slots are reused (from its end), then fresh ones.
        let mut reuse = cavity.len();
        for &(t, k) in &rim {
            let f = face_of(self.tets[t as usize], k);
            let out = self.nb[t as usize][k];
            // Which of the outside tet's faces this is, found before any
            // slot is reused (a reused slot may take a cavity tet's number).
            let back =
                (out != NONE).then(|| (0..4).find(|&j| self.nb[out as usize][j] == t).expect("the outside tet names the cavity tet"));
            let slot = if reuse > 0 {
                reuse -= 1;
                cavity[reuse]
            } else {
                self.fresh()
            };
            made.push(Made { slot, tet: [f[0], f[1], f[2], i], out, back });
        }
        for m in &made {
            let s = m.slot as usize;
            self.tets[s] = m.tet;
            self.dead[s] = false;
            self.nb[s] = [NONE; 4];
            self.nb[s][3] = m.out;
            if let Some(j) = m.back {
                self.nb[m.out as usize][j] = m.slot;
            }
        }
        for m in &made {
            let nt = m.tet;
            // Face opposite corner c (c < 3) holds the node and the edge of
            // the rim face without corner c.
            for c in 0..3 {
                let (a, b) = match c {
                    0 => (nt[1], nt[2]),
                    1 => (nt[0], nt[2]),
                    _ => (nt[0], nt[1]),
                };
                match by_edge.remove(&(a.min(b), a.max(b))) {
                    Some((o, oc)) => {
                        self.nb[m.slot as usize][c] = o;
                        self.nb[o as usize][oc] = m.slot;
                    }
                    None => {
                        by_edge.insert((a.min(b), a.max(b)), (m.slot, c));
                    }
                }
            }
        }
        debug_assert!(by_edge.is_empty(), "the cavity's rim is closed");
        self.free.extend_from_slice(&cavity[..reuse]);
        self.last = made[0].slot;
        self.cavity = cavity;
        self.rim = rim;
        self.made = made;
        self.by_edge = by_edge;
        Ok(())
    }

    /// A new tet slot (a dead one if any).
    fn fresh(&mut self) -> u32 {
        if let Some(s) = self.free.pop() {
            return s;
        }
        self.tets.push([0; 4]);
        self.nb.push([NONE; 4]);
        self.dead.push(true);
        self.mark.push(0);
        (self.tets.len() - 1) as u32
    }

    /// The live tets with no far vertex.
    fn finite_tets(&self) -> Vec<[u32; 4]> {
        self.tets.iter().zip(&self.dead).filter(|(t, &d)| !d && t.iter().all(|&v| v < self.n)).map(|(t, _)| *t).collect()
    }
}
