//! Exact in-sphere / in-circle tests with a symbolic tie-break.
//!
//! Packed nodes form a near-cubic lattice, so five co-spherical points (the
//! corners of a lattice cube) are the normal case. A tie is broken by
//! simulation of simplicity on the lifting map: node `i` is lifted by an
//! infinitesimal that grows with its index, so the node of highest index
//! among the five is perturbed most and decides. The result is the Delaunay
//! triangulation of generically perturbed weights (a regular
//! triangulation), which exists and is unique: the tets inside a lattice
//! cube are always one of its 5- or 6-tet splits, and every front face that
//! asks the same question gets the same answer.
//!
//! Geometric reading of the rule for `insphere(a, b, c, d; e)` when the five
//! points are co-spherical: take the point of highest index. If it is `e`,
//! lifting `e` pushes it out of the sphere: outside. If it is, say, `a`,
//! lifting `a` tilts the lifted plane of `a, b, c, d` up on `a`'s side of the
//! plane `b c d`: `e` is inside when it lies on the same side of `bcd` as `a`
//! and outside when on the other side; when `e` is on that plane the next
//! point decides. `e` always decides at the latest, so the test never
//! returns zero.

use glam::DVec3;
use robust::{Coord, Coord3D};

fn c3(p: DVec3) -> Coord3D<f64> {
    Coord3D { x: p.x, y: p.y, z: p.z }
}

fn c2(p: [f64; 2]) -> Coord<f64> {
    Coord { x: p[0], y: p[1] }
}

fn sign(v: f64) -> i8 {
    (v > 0.0) as i8 - (v < 0.0) as i8
}

pub use crate::geometry::predicates::{orient2d, orient3d};

/// A point with the index that ranks it in the tie-break.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ranked<P> {
    pub p: P,
    pub id: u32,
}

/// +1 when `e` is inside the sphere through `t` (positively oriented:
/// `orient3d(t) > 0`), -1 when outside; ties broken symbolically (never 0).
pub fn insphere(t: [Ranked<DVec3>; 4], e: Ranked<DVec3>) -> i8 {
    let s = sign(robust::insphere(c3(t[0].p), c3(t[1].p), c3(t[2].p), c3(t[3].p), c3(e.p)));
    if s != 0 {
        return s;
    }
    let mut order = [0usize, 1, 2, 3, 4];
    let id = |k: usize| if k == 4 { e.id } else { t[k].id };
    order.sort_unstable_by_key(|&k| std::cmp::Reverse(id(k)));
    for k in order {
        if k == 4 {
            return -1;
        }
        let others: Vec<DVec3> = (0..4).filter(|&j| j != k).map(|j| t[j].p).collect();
        let side_e = orient3d(others[0], others[1], others[2], e.p);
        if side_e == 0 {
            continue;
        }
        let side_k = orient3d(others[0], others[1], others[2], t[k].p);
        return if side_k == side_e { 1 } else { -1 };
    }
    -1
}

/// +1 when `d` is inside the circle through the counter-clockwise triangle
/// `t`, -1 when outside; ties broken symbolically as [`insphere`].
pub fn incircle(t: [Ranked<[f64; 2]>; 3], d: Ranked<[f64; 2]>) -> i8 {
    let s = sign(robust::incircle(c2(t[0].p), c2(t[1].p), c2(t[2].p), c2(d.p)));
    if s != 0 {
        return s;
    }
    let mut order = [0usize, 1, 2, 3];
    let id = |k: usize| if k == 3 { d.id } else { t[k].id };
    order.sort_unstable_by_key(|&k| std::cmp::Reverse(id(k)));
    for k in order {
        if k == 3 {
            return -1;
        }
        let others: Vec<[f64; 2]> = (0..3).filter(|&j| j != k).map(|j| t[j].p).collect();
        let side_d = orient2d(others[0], others[1], d.p);
        if side_d == 0 {
            continue;
        }
        let side_k = orient2d(others[0], others[1], t[k].p);
        return if side_k == side_d { 1 } else { -1 };
    }
    -1
}

#[cfg(test)]
mod tests {
    use super::*;

    fn r(p: DVec3, id: u32) -> Ranked<DVec3> {
        Ranked { p, id }
    }

    #[test]
    fn strict_cases_follow_the_geometry() {
        let t = [
            r(DVec3::new(0.0, 0.0, 0.0), 0),
            r(DVec3::new(0.0, 1.0, 0.0), 1),
            r(DVec3::new(1.0, 0.0, 0.0), 2),
            r(DVec3::new(0.0, 0.0, 1.0), 3),
        ];
        assert!(orient3d(t[0].p, t[1].p, t[2].p, t[3].p) > 0);
        assert_eq!(insphere(t, r(DVec3::splat(0.3), 4)), 1);
        assert_eq!(insphere(t, r(DVec3::splat(3.0), 4)), -1);
    }

    /// The perturbed predicate must behave as a real perturbation: for the
    /// eight corners of a cube, every 4-subset that is a tet has a definite
    /// answer for the other corners, and the Delaunay tets found by brute
    /// force tile the cube (volumes add up to 1, 5 or 6 tets).
    #[test]
    fn cube_corners_split_into_five_or_six_tets() {
        for perm in [[0u32, 1, 2, 3, 4, 5, 6, 7], [7, 3, 5, 1, 6, 2, 4, 0], [2, 7, 0, 5, 3, 6, 1, 4]] {
            let pts: Vec<Ranked<DVec3>> = (0..8)
                .map(|i| {
                    let p = DVec3::new((i & 1) as f64, ((i >> 1) & 1) as f64, ((i >> 2) & 1) as f64);
                    r(p, perm[i])
                })
                .collect();
            let mut tets = 0;
            let mut volume = 0.0;
            for a in 0..8 {
                for b in a + 1..8 {
                    for c in b + 1..8 {
                        for d in c + 1..8 {
                            let mut t = [pts[a], pts[b], pts[c], pts[d]];
                            let o = orient3d(t[0].p, t[1].p, t[2].p, t[3].p);
                            if o == 0 {
                                continue;
                            }
                            if o < 0 {
                                t.swap(0, 1);
                            }
                            let empty = (0..8).filter(|&e| ![a, b, c, d].contains(&e)).all(|e| insphere(t, pts[e]) < 0);
                            if empty {
                                tets += 1;
                                volume += (t[1].p - t[0].p).cross(t[2].p - t[0].p).dot(t[3].p - t[0].p).abs() / 6.0;
                            }
                        }
                    }
                }
            }
            assert!(tets == 5 || tets == 6, "{tets} tets");
            assert!((volume - 1.0).abs() < 1e-12, "volume {volume}");
        }
    }

    #[test]
    fn square_corners_split_into_two_triangles() {
        for perm in [[0u32, 1, 2, 3], [3, 1, 0, 2], [1, 3, 2, 0]] {
            let pts: Vec<Ranked<[f64; 2]>> =
                [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]].iter().zip(perm).map(|(p, id)| Ranked { p: *p, id }).collect();
            let mut tris = 0;
            for a in 0..4 {
                for b in a + 1..4 {
                    for c in b + 1..4 {
                        let mut t = [pts[a], pts[b], pts[c]];
                        if orient2d(t[0].p, t[1].p, t[2].p) < 0 {
                            t.swap(0, 1);
                        }
                        let d = (0..4).find(|e| ![a, b, c].contains(e)).unwrap();
                        tris += (incircle(t, pts[d]) < 0) as usize;
                    }
                }
            }
            assert_eq!(tris, 2);
        }
    }
}
