//! Hex and prism candidates (paper Sections 8.2-8.4): Pattern 1 (a corner
//! and its three edges), Pattern 2 (an edge with a shell of six tets), and
//! the prisms, collected per tet in parallel, deduplicated by node set and
//! sorted best first (minimum scaled Jacobian, ties by node ids).

use super::*;

/// A node combination and the quality of the element it would make.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Combo<const N: usize> {
    pub quality: f64,
    pub nodes: [u32; N],
}

pub(super) fn distinct(v: &[u32]) -> bool {
    (0..v.len()).all(|i| (i + 1..v.len()).all(|j| v[i] != v[j]))
}

/// Pattern 1 (Section 8.2): the tet's corner with the largest scaled
/// Jacobian becomes hex corner 0 and its three edges hex edges 0-1, 0-3,
/// 0-4; corners 5, 2, 7 are common neighbours of (1, 4), (1, 3), (3, 4) and
/// corner 6 a common neighbour of 5, 2 and 7. Corner Jacobians are checked
/// as soon as their neighbours are known.
pub(super) fn pattern1(tet: [u32; 4], x: &[DVec3], g: &Graph, min_q: f64, out: &mut Vec<Combo<8>>) {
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
    // The common-neighbour rows, merged once each rather than once per
    // enclosing loop turn (the same nodes in the same order).
    let (mut c5, mut c2, mut c7, mut c6) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    c5.extend(g.common(b, d));
    c2.extend(g.common(b, cc));
    c7.extend(g.common(cc, d));
    for &p5 in &c5 {
        if [a, cc].contains(&p5) {
            continue;
        }
        for &p2 in &c2 {
            if [a, d, p5].contains(&p2) || j(b, p2, a, p5) <= min_q {
                continue;
            }
            c6.clear();
            c6.extend(g.common(p5, p2));
            for &p7 in &c7 {
                if [a, b, p5, p2].contains(&p7) || j(cc, a, p2, p7) <= min_q || j(d, p7, p5, a) <= min_q {
                    continue;
                }
                for &p6 in &c6 {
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
pub(super) fn pattern2(tet: [u32; 4], x: &[DVec3], inc: &Incidence, tets: &[[u32; 4]], min_q: f64, out: &mut Vec<Combo<8>>) {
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
pub(super) fn ring_of(edges: &[[u32; 2]]) -> Option<[u32; 6]> {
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
pub(super) fn prism_candidates(tet: [u32; 4], x: &[DVec3], g: &Graph, min_q: f64, out: &mut Vec<Combo<6>>) {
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
pub(super) fn dedup_sort<const N: usize>(v: Vec<Combo<N>>) -> Vec<Combo<N>> {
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

/// The order combinations are tried in: best first, ties by nodes (a total
/// order, so the result is deterministic).
pub(super) fn best_first<const N: usize>(a: &Combo<N>, b: &Combo<N>) -> std::cmp::Ordering {
    b.quality.total_cmp(&a.quality).then(a.nodes.cmp(&b.nodes))
}

/// The union of two [`dedup_sort`]ed lists, deduplicated and sorted the
/// same way (what `dedup_sort` of their concatenation gives) without
/// sorting the long list again: a node set in both keeps the entry that
/// comes first in [`best_first`] order, and the lists are merged.
pub(super) fn union_sorted<const N: usize>(long: Vec<Combo<N>>, short: Vec<Combo<N>>) -> Vec<Combo<N>> {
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
