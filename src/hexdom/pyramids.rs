//! Pyramids on non-conforming quads (`--conforming`), after Owen, Canann
//! and Saigal (1999), cited by the paper in Section 3.
//!
//! A non-conforming quad is a hex or prism quad whose other side is two
//! tets, one per triangle of a split along the diagonal u-w. Construction:
//! - if the two tets share their fourth node v, they are replaced by the
//!   pyramid (quad, v): no new node;
//! - otherwise the tets around the diagonal u-w on the tets' side (the
//!   edge's shell, from one triangle to the other) are removed and the
//!   region they filled is re-filled from one new apex node p above the
//!   quad: the pyramid (quad, p) and, for each removed tet u w a b, the
//!   tets p u a b and p w a b (the cones from p over the region's other
//!   faces). p starts at the quad's centroid plus half its mean edge along
//!   its normal and moves towards the quad until every new tet is positive
//!   by exact orient3d and the pyramid's scaled Jacobian is positive at
//!   all corners; if no height works, the quad is left as it is (counted).
//!
//! Both cases keep every other face, so the mesh stays valid; the pyramid's
//! base is the same bilinear patch as the quad, so the gap disappears.

use super::quality::{min_scaled_jacobian, ElementKind};
use super::{sorted, HexDomMesh};
use crate::tetmesh::predicates::orient3d;
use crate::tetmesh::spatial::{FastMap, FastSet};
use crate::tetmesh::NodePlace;
use glam::DVec3;

/// Whether a VTK-ordered tet is positive (exact).
fn positive(p: [DVec3; 4]) -> bool {
    // VTK positive <=> Shewchuk's orient3d(p0, p2, p1, p3) > 0.
    orient3d(p[0], p[2], p[1], p[3]) > 0
}

/// Mutable tet set with face lookup.
struct Tets {
    tets: Vec<Option<[u32; 4]>>,
    by_face: FastMap<[u32; 3], Vec<u32>>,
}

impl Tets {
    fn new(tets: &[[u32; 4]]) -> Self {
        let mut s = Self { tets: Vec::with_capacity(tets.len()), by_face: FastMap::default() };
        for t in tets {
            s.add(*t);
        }
        s
    }

    fn add(&mut self, t: [u32; 4]) {
        let id = self.tets.len() as u32;
        self.tets.push(Some(t));
        for f in ElementKind::Tet.faces() {
            self.by_face.entry(sorted([t[f[0]], t[f[1]], t[f[2]]])).or_default().push(id);
        }
    }

    fn remove(&mut self, id: u32) {
        if let Some(t) = self.tets[id as usize].take() {
            for f in ElementKind::Tet.faces() {
                let k = sorted([t[f[0]], t[f[1]], t[f[2]]]);
                if let Some(v) = self.by_face.get_mut(&k) {
                    v.retain(|&i| i != id);
                    if v.is_empty() {
                        self.by_face.remove(&k);
                    }
                }
            }
        }
    }

    /// The tets having face `f` (sorted key).
    fn at(&self, f: [u32; 3]) -> &[u32] {
        self.by_face.get(&sorted(f)).map(Vec::as_slice).unwrap_or(&[])
    }
}

/// Replaces every non-conforming quad with a pyramid where it can; returns
/// the quads (sorted keys) it could not.
pub fn make_conforming(m: &mut HexDomMesh) -> FastSet<[u32; 4]> {
    let mut failed = FastSet::default();
    // Quads of hexes and prisms used once (outward from their element).
    let mut quads: FastMap<[u32; 4], ([u32; 4], u32)> = FastMap::default();
    let mut add = |q: [u32; 4]| {
        let e = quads.entry(sorted(q)).or_insert((q, 0));
        e.1 += 1;
    };
    for h in &m.hexes {
        for f in ElementKind::Hex.faces() {
            add([h[f[0]], h[f[1]], h[f[2]], h[f[3]]]);
        }
    }
    for p in &m.prisms {
        for f in ElementKind::Prism.faces().iter().filter(|f| f.len() == 4) {
            add([p[f[0]], p[f[1]], p[f[2]], p[f[3]]]);
        }
    }
    // Triangles that lie in a hex or prism quad: a pyramid made from two
    // tets must not turn one of them into a pyramid face.
    let mut in_quads: FastSet<[u32; 3]> = FastSet::default();
    for k in quads.keys() {
        for skip in 0..4 {
            let mut t = [0; 3];
            let mut j = 0;
            for (i, &v) in k.iter().enumerate() {
                if i != skip {
                    t[j] = v;
                    j += 1;
                }
            }
            in_quads.insert(t);
        }
    }
    let mut single: Vec<[u32; 4]> = quads.into_values().filter(|(_, n)| *n == 1).map(|(q, _)| q).collect();
    single.sort_unstable();
    let mut tets = Tets::new(&m.tets);
    let mut made = 0;
    for q in single {
        // Which split do the tets use? Triangle (a, b, c) of the quad seen
        // from outside the hex is (a, c, b) seen from the tet.
        let splits = [(q[0], q[2], [q[1], q[3]]), (q[1], q[3], [q[2], q[0]])];
        for (u, w, [s1, s2]) in splits {
            let t1 = tets.at([u, s1, w]);
            let t2 = tets.at([u, w, s2]);
            if t1.len() != 1 || t2.len() != 1 {
                continue;
            }
            let (t1, t2) = (t1[0], t2[0]);
            if make_pyramid(m, &mut tets, &in_quads, q, u, w, t1, t2) {
                made += 1;
            } else {
                failed.insert(sorted(q));
            }
            break;
        }
    }
    let _ = made;
    m.tets = tets.tets.into_iter().flatten().collect();
    failed
}

/// The fourth node of a tet beside face nodes.
fn other(t: [u32; 4], f: [u32; 3]) -> u32 {
    *t.iter().find(|v| !f.contains(v)).expect("a tet has a node off each face")
}

#[allow(clippy::too_many_arguments)]
fn make_pyramid(m: &mut HexDomMesh, tets: &mut Tets, in_quads: &FastSet<[u32; 3]>, q: [u32; 4], u: u32, w: u32, t1: u32, t2: u32) -> bool {
    let x = |i: u32, m: &HexDomMesh| m.nodes[i as usize];
    let tet1 = tets.tets[t1 as usize].expect("live tet");
    let tet2 = tets.tets[t2 as usize].expect("live tet");
    let (s1, s2) = if q[0] == u { (q[1], q[3]) } else { (q[2], q[0]) };
    let v1 = other(tet1, [u, w, s1]);
    let v2 = other(tet2, [u, w, s2]);
    let sides_free = (0..4).all(|i| !in_quads.contains(&sorted([q[i], q[(i + 1) % 4], v1])));
    if v1 == v2 && sides_free {
        let pyr = [q[0], q[1], q[2], q[3], v1];
        let pts: Vec<DVec3> = pyr.iter().map(|&i| x(i, m)).collect();
        if min_scaled_jacobian(ElementKind::Pyramid, &pts) > 0.0 {
            tets.remove(t1);
            tets.remove(t2);
            m.pyramids.push(pyr);
            m.stats.pyramids_merged += 1;
            return true;
        }
    }
    // The shell of u-w from t1 to t2 on the tets' side.
    let mut shell = vec![t1];
    let mut face_node = v1;
    let mut prev = t1;
    loop {
        let next: Vec<u32> = tets.at([u, w, face_node]).iter().copied().filter(|&t| t != prev).collect();
        if next.len() != 1 {
            m.stats.pyramid_shell_blocked += 1;
            return false;
        }
        let t = next[0];
        if t == t2 {
            shell.push(t2);
            break;
        }
        if shell.contains(&t) || shell.len() > 32 {
            m.stats.pyramid_shell_blocked += 1;
            return false;
        }
        shell.push(t);
        let tet = tets.tets[t as usize].expect("live tet");
        face_node = other(tet, [u, w, face_node]);
        prev = t;
    }
    let qp = q.map(|i| x(i, m));
    let centre = (qp[0] + qp[1] + qp[2] + qp[3]) / 4.0;
    // Outward from the hex: the quad is counter-clockwise seen from the
    // tets' side.
    let normal = ((qp[1] - qp[0]).cross(qp[3] - qp[0]) + (qp[3] - qp[2]).cross(qp[1] - qp[2])).normalize_or_zero();
    let edge = (qp[0].distance(qp[1]) + qp[1].distance(qp[2]) + qp[2].distance(qp[3]) + qp[3].distance(qp[0])) / 4.0;
    let shell_tets: Vec<[u32; 4]> = shell.iter().map(|&t| tets.tets[t as usize].expect("live tet")).collect();
    // Heights along the quad's normal, then towards the centroid of the
    // shell's far nodes (a leaning cavity).
    let far: Vec<u32> = shell_tets.iter().flatten().copied().filter(|&i| i != u && i != w && !q.contains(&i)).collect();
    let towards =
        if far.is_empty() { normal } else { (far.iter().map(|&i| x(i, m)).sum::<DVec3>() / far.len() as f64 - centre).normalize_or_zero() };
    let heights = [0.5, 0.4, 0.3, 0.22, 0.15, 0.1, 0.06];
    let tries = heights.iter().map(|&h| centre + normal * (h * edge)).chain(heights.iter().map(|&h| centre + towards * (h * edge)));
    for p in tries {
        let pyr_pts = [qp[0], qp[1], qp[2], qp[3], p];
        if min_scaled_jacobian(ElementKind::Pyramid, &pyr_pts) <= 0.0 {
            continue;
        }
        let mut new = Vec::with_capacity(2 * shell_tets.len());
        let mut ok = true;
        for t in &shell_tets {
            for replaced in [u, w] {
                let pts = t.map(|i| if i == replaced { p } else { x(i, m) });
                if !positive(pts) {
                    ok = false;
                    break;
                }
                new.push(t.map(|i| if i == replaced { u32::MAX } else { i }));
            }
            if !ok {
                break;
            }
        }
        if !ok {
            continue;
        }
        let id = m.nodes.len() as u32;
        m.nodes.push(p);
        m.place.push(NodePlace::Interior);
        for &t in &shell {
            tets.remove(t);
        }
        for t in new {
            tets.add(t.map(|i| if i == u32::MAX { id } else { i }));
        }
        m.pyramids.push([q[0], q[1], q[2], q[3], id]);
        m.stats.pyramids_new_apex += 1;
        return true;
    }
    m.stats.pyramid_no_apex += 1;
    false
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::hexdom::{check, BoundaryFacet, NONE};

    /// A unit cube hex with a cap of tets over its top quad: either two
    /// tets sharing an apex, or four tets around a centre edge.
    fn capped(apex_tets: bool) -> HexDomMesh {
        let mut nodes: Vec<DVec3> = [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0), (0, 0, 1), (1, 0, 1), (1, 1, 1), (0, 1, 1)]
            .iter()
            .map(|&(a, b, c)| DVec3::new(a as f64, b as f64, c as f64))
            .collect();
        let hex = [0u32, 1, 2, 3, 4, 5, 6, 7];
        let mut boundary: Vec<BoundaryFacet> = ElementKind::Hex.faces()[..]
            .iter()
            .enumerate()
            .filter(|(i, _)| *i != 1)
            .map(|(_, f)| BoundaryFacet { nodes: [hex[f[0]], hex[f[1]], hex[f[2]], hex[f[3]]], patch: 0 })
            .collect();
        let tets;
        if apex_tets {
            nodes.push(DVec3::new(0.5, 0.5, 1.6));
            tets = vec![[4, 5, 6, 8], [4, 6, 7, 8]];
            for t in [[4u32, 5, 8], [5, 6, 8], [6, 7, 8], [7, 4, 8]] {
                boundary.push(BoundaryFacet { nodes: [t[0], t[1], t[2], NONE], patch: 1 });
            }
        } else {
            // Apices 8 and 9 over the two triangles of the split 4-6, and
            // a tet between them along the diagonal.
            nodes.push(DVec3::new(0.8, 0.2, 1.5));
            nodes.push(DVec3::new(0.2, 0.8, 1.5));
            tets = vec![[4, 5, 6, 8], [4, 6, 7, 9], [4, 6, 9, 8]];
            let mut count: std::collections::BTreeMap<[u32; 3], (u32, [u32; 3])> = Default::default();
            for t in &tets {
                for f in ElementKind::Tet.faces() {
                    let tri = [t[f[0]], t[f[1]], t[f[2]]];
                    count.entry(sorted(tri)).or_insert((0, tri)).0 += 1;
                }
            }
            for (k, (n, tri)) in count {
                if n == 1 && k != [4, 5, 6] && k != [4, 6, 7] {
                    boundary.push(BoundaryFacet { nodes: [tri[0], tri[1], tri[2], NONE], patch: 1 });
                }
            }
        }
        HexDomMesh {
            nodes: nodes.clone(),
            place: vec![NodePlace::Interior; nodes.len()],
            hexes: vec![hex],
            tets,
            boundary,
            ..HexDomMesh::default()
        }
    }

    #[test]
    fn two_tets_with_one_apex_become_a_pyramid() {
        let mut m = capped(true);
        assert!(check(&m).ok());
        make_conforming(&mut m);
        let c = check(&m);
        assert!(c.ok(), "{}", c.summary());
        assert_eq!((m.pyramids.len(), m.tets.len(), c.nonconforming_quads), (1, 0, 0));
    }

    #[test]
    fn tets_with_two_apices_get_a_new_apex() {
        let mut m = capped(false);
        let before = check(&m);
        assert!(before.ok(), "{}", before.summary());
        assert_eq!(before.nonconforming_quads, 1);
        make_conforming(&mut m);
        let c = check(&m);
        assert!(c.ok(), "{}", c.summary());
        assert_eq!((m.pyramids.len(), m.stats.pyramids_new_apex, m.tets.len(), c.nonconforming_quads), (1, 1, 6, 0));
        assert!((c.volume - before.volume).abs() < 1e-12);
    }
}
