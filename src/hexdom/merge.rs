//! Tets to hexes and prisms (paper Sections 8.2-8.5).
//!
//! Hex corners are labelled in VTK order (0-3 bottom, 4-7 above them); the
//! paper's `A..H` with its faces ABCD, ADHE, BAEF, CBFG, DCGH, FEHG is the
//! same cell with another labelling. Candidates are collected per tet in
//! parallel, deduplicated by node set (the best labelling kept), sorted by
//! minimum scaled Jacobian (ties by node ids, so the result is
//! deterministic) and created greedily under conditions 1 and 2.

use super::quality::{corner_jacobian, min_scaled_jacobian, ElementKind};
use super::{sorted, vtk_tet, BoundaryFacet, HexDomMesh, HexDomOptions, HexDomStats, NONE};
use crate::tetmesh::spatial::{FastMap, FastSet};
use crate::tetmesh::TetMesh;
use glam::DVec3;
use rayon::prelude::*;
use std::sync::atomic::{AtomicBool, Ordering};

/// Node adjacency of a tet set (compressed rows, sorted).
pub(crate) struct Graph {
    off: Vec<u32>,
    adj: Vec<u32>,
}

impl Graph {
    pub(crate) fn new(n: usize, tets: impl Iterator<Item = [u32; 4]>) -> Self {
        let mut pairs: Vec<(u32, u32)> = Vec::new();
        for t in tets {
            for i in 0..4 {
                for j in 0..4 {
                    if i != j {
                        pairs.push((t[i], t[j]));
                    }
                }
            }
        }
        pairs.par_sort_unstable();
        pairs.dedup();
        let mut off = vec![0u32; n + 1];
        for &(a, _) in &pairs {
            off[a as usize + 1] += 1;
        }
        for i in 0..n {
            off[i + 1] += off[i];
        }
        Self { off, adj: pairs.into_iter().map(|(_, b)| b).collect() }
    }

    pub(crate) fn of(&self, v: u32) -> &[u32] {
        &self.adj[self.off[v as usize] as usize..self.off[v as usize + 1] as usize]
    }

    fn connected(&self, a: u32, b: u32) -> bool {
        self.of(a).binary_search(&b).is_ok()
    }

    /// Nodes adjacent to both `a` and `b`, in order (a merge of the two
    /// sorted rows; no allocation, as it runs in the candidate search's
    /// innermost loops).
    fn common(&self, a: u32, b: u32) -> impl Iterator<Item = u32> + '_ {
        let (x, y) = (self.of(a), self.of(b));
        let (mut i, mut j) = (0, 0);
        std::iter::from_fn(move || {
            while i < x.len() && j < y.len() {
                match x[i].cmp(&y[j]) {
                    std::cmp::Ordering::Less => i += 1,
                    std::cmp::Ordering::Greater => j += 1,
                    std::cmp::Ordering::Equal => {
                        i += 1;
                        j += 1;
                        return Some(x[i - 1]);
                    }
                }
            }
            None
        })
    }
}

/// Tets at each node (compressed rows).
struct Incidence {
    off: Vec<u32>,
    tets: Vec<u32>,
}

impl Incidence {
    fn new(n: usize, tets: &[[u32; 4]]) -> Self {
        let mut off = vec![0u32; n + 1];
        for t in tets {
            for &v in t {
                off[v as usize + 1] += 1;
            }
        }
        for i in 0..n {
            off[i + 1] += off[i];
        }
        let mut fill = off.clone();
        let mut out = vec![0u32; off[n] as usize];
        for (k, t) in tets.iter().enumerate() {
            for &v in t {
                out[fill[v as usize] as usize] = k as u32;
                fill[v as usize] += 1;
            }
        }
        Self { off, tets: out }
    }

    fn of(&self, v: u32) -> &[u32] {
        &self.tets[self.off[v as usize] as usize..self.off[v as usize + 1] as usize]
    }
}

/// A node combination and the quality of the element it would make.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Combo<const N: usize> {
    pub quality: f64,
    pub nodes: [u32; N],
}

fn distinct(v: &[u32]) -> bool {
    (0..v.len()).all(|i| (i + 1..v.len()).all(|j| v[i] != v[j]))
}

/// Pattern 1 (Section 8.2): the tet's corner with the largest scaled
/// Jacobian becomes hex corner 0 and its three edges hex edges 0-1, 0-3,
/// 0-4; corners 5, 2, 7 are common neighbours of (1, 4), (1, 3), (3, 4) and
/// corner 6 a common neighbour of 5, 2 and 7. Corner Jacobians are checked
/// as soon as their neighbours are known.
fn pattern1(tet: [u32; 4], x: &[DVec3], g: &Graph, min_q: f64, out: &mut Vec<Combo<8>>) {
    let p = tet.map(|i| x[i as usize]);
    let corners = ElementKind::Tet.corners();
    let mut best = 0;
    let mut best_j = f64::NEG_INFINITY;
    for (k, c) in corners.iter().enumerate() {
        let j = corner_jacobian(p[c[0]], p[c[1]], p[c[2]], p[c[3]]);
        if j > best_j {
            best_j = j;
            best = k;
        }
    }
    if best_j <= min_q {
        return;
    }
    let c = corners[best];
    let (a, b, cc, d) = (tet[c[0]], tet[c[1]], tet[c[2]], tet[c[3]]);
    let j = |n: u32, m1: u32, m2: u32, m3: u32| corner_jacobian(x[n as usize], x[m1 as usize], x[m2 as usize], x[m3 as usize]);
    for p5 in g.common(b, d) {
        if [a, cc].contains(&p5) {
            continue;
        }
        for p2 in g.common(b, cc) {
            if [a, d, p5].contains(&p2) || j(b, p2, a, p5) <= min_q {
                continue;
            }
            for p7 in g.common(cc, d) {
                if [a, b, p5, p2].contains(&p7) || j(cc, a, p2, p7) <= min_q || j(d, p7, p5, a) <= min_q {
                    continue;
                }
                for p6 in g.common(p5, p2) {
                    if !g.connected(p6, p7) {
                        continue;
                    }
                    let h = [a, b, p2, cc, d, p5, p6, p7];
                    if !distinct(&h) {
                        continue;
                    }
                    let pts = h.map(|i| x[i as usize]);
                    let q = min_scaled_jacobian(ElementKind::Hex, &pts);
                    if q > min_q {
                        out.push(Combo { quality: q, nodes: h });
                    }
                }
            }
        }
    }
}

/// Pattern 2 (Section 8.2): the tet's longest edge b-d becomes the hex
/// diagonal 0-6 when exactly six tets share it; the ring of their other
/// nodes alternates between neighbours of 0 (1, 3, 4) and of 6 (2, 7, 5),
/// ring order 1, 2, 3, 7, 4, 5. Of the two alternations (and the ring's
/// direction) the best valid labelling is kept.
fn pattern2(tet: [u32; 4], x: &[DVec3], inc: &Incidence, tets: &[[u32; 4]], min_q: f64, out: &mut Vec<Combo<8>>) {
    let mut e = (0, 1);
    let mut longest = -1.0;
    for i in 0..4 {
        for k in i + 1..4 {
            let l = x[tet[i] as usize].distance_squared(x[tet[k] as usize]);
            if l > longest {
                longest = l;
                e = (i, k);
            }
        }
    }
    let (b, d) = (tet[e.0], tet[e.1]);
    let shell: Vec<[u32; 2]> = inc
        .of(b)
        .iter()
        .map(|&t| tets[t as usize])
        .filter(|t| t.contains(&d))
        .map(|t| {
            let mut o = [NONE; 2];
            let mut k = 0;
            for v in t {
                if v != b && v != d && k < 2 {
                    o[k] = v;
                    k += 1;
                }
            }
            o
        })
        .collect();
    if shell.len() != 6 {
        return;
    }
    let Some(ring) = ring_of(&shell) else { return };
    let mut best: Option<Combo<8>> = None;
    for offset in 0..2 {
        for dir in [1usize, 5] {
            let r = |i: usize| ring[(offset + dir * i) % 6];
            let h = [b, r(0), r(1), r(2), r(4), r(5), d, r(3)];
            let pts = h.map(|i| x[i as usize]);
            let q = min_scaled_jacobian(ElementKind::Hex, &pts);
            if q > min_q && best.is_none_or(|c| q > c.quality) {
                best = Some(Combo { quality: q, nodes: h });
            }
        }
    }
    out.extend(best);
}

/// The closed cycle formed by six edges, if they form one.
fn ring_of(edges: &[[u32; 2]]) -> Option<[u32; 6]> {
    let mut ring = [NONE; 6];
    ring[0] = edges[0][0];
    ring[1] = edges[0][1];
    let mut used = [false; 6];
    used[0] = true;
    for k in 2..6 {
        let last = ring[k - 1];
        let prev = ring[k - 2];
        let (i, next) = edges.iter().enumerate().find_map(|(i, e)| {
            if used[i] {
                return None;
            }
            if e[0] == last && e[1] != prev {
                Some((i, e[1]))
            } else if e[1] == last && e[0] != prev {
                Some((i, e[0]))
            } else {
                None
            }
        })?;
        used[i] = true;
        ring[k] = next;
    }
    // The last edge closes the cycle.
    let closes =
        edges.iter().enumerate().any(|(i, e)| !used[i] && ((e[0] == ring[5] && e[1] == ring[0]) || (e[1] == ring[5] && e[0] == ring[0])));
    (closes && distinct(&ring)).then_some(ring)
}

/// Prism candidates (Section 8.4): corner `I` of a tet with two of its
/// edges in one triangle of the prism and the third the edge to the other
/// triangle; the two missing corners are common neighbours. Prism (VTK)
/// corner 0 with neighbours (2, 1, 3): for each pivot and each of the three
/// rotations of its right-handed neighbours.
fn prism_candidates(tet: [u32; 4], x: &[DVec3], g: &Graph, min_q: f64, out: &mut Vec<Combo<6>>) {
    for c in ElementKind::Tet.corners() {
        let piv = tet[c[0]];
        let m = [tet[c[1]], tet[c[2]], tet[c[3]]];
        for rot in 0..3 {
            let (p2, p1, p3) = (m[rot], m[(rot + 1) % 3], m[(rot + 2) % 3]);
            for p4 in g.common(p1, p3) {
                if p4 == piv || p4 == p2 {
                    continue;
                }
                for p5 in g.common(p2, p3) {
                    if !g.connected(p4, p5) {
                        continue;
                    }
                    let w = [piv, p1, p2, p3, p4, p5];
                    if !distinct(&w) {
                        continue;
                    }
                    let q = min_scaled_jacobian(ElementKind::Prism, &w.map(|i| x[i as usize]));
                    if q > min_q {
                        out.push(Combo { quality: q, nodes: w });
                    }
                }
            }
        }
    }
}

/// Keeps the best labelling per node set, then sorts best first (ties by
/// nodes).
fn dedup_sort<const N: usize>(v: Vec<Combo<N>>) -> Vec<Combo<N>> {
    // Each combination's node set (sorted nodes) is computed once: keyed in
    // the comparator, the first sort sorted two node arrays per comparison
    // (measured: most of the conversion's candidate stage).
    let mut keyed: Vec<([u32; N], Combo<N>)> = v.into_par_iter().map(|c| (sorted(c.nodes), c)).collect();
    keyed.par_sort_unstable_by(|(ka, a), (kb, b)| ka.cmp(kb).then_with(|| best_first(a, b)));
    keyed.dedup_by(|(kb, _), (ka, _)| ka == kb);
    let mut v: Vec<Combo<N>> = keyed.into_iter().map(|(_, c)| c).collect();
    v.par_sort_unstable_by(best_first);
    v
}

/// Combinations whose tets are looked up in one parallel batch, a batch
/// ahead of the greedy pass ([`Builder::create_all`]).
const CREATE_CHUNK: usize = 1 << 13;

/// The tets on a combination's nodes, inline up to 15 (a hex is five or
/// six tets; more only where flat tets lie on its faces).
#[derive(Clone, Debug)]
enum TetsOn {
    Few(u8, [u32; 15]),
    Many(Vec<u32>),
}

impl Default for TetsOn {
    fn default() -> Self {
        TetsOn::Few(0, [0; 15])
    }
}

impl TetsOn {
    fn as_slice(&self) -> &[u32] {
        match self {
            TetsOn::Few(n, a) => &a[..*n as usize],
            TetsOn::Many(v) => v,
        }
    }

    fn push(&mut self, t: u32) {
        match self {
            TetsOn::Few(n, a) if (*n as usize) < a.len() => {
                a[*n as usize] = t;
                *n += 1;
            }
            TetsOn::Few(_, a) => {
                let mut v = a.to_vec();
                v.push(t);
                *self = TetsOn::Many(v);
            }
            TetsOn::Many(v) => v.push(t),
        }
    }
}

/// The tets being merged. The look-ahead scan reads `alive` while the
/// greedy pass clears it; a tet only ever goes from live to taken, so a
/// scan sees a superset of the tets live when its combination's turn comes.
struct TetSet {
    tets: Vec<[u32; 4]>,
    alive: Vec<AtomicBool>,
    inc: Incidence,
}

impl TetSet {
    fn new(n: usize, tets: Vec<[u32; 4]>) -> Self {
        Self { inc: Incidence::new(n, &tets), alive: tets.iter().map(|_| AtomicBool::new(true)).collect(), tets }
    }

    fn alive(&self, t: u32) -> bool {
        self.alive[t as usize].load(Ordering::Relaxed)
    }

    /// The tets still live, in order.
    fn live(&self) -> Vec<[u32; 4]> {
        self.tets.iter().enumerate().filter(|(k, _)| self.alive(*k as u32)).map(|(_, t)| *t).collect()
    }

    /// The live tets with all four nodes among `nodes`. A tet on four of
    /// the nodes has its first one (in `nodes` order) among the first
    /// n - 3, so only their incidences are scanned.
    fn tets_on(&self, nodes: &[u32]) -> TetsOn {
        let mut on = TetsOn::default();
        for &v in &nodes[..nodes.len() - 3] {
            for &t in self.inc.of(v) {
                if self.alive(t) && !on.as_slice().contains(&t) && self.tets[t as usize].iter().all(|w| nodes.contains(w)) {
                    on.push(t);
                }
            }
        }
        on
    }
}

/// The order combinations are tried in: best first, ties by nodes (a total
/// order, so the result is deterministic).
fn best_first<const N: usize>(a: &Combo<N>, b: &Combo<N>) -> std::cmp::Ordering {
    b.quality.total_cmp(&a.quality).then(a.nodes.cmp(&b.nodes))
}

/// The union of two [`dedup_sort`]ed lists, deduplicated and sorted the
/// same way (what `dedup_sort` of their concatenation gives) without
/// sorting the long list again: a node set in both keeps the entry that
/// comes first in [`best_first`] order, and the lists are merged.
fn union_sorted<const N: usize>(long: Vec<Combo<N>>, short: Vec<Combo<N>>) -> Vec<Combo<N>> {
    let short_at: FastMap<[u32; N], usize> = short.iter().enumerate().map(|(i, c)| (sorted(c.nodes), i)).collect();
    // For each entry of `long`: whether it loses to its twin in `short`,
    // and which entries of `short` lose to theirs in `long`.
    let twins: Vec<(usize, usize, bool)> = long
        .par_iter()
        .enumerate()
        .filter_map(|(i, c)| {
            let j = *short_at.get(&sorted(c.nodes))?;
            Some((i, j, best_first(c, &short[j]) == std::cmp::Ordering::Less))
        })
        .collect();
    let mut drop_long = vec![false; long.len()];
    let mut drop_short = vec![false; short.len()];
    for &(i, j, long_wins) in &twins {
        if long_wins {
            drop_short[j] = true;
        } else {
            drop_long[i] = true;
        }
    }
    let mut a = long.into_iter().zip(drop_long).filter(|(_, d)| !d).map(|(c, _)| c).peekable();
    let mut b = short.into_iter().zip(drop_short).filter(|(_, d)| !d).map(|(c, _)| c).peekable();
    let mut out = Vec::with_capacity(a.size_hint().0 + b.size_hint().0);
    loop {
        let take_a = match (a.peek(), b.peek()) {
            (Some(x), Some(y)) => best_first(x, y) != std::cmp::Ordering::Greater,
            (Some(_), None) => true,
            (None, Some(_)) => false,
            (None, None) => break,
        };
        out.extend(if take_a { a.next() } else { b.next() });
    }
    out
}

/// Why a combination was not made.
enum Reject {
    Condition1,
    Condition2,
}

/// The mesh being converted.
struct Builder {
    set: TetSet,
    faces: Faces,
}

/// The faces of the elements made so far (what conditions 1 and 2 read
/// besides the tets).
struct Faces {
    /// Patch of each boundary triangle (sorted key).
    boundary: FastMap<[u32; 3], u32>,
    /// Each node triple of a made quad, with that quad's sorted key.
    quad_triples: FastMap<[u32; 3], [u32; 4]>,
    /// Triangle faces of made prisms.
    prism_triangles: FastSet<[u32; 3]>,
    /// Boundary quads made (outward nodes, patch) and the boundary
    /// triangles they replace.
    boundary_quads: Vec<BoundaryFacet>,
    covered: FastSet<[u32; 3]>,
    /// Scratch for [`Faces::try_make`].
    once: Vec<([u32; 3], [u32; 3])>,
}

/// Same cyclic order (a rotation of each other).
fn same_cycle(t: [u32; 3], u: [u32; 3]) -> bool {
    t == u || t == [u[1], u[2], u[0]] || t == [u[2], u[0], u[1]]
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

impl Faces {
    /// Tries to merge the tets on `nodes` into one element of `kind`
    /// (conditions 1 and 2 of Sections 8.3 and 8.5).
    /// `on`: the tets on `nodes` that were live a little earlier
    /// ([`TetSet::tets_on`]).
    fn try_make(&mut self, set: &TetSet, kind: ElementKind, nodes: &[u32], on: &TetsOn) -> Result<Vec<[u32; 4]>, Reject> {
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
    fn faces_match(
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
