//! Tet quality: the radius ratio of paper Section 9 (circumradius over
//! inradius, 3 for the regular tet, large for slivers and needles).

use glam::DVec3;
use serde::Serialize;

/// Circumradius / inradius of a tet (3 for a regular tet; infinity for a
/// flat one).
pub fn radius_ratio(p: [DVec3; 4]) -> f64 {
    let v = ((p[1] - p[0]).dot((p[2] - p[0]).cross(p[3] - p[0])) / 6.0).abs();
    let area = |a: DVec3, b: DVec3, c: DVec3| 0.5 * (b - a).cross(c - a).length();
    let s = area(p[0], p[1], p[2]) + area(p[0], p[1], p[3]) + area(p[0], p[2], p[3]) + area(p[1], p[2], p[3]);
    if v <= 0.0 || s <= 0.0 {
        return f64::INFINITY;
    }
    let inr = 3.0 * v / s;
    // Circumradius: |a|^2 (b x c) + |b|^2 (c x a) + |c|^2 (a x b) / (12 V),
    // with a, b, c the edge vectors from p0.
    let (a, b, c) = (p[1] - p[0], p[2] - p[0], p[3] - p[0]);
    let num = b.cross(c) * a.length_squared() + c.cross(a) * b.length_squared() + a.cross(b) * c.length_squared();
    let circ = num.length() / (12.0 * v);
    circ / inr
}

/// Histogram of radius ratios in the paper's form (Figures 18-21 (f)):
/// bins of 0.5 from 3.0, the last one open.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct RadiusRatioHistogram {
    /// Lower edge of each bin; the last bin has no upper edge.
    pub lower: Vec<f64>,
    pub counts: Vec<usize>,
    pub total: usize,
    /// Tets with ratio above 7.
    pub above_7: usize,
    pub max: f64,
    pub mean: f64,
}

impl RadiusRatioHistogram {
    /// Bins 3.0, 3.5, ..., 9.5 and >= 10.
    pub fn new(ratios: impl IntoIterator<Item = f64>) -> Self {
        let lower: Vec<f64> = (0..15).map(|k| 3.0 + 0.5 * k as f64).collect();
        let mut counts = vec![0usize; lower.len()];
        let (mut total, mut above_7, mut max, mut sum) = (0usize, 0usize, 0.0f64, 0.0f64);
        for r in ratios {
            let k = (((r - 3.0) / 0.5).floor().max(0.0) as usize).min(lower.len() - 1);
            counts[k] += 1;
            total += 1;
            above_7 += (r > 7.0) as usize;
            max = max.max(r);
            sum += r.min(1e6);
        }
        Self { lower, counts, total, above_7, max, mean: if total > 0 { sum / total as f64 } else { 0.0 } }
    }

    /// Fraction of tets with ratio above 7.
    pub fn fraction_above_7(&self) -> f64 {
        if self.total == 0 {
            0.0
        } else {
            self.above_7 as f64 / self.total as f64
        }
    }

    /// A text rendering, one bar per bin.
    pub fn render(&self) -> String {
        let peak = self.counts.iter().copied().max().unwrap_or(1).max(1);
        let mut s = String::new();
        for (k, (&lo, &n)) in self.lower.iter().zip(&self.counts).enumerate() {
            let label = if k + 1 == self.lower.len() { format!("  >= {lo:4.1}   ") } else { format!("{lo:4.1} - {:4.1}  ", lo + 0.5) };
            let bar = "#".repeat((40 * n).div_ceil(peak));
            s.push_str(&format!("{label}{n:8}  {bar}\n"));
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn regular_tet_is_three_and_cube_tets_about_four() {
        let reg = [DVec3::new(1.0, 1.0, 1.0), DVec3::new(1.0, -1.0, -1.0), DVec3::new(-1.0, 1.0, -1.0), DVec3::new(-1.0, -1.0, 1.0)];
        assert!((radius_ratio(reg) - 3.0).abs() < 1e-12);
        let corner = [DVec3::ZERO, DVec3::X, DVec3::Y, DVec3::Z];
        assert!((radius_ratio(corner) - 4.098).abs() < 1e-3);
        let kuhn = [DVec3::ZERO, DVec3::X, DVec3::new(1.0, 1.0, 0.0), DVec3::ONE];
        assert!((radius_ratio(kuhn) - 4.182).abs() < 1e-3);
        let sliver = [DVec3::ZERO, DVec3::X, DVec3::new(1.0, 1.0, 0.01), DVec3::new(0.0, 1.0, 0.0)];
        assert!(radius_ratio(sliver) > 50.0);
    }
}

/// Smallest corner angle of a triangle, in degrees (60 for equilateral).
pub fn triangle_min_angle(p: [DVec3; 3]) -> f64 {
    let mut best = 180.0f64;
    for k in 0..3 {
        let a = p[(k + 1) % 3] - p[k];
        let b = p[(k + 2) % 3] - p[k];
        let ang = a.angle_between(b).to_degrees();
        best = best.min(if ang.is_finite() { ang } else { 0.0 });
    }
    best
}

/// Histogram of the smallest triangle angles of the boundary
/// triangulation: bins of 10 degrees from 0 to 60.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct AngleHistogram {
    /// Lower edge of each bin, degrees.
    pub lower: Vec<f64>,
    pub counts: Vec<usize>,
    pub total: usize,
    /// The smallest angle found.
    pub min: f64,
    pub mean: f64,
}

impl AngleHistogram {
    pub fn new(angles: impl IntoIterator<Item = f64>) -> Self {
        let lower: Vec<f64> = (0..6).map(|k| 10.0 * k as f64).collect();
        let mut counts = vec![0usize; 6];
        let (mut total, mut min, mut sum) = (0usize, 180.0f64, 0.0);
        for a in angles {
            counts[((a / 10.0).floor().max(0.0) as usize).min(5)] += 1;
            total += 1;
            min = min.min(a);
            sum += a;
        }
        Self { lower, counts, total, min: if total > 0 { min } else { 0.0 }, mean: if total > 0 { sum / total as f64 } else { 0.0 } }
    }
}
