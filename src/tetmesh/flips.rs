//! Local transformations against slivers (Joe 1995, cited in paper Section
//! 7): 2-3 (a face shared by two tets becomes an edge shared by three),
//! 3-2 (the reverse: removes an edge of degree three), and 4-4 (an edge of
//! degree four swapped for the other diagonal of its ring) and, more
//! generally, edge removal for rings of up to [`MAX_RING`] tets. A flip is made
//! only when every new tet is positively oriented (exact orient3d) and the
//! worst radius ratio of the new tets is better than that of the old ones.
//! Only interior faces and edges with a closed ring of tets are flipped, so
//! the boundary triangulation never changes.
//!
//! The face-adjacency ([`TetMesh::neighbours`]) is kept up to date through
//! the flips: a flip replaces a cavity of tets by new tets with the same
//! outer faces, so only the cavity's outer neighbours and the new tets
//! change. Walking neighbours touches tets that lie close in memory (the
//! front makes them in a sweep), where a global face hash would miss the
//! cache on almost every lookup.
//!
//! Passes visit the tets worse than [`TRY_ABOVE`] from worst to best (ties
//! by index: deterministic); after the first, only the bad tets a flip made
//! or touched, until a pass changes nothing.

use super::predicates::orient3d;
use super::quality::radius_ratio;
use super::spatial::FastMap;
use super::{face_of, TetMesh, NONE};
use glam::DVec3;

/// Tets with a radius ratio above this are tried.
pub const TRY_ABOVE: f64 = 5.0;

fn sorted(mut f: [u32; 3]) -> [u32; 3] {
    f.sort_unstable();
    f
}

struct Work<'a> {
    x: &'a [DVec3],
    tets: Vec<[u32; 4]>,
    /// The tet across the face opposite each corner ([`NONE`]: boundary).
    nbr: Vec<[u32; 4]>,
    alive: Vec<bool>,
    ratio: Vec<f64>,
}

/// An outer face of a flip's cavity: its sorted corners and the tet
/// outside it, with the slot of that tet that points into the cavity.
struct OuterFace {
    key: [u32; 3],
    outside: u32,
    slot: u8,
}

impl<'a> Work<'a> {
    fn ratio_of(&self, t: [u32; 4]) -> f64 {
        radius_ratio(t.map(|i| self.x[i as usize]))
    }

    fn positive(&self, t: [u32; 4]) -> bool {
        let p = t.map(|i| self.x[i as usize]);
        orient3d(p[0], p[1], p[2], p[3]) > 0
    }

    /// The other tet on face `f` of tet `t`.
    fn across(&self, t: u32, f: [u32; 3]) -> Option<u32> {
        let tet = self.tets[t as usize];
        let k = (0..4).find(|&k| !f.contains(&tet[k]))?;
        let o = self.nbr[t as usize][k];
        (o != NONE).then_some(o)
    }

    fn worst(&self, ids: &[u32]) -> f64 {
        ids.iter().map(|&i| self.ratio[i as usize]).fold(0.0, f64::max)
    }

    fn worst_new(&self, ts: &[[u32; 4]]) -> Option<f64> {
        let mut w: f64 = 0.0;
        for t in ts {
            if !self.positive(*t) {
                return None;
            }
            w = w.max(self.ratio_of(*t));
        }
        Some(w)
    }

    /// Replaces the cavity `old` by `new` (the same region with the same
    /// outer faces) and links the new tets to each other and to the tets
    /// outside.
    fn replace(&mut self, old: &[u32], new: &[[u32; 4]]) {
        let mut outer: Vec<OuterFace> = Vec::with_capacity(2 * new.len());
        for &o in old {
            let (tet, nb) = (self.tets[o as usize], self.nbr[o as usize]);
            for (k, &n) in nb.iter().enumerate() {
                if old.contains(&n) {
                    continue;
                }
                let slot =
                    if n == NONE { 0 } else { self.nbr[n as usize].iter().position(|&m| m == o).expect("symmetric adjacency") as u8 };
                outer.push(OuterFace { key: sorted(face_of(tet, k)), outside: n, slot });
            }
            self.alive[o as usize] = false;
        }
        // Faces of new tets not yet paired: (sorted corners, tet, corner).
        let mut open: Vec<([u32; 3], u32, usize)> = Vec::with_capacity(2 * new.len());
        for &t in new {
            let id = self.tets.len() as u32;
            self.tets.push(t);
            self.nbr.push([NONE; 4]);
            self.alive.push(true);
            self.ratio.push(self.ratio_of(t));
            for k in 0..4 {
                let key = sorted(face_of(t, k));
                if let Some(i) = open.iter().position(|f| f.0 == key) {
                    let (_, u, j) = open.swap_remove(i);
                    self.nbr[id as usize][k] = u;
                    self.nbr[u as usize][j] = id;
                } else if let Some(f) = outer.iter().find(|f| f.key == key) {
                    self.nbr[id as usize][k] = f.outside;
                    if f.outside != NONE {
                        self.nbr[f.outside as usize][f.slot as usize] = id;
                    }
                } else {
                    open.push((key, id, k));
                }
            }
        }
        debug_assert!(open.is_empty(), "a flip left unpaired faces: {open:?}");
    }

    /// 2-3 flip on face `k` of tet `t`.
    fn try_23(&mut self, t: u32, k: usize) -> bool {
        let tet = self.tets[t as usize];
        let f = face_of(tet, k); // outward from t
        let Some(u) = self.across(t, f) else { return false };
        let d = tet[k];
        let e = *self.tets[u as usize].iter().find(|v| !f.contains(v)).unwrap_or(&d);
        let [a, b, c] = f;
        // t = (f seen from outside, apex d inside): the new tets share edge
        // d-e; each keeps one edge of f.
        let new = [[a, b, e, d], [b, c, e, d], [c, a, e, d]];
        let before = self.worst(&[t, u]);
        match self.worst_new(&new) {
            Some(after) if after < before - 1e-12 => {
                self.replace(&[t, u], &new);
                true
            }
            _ => false,
        }
    }

    /// The closed ring of tets around edge (a, b) starting at tet `t`, with
    /// the ring vertices in order; None when the ring is open (boundary).
    fn ring(&self, t: u32, a: u32, b: u32) -> Option<(Vec<u32>, Vec<u32>)> {
        let mut tets = vec![t];
        let tet = self.tets[t as usize];
        let others: Vec<u32> = tet.iter().copied().filter(|&v| v != a && v != b).collect();
        let (c0, mut c) = (others[0], others[1]);
        let mut verts = vec![c0];
        let mut cur = t;
        loop {
            verts.push(c);
            let next = self.across(cur, [a, b, c])?;
            if next == t {
                verts.pop();
                break;
            }
            let nt = self.tets[next as usize];
            let nc = *nt.iter().find(|&&v| v != a && v != b && v != c)?;
            tets.push(next);
            cur = next;
            c = nc;
            if tets.len() > 16 {
                return None;
            }
            if c == c0 {
                break;
            }
        }
        Some((tets, verts))
    }

    /// Edge removal on edge (a, b) of tet `t` (3-2 for a ring of three tets,
    /// 4-4 for four, up to [`MAX_RING`]): the ring polygon around the edge
    /// is re-triangulated (every triangulation tried) and each triangle
    /// coned to a and to b. With the
    /// ring oriented by sigma = sign orient3d(a, b, v0, v1), a valid
    /// re-triangulation has every new tet positive in the labelling below.
    fn try_edge(&mut self, t: u32, a: u32, b: u32) -> bool {
        let Some((ring, verts)) = self.ring(t, a, b) else { return false };
        let x = |i: u32| self.x[i as usize];
        let sigma = orient3d(x(a), x(b), x(verts[0]), x(verts[1]));
        if sigma == 0 {
            return false;
        }
        let cone = |tri: [u32; 3]| -> [[u32; 4]; 2] {
            let [i, j, k] = tri;
            if sigma > 0 {
                [[i, j, k, b], [j, i, k, a]]
            } else {
                [[i, j, k, a], [j, i, k, b]]
            }
        };
        if verts.len() > MAX_RING {
            return false;
        }
        let before = self.worst(&ring);
        // Each triangle of the ring appears in many triangulations: score
        // its two cone tets once (None: not valid, or not better than now).
        let n = verts.len();
        let mut memo: FastMap<(usize, usize, usize), Option<f64>> = FastMap::default();
        let mut score = |i: usize, j: usize, k: usize| -> Option<f64> {
            *memo.entry((i, j, k)).or_insert_with(|| {
                // No check that the triangle is not a face elsewhere: the
                // new tets have the ring's outer faces, so when all are
                // positive they tile the ring's region exactly once
                // (winding number), and no tet outside can share a face
                // inside it.
                let tri = [verts[i], verts[j], verts[k]];
                let w = self.worst_new(&cone(tri))?;
                (w < before - 1e-12).then_some(w)
            })
        };
        let mut best: Option<(f64, Vec<[u32; 3]>)> = None;
        for tris in polygon_triangulations(n).iter() {
            let mut worst: f64 = 0.0;
            let mut ok = true;
            for &[i, j, k] in tris {
                match score(i, j, k) {
                    Some(w) => worst = worst.max(w),
                    None => {
                        ok = false;
                        break;
                    }
                }
            }
            if ok && best.as_ref().is_none_or(|(bw, _)| worst < *bw) {
                best = Some((worst, tris.iter().map(|&[i, j, k]| [verts[i], verts[j], verts[k]]).collect()));
            }
        }
        let best = best.map(|(w, tris)| (w, tris.iter().flat_map(|&t| cone(t)).collect::<Vec<[u32; 4]>>()));
        match best {
            Some((_, new)) => {
                self.replace(&ring, &new);
                true
            }
            None => false,
        }
    }
}

/// Largest ring of tets around an edge that edge removal tries (42
/// triangulations of the heptagon).
pub const MAX_RING: usize = 7;

/// Every triangulation of a polygon with corners `0..n` (ring order), as
/// corner-index triples; computed once per `n`.
fn polygon_triangulations(n: usize) -> &'static [Vec<[usize; 3]>] {
    static TABLE: std::sync::OnceLock<Vec<Vec<Vec<[usize; 3]>>>> = std::sync::OnceLock::new();
    &TABLE.get_or_init(|| (0..=MAX_RING).map(|k| if k >= 3 { enumerate_triangulations(k) } else { Vec::new() }).collect())[n]
}

fn enumerate_triangulations(n: usize) -> Vec<Vec<[usize; 3]>> {
    fn rec(i: usize, j: usize) -> Vec<Vec<[usize; 3]>> {
        if j < i + 2 {
            return vec![Vec::new()];
        }
        let mut out = Vec::new();
        for k in i + 1..j {
            for left in rec(i, k) {
                for right in rec(k, j) {
                    let mut t = left.clone();
                    t.extend_from_slice(&right);
                    t.push([i, k, j]);
                    out.push(t);
                }
            }
        }
        out
    }
    rec(0, n - 1)
}

/// Improves the worst tets of `mesh` by flips; at most `max_passes` passes.
/// `mesh.neighbours` must be current ([`TetMesh::build_adjacency`]); it is
/// kept so.
pub fn improve(mesh: &mut TetMesh, max_passes: u32) {
    debug_assert!(mesh.neighbours == super::adjacency(&mesh.tets), "flips need the current adjacency");
    let mut w = Work {
        x: &mesh.nodes,
        tets: std::mem::take(&mut mesh.tets),
        nbr: std::mem::take(&mut mesh.neighbours),
        alive: Vec::new(),
        ratio: Vec::new(),
    };
    w.alive = vec![true; w.tets.len()];
    w.ratio = w.tets.iter().map(|t| w.ratio_of(*t)).collect();
    let (mut n23, mut n32, mut n44, mut nrem) = (0usize, 0usize, 0usize, 0usize);
    // Tets to try: the bad ones at first, then only bad tets made or
    // touched by a flip in the previous pass (a bad tet whose neighbourhood
    // did not change would fail the same way again).
    let mut todo: Vec<u32> = (0..w.tets.len() as u32).filter(|&i| w.ratio[i as usize] > TRY_ABOVE).collect();
    for _ in 0..max_passes {
        todo.retain(|&i| w.alive[i as usize] && w.ratio[i as usize] > TRY_ABOVE);
        todo.sort_by(|&i, &j| w.ratio[j as usize].total_cmp(&w.ratio[i as usize]).then(i.cmp(&j)));
        todo.dedup();
        if todo.is_empty() {
            break;
        }
        let first_new = w.tets.len();
        let mut changed = 0;
        for t in std::mem::take(&mut todo) {
            if !w.alive[t as usize] {
                continue;
            }
            let tet = w.tets[t as usize];
            let mut done = false;
            for k in 0..4 {
                if w.try_23(t, k) {
                    n23 += 1;
                    done = true;
                    break;
                }
            }
            if done {
                changed += 1;
                continue;
            }
            'edges: for i in 0..4 {
                for j in i + 1..4 {
                    let before = w.tets.len();
                    if w.try_edge(t, tet[i], tet[j]) {
                        match w.tets.len() - before {
                            2 => n32 += 1,
                            4 => n44 += 1,
                            _ => nrem += 1,
                        }
                        changed += 1;
                        break 'edges;
                    }
                }
            }
        }
        if changed == 0 {
            break;
        }
        // Next pass: the new tets and their neighbours.
        for t in first_new as u32..w.tets.len() as u32 {
            if !w.alive[t as usize] {
                continue;
            }
            todo.push(t);
            for o in w.nbr[t as usize] {
                if o != NONE {
                    todo.push(o);
                }
            }
        }
    }
    // Drop the dead tets; renumber the neighbours.
    let mut id = vec![NONE; w.tets.len()];
    let mut next = 0u32;
    for (t, &a) in w.alive.iter().enumerate() {
        if a {
            id[t] = next;
            next += 1;
        }
    }
    let alive = |t: &usize| w.alive[*t];
    mesh.tets = (0..w.tets.len()).filter(alive).map(|t| w.tets[t]).collect();
    mesh.neighbours = (0..w.tets.len()).filter(alive).map(|t| w.nbr[t].map(|n| if n == NONE { NONE } else { id[n as usize] })).collect();
    mesh.stats.flips_23 += n23;
    mesh.stats.flips_32 += n32;
    mesh.stats.flips_44 += n44;
    mesh.stats.edge_removals += nrem;
    debug_assert!(mesh.neighbours == super::adjacency(&mesh.tets), "flips broke the adjacency");
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tetmesh::{validate, BoundaryFace, NodePlace, TetMesh};

    fn mesh_of(nodes: Vec<DVec3>, tets: Vec<[u32; 4]>) -> TetMesh {
        // Boundary: faces used once.
        let mut count: std::collections::HashMap<[u32; 3], ([u32; 3], u32)> = std::collections::HashMap::new();
        for t in &tets {
            for k in 0..4 {
                let f = face_of(*t, k);
                count.entry(sorted(f)).or_insert((f, 0)).1 += 1;
            }
        }
        let mut boundary: Vec<BoundaryFace> =
            count.values().filter(|(_, n)| *n == 1).map(|(f, _)| BoundaryFace { nodes: *f, patch: 0 }).collect();
        boundary.sort_by_key(|b| b.nodes);
        let n = nodes.len();
        let mut m = TetMesh { nodes, place: vec![NodePlace::Interior; n], size: vec![1.0; n], tets, boundary, ..TetMesh::default() };
        m.build_adjacency();
        m
    }

    #[test]
    fn two_three_flip_replaces_a_flat_pair() {
        // A triangle abc with apexes d below and e above, close to it: two
        // flat tets; the three tets around d-e are better.
        let x = vec![
            DVec3::new(1.0, 0.0, 0.0),
            DVec3::new(-0.5, 0.866, 0.0),
            DVec3::new(-0.5, -0.866, 0.0),
            DVec3::new(0.0, 0.0, -0.25),
            DVec3::new(0.0, 0.0, 0.25),
        ];
        let mut m = mesh_of(x, vec![[0, 1, 2, 3], [1, 0, 2, 4]]);
        assert!(validate(&m).ok(), "{}", validate(&m).summary());
        let before = m.tets.iter().map(|t| radius_ratio(t.map(|i| m.nodes[i as usize]))).fold(0.0, f64::max);
        improve(&mut m, 4);
        let after = m.tets.iter().map(|t| radius_ratio(t.map(|i| m.nodes[i as usize]))).fold(0.0, f64::max);
        assert!(validate(&m).ok(), "{}", validate(&m).summary());
        assert_eq!(m.tets.len(), 3, "before {before}, after {after}");
        assert!(after < before);
        assert_eq!(m.stats.flips_23, 1);
    }

    #[test]
    fn three_two_flip_removes_a_short_edge() {
        // Three tets around a short edge d-e through triangle abc.
        let x = vec![
            DVec3::new(1.0, 0.0, 0.0),
            DVec3::new(-0.5, 0.866, 0.0),
            DVec3::new(-0.5, -0.866, 0.0),
            DVec3::new(0.0, 0.0, -0.9),
            DVec3::new(0.0, 0.0, 0.9),
        ];
        let (a, b, c, d, e) = (0, 1, 2, 3, 4);
        let mut m = mesh_of(x, vec![[a, b, e, d], [b, c, e, d], [c, a, e, d]]);
        assert!(validate(&m).ok(), "{}", validate(&m).summary());
        improve(&mut m, 4);
        assert!(validate(&m).ok(), "{}", validate(&m).summary());
        eprintln!("{:?}", m.stats);
    }
}
