//! Delaunay conformity of the boundary triangulation.
//!
//! The advancing front of Section 7 takes, for each front face, the node
//! that makes an empty-circumsphere tet. If every boundary triangle is a
//! face of the Delaunay tetrahedralization of all the nodes, that rule
//! rebuilds exactly the Delaunay tets inside the domain and can never
//! stall (gift wrapping). A boundary triangle is such a face when some
//! sphere through its three corners holds no node. The spheres through a
//! triangle form a pencil, centres `c + t n` on the line through its
//! circumcentre `c` along its outward normal `n`, radius^2 = R^2 + t^2.
//! A node `p` at height `h = (p - c) . n` with power
//! `w = |p - c|^2 - R^2` lies inside the sphere of parameter `t` exactly
//! when `2 h t > w`, so a node on the inner side (`h < 0`) asks for
//! `t >= w / 2h` and one on the outer side for `t <= w / 2h`: the triangle
//! is conforming when the largest lower bound is at most the smallest
//! upper bound.
//!
//! Interior nodes closer to a boundary triangle than that would make the
//! front's Delaunay rule ask for a tet that crosses the boundary;
//! [`encroaching_nodes`] finds the fewest interior nodes whose removal makes
//! each triangle conforming (which the paper's population control would
//! allow: a node deleted where the nodes crowd), and counts the triangles
//! that boundary nodes alone spoil. The stage reports both
//! ([`super::TetStats::boundary_not_delaunay`]); on the whole test suite
//! (6 parts, 3 sizes, 2 fields) every boundary triangle conforms as packed,
//! so no node is removed; the front's stall recovery remains for inputs
//! where some do not.
//!
//! Floating point decides here, with a margin: a wrong decision costs a
//! node or leaves a rare stall to the front's recovery, never validity.

use super::spatial::NodeIndex;
use super::NodePlace;
use glam::DVec3;

/// Relative margin of the sphere tests.
const MARGIN: f64 = 1e-9;

/// What a boundary triangle needs to be a Delaunay face.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Conformity {
    /// Triangles conforming as they are.
    pub conforming: usize,
    /// Triangles conforming once interior nodes are removed.
    pub by_removal: usize,
    /// Triangles that boundary nodes alone keep from conforming.
    pub by_boundary: usize,
    /// The interior nodes to remove, ascending, without repeats.
    pub remove: Vec<u32>,
}

/// One constraint on the pencil parameter: the node is inside the sphere
/// for `t < bound` (`lower`, inner side) or for `t > bound` (upper).
#[derive(Clone, Copy, Debug)]
struct Bound {
    t: f64,
    lower: bool,
    interior: bool,
    node: u32,
}

/// The interior nodes to remove so that every triangle of `triangles`
/// (counter-clockwise from outside) is a Delaunay face of the remaining
/// nodes; triangles that boundary nodes alone spoil are counted.
pub fn encroaching_nodes(x: &[DVec3], place: &[NodePlace], size: &[f64], triangles: &[[u32; 3]]) -> Conformity {
    let index = NodeIndex::new(x);
    let mut out = Conformity::default();
    let mut remove = Vec::new();
    for tri in triangles {
        match triangle_needs(x, place, size, &index, *tri) {
            Need::Nothing => out.conforming += 1,
            Need::Remove(v) => {
                out.by_removal += 1;
                remove.extend(v);
            }
            Need::Boundary => out.by_boundary += 1,
        }
    }
    remove.sort_unstable();
    remove.dedup();
    out.remove = remove;
    out
}

enum Need {
    Nothing,
    Remove(Vec<u32>),
    Boundary,
}

fn triangle_needs(x: &[DVec3], place: &[NodePlace], size: &[f64], index: &NodeIndex, tri: [u32; 3]) -> Need {
    let [a, b, c] = tri.map(|i| x[i as usize]);
    let n = (b - a).cross(c - a);
    if n.length_squared() == 0.0 {
        return Need::Boundary;
    }
    let n = n.normalize();
    let cc = circumcentre(a, b, c);
    let r2 = cc.distance_squared(a);
    let h = tri.iter().map(|&i| size[i as usize]).fold(r2.sqrt(), f64::max);
    let scale = h * h;
    let mut gather = 2.5 * h;
    loop {
        let mut bounds = Vec::new();
        for q in index.within(cc, gather) {
            if tri.contains(&q) {
                continue;
            }
            let p = x[q as usize];
            let ht = (p - cc).dot(n);
            let w = p.distance_squared(cc) - r2;
            let interior = place[q as usize] == NodePlace::Interior;
            if ht.abs() <= MARGIN * h {
                // In the triangle's plane: inside every sphere of the
                // pencil iff inside the circumcircle.
                if w < -MARGIN * scale {
                    bounds.push(Bound { t: f64::INFINITY, lower: true, interior, node: q });
                }
                continue;
            }
            bounds.push(Bound { t: w / (2.0 * ht), lower: ht < 0.0, interior, node: q });
        }
        let (mut lo, mut hi) = (f64::NEG_INFINITY, f64::INFINITY);
        for bd in bounds.iter().filter(|bd| !bd.interior) {
            if bd.lower {
                lo = lo.max(bd.t);
            } else {
                hi = hi.min(bd.t);
            }
        }
        if lo > hi + MARGIN * h {
            return Need::Boundary;
        }
        // The t in [lo, hi] that leaves the fewest interior nodes inside
        // (ties: nearest 0, the smallest sphere).
        let inter: Vec<&Bound> = bounds.iter().filter(|bd| bd.interior).collect();
        // (lo may exceed hi by the margin.)
        let mut cands: Vec<f64> = vec![if lo <= hi { 0.0f64.clamp(lo, hi) } else { 0.5 * (lo + hi) }];
        for bd in &inter {
            if bd.t.is_finite() {
                for t in [bd.t + MARGIN * h, bd.t - MARGIN * h] {
                    if t >= lo && t <= hi {
                        cands.push(t);
                    }
                }
            }
        }
        let inside = |t: f64, bd: &Bound| if bd.lower { t < bd.t + MARGIN * h } else { t > bd.t - MARGIN * h };
        let mut best = (usize::MAX, f64::INFINITY, 0.0);
        for &t in &cands {
            let k = inter.iter().filter(|bd| inside(t, bd)).count();
            if k < best.0 || (k == best.0 && t.abs() < best.1) {
                best = (k, t.abs(), t);
            }
        }
        let t = best.2;
        // The chosen sphere must lie within the gathered ball.
        let reach = t.abs() + (r2 + t * t).sqrt();
        if reach > gather && gather < 40.0 * h {
            gather = reach * 1.05;
            continue;
        }
        if best.0 == 0 {
            return Need::Nothing;
        }
        return Need::Remove(inter.iter().filter(|bd| inside(t, bd)).map(|bd| bd.node).collect());
    }
}

/// Circumcentre of a triangle (in its plane).
fn circumcentre(a: DVec3, b: DVec3, c: DVec3) -> DVec3 {
    let (u, v) = (b - a, c - a);
    let w = u.cross(v);
    a + (v.length_squared() * w.cross(u) + u.length_squared() * v.cross(w)) / (2.0 * w.length_squared())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn circumcentre_is_equidistant() {
        let (a, b, c) = (DVec3::new(0.1, 0.0, 0.3), DVec3::new(1.0, 0.2, 0.0), DVec3::new(0.3, 0.9, 0.5));
        let o = circumcentre(a, b, c);
        assert!((o.distance(a) - o.distance(b)).abs() < 1e-12 && (o.distance(a) - o.distance(c)).abs() < 1e-12);
        assert!((o - a).dot((b - a).cross(c - a)).abs() < 1e-12);
    }

    #[test]
    fn a_node_just_under_a_triangle_is_named_and_a_deep_one_is_not() {
        let s = 3f64.sqrt() / 2.0;
        // Triangle in z = 0 facing +z (outside up); interior below; one
        // boundary node slightly above the plane (a reflex edge) bounds
        // the pencil from above.
        let x = vec![
            DVec3::new(0.0, 0.0, 0.0),
            DVec3::new(1.0, 0.0, 0.0),
            DVec3::new(0.5, s, 0.0),
            DVec3::new(0.5, -0.35, 0.1),
            DVec3::new(0.5, 0.3, -0.2),
            DVec3::new(0.5, 0.3, -0.9),
        ];
        let place = [vec![NodePlace::Face(0); 4], vec![NodePlace::Interior; 2]].concat();
        let size = vec![1.0; x.len()];
        let c = encroaching_nodes(&x, &place, &size, &[[0, 1, 2]]);
        assert_eq!((c.by_removal, c.remove.clone()), (1, vec![4]));
        // Without the upper bound any inner node can be left outside.
        let c = encroaching_nodes(&[&x[..3], &x[4..]].concat(), &[&place[..3], &place[4..]].concat(), &size[..5], &[[0, 1, 2]]);
        assert_eq!(c.conforming, 1);
        assert!(c.remove.is_empty());
    }
}
