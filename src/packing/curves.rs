//! Feature curves as arc-length parameterised polylines, for placing and
//! moving edge cells along them.

use crate::geometry::{FeatureCurve, Surface};
use glam::DVec3;

/// A polyline with cumulative arc length.
#[derive(Clone, Debug)]
pub struct CurvePath {
    pts: Vec<DVec3>,
    cum: Vec<f64>,
    closed: bool,
}

impl CurvePath {
    /// The path of a feature curve (closed curves repeat their first point).
    pub fn new(surface: &Surface, curve: &FeatureCurve) -> Self {
        let mut pts: Vec<DVec3> = curve.vertices.iter().map(|&v| surface.vertices[v as usize]).collect();
        if curve.closed {
            pts.push(pts[0]);
        }
        let mut cum = vec![0.0];
        for w in pts.windows(2) {
            cum.push(cum.last().unwrap() + w[0].distance(w[1]));
        }
        Self { pts, cum, closed: curve.closed }
    }

    /// Total length.
    pub fn length(&self) -> f64 {
        *self.cum.last().unwrap()
    }

    /// True for a loop.
    pub fn closed(&self) -> bool {
        self.closed
    }

    /// Wraps (closed) or clamps (open) a parameter into the curve.
    pub fn normalise(&self, s: f64, margin: f64) -> f64 {
        let l = self.length();
        if self.closed {
            s.rem_euclid(l)
        } else {
            s.clamp(margin.min(0.5 * l), (l - margin).max(0.5 * l))
        }
    }

    /// Point and unit tangent at arc length `s` (in `[0, length]`).
    pub fn at(&self, s: f64) -> (DVec3, DVec3) {
        let s = s.clamp(0.0, self.length());
        let seg = match self.cum.binary_search_by(|c| c.total_cmp(&s)) {
            Ok(i) => i.min(self.pts.len() - 2),
            Err(i) => (i.max(1) - 1).min(self.pts.len() - 2),
        };
        let (a, b) = (self.pts[seg], self.pts[seg + 1]);
        let len = self.cum[seg + 1] - self.cum[seg];
        let t = if len > 0.0 { (s - self.cum[seg]) / len } else { 0.0 };
        (a + (b - a) * t, (b - a).normalize_or_zero())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::{shapes, Geometry, GeometryOptions};

    #[test]
    fn arc_length_walks_the_curve() {
        let g = Geometry::from_soup(&shapes::cuboid(DVec3::ZERO, DVec3::new(3.0, 2.0, 1.0)), &GeometryOptions::default()).unwrap();
        for c in &g.features.curves {
            let path = CurvePath::new(&g.surface, c);
            assert!((path.length() - c.length).abs() < 1e-12);
            let (start, _) = path.at(0.0);
            let (end, _) = path.at(path.length());
            assert_eq!(start, g.surface.vertices[c.vertices[0] as usize]);
            assert_eq!(end, g.surface.vertices[*c.vertices.last().unwrap() as usize]);
            let (mid, t) = path.at(0.5 * path.length());
            assert!((mid - (start + end) * 0.5).length() < 1e-12);
            assert!((t - (end - start).normalize()).length() < 1e-12);
        }
    }
}
