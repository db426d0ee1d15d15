//! Validity of a hex-dominant mesh, checked by code (the developers'
//! standards): a positive scaled Jacobian at every corner of every element;
//! every face used by at most two elements, in opposite orientations; a
//! quad used once is on the boundary or is a non-conforming quad in the
//! paper's allowed form (Section 3: facing exactly two tets whose faces
//! split it); the boundary facets form a closed surface; and the element
//! volumes add up to the volume the boundary encloses plus the gaps of the
//! non-conforming quads (each quad taken as a bilinear patch, so the sum is
//! exact up to rounding when the mesh is conforming).

use super::quality::{element_volume, face_flux_bilinear, face_flux_triangle, min_scaled_jacobian, ElementKind};
use super::{sorted, HexDomMesh, NONE};
use crate::tetmesh::spatial::FastMap;
use glam::DVec3;
use serde::Serialize;

/// What [`check`] found.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct MeshCheck {
    pub elements: usize,
    /// Elements with a corner whose scaled Jacobian is <= 0.
    pub inverted: usize,
    /// Smallest raw minimum scaled Jacobian over all elements.
    pub worst_quality: f64,
    /// Faces used by more than two elements, or twice the same way round.
    pub bad_faces: usize,
    /// Quads facing two tets (allowed by the paper's relaxed conformity).
    pub nonconforming_quads: usize,
    /// Faces used once that are neither boundary facets nor part of an
    /// allowed non-conforming quad.
    pub open_faces: usize,
    /// Edges of the boundary surface not used exactly twice, or twice the
    /// same way round.
    pub boundary_edge_errors: usize,
    /// Boundary facets that no element has as a face.
    pub orphan_boundary_facets: usize,
    pub boundary_facets: usize,
    /// Sum of element volumes.
    pub volume: f64,
    /// Volume enclosed by the boundary facets.
    pub enclosed_volume: f64,
    /// Signed volume between the non-conforming quads (bilinear patches)
    /// and the tets' triangles on their other side: positive where an
    /// element overlaps its tets, negative where a gap opens (Section 3).
    pub gap_volume: f64,
    /// |volume - enclosed - gaps| / enclosed.
    pub volume_error: f64,
    /// The first problems, in words.
    pub problems: Vec<String>,
}

impl MeshCheck {
    pub fn ok(&self) -> bool {
        self.inverted == 0
            && self.bad_faces == 0
            && self.open_faces == 0
            && self.boundary_edge_errors == 0
            && self.orphan_boundary_facets == 0
            && self.volume_error < 1e-9
    }

    fn problem(&mut self, s: String) {
        if self.problems.len() < 10 {
            self.problems.push(s);
        }
    }

    /// One line per problem.
    pub fn summary(&self) -> String {
        format!(
            "{} inverted elements, {} bad faces, {} open faces, {} boundary edge errors, {} orphan boundary facets, volume error {:.2e}{}{}",
            self.inverted,
            self.bad_faces,
            self.open_faces,
            self.boundary_edge_errors,
            self.orphan_boundary_facets,
            self.volume_error,
            if self.problems.is_empty() { "" } else { ": " },
            self.problems.join("; ")
        )
    }
}

/// One use of a face by an element: the element's kind and index, and the
/// face's nodes seen counter-clockwise from outside that element.
#[derive(Clone, Copy)]
struct Use {
    kind: ElementKind,
    element: usize,
    nodes: [u32; 4],
}

fn reversed_cycle(a: &[u32], b: &[u32]) -> bool {
    let n = a.len();
    (0..n).any(|s| (0..n).all(|i| a[i] == b[(s + n - i) % n]))
}

fn same_cycle(a: &[u32], b: &[u32]) -> bool {
    let n = a.len();
    (0..n).any(|s| (0..n).all(|i| a[i] == b[(s + i) % n]))
}

/// Every face use of every element, by sorted key: sorted by key, and
/// within a key in element order ([`HexDomMesh::elements`], each
/// element's faces in [`ElementKind::faces`] order). Sorted lists rather
/// than a map of lists: no allocation per face, and the sort runs in
/// parallel (at 1M nodes the map took most of the check).
struct Faces {
    tris: Vec<([u32; 3], Use)>,
    quads: Vec<([u32; 4], Use)>,
}

/// The uses of key `k` in a list sorted by key.
fn uses_of<'a, K: Ord>(list: &'a [(K, Use)], k: &K) -> &'a [(K, Use)] {
    let a = list.partition_point(|(f, _)| f < k);
    let b = a + list[a..].partition_point(|(f, _)| f == k);
    &list[a..b]
}

/// The uses of one key after another, keys ascending.
fn by_key<K: PartialEq>(list: &[(K, Use)]) -> impl Iterator<Item = &[(K, Use)]> {
    list.chunk_by(|a, b| a.0 == b.0)
}

impl Faces {
    fn tri_uses(&self, k: &[u32; 3]) -> &[([u32; 3], Use)] {
        uses_of(&self.tris, k)
    }
}

/// The uses of the `M`-node faces (triangles or quads) of the elements of
/// one kind, in element order (not yet sorted).
fn uses_of_kind<const N: usize, const M: usize>(kind: ElementKind, elements: &[[u32; N]]) -> Vec<([u32; M], Use)> {
    use rayon::prelude::*;
    let faces = kind.faces();
    elements
        .par_iter()
        .enumerate()
        .flat_map_iter(|(element, nodes)| {
            faces.iter().filter(|f| f.len() == M).map(move |face| {
                let f: [u32; M] = std::array::from_fn(|i| nodes[face[i]]);
                let mut padded = [NONE; 4];
                padded[..M].copy_from_slice(&f);
                (sorted(f), Use { kind, element, nodes: padded })
            })
        })
        .collect()
}

/// Both face sizes of the elements of one kind.
fn faces_of_kind<const N: usize>(kind: ElementKind, elements: &[[u32; N]]) -> Faces {
    Faces { tris: uses_of_kind(kind, elements), quads: uses_of_kind(kind, elements) }
}

fn faces_of(m: &HexDomMesh) -> Faces {
    use rayon::prelude::*;
    let parts = [
        faces_of_kind(ElementKind::Hex, &m.hexes),
        faces_of_kind(ElementKind::Prism, &m.prisms),
        faces_of_kind(ElementKind::Pyramid, &m.pyramids),
        faces_of_kind(ElementKind::Tet, &m.tets),
    ];
    let mut f = Faces { tris: Vec::new(), quads: Vec::new() };
    for p in parts {
        f.tris.extend(p.tris);
        f.quads.extend(p.quads);
    }
    // Stable: within a key the uses stay in element order.
    f.tris.par_sort_by(|a, b| a.0.cmp(&b.0));
    f.quads.par_sort_by(|a, b| a.0.cmp(&b.0));
    f
}

/// For a quad used by one element, the split of it whose two triangles are
/// each a face of exactly one tet, facing the quad.
fn tet_split(f: &Faces, q: [u32; 4]) -> Option<[[u32; 3]; 2]> {
    let splits = [[[q[0], q[1], q[2]], [q[0], q[2], q[3]]], [[q[1], q[2], q[3]], [q[1], q[3], q[0]]]];
    splits.into_iter().find(|s| {
        s.iter().all(|t| {
            let u = f.tri_uses(&sorted(*t));
            u.len() == 1 && u[0].1.kind == ElementKind::Tet && reversed_cycle(&u[0].1.nodes[..3], t)
        })
    })
}

/// Non-conforming quads (a hex or prism quad facing two tets).
pub fn nonconforming_quads(m: &HexDomMesh) -> usize {
    let f = faces_of(m);
    by_key(&f.quads).filter(|u| u.len() == 1 && tet_split(&f, u[0].1.nodes).is_some()).count()
}

/// Checks a hex-dominant mesh; see the module documentation.
pub fn check(m: &HexDomMesh) -> MeshCheck {
    use rayon::prelude::*;
    let mut c = MeshCheck { worst_quality: f64::INFINITY, boundary_facets: m.boundary.len(), ..MeshCheck::default() };
    // Each element's quality and volume in parallel (None: a node out of
    // range), then taken in element order as the serial loop would.
    let measure = |kind: ElementKind, nodes: &[u32]| -> Option<(f64, f64)> {
        if nodes.iter().any(|&i| i as usize >= m.nodes.len()) {
            return None;
        }
        let p = m.points(nodes);
        Some((min_scaled_jacobian(kind, &p), element_volume(kind, &p)))
    };
    let mut measured: Vec<Option<(f64, f64)>> = Vec::with_capacity(m.hexes.len() + m.prisms.len() + m.pyramids.len() + m.tets.len());
    measured.par_extend(m.hexes.par_iter().map(|e| measure(ElementKind::Hex, e)));
    measured.par_extend(m.prisms.par_iter().map(|e| measure(ElementKind::Prism, e)));
    measured.par_extend(m.pyramids.par_iter().map(|e| measure(ElementKind::Pyramid, e)));
    measured.par_extend(m.tets.par_iter().map(|e| measure(ElementKind::Tet, e)));
    for ((kind, nodes), measure) in m.elements().zip(measured) {
        c.elements += 1;
        let Some((q, volume)) = measure else {
            c.inverted += 1;
            c.problem(format!("{} {:?} names a node that does not exist", kind.name(), nodes));
            continue;
        };
        c.worst_quality = c.worst_quality.min(q);
        if q.is_nan() || q <= 0.0 {
            c.inverted += 1;
            c.problem(format!("{} {:?} has min scaled Jacobian {q:.3e}", kind.name(), nodes));
        }
        c.volume += volume;
    }
    if c.elements == 0 {
        c.worst_quality = 0.0;
    }
    if c.inverted > 0 {
        c.volume_error = f64::INFINITY;
        return c;
    }
    let f = faces_of(m);
    let mut boundary: FastMap<Vec<u32>, usize> = FastMap::default();
    for (i, b) in m.boundary.iter().enumerate() {
        let mut k = b.corners().to_vec();
        k.sort_unstable();
        boundary.insert(k, i);
    }
    let mut used_boundary = vec![false; m.boundary.len()];
    let mut in_split: FastMap<[u32; 3], ()> = FastMap::default();
    let x = |i: u32| m.nodes[i as usize];
    // Quads.
    for u in by_key(&f.quads) {
        let k = &u[0].0;
        match u.len() {
            1 => {
                if let Some(&b) = boundary.get(k.as_slice()) {
                    used_boundary[b] = true;
                    if !same_cycle(m.boundary[b].corners(), &u[0].1.nodes) {
                        c.bad_faces += 1;
                        c.problem(format!("boundary quad {:?} faces inwards", u[0].1.nodes));
                    }
                } else if let Some(split) = tet_split(&f, u[0].1.nodes) {
                    c.nonconforming_quads += 1;
                    let q = u[0].1.nodes.map(x);
                    let tri: f64 = split.iter().map(|t| face_flux_triangle(x(t[0]), x(t[1]), x(t[2]))).sum();
                    // Outward from the element: positive where the
                    // bilinear quad bulges past the tets' triangles.
                    c.gap_volume += (face_flux_bilinear(q) - tri) / 3.0;
                    for t in split {
                        in_split.insert(sorted(t), ());
                    }
                } else {
                    c.open_faces += 1;
                    c.problem(format!(
                        "{} {} quad {:?} is open (no boundary facet, no neighbour, not two tets)",
                        u[0].1.kind.name(),
                        u[0].1.element,
                        u[0].1.nodes
                    ));
                }
            }
            2 if reversed_cycle(&u[0].1.nodes, &u[1].1.nodes) => {}
            _ => {
                c.bad_faces += 1;
                c.problem(format!("quad {:?} is used by {} elements", u[0].1.nodes, u.len()));
            }
        }
    }
    // Triangles.
    for u in by_key(&f.tris) {
        let k = &u[0].0;
        match u.len() {
            1 => {
                if in_split.contains_key(k) {
                    continue;
                }
                if let Some(&b) = boundary.get(k.as_slice()) {
                    used_boundary[b] = true;
                    if !same_cycle(m.boundary[b].corners(), &u[0].1.nodes[..3]) {
                        c.bad_faces += 1;
                        c.problem(format!("boundary triangle {:?} faces inwards", &u[0].1.nodes[..3]));
                    }
                } else {
                    c.open_faces += 1;
                    c.problem(format!("{} {} triangle {:?} is open", u[0].1.kind.name(), u[0].1.element, &u[0].1.nodes[..3]));
                }
            }
            2 if reversed_cycle(&u[0].1.nodes[..3], &u[1].1.nodes[..3]) && !in_split.contains_key(k) => {}
            _ => {
                c.bad_faces += 1;
                c.problem(format!("triangle {:?} is used by {} elements", &u[0].1.nodes[..3], u.len()));
            }
        }
    }
    c.orphan_boundary_facets = used_boundary.iter().filter(|u| !**u).count();
    if c.orphan_boundary_facets > 0 {
        c.problem(format!("{} boundary facets are faces of no element", c.orphan_boundary_facets));
    }
    // Closed, consistently oriented boundary surface.
    let mut edges: FastMap<(u32, u32), i32> = FastMap::default();
    for b in &m.boundary {
        let v = b.corners();
        for i in 0..v.len() {
            let (a, bb) = (v[i], v[(i + 1) % v.len()]);
            *edges.entry((a.min(bb), a.max(bb))).or_insert(0) += if a < bb { 1 } else { 1 << 8 };
        }
        c.enclosed_volume += match v.len() {
            3 => face_flux_triangle(x(v[0]), x(v[1]), x(v[2])),
            _ => face_flux_bilinear([x(v[0]), x(v[1]), x(v[2]), x(v[3])]),
        } / 3.0;
    }
    c.boundary_edge_errors = edges.values().filter(|&&n| n != 1 + (1 << 8)).count();
    if c.boundary_edge_errors > 0 {
        c.problem(format!("{} boundary edges are not shared by exactly two facets in opposite directions", c.boundary_edge_errors));
    }
    let scale = c.enclosed_volume.abs().max(1e-300);
    c.volume_error = (c.volume - c.enclosed_volume - c.gap_volume).abs() / scale;
    let _ = DVec3::ZERO;
    c
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::hexdom::BoundaryFacet;

    fn cube() -> HexDomMesh {
        let nodes = [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0), (0, 0, 1), (1, 0, 1), (1, 1, 1), (0, 1, 1)]
            .iter()
            .map(|&(a, b, c)| DVec3::new(a as f64, b as f64, c as f64))
            .collect();
        let hex = [0u32, 1, 2, 3, 4, 5, 6, 7];
        let boundary = ElementKind::Hex
            .faces()
            .iter()
            .enumerate()
            .map(|(p, f)| BoundaryFacet { nodes: [hex[f[0]], hex[f[1]], hex[f[2]], hex[f[3]]], patch: p as u32 })
            .collect();
        HexDomMesh { nodes, place: vec![crate::tetmesh::NodePlace::Interior; 8], hexes: vec![hex], boundary, ..HexDomMesh::default() }
    }

    #[test]
    fn a_cube_is_valid_and_its_breakages_are_named() {
        let m = cube();
        let c = check(&m);
        assert!(c.ok(), "{}", c.summary());
        assert!((c.volume - 1.0).abs() < 1e-12);
        let mut open = m.clone();
        open.boundary.pop();
        let c = check(&open);
        assert!(!c.ok() && c.open_faces == 1 && c.boundary_edge_errors == 4, "{}", c.summary());
        let mut inverted = m.clone();
        inverted.hexes[0].swap(0, 4);
        assert_eq!(check(&inverted).inverted, 1);
    }

    #[test]
    fn a_quad_facing_two_tets_is_allowed_three_are_not() {
        // The cube with a pyramid-shaped cap of two tets on its top quad.
        let mut m = cube();
        m.nodes.push(DVec3::new(0.5, 0.5, 1.5));
        m.boundary.retain(|b| b.patch != 1);
        // Top quad 4 5 6 7 split along 4-6; tets above it (VTK order).
        m.tets = vec![[4, 5, 6, 8], [4, 6, 7, 8]];
        for t in [[4u32, 5, 8], [5, 6, 8], [6, 7, 8], [7, 4, 8]] {
            m.boundary.push(BoundaryFacet { nodes: [t[0], t[1], t[2], NONE], patch: 1 });
        }
        let c = check(&m);
        assert!(c.ok(), "{}", c.summary());
        assert_eq!(c.nonconforming_quads, 1);
        // The two tets as one pyramid make it conforming, with no gap.
        let mut p = m.clone();
        p.tets.clear();
        p.pyramids = vec![[4, 5, 6, 7, 8]];
        let c = check(&p);
        assert!(c.ok() && c.nonconforming_quads == 0, "{}", c.summary());
        assert!((c.volume - (1.0 + 0.5 / 3.0)).abs() < 1e-12);
    }
}
