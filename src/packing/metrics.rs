//! Measures of a packing: spacing, lattice regularity, containment. Used by
//! the tests, the CLI summary and the closing figures of the packing issue.

use super::{Cell, CellKind, Packing};
use crate::geometry::SurfaceQuery;
use glam::DVec3;
use serde::Serialize;

/// Summary figures of a packing.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PackingMetrics {
    pub cells: usize,
    pub corners: usize,
    pub edges: usize,
    pub faces: usize,
    pub interior: usize,
    /// Median over all (cell, neighbour) pairs of the distance to each of
    /// the 6 nearest neighbours divided by the cell's d.
    pub median_nn: f64,
    /// Smallest centre distance divided by the mean d of the pair.
    pub min_pair: f64,
    /// Fraction of interior cells whose 6 nearest neighbours all lie within
    /// 20 degrees of one of +-u, +-v, +-w of the cell's frame.
    pub regular_fraction: f64,
    /// Largest distance of a surface cell from the surface, and the number
    /// of interior cells not strictly inside.
    pub max_surface_offset: f64,
    pub interior_outside: usize,
    /// Iterations over all stages.
    pub iterations: u32,
}

/// The `k` nearest other cells of each cell (brute force within a grid).
fn nearest(points: &[DVec3], sizes: &[f64], k: usize) -> Vec<Vec<(f64, u32)>> {
    use rayon::prelude::*;
    let dmax = sizes.iter().copied().fold(0.0, f64::max);
    let grid = super::UniformGrid::build(points, 1.6 * dmax);
    (0..points.len())
        .into_par_iter()
        .map(|i| {
            let mut best: Vec<(f64, u32)> = Vec::with_capacity(64);
            grid.for_each_candidate(points[i], |j| {
                if j as usize != i {
                    best.push((points[i].distance(points[j as usize]), j));
                }
            });
            best.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
            best.truncate(k);
            best
        })
        .collect()
}

/// True when all 6 nearest neighbours of `c` lie within 20 degrees of one of
/// +-u, +-v, +-w of its frame.
fn is_regular(c: &Cell, nn: &[(f64, u32)], pts: &[DVec3]) -> bool {
    let cos20 = 20f64.to_radians().cos();
    nn.len() == 6
        && nn.iter().all(|&(_, j)| {
            let dir = (pts[j as usize] - c.x).normalize();
            [c.frame.u, c.frame.v, c.frame.w].iter().any(|a| a.dot(dir).abs() >= cos20)
        })
}

/// Fraction of the cells selected by `count` that are regular (see
/// [`PackingMetrics::regular_fraction`]), neighbours taken among all cells.
pub fn regularity(cells: &[Cell], count: impl Fn(&Cell) -> bool) -> f64 {
    let pts: Vec<DVec3> = cells.iter().map(|c| c.x).collect();
    let sizes: Vec<f64> = cells.iter().map(|c| c.size).collect();
    let nn = nearest(&pts, &sizes, 6);
    let (mut regular, mut total) = (0usize, 0usize);
    for (i, c) in cells.iter().enumerate() {
        if count(c) {
            total += 1;
            regular += is_regular(c, &nn[i], &pts) as usize;
        }
    }
    if total == 0 {
        1.0
    } else {
        regular as f64 / total as f64
    }
}

impl PackingMetrics {
    /// Measures a packing against the surface it was packed in.
    pub fn measure(p: &Packing, query: &SurfaceQuery) -> Self {
        let pts: Vec<DVec3> = p.cells.iter().map(|c| c.x).collect();
        let sizes: Vec<f64> = p.cells.iter().map(|c| c.size).collect();
        let nn = nearest(&pts, &sizes, 6);
        let mut ratios: Vec<f64> = Vec::new();
        let mut min_pair = f64::INFINITY;
        let (mut regular, mut interior) = (0usize, 0usize);
        for (i, c) in p.cells.iter().enumerate() {
            for &(dist, j) in &nn[i] {
                ratios.push(dist / c.size);
                min_pair = min_pair.min(dist / (0.5 * (c.size + sizes[j as usize])));
            }
            if c.kind == CellKind::Interior {
                interior += 1;
                regular += is_regular(c, &nn[i], &pts) as usize;
            }
        }
        ratios.sort_by(f64::total_cmp);
        let median_nn = if ratios.is_empty() { 0.0 } else { ratios[ratios.len() / 2] };
        let mut max_surface_offset: f64 = 0.0;
        let mut interior_outside = 0;
        for c in &p.cells {
            let (sp, inside) = query.project(c.x);
            if c.kind == CellKind::Interior {
                interior_outside += (!inside) as usize;
            } else {
                max_surface_offset = max_surface_offset.max(sp.distance);
            }
        }
        PackingMetrics {
            cells: p.cells.len(),
            corners: p.count(CellKind::Corner),
            edges: p.count(CellKind::Edge),
            faces: p.count(CellKind::Face),
            interior: p.count(CellKind::Interior),
            median_nn,
            min_pair,
            regular_fraction: if interior == 0 { 1.0 } else { regular as f64 / interior as f64 },
            max_surface_offset,
            interior_outside,
            iterations: p.iterations(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::field::Frame;

    fn cell(x: DVec3, frame: Frame) -> Cell {
        Cell { x, kind: CellKind::Interior, frame, size: 1.0, owner: 0, speed: 0.0 }
    }

    /// The ceiling the metric puts on a polar packing: an ideal polar
    /// lattice (rings at spacing d, round(2 pi r / d) cells per ring, layers
    /// at spacing d) with radial / circumferential / axial frames scores only
    /// ~57 %, because every ring changes the cell count and chords near the
    /// axis leave the 20 degree cone. A cubic lattice scores 100 %. The
    /// boundary-aligned field makes the mechanical part's cylinder and the
    /// plate under it polar, which is what caps its packing's regularity.
    #[test]
    fn ideal_polar_lattice_caps_regularity() {
        let mut polar = Vec::new();
        for z in 0..7 {
            let z = z as f64;
            polar.push(cell(DVec3::new(0.0, 0.0, z), Frame::IDENTITY));
            for k in 1..=10 {
                let r = k as f64;
                let n = (std::f64::consts::TAU * r).round() as usize;
                for i in 0..n {
                    let a = std::f64::consts::TAU * i as f64 / n as f64;
                    let u = DVec3::new(a.cos(), a.sin(), 0.0);
                    polar.push(cell(u * r + DVec3::Z * z, Frame::from_uv(u, DVec3::Z.cross(u))));
                }
            }
        }
        // Judge the cells away from the packing's own outer faces.
        let inner = |c: &Cell| (2.0..=4.0).contains(&c.x.z) && c.x.truncate().length() <= 8.5;
        let polar_fraction = regularity(&polar, inner);
        eprintln!("ideal polar lattice regularity {polar_fraction:.3}");
        assert!((0.5..0.62).contains(&polar_fraction), "polar {polar_fraction}");
        let cubic: Vec<Cell> =
            (0..343).map(|i| cell(DVec3::new((i % 7) as f64, ((i / 7) % 7) as f64, (i / 49) as f64), Frame::IDENTITY)).collect();
        let cubic_inner = |c: &Cell| c.x.min_element() >= 1.0 && c.x.max_element() <= 5.0;
        assert_eq!(regularity(&cubic, cubic_inner), 1.0);
    }
}
