//! Conditions 1 and 2 of paper Section 8.5: the live tets on a
//! candidate's nodes bound exactly its faces, paired into its quads with
//! matching orientation (boundary quads on one patch), and no quad shares
//! three nodes with a quad or faces a triangle of an element already made.

use super::*;

/// Why a combination was not made.
pub(super) enum Reject {
    Condition1,
    Condition2,
}

/// The faces of the elements made so far (what conditions 1 and 2 read
/// besides the tets).
pub(super) struct Faces {
    /// Patch of each boundary triangle (sorted key).
    pub(super) boundary: FastMap<[u32; 3], u32>,
    /// Each node triple of a made quad, with that quad's sorted key.
    pub(super) quad_triples: FastMap<[u32; 3], [u32; 4]>,
    /// Triangle faces of made prisms.
    pub(super) prism_triangles: FastSet<[u32; 3]>,
    /// Boundary quads made (outward nodes, patch) and the boundary
    /// triangles they replace.
    pub(super) boundary_quads: Vec<BoundaryFacet>,
    pub(super) covered: FastSet<[u32; 3]>,
    /// Scratch for [`Faces::try_make`].
    pub(super) once: Vec<([u32; 3], [u32; 3])>,
}

/// Same cyclic order (a rotation of each other).
pub(super) fn same_cycle(t: [u32; 3], u: [u32; 3]) -> bool {
    t == u || t == [u[1], u[2], u[0]] || t == [u[2], u[0], u[1]]
}

impl Faces {
    /// Tries to merge the tets on `nodes` into one element of `kind`
    /// (conditions 1 and 2 of Sections 8.3 and 8.5).
    /// `on`: the tets on `nodes` that were live a little earlier
    /// ([`TetSet::tets_on`]).
    pub(super) fn try_make(&mut self, set: &TetSet, kind: ElementKind, nodes: &[u32], on: &TetsOn) -> Result<Vec<[u32; 4]>, Reject> {
        // Condition 1: the live tets with all four nodes among `nodes`
        // bound a polyhedron with exactly the element's faces, each quad a
        // unique pair of adjacent triangles.
        let mut inside = TetsOn::default();
        for &t in on.as_slice() {
            if set.alive(t) {
                inside.push(t);
            }
        }
        let inside = inside.as_slice();
        // The faces used once, each with its sorted key (kept, not
        // recomputed per comparison); a reused buffer, as almost every
        // combination ends here.
        let mut once = std::mem::take(&mut self.once);
        once.clear();
        for &t in inside {
            let tet = set.tets[t as usize];
            for f in ElementKind::Tet.faces() {
                let tri = [tet[f[0]], tet[f[1]], tet[f[2]]];
                let k = sorted(tri);
                if let Some(i) = once.iter().position(|(g, _)| *g == k) {
                    once.swap_remove(i);
                } else {
                    once.push((k, tri));
                }
            }
        }
        let result = self.faces_match(set, kind, nodes, inside, &once);
        self.once = once;
        result
    }

    /// The rest of [`Faces::try_make`], given the faces used once by the
    /// live tets `inside` (sorted key, oriented).
    pub(super) fn faces_match(
        &mut self,
        set: &TetSet,
        kind: ElementKind,
        nodes: &[u32],
        inside: &[u32],
        once: &[([u32; 3], [u32; 3])],
    ) -> Result<Vec<[u32; 4]>, Reject> {
        let faces = || once.iter().map(|(_, g)| *g);
        let want: usize = kind.faces().iter().map(|f| if f.len() == 4 { 2 } else { 1 }).sum();
        if once.len() != want {
            return Err(Reject::Condition1);
        }
        let mut new_quads: Vec<([u32; 4], Option<u32>)> = Vec::new();
        let mut tris: Vec<[u32; 3]> = Vec::new();
        for f in kind.faces() {
            if f.len() == 3 {
                let t = [nodes[f[0]], nodes[f[1]], nodes[f[2]]];
                if !faces().any(|g| same_cycle(g, t)) {
                    return Err(Reject::Condition1);
                }
                tris.push(t);
                continue;
            }
            let q = [nodes[f[0]], nodes[f[1]], nodes[f[2]], nodes[f[3]]];
            let splits = [[[q[0], q[1], q[2]], [q[0], q[2], q[3]]], [[q[1], q[2], q[3]], [q[1], q[3], q[0]]]];
            let Some(pair) = splits.iter().find(|s| s.iter().all(|t| faces().any(|g| same_cycle(g, *t)))) else {
                return Err(Reject::Condition1);
            };
            // Both triangles on the boundary (one patch) or both inside.
            let pb = pair.map(|t| self.boundary.get(&sorted(t)).copied());
            match pb {
                [None, None] => new_quads.push((q, None)),
                [Some(a), Some(b)] if a == b => new_quads.push((q, Some(a))),
                _ => return Err(Reject::Condition1),
            }
        }
        // Condition 2: no quad shares three of four nodes with a made quad
        // (and none faces a made prism's triangle, nor a new triangle half
        // a made quad).
        for (q, _) in &new_quads {
            let key = sorted(*q);
            for skip in 0..4 {
                let tri = sorted([q[(skip + 1) % 4], q[(skip + 2) % 4], q[(skip + 3) % 4]]);
                if self.quad_triples.get(&tri).is_some_and(|k| *k != key) || self.prism_triangles.contains(&tri) {
                    return Err(Reject::Condition2);
                }
            }
        }
        for t in &tris {
            if self.quad_triples.contains_key(&sorted(*t)) {
                return Err(Reject::Condition2);
            }
        }
        for &t in inside {
            set.alive[t as usize].store(false, Ordering::Relaxed);
        }
        for (q, patch) in new_quads {
            let key = sorted(q);
            for skip in 0..4 {
                self.quad_triples.insert(sorted([q[(skip + 1) % 4], q[(skip + 2) % 4], q[(skip + 3) % 4]]), key);
            }
            if let Some(p) = patch {
                self.boundary_quads.push(BoundaryFacet { nodes: q, patch: p });
                for skip in 0..4 {
                    self.covered.insert(sorted([q[(skip + 1) % 4], q[(skip + 2) % 4], q[(skip + 3) % 4]]));
                }
            }
        }
        for t in tris {
            self.prism_triangles.insert(sorted(t));
        }
        Ok(inside.iter().map(|&t| set.tets[t as usize]).collect())
    }
}
