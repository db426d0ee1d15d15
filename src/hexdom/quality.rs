//! Scaled Jacobian (paper Section 8.1) of hexes, prisms, pyramids and tets.
//!
//! At a corner `n` with edge neighbours `m1, m2, m3` (ordered so that the
//! value is positive for a valid element),
//! `J(n) = (m1 - n) . (m2 - n) x (m3 - n) / (|m1 - n| |m2 - n| |m3 - n|)`;
//! the element's quality is the minimum over its corners. Raw maxima, as
//! the paper states: 1 for a cube, sin 60 deg = 0.866 for a right prism on
//! an equilateral triangle, 1/sqrt 2 = 0.707 for a regular tet (and for a
//! pyramid with equilateral sides). [`ScaledJacobian::normalised`] divides
//! by those maxima, as Verdict does, so every type peaks at 1. The paper's
//! tables and histograms (and ours: the report, the SVG plots, the summary)
//! use the raw values; the JSON report carries both.
//!
//! Node orders are VTK's: hex 0-3 bottom (counter-clockwise seen from the
//! top), 4-7 above them; wedge 0-2 with the right-hand normal pointing away
//! from 3-5; pyramid 0-3 base with the normal towards the apex 4; tet with
//! (1 - 0) x (2 - 0) . (3 - 0) > 0.

use glam::DVec3;
use serde::Serialize;

/// Element types of a hex-dominant mesh.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum ElementKind {
    Hex,
    Prism,
    Pyramid,
    Tet,
}

impl ElementKind {
    /// Nodes per element.
    pub fn nodes(self) -> usize {
        match self {
            ElementKind::Hex => 8,
            ElementKind::Prism => 6,
            ElementKind::Pyramid => 5,
            ElementKind::Tet => 4,
        }
    }

    /// The largest raw minimum scaled Jacobian (Section 8.1).
    pub fn ideal(self) -> f64 {
        match self {
            ElementKind::Hex => 1.0,
            ElementKind::Prism => 0.75f64.sqrt(),
            ElementKind::Pyramid | ElementKind::Tet => std::f64::consts::FRAC_1_SQRT_2,
        }
    }

    /// The corners with their edge neighbours, right-handed for a valid
    /// element (VTK order).
    pub fn corners(self) -> &'static [[usize; 4]] {
        match self {
            ElementKind::Hex => &HEX_CORNERS,
            ElementKind::Prism => &PRISM_CORNERS,
            ElementKind::Pyramid => &PYRAMID_CORNERS,
            ElementKind::Tet => &TET_CORNERS,
        }
    }

    /// Faces, each seen counter-clockwise from outside (VTK order).
    pub fn faces(self) -> &'static [&'static [usize]] {
        match self {
            ElementKind::Hex => &[&[0, 3, 2, 1], &[4, 5, 6, 7], &[0, 1, 5, 4], &[1, 2, 6, 5], &[2, 3, 7, 6], &[3, 0, 4, 7]],
            ElementKind::Prism => &[&[0, 1, 2], &[3, 5, 4], &[0, 3, 4, 1], &[1, 4, 5, 2], &[2, 5, 3, 0]],
            ElementKind::Pyramid => &[&[0, 3, 2, 1], &[0, 1, 4], &[1, 2, 4], &[2, 3, 4], &[3, 0, 4]],
            ElementKind::Tet => &[&[0, 2, 1], &[0, 1, 3], &[1, 2, 3], &[2, 0, 3]],
        }
    }

    /// Lower-case name.
    pub fn name(self) -> &'static str {
        match self {
            ElementKind::Hex => "hex",
            ElementKind::Prism => "prism",
            ElementKind::Pyramid => "pyramid",
            ElementKind::Tet => "tet",
        }
    }
}

/// Hex corners: 0 (1, 3, 4), ..., top corners looking down.
const HEX_CORNERS: [[usize; 4]; 8] =
    [[0, 1, 3, 4], [1, 2, 0, 5], [2, 3, 1, 6], [3, 0, 2, 7], [4, 7, 5, 0], [5, 4, 6, 1], [6, 5, 7, 2], [7, 6, 4, 3]];

const PRISM_CORNERS: [[usize; 4]; 6] = [[0, 2, 1, 3], [1, 0, 2, 4], [2, 1, 0, 5], [3, 4, 5, 0], [4, 5, 3, 1], [5, 3, 4, 2]];

/// Base corners with their two base neighbours and the apex; the apex with
/// each three consecutive base corners.
const PYRAMID_CORNERS: [[usize; 4]; 8] =
    [[0, 1, 3, 4], [1, 2, 0, 4], [2, 3, 1, 4], [3, 0, 2, 4], [4, 1, 0, 2], [4, 2, 1, 3], [4, 3, 2, 0], [4, 0, 3, 1]];

const TET_CORNERS: [[usize; 4]; 4] = [[0, 1, 2, 3], [1, 0, 3, 2], [2, 0, 1, 3], [3, 0, 2, 1]];

/// The scaled Jacobian at corner `n` with neighbours `m1, m2, m3`.
pub fn corner_jacobian(n: DVec3, m1: DVec3, m2: DVec3, m3: DVec3) -> f64 {
    let (a, b, c) = (m1 - n, m2 - n, m3 - n);
    let l = a.length() * b.length() * c.length();
    if l == 0.0 {
        return -1.0;
    }
    a.dot(b.cross(c)) / l
}

/// Minimum scaled Jacobian of an element (raw, Section 8.1).
pub fn min_scaled_jacobian(kind: ElementKind, p: &[DVec3]) -> f64 {
    kind.corners().iter().map(|c| corner_jacobian(p[c[0]], p[c[1]], p[c[2]], p[c[3]])).fold(f64::INFINITY, f64::min)
}

/// Both forms of an element's quality.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct ScaledJacobian {
    /// As the paper defines it (maxima 1 / 0.866 / 0.707).
    pub raw: f64,
    /// Divided by the type's maximum (Verdict's convention).
    pub normalised: f64,
}

impl ScaledJacobian {
    pub fn of(kind: ElementKind, p: &[DVec3]) -> Self {
        let raw = min_scaled_jacobian(kind, p);
        Self { raw, normalised: raw / kind.ideal() }
    }
}

/// Volume enclosed by an element's faces, quads taken as bilinear patches
/// (exact for trilinear hexes and linear prisms/pyramids; adjacent elements
/// sharing a face get complementary contributions, so a conforming mesh's
/// volumes add up to the volume its boundary encloses).
pub fn element_volume(kind: ElementKind, p: &[DVec3]) -> f64 {
    let mut v = 0.0;
    for f in kind.faces() {
        v += match f.len() {
            3 => face_flux_triangle(p[f[0]], p[f[1]], p[f[2]]),
            _ => face_flux_bilinear([p[f[0]], p[f[1]], p[f[2]], p[f[3]]]),
        };
    }
    v / 3.0
}

/// `integral of x . n dA` over a triangle (counter-clockwise normal).
pub fn face_flux_triangle(a: DVec3, b: DVec3, c: DVec3) -> f64 {
    a.dot(b.cross(c)) / 2.0
}

/// `integral of x . n dA` over the bilinear patch through `q` (in order),
/// by 2 x 2 Gauss points (exact: the integrand has degree 2 in each
/// parameter).
pub fn face_flux_bilinear(q: [DVec3; 4]) -> f64 {
    let g = [0.5 - 0.5 / 3f64.sqrt(), 0.5 + 0.5 / 3f64.sqrt()];
    let mut s = 0.0;
    for &u in &g {
        for &v in &g {
            let x = q[0] * ((1.0 - u) * (1.0 - v)) + q[1] * (u * (1.0 - v)) + q[2] * (u * v) + q[3] * ((1.0 - u) * v);
            let xu = (q[1] - q[0]) * (1.0 - v) + (q[2] - q[3]) * v;
            let xv = (q[3] - q[0]) * (1.0 - u) + (q[2] - q[1]) * u;
            s += x.dot(xu.cross(xv));
        }
    }
    s / 4.0
}

/// Histogram of minimum scaled Jacobians in bins of 0.1 over [-1, 1] (the
/// paper's Figures 18-21 show the positive half).
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct JacobianHistogram {
    /// Lower edges of the bins.
    pub edges: Vec<f64>,
    pub counts: Vec<usize>,
    pub min: f64,
    pub mean: f64,
    pub count: usize,
}

impl JacobianHistogram {
    pub fn new(values: impl IntoIterator<Item = f64>) -> Self {
        let edges: Vec<f64> = (0..20).map(|i| -1.0 + 0.1 * i as f64).collect();
        let mut counts = vec![0; 20];
        let (mut min, mut sum, mut n) = (f64::INFINITY, 0.0, 0usize);
        for v in values {
            let b = (((v + 1.0) / 0.1).floor() as i64).clamp(0, 19) as usize;
            counts[b] += 1;
            min = min.min(v);
            sum += v;
            n += 1;
        }
        Self { edges, counts, min: if n > 0 { min } else { 0.0 }, mean: if n > 0 { sum / n as f64 } else { 0.0 }, count: n }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn unit_hex() -> Vec<DVec3> {
        [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0), (0, 0, 1), (1, 0, 1), (1, 1, 1), (0, 1, 1)]
            .iter()
            .map(|&(x, y, z)| DVec3::new(x as f64, y as f64, z as f64))
            .collect()
    }

    #[test]
    fn ideal_shapes_reach_the_papers_maxima() {
        assert!((min_scaled_jacobian(ElementKind::Hex, &unit_hex()) - 1.0).abs() < 1e-12);
        let s = 0.75f64.sqrt();
        let prism = [
            DVec3::new(0.0, 0.0, 0.0),
            DVec3::new(0.5, s, 0.0),
            DVec3::new(1.0, 0.0, 0.0),
            DVec3::new(0.0, 0.0, 1.0),
            DVec3::new(0.5, s, 1.0),
            DVec3::new(1.0, 0.0, 1.0),
        ];
        assert!((min_scaled_jacobian(ElementKind::Prism, &prism) - s).abs() < 1e-12);
        let tet = [DVec3::new(1.0, 1.0, 1.0), DVec3::new(1.0, -1.0, -1.0), DVec3::new(-1.0, 1.0, -1.0), DVec3::new(-1.0, -1.0, 1.0)];
        let t = if (tet[1] - tet[0]).cross(tet[2] - tet[0]).dot(tet[3] - tet[0]) > 0.0 { tet } else { [tet[1], tet[0], tet[2], tet[3]] };
        assert!((min_scaled_jacobian(ElementKind::Tet, &t) - std::f64::consts::FRAC_1_SQRT_2).abs() < 1e-12);
        let h = std::f64::consts::FRAC_1_SQRT_2;
        let pyr = [
            DVec3::new(0.0, 0.0, 0.0),
            DVec3::new(1.0, 0.0, 0.0),
            DVec3::new(1.0, 1.0, 0.0),
            DVec3::new(0.0, 1.0, 0.0),
            DVec3::new(0.5, 0.5, h),
        ];
        let j = min_scaled_jacobian(ElementKind::Pyramid, &pyr);
        assert!(j > 0.0 && (j - std::f64::consts::FRAC_1_SQRT_2).abs() < 1e-12, "{j}");
    }

    #[test]
    fn inverted_and_volumes() {
        let mut h = unit_hex();
        assert!((element_volume(ElementKind::Hex, &h) - 1.0).abs() < 1e-12);
        h.swap(4, 6);
        assert!(min_scaled_jacobian(ElementKind::Hex, &h) < 0.0);
        // A twisted (non-planar top) hex: volume by trilinear Gauss
        // integration of det J agrees with the bilinear-face flux.
        let mut h = unit_hex();
        h[6] += DVec3::new(0.2, -0.1, 0.3);
        // Trilinear map x(a, b, c); det J integrated by 2 x 2 x 2 Gauss
        // points (exact for a trilinear hex).
        let x = |a: f64, b: f64, c: f64| {
            let w = [
                (1.0 - a) * (1.0 - b) * (1.0 - c),
                a * (1.0 - b) * (1.0 - c),
                a * b * (1.0 - c),
                (1.0 - a) * b * (1.0 - c),
                (1.0 - a) * (1.0 - b) * c,
                a * (1.0 - b) * c,
                a * b * c,
                (1.0 - a) * b * c,
            ];
            (0..8).map(|i| h[i] * w[i]).sum::<DVec3>()
        };
        let g = [0.5 - 0.5 / 3f64.sqrt(), 0.5 + 0.5 / 3f64.sqrt()];
        let e = 1e-5;
        let mut v = 0.0;
        for &a in &g {
            for &b in &g {
                for &c in &g {
                    // Central differences are exact: x is linear in each
                    // parameter.
                    let xa = (x(a + e, b, c) - x(a - e, b, c)) / (2.0 * e);
                    let xb = (x(a, b + e, c) - x(a, b - e, c)) / (2.0 * e);
                    let xc = (x(a, b, c + e) - x(a, b, c - e)) / (2.0 * e);
                    v += xa.dot(xb.cross(xc)) / 8.0;
                }
            }
        }
        assert!((element_volume(ElementKind::Hex, &h) - v).abs() < 1e-8, "{} {v}", element_volume(ElementKind::Hex, &h));
    }

    #[test]
    fn faces_are_outward() {
        // Every face's flux contribution adds to the element volume; a
        // face seen clockwise would flip its sign. Check with the centroid
        // moved off the origin.
        for kind in [ElementKind::Hex, ElementKind::Prism, ElementKind::Pyramid, ElementKind::Tet] {
            let p: Vec<DVec3> = match kind {
                ElementKind::Hex => unit_hex(),
                ElementKind::Prism => vec![DVec3::ZERO, DVec3::Y, DVec3::X, DVec3::Z, DVec3::Y + DVec3::Z, DVec3::X + DVec3::Z],
                ElementKind::Pyramid => vec![DVec3::ZERO, DVec3::X, DVec3::X + DVec3::Y, DVec3::Y, DVec3::new(0.5, 0.5, 1.0)],
                ElementKind::Tet => vec![DVec3::ZERO, DVec3::X, DVec3::Y, DVec3::Z],
            };
            assert!(min_scaled_jacobian(kind, &p) > 0.0, "{kind:?}");
            let c = p.iter().sum::<DVec3>() / p.len() as f64;
            for f in kind.faces() {
                let q: Vec<DVec3> = f.iter().map(|&i| p[i]).collect();
                let n = (q[1] - q[0]).cross(q[2] - q[0]);
                assert!(n.dot(q[0] - c) > 0.0, "{kind:?} face {f:?} points inwards");
            }
            let shifted: Vec<DVec3> = p.iter().map(|x| *x + DVec3::new(3.0, -2.0, 5.0)).collect();
            assert!((element_volume(kind, &shifted) - element_volume(kind, &p)).abs() < 1e-12);
        }
    }
}
