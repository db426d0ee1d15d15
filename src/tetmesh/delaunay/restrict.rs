//! The tets of the Delaunay mesh inside the domain: every boundary
//! triangle must be a face of the mesh; a flood from the tets on the inner
//! side of the boundary triangles (`orient3d(triangle, apex) > 0`, the
//! front's convention) across every face that is not a boundary triangle,
//! along the kernel's own face neighbours, reaches exactly the domain's
//! tets. Only faces whose three corners are boundary nodes are looked up
//! among the triangles.

use super::insert::DEAD;
use super::{Fallback, Kernel};
use crate::tetmesh::spatial::FastMap;
use crate::tetmesh::{face_of, sorted3, NONE};
use rayon::prelude::*;
use std::sync::atomic::{AtomicBool, Ordering};

/// The domain's tets in the caller's numbering, with their face
/// neighbours (indices into `tets`; [`NONE`] on the boundary).
pub(super) struct Inside {
    pub tets: Vec<[u32; 4]>,
    pub neighbours: Vec<[u32; 4]>,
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
        // Seeds: each boundary triangle's inner tet, found by a parallel
        // scan of the tets with three or more boundary corners.
        let found: Vec<AtomicBool> = (0..boundary.len()).map(|_| AtomicBool::new(false)).collect();
        let inside: Vec<AtomicBool> = (0..top).map(|_| AtomicBool::new(false)).collect();
        let mut frontier: Vec<u32> = (0..top)
            .into_par_iter()
            .filter_map(|t| {
                if self.mark[t] == DEAD {
                    return None;
                }
                let tet = self.tets[t];
                if tet.iter().filter(|&&v| on_wall[v as usize]).count() < 3 {
                    return None;
                }
                let mut seed = false;
                for k in 0..4 {
                    let f = face_of(tet, k);
                    if let Some(w) = wall(f) {
                        found[w as usize].store(true, Ordering::Relaxed);
                        // The tet whose own face runs as the triangle does
                        // is on its positive side: the domain's.
                        seed |= same_cycle(f, walls_in[w as usize]);
                    }
                }
                (seed && !inside[t].swap(true, Ordering::Relaxed)).then_some(t as u32)
            })
            .collect();
        let missing = found.iter().filter(|f| !f.load(Ordering::Relaxed)).count();
        if missing > 0 {
            return Err(Fallback::MissingBoundary { triangles: missing });
        }
        // The flood, a level at a time in parallel (the set it reaches is
        // the same whatever the order).
        let (inside_ref, wall_ref) = (&inside, &wall);
        while !frontier.is_empty() {
            frontier = frontier
                .par_iter()
                .flat_map_iter(|&t| {
                    let tet = self.tets[t as usize];
                    (0..4).filter_map(move |k| {
                        let w = self.nb[t as usize][k];
                        if w == NONE || inside_ref[(w >> 2) as usize].load(Ordering::Relaxed) || wall_ref(face_of(tet, k)).is_some() {
                            return None;
                        }
                        (!inside_ref[(w >> 2) as usize].swap(true, Ordering::Relaxed)).then_some(w >> 2)
                    })
                })
                .collect();
        }
        let inside: Vec<bool> = inside.into_iter().map(AtomicBool::into_inner).collect();
        let mut index = vec![NONE; top];
        let mut tets = Vec::new();
        for t in (0..top).filter(|&t| inside[t]) {
            let tet = self.tets[t];
            if tet.iter().any(|&v| v >= self.n) {
                // The boundary does not close the domain off from the far
                // vertices: not a mesh of the domain.
                return Err(Fallback::MissingBoundary { triangles: 0 });
            }
            index[t] = tets.len() as u32;
            tets.push(tet.map(|v| self.rank[v as usize]));
        }
        let neighbours = (0..top)
            .filter(|&t| inside[t])
            .map(|t| {
                let tet = self.tets[t];
                std::array::from_fn(|k| {
                    let w = self.nb[t][k];
                    if w == NONE || wall(face_of(tet, k)).is_some() {
                        NONE
                    } else {
                        index[(w >> 2) as usize]
                    }
                })
            })
            .collect();
        Ok(Inside { tets, neighbours })
    }
}

/// Whether `a` and `b` are the same triangle with the same orientation.
fn same_cycle(a: [u32; 3], b: [u32; 3]) -> bool {
    (0..3).any(|r| a == [b[r], b[(r + 1) % 3], b[(r + 2) % 3]])
}
