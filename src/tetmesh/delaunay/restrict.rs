//! The tets of the Delaunay mesh inside the domain: every boundary
//! triangle must be a face of the mesh; a flood from the tets on the inner
//! side of the boundary triangles (`orient3d(triangle, apex) > 0`, the
//! front's convention) across every face that is not a boundary triangle,
//! along the kernel's own face neighbours, reaches exactly the domain's
//! tets.

use super::{Fallback, Kernel};
use crate::tetmesh::spatial::FastMap;
use crate::tetmesh::{face_of, sorted3, NONE};

impl Kernel {
    /// The live tets inside the surface `boundary` (oriented triangles,
    /// the domain on their positive side), in slot order.
    pub(super) fn inside(&self, boundary: &[[u32; 3]]) -> Result<Vec<[u32; 4]>, Fallback> {
        let walls: FastMap<[u32; 3], u32> = boundary.iter().enumerate().map(|(i, b)| (sorted3(*b), i as u32)).collect();
        let mut found = vec![false; boundary.len()];
        let mut inside = vec![false; self.tets.len()];
        let mut stack = Vec::new();
        for (t, tet) in self.tets.iter().enumerate() {
            if self.dead[t] {
                continue;
            }
            for k in 0..4 {
                let f = face_of(*tet, k);
                if let Some(&w) = walls.get(&sorted3(f)) {
                    found[w as usize] = true;
                    // The tet whose own face runs as the triangle does is
                    // on its positive side: the domain's.
                    if same_cycle(f, boundary[w as usize]) && !inside[t] {
                        inside[t] = true;
                        stack.push(t as u32);
                    }
                }
            }
        }
        let missing = found.iter().filter(|&&f| !f).count();
        if missing > 0 {
            return Err(Fallback::MissingBoundary { triangles: missing });
        }
        while let Some(t) = stack.pop() {
            let tet = self.tets[t as usize];
            for k in 0..4 {
                let o = self.nb[t as usize][k];
                if o == NONE || inside[o as usize] || walls.contains_key(&sorted3(face_of(tet, k))) {
                    continue;
                }
                inside[o as usize] = true;
                stack.push(o);
            }
        }
        let far = self.tets.iter().zip(&inside).filter(|(t, &i)| i && t.iter().any(|&v| v >= self.n)).count();
        if far > 0 {
            // The boundary does not close the domain off from the far
            // vertices: not a mesh of the domain.
            return Err(Fallback::MissingBoundary { triangles: 0 });
        }
        Ok(self.tets.iter().zip(&inside).filter(|(_, &i)| i).map(|(t, _)| *t).collect())
    }
}

/// Whether `a` and `b` are the same triangle with the same orientation.
fn same_cycle(a: [u32; 3], b: [u32; 3]) -> bool {
    (0..3).any(|r| a == [b[r], b[(r + 1) % 3], b[(r + 2) % 3]])
}
