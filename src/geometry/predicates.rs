//! Exact geometric predicates (Shewchuk's adaptive orient2d / orient3d via
//! the `robust` crate), returning signs, and the exact triangle-triangle
//! intersection test built on them.

use glam::DVec3;
use robust::{Coord, Coord3D};

fn c3(p: DVec3) -> Coord3D<f64> {
    Coord3D { x: p.x, y: p.y, z: p.z }
}

/// Sign of the orientation of `d` against the plane `abc`: +1, 0 or -1
/// (exact). Positive when `d` is below the plane, with `abc` counter-clockwise
/// seen from above (Shewchuk's convention).
pub fn orient3d(a: DVec3, b: DVec3, c: DVec3, d: DVec3) -> i8 {
    // Four points with one coordinate in common lie in an axis-aligned
    // plane: the determinant has a zero column, so it is exactly 0. Parts
    // are full of such planes, and there the adaptive arithmetic below
    // would work through every expansion to find the zero.
    let equal = (a.cmpeq(b) & a.cmpeq(c) & a.cmpeq(d)).bitmask();
    if equal != 0 {
        return 0;
    }
    let v = robust::orient3d(c3(a), c3(b), c3(c), c3(d));
    (v > 0.0) as i8 - (v < 0.0) as i8
}

/// Sign of the 2D orientation of `c` against the line `ab` (exact):
/// positive when `c` is left of `a -> b`.
pub fn orient2d(a: [f64; 2], b: [f64; 2], c: [f64; 2]) -> i8 {
    let v = robust::orient2d(Coord { x: a[0], y: a[1] }, Coord { x: b[0], y: b[1] }, Coord { x: c[0], y: c[1] });
    (v > 0.0) as i8 - (v < 0.0) as i8
}

fn same_side(s: [i8; 3]) -> bool {
    (s[0] > 0 && s[1] > 0 && s[2] > 0) || (s[0] < 0 && s[1] < 0 && s[2] < 0)
}

/// True when segment `pq` meets triangle `t` (touching counts), for a
/// segment not lying in the triangle's plane.
fn segment_meets_triangle(p: DVec3, q: DVec3, t: &[DVec3; 3]) -> bool {
    let s1 = orient3d(t[0], t[1], t[2], p);
    let s2 = orient3d(t[0], t[1], t[2], q);
    if s1 == s2 {
        return false; // same side, or both in the plane (handled in 2D)
    }
    let o = [orient3d(p, q, t[0], t[1]), orient3d(p, q, t[1], t[2]), orient3d(p, q, t[2], t[0])];
    (o[0] >= 0 && o[1] >= 0 && o[2] >= 0) || (o[0] <= 0 && o[1] <= 0 && o[2] <= 0)
}

/// The two coordinates kept when projecting the plane of `t` to 2D (drops
/// the axis of the largest normal component, so the projection is 1-to-1).
fn projector(t: &[DVec3; 3]) -> impl Fn(DVec3) -> [f64; 2] {
    let n = (t[1] - t[0]).cross(t[2] - t[0]).abs();
    let drop = if n.x >= n.y && n.x >= n.z {
        0
    } else if n.y >= n.z {
        1
    } else {
        2
    };
    move |p: DVec3| match drop {
        0 => [p.y, p.z],
        1 => [p.z, p.x],
        _ => [p.x, p.y],
    }
}

/// True when 2D segments `ab` and `cd` meet (touching counts; collinear
/// overlap included).
pub fn segments_meet_2d(a: [f64; 2], b: [f64; 2], c: [f64; 2], d: [f64; 2]) -> bool {
    let (d1, d2) = (orient2d(a, b, c), orient2d(a, b, d));
    let (d3, d4) = (orient2d(c, d, a), orient2d(c, d, b));
    if d1 != 0 && d1 == d2 || d3 != 0 && d3 == d4 {
        return false;
    }
    if d1 == 0 && d2 == 0 {
        // Collinear: overlap of the projections on the longer axis.
        let axis = if (a[0] - b[0]).abs() >= (a[1] - b[1]).abs() { 0 } else { 1 };
        let (lo1, hi1) = (a[axis].min(b[axis]), a[axis].max(b[axis]));
        let (lo2, hi2) = (c[axis].min(d[axis]), c[axis].max(d[axis]));
        return lo1 <= hi2 && lo2 <= hi1;
    }
    true
}

fn point_in_triangle_2d(p: [f64; 2], t: [[f64; 2]; 3]) -> bool {
    let o = [orient2d(t[0], t[1], p), orient2d(t[1], t[2], p), orient2d(t[2], t[0], p)];
    (o[0] >= 0 && o[1] >= 0 && o[2] >= 0) || (o[0] <= 0 && o[1] <= 0 && o[2] <= 0)
}

/// True when two coplanar triangles overlap (touching counts).
fn coplanar_overlap(a: &[DVec3; 3], b: &[DVec3; 3]) -> bool {
    let proj = projector(a);
    let pa = a.map(&proj);
    let pb = b.map(&proj);
    for i in 0..3 {
        for j in 0..3 {
            if segments_meet_2d(pa[i], pa[(i + 1) % 3], pb[j], pb[(j + 1) % 3]) {
                return true;
            }
        }
    }
    point_in_triangle_2d(pa[0], pb) || point_in_triangle_2d(pb[0], pa)
}

/// Exact test whether two triangles that share no vertex intersect (any
/// contact counts).
pub fn triangles_intersect(a: &[DVec3; 3], b: &[DVec3; 3]) -> bool {
    let sb = b.map(|p| orient3d(a[0], a[1], a[2], p));
    if same_side(sb) {
        return false;
    }
    let sa = a.map(|p| orient3d(b[0], b[1], b[2], p));
    if same_side(sa) {
        return false;
    }
    if sb == [0, 0, 0] {
        return coplanar_overlap(a, b);
    }
    for i in 0..3 {
        if segment_meets_triangle(a[i], a[(i + 1) % 3], b) || segment_meets_triangle(b[i], b[(i + 1) % 3], a) {
            return true;
        }
    }
    // An edge lying in the other's plane (the other triangle crossing it).
    for (t, u, s) in [(a, b, sa), (b, a, sb)] {
        for i in 0..3 {
            if s[i] == 0 && s[(i + 1) % 3] == 0 {
                let proj = projector(u);
                let (p, q) = (proj(t[i]), proj(t[(i + 1) % 3]));
                let pu = u.map(&proj);
                if (0..3).any(|j| segments_meet_2d(p, q, pu[j], pu[(j + 1) % 3])) || point_in_triangle_2d(p, pu) {
                    return true;
                }
            }
        }
    }
    false
}

/// Exact test whether two triangles sharing exactly the vertex `a[ka] ==
/// b[kb]` meet anywhere else. Non-coplanar pairs only: coplanar fold-overs
/// around a shared vertex are not detected.
pub fn triangles_cross_at_vertex(a: &[DVec3; 3], ka: usize, b: &[DVec3; 3], kb: usize) -> bool {
    let sb = b.map(|p| orient3d(a[0], a[1], a[2], p));
    if sb == [0, 0, 0] {
        return false;
    }
    let opp_a = (a[(ka + 1) % 3], a[(ka + 2) % 3]);
    let opp_b = (b[(kb + 1) % 3], b[(kb + 2) % 3]);
    segment_meets_triangle(opp_a.0, opp_a.1, b) || segment_meets_triangle(opp_b.0, opp_b.1, a)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn t(p: [[f64; 3]; 3]) -> [DVec3; 3] {
        p.map(DVec3::from_array)
    }

    #[test]
    fn crossing_touching_and_separate_triangles() {
        let a = t([[0.0, 0.0, 0.0], [2.0, 0.0, 0.0], [0.0, 2.0, 0.0]]);
        let crossing = t([[0.5, 0.5, -1.0], [0.5, 0.5, 1.0], [3.0, 3.0, 0.5]]);
        let apart = t([[0.5, 0.5, 0.1], [1.0, 0.5, 1.0], [0.5, 1.0, 1.0]]);
        let touching = t([[0.5, 0.5, 0.0], [1.0, 0.5, 1.0], [0.5, 1.0, 1.0]]);
        let coplanar_overlap = t([[0.5, 0.5, 0.0], [3.0, 0.5, 0.0], [0.5, 3.0, 0.0]]);
        let coplanar_apart = t([[3.0, 3.0, 0.0], [4.0, 3.0, 0.0], [3.0, 4.0, 0.0]]);
        assert!(triangles_intersect(&a, &crossing));
        assert!(!triangles_intersect(&a, &apart));
        assert!(triangles_intersect(&a, &touching));
        assert!(triangles_intersect(&a, &coplanar_overlap));
        assert!(!triangles_intersect(&a, &coplanar_apart));
        // Sharing vertex 0: a fan neighbour does not cross, a flap through the face does.
        let fan = t([[0.0, 0.0, 0.0], [-1.0, 1.0, 0.5], [-1.0, -1.0, 1.0]]);
        assert!(!triangles_cross_at_vertex(&a, 0, &fan, 0));
        let through = t([[0.0, 0.0, 0.0], [1.0, 1.0, -1.0], [1.0, 0.2, 1.0]]);
        assert!(triangles_cross_at_vertex(&a, 0, &through, 0));
    }
}
