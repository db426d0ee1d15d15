//! The canonical form of a tet list: each tet turned (by an even
//! permutation, so its orientation holds) to start at its smallest node,
//! the next corner the smallest of the other three, and the list sorted by
//! the place of that first node on a Morton curve over the nodes, then by
//! the turned tet. The advancing front and the Delaunay kernel make the
//! same set of tets in different orders (and the kernel's order depends on
//! its thread count); the flips and everything after them walk the tets in
//! list order, so both put them in this form first and the mesh comes out
//! the same, bit for bit. The curve keeps tets that are near in space near
//! in memory whatever the order of the caller's node ids (the flips walk
//! rings of neighbours, which miss the cache on every step in an order by
//! node id).

use super::spatial::{inverse_permutation, morton_ranks};
use super::NONE;
use crate::geometry::Aabb;
use glam::DVec3;
use rayon::prelude::*;

/// The even permutation turning `t` into canonical form: corner `p[i]` of
/// `t` goes to position `i`.
fn turn(t: [u32; 4]) -> [usize; 4] {
    let first = (0..4).min_by_key(|&k| t[k]).unwrap_or(0);
    // The double transposition bringing `first` to the front.
    let p: [usize; 4] = match first {
        0 => [0, 1, 2, 3],
        1 => [1, 0, 3, 2],
        2 => [2, 3, 0, 1],
        _ => [3, 2, 1, 0],
    };
    // Then the rotation of the other three putting their smallest second.
    let second = (1..4).min_by_key(|&i| t[p[i]]).unwrap_or(1);
    match second {
        1 => p,
        2 => [p[0], p[2], p[3], p[1]],
        _ => [p[0], p[3], p[1], p[2]],
    }
}

/// Puts `tets` (on the nodes `x`) in canonical form, and `neighbours` with
/// them when given (empty: none kept), renumbered to the new positions.
pub fn canonical(tets: &mut Vec<[u32; 4]>, neighbours: &mut Vec<[u32; 4]>, x: &[DVec3]) {
    let with_nb = !neighbours.is_empty();
    debug_assert!(!with_nb || neighbours.len() == tets.len());
    let turned: Vec<[u32; 4]> = tets
        .par_iter()
        .map(|t| {
            let p = turn(*t);
            p.map(|k| t[k])
        })
        .collect();
    // Each node's place on the curve (nodes no tet uses included: the
    // place is a function of the node set).
    let place = morton_ranks(x, &Aabb::from_points(x.iter().copied()), None);
    // Sorted by the first node's place (with the list position, a plain
    // integer sort, in parallel), then each run of one first node by the
    // turned tet.
    let mut keyed: Vec<u64> = turned.par_iter().enumerate().map(|(i, t)| (place[t[0] as usize] as u64) << 32 | i as u64).collect();
    keyed.par_sort_unstable();
    let mut order: Vec<u32> = keyed.into_par_iter().map(|k| k as u32).collect();
    order.par_chunk_by_mut(|&a, &b| turned[a as usize][0] == turned[b as usize][0]).for_each(|bucket| {
        bucket.sort_unstable_by_key(|&i| turned[i as usize]);
    });
    if with_nb {
        // Each tet's new position.
        let index = inverse_permutation(&order);
        *neighbours = order
            .par_iter()
            .map(|&old| {
                let p = turn(tets[old as usize]);
                p.map(|k| {
                    let o = neighbours[old as usize][k];
                    if o == NONE {
                        NONE
                    } else {
                        index[o as usize]
                    }
                })
            })
            .collect();
    }
    *tets = order.par_iter().map(|&old| turned[old as usize]).collect();
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tetmesh::adjacency;

    #[test]
    fn every_even_turn_of_a_tet_has_one_form() {
        let t = [7u32, 3, 9, 5];
        let even = [[0, 1, 2, 3], [1, 0, 3, 2], [2, 3, 0, 1], [3, 2, 1, 0], [0, 2, 3, 1], [0, 3, 1, 2]];
        let mut forms = std::collections::BTreeSet::new();
        for a in even {
            for b in even {
                let u: [u32; 4] = b.map(|k| a.map(|j| t[j])[k]);
                let p = turn(u);
                forms.insert(p.map(|k| u[k]));
            }
        }
        assert_eq!(forms.len(), 1, "{forms:?}");
        assert_eq!(forms.into_iter().next(), Some([3, 5, 9, 7]));
    }

    #[test]
    fn neighbours_follow_their_tets() {
        let mut tets = vec![[4u32, 1, 2, 3], [0, 2, 1, 3], [5, 1, 3, 2], [1, 4, 2, 0]];
        let mut nb = adjacency(&tets);
        let x: Vec<DVec3> = (0..6).map(|i| DVec3::new(i as f64, (i * i % 5) as f64, (i % 2) as f64)).collect();
        canonical(&mut tets, &mut nb, &x);
        assert_eq!(nb, adjacency(&tets));
        assert_eq!(tets.len(), 4);
        // Sorted by the first node's place on the curve, then by the tet.
        let place = morton_ranks(&x, &Aabb::from_points(x.iter().copied()), None);
        assert!(tets.windows(2).all(|w| (place[w[0][0] as usize], w[0]) < (place[w[1][0] as usize], w[1])), "{tets:?}");
        assert!(tets.iter().all(|t| t[0] < t[1] && t[0] < t[2] && t[0] < t[3] && t[1] < t[2] && t[1] < t[3]));
    }
}
