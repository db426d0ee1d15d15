//! The tets of the Delaunay mesh inside the domain: a flood from the tets
//! on the inner side of the boundary triangles (where `orient3d(triangle,
//! apex) > 0`, the front's convention) across every face that is not a
//! boundary triangle, along the kernel's own face neighbours, reaches
//! exactly the domain's tets when every boundary triangle is a face of the
//! mesh. Only faces whose three corners are boundary nodes are looked up
//! among the triangles. The flood is made as the connected components of
//! the tets across such faces ([`Components`], a concurrent union-find in
//! slot order), the seeds' components kept.
//!
//! Where some triangles are missing, the tets that meet them
//! ([`super::cavity`]) are cut out and the flood does not enter them: what
//! it reaches is kept, and the rest of the domain (the cavities) is
//! described by its surface for the front to fill ([`Holes`]). Every kept
//! tet is a tet of the constrained Delaunay tetrahedralization of the
//! boundary (its circumsphere is empty and it crosses no triangle), which
//! is unique under the tie-break, so a front that builds that
//! tetrahedralization gives in the cavities what it gives for the whole
//! part.

use super::insert::DEAD;
use super::{Fallback, Holes, Kernel};
use crate::tetmesh::spatial::FastMap;
use crate::tetmesh::{face_of, kept_slots, sorted3, Kept, NONE};
use rayon::prelude::*;
use std::sync::atomic::{AtomicBool, AtomicU32, Ordering};

/// The domain's tets in the caller's numbering, with their face
/// neighbours (indices into `tets`; [`NONE`] on the boundary and on the
/// cavities' surface), and the cavities left where boundary triangles are
/// missing (none: the tets fill the domain).
pub(super) struct Inside {
    pub tets: Vec<[u32; 4]>,
    pub neighbours: Vec<[u32; 4]>,
    pub holes: Option<Holes>,
}

impl Kernel {
    /// The live tets inside the surface `boundary` (oriented triangles in
    /// the caller's numbering, the domain on their positive side), in slot
    /// order.
    pub(super) fn inside(&self, boundary: &[[u32; 3]]) -> Result<Inside, Fallback> {
        let n = self.n as usize;
        let mut internal = vec![0u32; n];
        for (k, &r) in self.rank[..n].iter().enumerate() {
            internal[r as usize] = k as u32;
        }
        let walls_in: Vec<[u32; 3]> = boundary.iter().map(|t| t.map(|v| internal[v as usize])).collect();
        let mut on_wall = vec![false; n + 4];
        for t in &walls_in {
            for &v in t {
                on_wall[v as usize] = true;
            }
        }
        let walls: FastMap<[u32; 3], u32> = walls_in.iter().enumerate().map(|(i, b)| (sorted3(*b), i as u32)).collect();
        let wall = |f: [u32; 3]| -> Option<u32> {
            if f.iter().all(|&v| on_wall[v as usize]) {
                walls.get(&sorted3(f)).copied()
            } else {
                None
            }
        };
        let top = self.top as usize;
        // One parallel scan of the tets with three or more boundary
        // corners: which of their faces are boundary triangles (bit k for
        // face k) and whether they are seeds, on a triangle's inner side
        // (bit 4); which triangles are faces at all.
        let found: Vec<AtomicBool> = (0..boundary.len()).map(|_| AtomicBool::new(false)).collect();
        let walls_of: Vec<u8> = (0..top)
            .into_par_iter()
            .with_min_len(CHUNK)
            .map(|t| {
                let tet = self.tets[t];
                if self.mark[t] == DEAD || tet.iter().filter(|&&v| on_wall[v as usize]).count() < 3 {
                    return 0;
                }
                let mut bits = 0u8;
                for k in 0..4 {
                    let f = face_of(tet, k);
                    if let Some(w) = wall(f) {
                        found[w as usize].store(true, Ordering::Relaxed);
                        bits |= 1 << k;
                        // The tet whose own face runs as the triangle does
                        // is on its positive side: the domain's.
                        if same_cycle(f, walls_in[w as usize]) {
                            bits |= SEED;
                        }
                    }
                }
                bits
            })
            .collect();
        let missing: Vec<u32> = (0..walls_in.len() as u32).filter(|&w| !found[w as usize].load(Ordering::Relaxed)).collect();
        // The tets that meet a missing triangle: cut out, and the flood
        // stays out of them.
        let mut cut: Vec<bool> = if missing.is_empty() {
            Vec::new()
        } else {
            let mut cut = vec![false; top];
            let triangles: Vec<[u32; 3]> = missing.iter().map(|&w| walls_in[w as usize]).collect();
            for t in self.meeting(&triangles)? {
                cut[t as usize] = true;
            }
            cut
        };
        let is_cut = |t: usize| !cut.is_empty() && cut[t];
        // The flood: the tets joined to a seed across faces that are no
        // boundary triangles and avoiding the cut tets, as the components
        // of a union-find over the slots (one pass in slot order, where a
        // breadth-first flood misses the cache at every step). The
        // components are a function of the mesh alone, whatever the order
        // of the unions.
        let sets = Components::new(top);
        (0..top).into_par_iter().with_min_len(CHUNK).for_each(|t| {
            if self.mark[t] == DEAD || is_cut(t) {
                return;
            }
            for k in 0..4 {
                let w = self.nb[t][k];
                if w == NONE || walls_of[t] & (1 << k) != 0 {
                    continue;
                }
                let u = (w >> 2) as usize;
                if u > t && !is_cut(u) {
                    sets.union(t as u32, u as u32);
                }
            }
        });
        let seeded: Vec<AtomicBool> = (0..top).map(|_| AtomicBool::new(false)).collect();
        (0..top).into_par_iter().with_min_len(CHUNK).for_each(|t| {
            if walls_of[t] & SEED != 0 && !is_cut(t) {
                seeded[sets.find(t as u32) as usize].store(true, Ordering::Relaxed);
            }
        });
        let mut inside: Vec<bool> = (0..top)
            .into_par_iter()
            .with_min_len(CHUNK)
            .map(|t| self.mark[t] != DEAD && !is_cut(t) && seeded[sets.find(t as u32) as usize].load(Ordering::Relaxed))
            .collect();
        // The cavities' surface (kernel ids), made a manifold.
        let cavities =
            if cut.is_empty() { None } else { Some(self.manifold_cavities(&mut inside, &mut cut, &wall, &walls_in, &missing)?) };
        // The kept slots in order, numbered in parallel.
        let Kept { index, slots: kept } = kept_slots(&inside);
        if kept.par_iter().any(|&t| self.tets[t as usize].iter().any(|&v| v >= self.n)) {
            // The boundary does not close the domain off from the far
            // vertices: not a mesh of the domain.
            return Err(Fallback::MissingBoundary { triangles: 0 });
        }
        let tets: Vec<[u32; 4]> = kept.par_iter().map(|&t| self.tets[t as usize].map(|v| self.rank[v as usize])).collect();
        let neighbours = kept
            .par_iter()
            .map(|&t| {
                let t = t as usize;
                std::array::from_fn(|k| {
                    let w = self.nb[t][k];
                    if w == NONE || walls_of[t] & (1 << k) != 0 {
                        NONE
                    } else {
                        index[(w >> 2) as usize]
                    }
                })
            })
            .collect();
        let holes = match cavities {
            None => None,
            Some(faces) => Some(self.holes(&faces, &tets, &index, &cut, missing.len())?),
        };
        Ok(Inside { tets, neighbours, holes })
    }

    /// The cavities' surface around the cut slots (`cut_list`), in kernel
    /// ids, with the unmeshed side positive: each kept tet's face onto a
    /// cut tet turned over, with the kept tet's word `4 * slot + corner`,
    /// and each boundary triangle whose inner tet is cut or missing (with
    /// [`NONE`]).
    fn cavity_faces(
        &self,
        kept: &[bool],
        cut_list: &[u32],
        wall: &dyn Fn([u32; 3]) -> Option<u32>,
        walls: &[[u32; 3]],
        missing: &[u32],
    ) -> Vec<([u32; 3], u32)> {
        let mut faces: Vec<([u32; 3], u32)> = missing.iter().map(|&w| (walls[w as usize], NONE)).collect();
        for &c in cut_list {
            let tet = self.tets[c as usize];
            for k in 0..4 {
                let f = face_of(tet, k);
                if let Some(w) = wall(f) {
                    if same_cycle(f, walls[w as usize]) {
                        faces.push((walls[w as usize], NONE));
                    }
                    continue;
                }
                let o = self.nb[c as usize][k];
                if o != NONE && kept[(o >> 2) as usize] {
                    let g = face_of(self.tets[(o >> 2) as usize], (o & 3) as usize);
                    faces.push(([g[0], g[2], g[1]], o));
                }
            }
        }
        faces
    }

    /// The cavities' surface ([`Kernel::cavity_faces`]), first made a
    /// manifold: where the cavities meet along an edge (its directed uses
    /// are not one each way) the kept tets on that edge are cut too, until
    /// none is left (a few rounds at most; else the front meshes the part).
    fn manifold_cavities(
        &self,
        kept: &mut [bool],
        cut: &mut [bool],
        wall: &dyn Fn([u32; 3]) -> Option<u32>,
        walls: &[[u32; 3]],
        missing: &[u32],
    ) -> Result<Vec<([u32; 3], u32)>, Fallback> {
        let mut cut_list: Vec<u32> = (0..cut.len() as u32).filter(|&t| cut[t as usize]).collect();
        for _ in 0..MANIFOLD_ROUNDS {
            let faces = self.cavity_faces(kept, &cut_list, wall, walls, missing);
            let mut uses: FastMap<(u32, u32), u32> = FastMap::default();
            for (f, _) in &faces {
                for k in 0..3 {
                    *uses.entry((f[k], f[(k + 1) % 3])).or_insert(0) += 1;
                }
            }
            let mut bad: Vec<(u32, u32)> = uses
                .iter()
                .filter(|(&(a, b), &n)| n != 1 || uses.get(&(b, a)).copied() != Some(1))
                .map(|(&(a, b), _)| (a.min(b), a.max(b)))
                .collect();
            if bad.is_empty() {
                return Ok(faces);
            }
            bad.sort_unstable();
            bad.dedup();
            for (a, b) in bad {
                for t in self.star(a) {
                    if kept[t as usize] && self.tets[t as usize].contains(&b) {
                        kept[t as usize] = false;
                        cut[t as usize] = true;
                        cut_list.push(t);
                    }
                }
            }
        }
        Err(Fallback::MissingBoundary { triangles: missing.len() })
    }

    /// The holes in the caller's numbering: the cavities' `faces` with the
    /// kept tets' words renumbered by `index` (a kept slot's place in
    /// `kept`), and the nodes the front may use, the corners of the faces
    /// and of the `cut` tets. A node on none of these and on no kept tet
    /// (a pocket the flood did not reach) sends the part to the front.
    fn holes(&self, faces: &[([u32; 3], u32)], kept: &[[u32; 4]], index: &[u32], cut: &[bool], missing: usize) -> Result<Holes, Fallback> {
        let n = self.n as usize;
        let rank = |v: u32| self.rank[v as usize];
        let mut nodes: Vec<u32> = faces.iter().flat_map(|(f, _)| f.map(rank)).collect();
        for (t, _) in cut.iter().enumerate().filter(|(_, c)| **c) {
            nodes.extend(self.tets[t].iter().filter(|&&v| v < self.n).map(|&v| rank(v)));
        }
        nodes.sort_unstable();
        nodes.dedup();
        let mut used = vec![false; n];
        for &v in kept.iter().flatten().chain(&nodes) {
            used[v as usize] = true;
        }
        if used.iter().any(|u| !u) {
            return Err(Fallback::MissingBoundary { triangles: missing });
        }
        Ok(Holes {
            faces: faces.iter().map(|(f, _)| f.map(rank)).collect(),
            owner: faces.iter().map(|&(_, o)| if o == NONE { NONE } else { 4 * index[(o >> 2) as usize] + (o & 3) }).collect(),
            nodes,
            missing,
            cut: cut.iter().filter(|c| **c).count(),
        })
    }
}

/// Slots a parallel job of the flood's passes at least.
const CHUNK: usize = 4096;

/// The seed bit of a tet's wall bits (the faces' bits are 0 to 3).
const SEED: u8 = 1 << 4;

/// Disjoint sets of slots, joined concurrently: a root is linked under the
/// smaller root by compare-and-swap (the union retries when another thread
/// moved a root first), and finds halve their paths. Each set's root is
/// its smallest slot, so the result does not depend on the order of the
/// unions.
struct Components {
    parent: Vec<AtomicU32>,
}

impl Components {
    fn new(n: usize) -> Self {
        Self { parent: (0..n as u32).into_par_iter().map(AtomicU32::new).collect() }
    }

    fn find(&self, mut x: u32) -> u32 {
        loop {
            let p = self.parent[x as usize].load(Ordering::Relaxed);
            if p == x {
                return x;
            }
            let g = self.parent[p as usize].load(Ordering::Relaxed);
            if g != p {
                // Path halving; losing the race only skips a shortcut.
                let _ = self.parent[x as usize].compare_exchange_weak(p, g, Ordering::Relaxed, Ordering::Relaxed);
            }
            x = g;
        }
    }

    fn union(&self, mut a: u32, mut b: u32) {
        loop {
            a = self.find(a);
            b = self.find(b);
            if a == b {
                return;
            }
            let (hi, lo) = if a > b { (a, b) } else { (b, a) };
            if self.parent[hi as usize].compare_exchange(hi, lo, Ordering::AcqRel, Ordering::Relaxed).is_ok() {
                return;
            }
        }
    }
}

/// Rounds of [`Kernel::manifold_cavities`] at most.
const MANIFOLD_ROUNDS: usize = 8;

/// Whether `a` and `b` are the same triangle with the same orientation.
fn same_cycle(a: [u32; 3], b: [u32; 3]) -> bool {
    (0..3).any(|r| a == [b[r], b[(r + 1) % 3], b[(r + 2) % 3]])
}
