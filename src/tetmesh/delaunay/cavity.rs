//! The tets that meet a boundary triangle missing from the Delaunay mesh:
//! they are cut out of the kernel's mesh and the front fills the cavity
//! they leave ([`super::restrict`]).
//!
//! The set is found by a search from the tets on a corner of the triangle
//! across faces, taking each tet whose closure may meet the closed
//! triangle. The test is conservative (a separating-axis test in floating
//! point that calls a near miss a meeting), so the set holds every tet
//! that meets the triangle, and the search reaches all of them: the tets
//! that meet a convex set form a face-connected set (the star of any
//! point in it is, and the set is covered by such stars).

use super::insert::DEAD;
use super::{Fallback, Kernel};
use glam::DVec3;

impl Kernel {
    /// The slots of the tets that may meet one of the `missing` triangles
    /// (kernel ids), ascending.
    pub(super) fn meeting(&self, missing: &[[u32; 3]]) -> Result<Vec<u32>, Fallback> {
        let mut seen: std::collections::HashSet<u32> = Default::default();
        let mut out = Vec::new();
        let mut stack = Vec::new();
        for tri in missing {
            let p = tri.map(|v| self.x[v as usize]);
            let start = self.vtet[tri[0] as usize];
            if start == NONE_TET || self.mark[start as usize] == DEAD || !self.tets[start as usize].contains(&tri[0]) {
                return Err(Fallback::MissingBoundary { triangles: missing.len() });
            }
            seen.clear();
            seen.insert(start);
            stack.push(start);
            while let Some(t) = stack.pop() {
                out.push(t);
                for w in self.nb[t as usize] {
                    if w == NONE_TET {
                        continue;
                    }
                    let u = w >> 2;
                    if seen.insert(u) && may_meet(self.tets[u as usize].map(|v| self.x[v as usize]), p) {
                        stack.push(u);
                    }
                }
            }
        }
        out.sort_unstable();
        out.dedup();
        Ok(out)
    }

    /// The live tets on kernel vertex `v` (a search across faces from
    /// [`Kernel::vtet`]'s tet).
    pub(super) fn star(&self, v: u32) -> Vec<u32> {
        let start = self.vtet[v as usize];
        let mut out = vec![start];
        let mut at = 0;
        while at < out.len() {
            let t = out[at];
            at += 1;
            for w in self.nb[t as usize] {
                if w != NONE_TET && self.tets[(w >> 2) as usize].contains(&v) && !out.contains(&(w >> 2)) {
                    out.push(w >> 2);
                }
            }
        }
        out
    }
}

const NONE_TET: u32 = crate::tetmesh::NONE;

/// Whether the closed tet `t` and the closed triangle `p` may meet: false
/// only when an axis (the triangle's normal, a face normal of the tet, or
/// a cross product of their edges) separates their projections by more
/// than a rounding margin.
pub(super) fn may_meet(t: [DVec3; 4], p: [DVec3; 3]) -> bool {
    let scale = t.iter().chain(&p).fold(0.0f64, |m, q| m.max(q.abs().max_element())).max(1e-300);
    let te = [t[1] - t[0], t[2] - t[0], t[3] - t[0], t[2] - t[1], t[3] - t[1], t[3] - t[2]];
    let pe = [p[1] - p[0], p[2] - p[1], p[0] - p[2]];
    let separates = |a: DVec3| -> bool {
        let len = a.length();
        if len <= 1e-300 {
            return false;
        }
        let (tl, th) = t.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), q| (l.min(a.dot(*q)), h.max(a.dot(*q))));
        let (pl, ph) = p.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), q| (l.min(a.dot(*q)), h.max(a.dot(*q))));
        let margin = 1e-9 * len * scale;
        tl > ph + margin || pl > th + margin
    };
    if separates(pe[0].cross(pe[1])) {
        return false;
    }
    for (a, b, c) in [(0, 1, 2), (0, 1, 3), (0, 2, 3), (1, 2, 3)] {
        if separates((t[b] - t[a]).cross(t[c] - t[a])) {
            return false;
        }
    }
    for e in &te {
        for f in &pe {
            if separates(e.cross(*f)) {
                return false;
            }
        }
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;

    fn unit() -> [DVec3; 4] {
        [DVec3::ZERO, DVec3::X, DVec3::Y, DVec3::Z]
    }

    #[test]
    fn a_triangle_through_the_tet_meets_it() {
        let p = [DVec3::new(0.1, 0.1, -1.0), DVec3::new(0.1, 0.1, 1.0), DVec3::new(2.0, 2.0, 0.0)];
        assert!(may_meet(unit(), p));
    }

    #[test]
    fn a_triangle_touching_a_corner_meets_it() {
        let p = [DVec3::ZERO, DVec3::new(-1.0, 0.0, 0.0), DVec3::new(0.0, -1.0, -1.0)];
        assert!(may_meet(unit(), p));
    }

    #[test]
    fn a_triangle_beyond_the_slanted_face_does_not() {
        // Above the face x + y + z = 1, parallel to it.
        let c = DVec3::splat(0.5);
        let p = [c + DVec3::new(0.2, -0.1, -0.1), c + DVec3::new(-0.1, 0.2, -0.1), c + DVec3::new(-0.1, -0.1, 0.2)];
        assert!(!may_meet(unit(), p));
        // Near the edge from X to Y, beside it: separated only by an
        // edge-cross-edge axis.
        let q = [DVec3::new(0.6, 0.6, -0.5), DVec3::new(0.6, 0.6, 0.5), DVec3::new(2.0, 2.0, 0.0)];
        assert!(!may_meet(unit(), q));
    }
}
