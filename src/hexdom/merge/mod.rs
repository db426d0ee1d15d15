//! Tets to hexes and prisms (paper Sections 8.2-8.5).
//!
//! Hex corners are labelled in VTK order (0-3 bottom, 4-7 above them); the
//! paper's `A..H` with its faces ABCD, ADHE, BAEF, CBFG, DCGH, FEHG is the
//! same cell with another labelling. Candidates are collected per tet in
//! parallel, deduplicated by node set (the best labelling kept), sorted by
//! minimum scaled Jacobian (ties by node ids, so the result is
//! deterministic) and created greedily under conditions 1 and 2.

mod adjacency;
mod candidates;
mod conditions;

use super::quality::{corner_jacobian, min_scaled_jacobian, ElementKind};
use super::{sorted, vtk_tet, BoundaryFacet, HexDomMesh, HexDomOptions, HexDomStats, NONE};
use crate::tetmesh::spatial::{FastMap, FastSet};
use crate::tetmesh::TetMesh;
use adjacency::*;
use candidates::*;
use conditions::*;
use glam::DVec3;
use rayon::prelude::*;
use std::sync::atomic::{AtomicBool, Ordering};

/// Combinations whose tets are looked up in one parallel batch, a batch
/// ahead of the greedy pass ([`Builder::create_all`]).
const CREATE_CHUNK: usize = 1 << 13;

/// The mesh being converted.
struct Builder {
    set: TetSet,
    faces: Faces,
}

/// What [`Builder::create_all`] made: the elements, the tets of each, and
/// the combinations discarded by condition 1 and by condition 2.
type Made<const N: usize> = (Vec<[u32; N]>, Vec<Vec<[u32; 4]>>, usize, usize);

impl Builder {
    /// Makes the elements of `combos`, best first, where conditions 1 and 2
    /// allow.
    ///
    /// The greedy pass is serial (each merge changes what later ones may
    /// take), and most of its time went to finding the tets on each
    /// combination's nodes, at random places in memory (the order is by
    /// quality). That lookup runs in parallel a chunk ahead of the pass,
    /// which then only drops the tets taken since: the same elements are
    /// made, in the same order.
    fn create_all<const N: usize>(&mut self, kind: ElementKind, combos: &[Combo<N>]) -> Made<N> {
        let (set, faces) = (&self.set, &mut self.faces);
        let (mut made, mut tets, mut c1, mut c2) = (Vec::new(), Vec::new(), 0, 0);
        let chunks: Vec<&[Combo<N>]> = combos.chunks(CREATE_CHUNK).collect();
        let scan = |c: &[Combo<N>]| -> Vec<TetsOn> { c.par_iter().map(|c| set.tets_on(&c.nodes)).collect() };
        let mut on = chunks.first().map(|c| scan(c)).unwrap_or_default();
        for (k, chunk) in chunks.iter().enumerate() {
            let (next, ()) = rayon::join(
                || chunks.get(k + 1).map(|c| scan(c)).unwrap_or_default(),
                || {
                    for (c, o) in chunk.iter().zip(&on) {
                        match faces.try_make(set, kind, &c.nodes, o) {
                            Ok(src) => {
                                made.push(c.nodes);
                                tets.push(src);
                            }
                            Err(Reject::Condition1) => c1 += 1,
                            Err(Reject::Condition2) => c2 += 1,
                        }
                    }
                },
            );
            on = next;
        }
        (made, tets, c1, c2)
    }
}

/// The tets each hex and prism was merged from (for undoing a merge).
#[derive(Clone, Debug, Default)]
pub struct Sources {
    pub hexes: Vec<Vec<[u32; 4]>>,
    pub prisms: Vec<Vec<[u32; 4]>>,
}

/// Sections 8.2-8.5 on a tet mesh.
pub fn merge(tm: &TetMesh, opts: &HexDomOptions) -> (HexDomMesh, Sources) {
    let mut sources = Sources::default();
    let x = &tm.nodes;
    let n = x.len();
    let tets: Vec<[u32; 4]> = tm.tets.iter().map(|t| vtk_tet(*t)).collect();
    let mut stats = HexDomStats::default();
    let mut b = Builder {
        set: TetSet::new(n, tets),
        faces: Faces {
            boundary: tm.boundary.iter().map(|f| (sorted(f.nodes), f.patch)).collect(),
            quad_triples: FastMap::default(),
            prism_triangles: FastSet::default(),
            boundary_quads: Vec::new(),
            covered: FastSet::default(),
            once: Vec::with_capacity(64),
        },
    };
    let mut hexes: Vec<[u32; 8]> = Vec::new();
    let mut prisms: Vec<[u32; 6]> = Vec::new();
    let t0 = std::time::Instant::now();
    if opts.hexes {
        let g = Graph::new(n, b.set.tets.iter().copied());
        let p1: Vec<Combo<8>> = b
            .set
            .tets
            .par_iter()
            .flat_map_iter(|t| {
                let mut v = Vec::new();
                pattern1(*t, x, &g, opts.min_quality, &mut v);
                v
            })
            .collect();
        let p2: Vec<Combo<8>> = b
            .set
            .tets
            .par_iter()
            .flat_map_iter(|t| {
                let mut v = Vec::new();
                pattern2(*t, x, &b.set.inc, &b.set.tets, opts.min_quality, &mut v);
                v
            })
            .collect();
        let p1 = dedup_sort(p1);
        let p2 = dedup_sort(p2);
        stats.hex_candidates_pattern1 = p1.len();
        stats.hex_candidates_pattern2 = p2.len();
        let all = union_sorted(p1, p2);
        stats.seconds_hex_candidates = t0.elapsed().as_secs_f64();
        let made = b.create_all(ElementKind::Hex, &all);
        (hexes, sources.hexes, stats.hex_rejected_condition1, stats.hex_rejected_condition2) = made;
    }
    stats.seconds_hexes = t0.elapsed().as_secs_f64();
    let t1 = std::time::Instant::now();
    if opts.prisms {
        let live = b.set.live();
        let g = Graph::new(n, live.iter().copied());
        let c: Vec<Combo<6>> = live
            .par_iter()
            .flat_map_iter(|t| {
                let mut v = Vec::new();
                prism_candidates(*t, x, &g, opts.min_quality, &mut v);
                v
            })
            .collect();
        let c = dedup_sort(c);
        stats.prism_candidates = c.len();
        let made = b.create_all(ElementKind::Prism, &c);
        (prisms, sources.prisms, stats.prism_rejected_condition1, stats.prism_rejected_condition2) = made;
    }
    stats.seconds_prisms = t1.elapsed().as_secs_f64();
    let mut boundary = b.faces.boundary_quads.clone();
    boundary.extend(
        tm.boundary
            .iter()
            .filter(|f| !b.faces.covered.contains(&sorted(f.nodes)))
            .map(|f| BoundaryFacet { nodes: [f.nodes[0], f.nodes[1], f.nodes[2], NONE], patch: f.patch }),
    );
    let tets = b.set.live();
    let mesh = HexDomMesh { nodes: x.clone(), place: tm.place.clone(), hexes, prisms, pyramids: Vec::new(), tets, boundary, stats };
    (mesh, sources)
}

/// Removes the elements of `kind` that own any of `quads` (with their
/// source lists), their tets into `freed`. Returns how many.
fn split_off<const N: usize>(
    kind: ElementKind,
    elems: &mut Vec<[u32; N]>,
    src: &mut Vec<Vec<[u32; 4]>>,
    quads: &FastSet<[u32; 4]>,
    freed: &mut Vec<[u32; 4]>,
) -> usize {
    let owns =
        |e: &[u32; N]| kind.faces().iter().filter(|f| f.len() == 4).any(|f| quads.contains(&sorted([e[f[0]], e[f[1]], e[f[2]], e[f[3]]])));
    let (mut keep, mut keep_src, mut n) = (Vec::new(), Vec::new(), 0);
    for (e, s) in elems.drain(..).zip(src.drain(..)) {
        if owns(&e) {
            freed.extend(s);
            n += 1;
        } else {
            keep.push(e);
            keep_src.push(s);
        }
    }
    *elems = keep;
    *src = keep_src;
    n
}

/// Splits the hexes and prisms that own any of `quads` (sorted keys) back
/// into the tets they were merged from; their boundary quads become the
/// tets' boundary triangles again. Returns how many were split.
pub fn revert(m: &mut HexDomMesh, src: &mut Sources, quads: &FastSet<[u32; 4]>) -> usize {
    let mut freed: Vec<[u32; 4]> = Vec::new();
    let n = split_off(ElementKind::Hex, &mut m.hexes, &mut src.hexes, quads, &mut freed)
        + split_off(ElementKind::Prism, &mut m.prisms, &mut src.prisms, quads, &mut freed);
    // Boundary quads made of freed tets' faces go back to triangles: the
    // split whose two triangles each bound one freed tet only (a flat tet
    // of the quad's four nodes, which a hex can be merged from, has the
    // faces of both splits; the other split's are shared with the tets
    // behind it).
    let mut faces: FastMap<[u32; 3], ([u32; 3], u32)> = FastMap::default();
    for t in &freed {
        for f in ElementKind::Tet.faces() {
            let tri = [t[f[0]], t[f[1]], t[f[2]]];
            faces.entry(sorted(tri)).or_insert((tri, 0)).1 += 1;
        }
    }
    let mut boundary = Vec::with_capacity(m.boundary.len());
    for b in m.boundary.drain(..) {
        if b.nodes[3] == NONE {
            boundary.push(b);
            continue;
        }
        let q = b.nodes;
        let splits = [[[q[0], q[1], q[2]], [q[0], q[2], q[3]]], [[q[1], q[2], q[3]], [q[1], q[3], q[0]]]];
        match splits.iter().find(|s| s.iter().all(|t| faces.get(&sorted(*t)).is_some_and(|f| f.1 == 1))) {
            Some(s) => {
                for t in s {
                    let tri = faces[&sorted(*t)].0;
                    boundary.push(BoundaryFacet { nodes: [tri[0], tri[1], tri[2], NONE], patch: b.patch });
                }
            }
            None => boundary.push(b),
        }
    }
    m.boundary = boundary;
    m.tets.extend(freed);
    n
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ring_of_six_edges() {
        let e = [[1, 2], [3, 4], [2, 3], [6, 1], [4, 5], [5, 6]];
        let r = ring_of(&e).expect("a cycle");
        assert_eq!(r[0], 1);
        assert!(distinct(&r));
        for k in 0..6 {
            let (a, b) = (r[k], r[(k + 1) % 6]);
            assert!(e.iter().any(|x| (x[0] == a && x[1] == b) || (x[0] == b && x[1] == a)));
        }
        assert!(ring_of(&[[1, 2], [2, 3], [3, 1], [4, 5], [5, 6], [6, 4]]).is_none());
    }

    /// Combinations on few nodes and few qualities, so that node sets and
    /// qualities repeat within and across the lists.
    fn combos(seed: u64, n: usize) -> Vec<Combo<4>> {
        let mut r = seed;
        let mut next = || {
            r = r.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (r >> 33) as u32
        };
        (0..n).map(|_| Combo { quality: (next() % 5) as f64 / 4.0, nodes: [next() % 5, next() % 5, next() % 5, next() % 5] }).collect()
    }

    #[test]
    fn union_of_sorted_lists_is_the_sort_of_their_concatenation() {
        for seed in 0..50 {
            let (a, b) = (combos(seed, 300), combos(seed + 1000, 40));
            let whole = dedup_sort(a.iter().chain(&b).copied().collect());
            assert_eq!(union_sorted(dedup_sort(a), dedup_sort(b)), whole, "seed {seed}");
        }
    }
}
