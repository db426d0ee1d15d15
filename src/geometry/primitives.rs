//! Closest points on triangles and segments.

use glam::DVec3;

/// Which part of a triangle a closest point lies on.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TriRegion {
    /// The open face.
    Face,
    /// Local edge `k` (from corner `k` to corner `(k + 1) % 3`).
    Edge(u8),
    /// Corner `k`.
    Vertex(u8),
}

/// Closest point of a triangle to a query point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TriClosest {
    /// The closest point.
    pub point: DVec3,
    /// Barycentric coordinates of `point` with respect to the three corners.
    pub bary: DVec3,
    /// The feature of the triangle the point lies on.
    pub region: TriRegion,
}

/// Closest point on triangle `abc` to `p` (the Voronoi-region method of
/// Ericson, Real-Time Collision Detection, Section 5.1.5).
pub fn closest_on_triangle(p: DVec3, a: DVec3, b: DVec3, c: DVec3) -> TriClosest {
    let ab = b - a;
    let ac = c - a;
    let ap = p - a;
    let d1 = ab.dot(ap);
    let d2 = ac.dot(ap);
    if d1 <= 0.0 && d2 <= 0.0 {
        return vertex(a, 0);
    }
    let bp = p - b;
    let d3 = ab.dot(bp);
    let d4 = ac.dot(bp);
    if d3 >= 0.0 && d4 <= d3 {
        return vertex(b, 1);
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        let v = d1 / (d1 - d3);
        return TriClosest { point: a + ab * v, bary: DVec3::new(1.0 - v, v, 0.0), region: TriRegion::Edge(0) };
    }
    let cp = p - c;
    let d5 = ab.dot(cp);
    let d6 = ac.dot(cp);
    if d6 >= 0.0 && d5 <= d6 {
        return vertex(c, 2);
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        let w = d2 / (d2 - d6);
        return TriClosest { point: a + ac * w, bary: DVec3::new(1.0 - w, 0.0, w), region: TriRegion::Edge(2) };
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        let w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
        return TriClosest { point: b + (c - b) * w, bary: DVec3::new(0.0, 1.0 - w, w), region: TriRegion::Edge(1) };
    }
    let denom = 1.0 / (va + vb + vc);
    let v = vb * denom;
    let w = vc * denom;
    TriClosest { point: a + ab * v + ac * w, bary: DVec3::new(1.0 - v - w, v, w), region: TriRegion::Face }
}

fn vertex(p: DVec3, k: u8) -> TriClosest {
    let mut bary = DVec3::ZERO;
    bary[k as usize] = 1.0;
    TriClosest { point: p, bary, region: TriRegion::Vertex(k) }
}

/// Closest point on segment `ab` to `p`, with its parameter in `[0, 1]`.
pub fn closest_on_segment(p: DVec3, a: DVec3, b: DVec3) -> (DVec3, f64) {
    let ab = b - a;
    let len2 = ab.length_squared();
    if len2 == 0.0 {
        return (a, 0.0);
    }
    let t = ((p - a).dot(ab) / len2).clamp(0.0, 1.0);
    (a + ab * t, t)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn brute(p: DVec3, a: DVec3, b: DVec3, c: DVec3) -> f64 {
        let n = 400;
        let mut best = f64::INFINITY;
        for i in 0..=n {
            for j in 0..=(n - i) {
                let (u, v) = (i as f64 / n as f64, j as f64 / n as f64);
                let q = a + (b - a) * u + (c - a) * v;
                best = best.min(q.distance(p));
            }
        }
        best
    }

    #[test]
    fn triangle_closest_matches_sampling() {
        let (a, b, c) = (DVec3::new(0.0, 0.0, 0.0), DVec3::new(2.0, 0.0, 0.0), DVec3::new(0.5, 1.5, 0.0));
        let mut seed = 12345u64;
        let mut rnd = || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            ((seed >> 11) as f64 / (1u64 << 53) as f64) * 6.0 - 3.0
        };
        for _ in 0..200 {
            let p = DVec3::new(rnd(), rnd(), rnd() * 0.5);
            let r = closest_on_triangle(p, a, b, c);
            let d = r.point.distance(p);
            assert!(d <= brute(p, a, b, c) + 1e-9);
            assert!(d >= brute(p, a, b, c) - 0.02);
            let recon = a * r.bary.x + b * r.bary.y + c * r.bary.z;
            assert!(recon.distance(r.point) < 1e-12);
        }
    }

    #[test]
    fn regions_are_named() {
        let (a, b, c) = (DVec3::ZERO, DVec3::X, DVec3::Y);
        assert_eq!(closest_on_triangle(DVec3::new(-1.0, -1.0, 0.0), a, b, c).region, TriRegion::Vertex(0));
        assert_eq!(closest_on_triangle(DVec3::new(0.5, -1.0, 0.0), a, b, c).region, TriRegion::Edge(0));
        assert_eq!(closest_on_triangle(DVec3::new(1.0, 1.0, 0.0), a, b, c).region, TriRegion::Edge(1));
        assert_eq!(closest_on_triangle(DVec3::new(-1.0, 0.5, 0.0), a, b, c).region, TriRegion::Edge(2));
        assert_eq!(closest_on_triangle(DVec3::new(0.2, 0.2, 1.0), a, b, c).region, TriRegion::Face);
    }
}
