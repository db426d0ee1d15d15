//! Whether a picked tet may be made: it crosses no front face (exact
//! triangle-triangle tests), holds no live node where it is not the
//! Delaunay pick, is no all-boundary sliver, and leaves no new face flat on
//! the boundary.

use super::*;

/// Radius ratio above which an all-boundary tet counts as a sliver.
pub(super) const BOUNDARY_SLIVER: f64 = 12.0;

/// Bounding box of a tet's corners.
pub(super) fn tet_box(x: &[DVec3; 4]) -> (DVec3, DVec3) {
    (x[0].min(x[1]).min(x[2]).min(x[3]), x[0].max(x[1]).max(x[2]).max(x[3]))
}

impl Front {
    /// Whether tet (f, p) crosses no front face and, if `check_nodes`,
    /// contains no live node. What it reads is added to `reads`.
    pub(super) fn acceptable(&self, f: [u32; 3], p: u32, check_nodes: bool, reads: &mut Reads) -> bool {
        let [a, b, c] = f;
        let v = [a, b, c, p];
        let x = v.map(|i| self.x[i as usize]);
        let (lo, hi) = tet_box(&x);
        // The face map and front hash are read within the tet's box.
        reads.boxed(lo, hi);
        if check_nodes {
            let centre = (x[0] + x[1] + x[2] + x[3]) * 0.25;
            let r = x.iter().map(|q| q.distance(centre)).fold(0.0, f64::max);
            reads.ball(centre, r);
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
        if new_faces.iter().any(|nf| !self.faces.contains_key(&key(*nf)) && self.lies_on_boundary(*nf)) {
            return false;
        }
        // Float pre-filter (never decides a conflict, only skips exact
        // tests): a front face whose vertices other than those it shares
        // with the tet lie clearly outside one face plane of the tet that
        // holds all the shared ones can touch the tet only in what they
        // share. The margin is far above the rounding error of the plane
        // test.
        let tet = [a, b, c, p];
        let planes: Vec<([u32; 3], DVec3, f64)> = (0..4)
            .map(|k| {
                let fv = super::super::face_of(tet, k);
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
        self.hash.query(lo, hi, |e| {
            if conflict || e.key == fk || e.lo.cmpgt(hi).any() || e.hi.cmplt(lo).any() {
                return;
            }
            let (k, g) = (e.key, e.face);
            let gx = g.map(|i| self.x[i as usize]);
            if separated(&g, &gx) {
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

    /// A flat tet whose four corners are all boundary nodes: on a curved
    /// patch such tets cut chords just under the surface and leave thin
    /// lens-shaped gaps between the chord faces and the boundary triangles
    /// that no tet can fill (seen on spheres, whose boundary nodes are all
    /// nearly co-spherical). Skipped unless the front is stuck.
    pub(super) fn boundary_sliver(&self, f: [u32; 3], p: u32) -> bool {
        if self.place[p as usize] == NodePlace::Interior || f.iter().any(|&v| self.place[v as usize] == NodePlace::Interior) {
            return false;
        }
        let x = [f[0], f[1], f[2], p].map(|i| self.x[i as usize]);
        super::super::radius_ratio(x) > BOUNDARY_SLIVER
    }

    /// Whether a face that is not a boundary triangle would lie on the
    /// boundary: all three corners are boundary nodes and, at one of them,
    /// the face is in the plane of a boundary triangle and overlaps it
    /// there (exact). Such a face would leave a flat, unfillable gap
    /// between itself and the boundary triangles (seen on faceted spheres,
    /// where the nodes of one STL facet are exactly coplanar). A face in
    /// the plane but beside the boundary triangles is inside the domain:
    /// where a planar patch meets a curve at a concave edge (a boss on a
    /// plate), faces of three rim nodes cross the boss on the plate's
    /// plane.
    pub(super) fn lies_on_boundary(&self, f: [u32; 3]) -> bool {
        if f.iter().any(|&v| self.place[v as usize] == NodePlace::Interior) {
            return false;
        }
        let x = f.map(|i| self.x[i as usize]);
        for (k, v) in f.iter().enumerate() {
            let (o1, o2) = (x[(k + 1) % 3], x[(k + 2) % 3]);
            for t in self.boundary_at.get(v).map(Vec::as_slice).unwrap_or(&[]) {
                let q = t.map(|i| self.x[i as usize]);
                if orient3d(q[0], q[1], q[2], o1) != 0 || orient3d(q[0], q[1], q[2], o2) != 0 {
                    continue;
                }
                let j = t.iter().position(|u| u == v).unwrap_or(0);
                if sectors_overlap(x[k], [o1, o2], [q[(j + 1) % 3], q[(j + 2) % 3]]) {
                    return true;
                }
            }
        }
        false
    }
}

/// Whether two triangles (node ids) meet anywhere other than in the
/// vertices and edges they share.
pub(super) fn faces_conflict(s: [u32; 3], t: [u32; 3], x: &[DVec3]) -> bool {
    let sx = s.map(|i| x[i as usize]);
    let tx = t.map(|i| x[i as usize]);
    let shared: Vec<(usize, usize)> = (0..3).flat_map(|i| (0..3).map(move |j| (i, j))).filter(|&(i, j)| s[i] == t[j]).collect();
    match shared.len() {
        0 => triangles_intersect(&sx, &tx),
        1 => {
            let (i, j) = shared[0];
            if triangles_cross_at_vertex(&sx, i, &tx, j) {
                return true;
            }
            // Coplanar triangles around the shared vertex overlap where
            // their angles there do.
            let coplanar = (0..3).all(|k| orient3d(sx[0], sx[1], sx[2], tx[k]) == 0);
            coplanar && sectors_overlap(sx[i], [sx[(i + 1) % 3], sx[(i + 2) % 3]], [tx[(j + 1) % 3], tx[(j + 2) % 3]])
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

/// Whether the angles at apex `v` of two coplanar triangles (v, a0, a1) and
/// (v, b0, b1) share an open piece of the plane. Exact sides (orient3d
/// against a point off the plane): they do exactly when a side ray of one
/// is strictly inside the other's angle, or, for angles with the same two
/// rays, when one angle's interior direction is inside the other.
pub(super) fn sectors_overlap(v: DVec3, a: [DVec3; 2], b: [DVec3; 2]) -> bool {
    let n = (a[0] - v).cross(a[1] - v);
    let n = if n.length_squared() > 0.0 { n } else { (b[0] - v).cross(b[1] - v) };
    let up = v + n.normalize_or_zero() * (a[0] - v).length().max((b[0] - v).length());
    // Strictly inside the angle (v; r0, r1), r0 to r1 counter-clockwise
    // about n or the other way.
    let inside = |r: [DVec3; 2], d: DVec3| {
        let turn = orient3d(v, r[0], r[1], up);
        turn != 0 && orient3d(v, r[0], d, up) == turn && orient3d(v, d, r[1], up) == turn
    };
    let mid = |r: [DVec3; 2]| v + (r[0] - v).normalize_or_zero() + (r[1] - v).normalize_or_zero();
    a.iter().any(|&d| inside(b, d)) || b.iter().any(|&d| inside(a, d)) || inside(b, mid(a)) || inside(a, mid(b))
}

#[cfg(test)]
mod tests {
    use super::sectors_overlap;
    use glam::DVec3;

    /// The angle cases at one apex in the plane z = 0: crossing, nested,
    /// equal, sharing one ray on the same or the other side, apart.
    #[test]
    fn sectors_overlap_in_every_case() {
        let v = DVec3::new(0.5, 0.25, 0.0);
        let at = |deg: f64| v + DVec3::new(deg.to_radians().cos(), deg.to_radians().sin(), 0.0) * 2.0;
        let cases = [
            ((0.0, 60.0), (30.0, 90.0), true),
            ((0.0, 90.0), (20.0, 40.0), true),
            ((0.0, 90.0), (0.0, 90.0), true),
            ((0.0, 90.0), (90.0, 0.0), true),
            ((0.0, 40.0), (0.0, 80.0), true),
            ((0.0, 40.0), (-40.0, 0.0), false),
            ((0.0, 40.0), (40.0, 80.0), false),
            ((0.0, 40.0), (100.0, 170.0), false),
            ((0.0, 40.0), (180.0, 220.0), false),
        ];
        for ((a0, a1), (b0, b1), want) in cases {
            let (a, b) = ([at(a0), at(a1)], [at(b0), at(b1)]);
            assert_eq!(sectors_overlap(v, a, b), want, "({a0}, {a1}) and ({b0}, {b1})");
            assert_eq!(sectors_overlap(v, b, a), want, "({b0}, {b1}) and ({a0}, {a1})");
        }
    }
}
