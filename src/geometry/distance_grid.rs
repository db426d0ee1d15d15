//! The signed distance to the surface sampled on a regular grid: what the
//! GPU packing kernels read to keep interior cells inside the domain
//! (wgsl/shared/distance_grid.wgsl samples it the same way).
//!
//! Trilinear interpolation of the node values. The signed distance is
//! 1-Lipschitz, so the interpolated value is within `error_bound()` of the
//! true one; it is exact (to rounding) next to a flat wall, where the
//! distance is linear.

use super::{Aabb, SurfaceQuery};
use glam::DVec3;

/// Signed distance (negative inside, as [`SurfaceQuery::signed_distance`])
/// on a grid of `dims` nodes from `origin` at `spacing`, x fastest.
#[derive(Clone, Debug, PartialEq)]
pub struct DistanceGrid {
    pub origin: DVec3,
    pub spacing: f64,
    pub dims: [u32; 3],
    pub values: Vec<f32>,
}

impl DistanceGrid {
    /// Samples the signed distance on a grid covering `bounds` at about
    /// `spacing`, coarsened (by 10 % steps) until at most `max_nodes` nodes.
    /// Parallel and deterministic.
    pub fn sample(query: &SurfaceQuery, bounds: Aabb, spacing: f64, max_nodes: usize) -> Self {
        let (h, dims, values) = bounds.sample_grid(spacing, max_nodes, |p| query.signed_distance(p) as f32);
        DistanceGrid { origin: bounds.min, spacing: h, dims, values }
    }

    /// [`DistanceGrid::sample`] exact only where it can be read: at the
    /// nodes within `reach` of the domain. Each block of nodes
    /// ([`Aabb::sample_grid_culled`]) whose ball lies farther than that
    /// outside takes a lower bound of its nodes' distance (the block
    /// centre's less the ball's radius, still above `reach`) from one query.
    pub fn sample_near(query: &SurfaceQuery, bounds: Aabb, spacing: f64, max_nodes: usize, reach: f64) -> Self {
        let skip = |c: DVec3, r: f64| query.ball_is_outside(c, r + reach).map(|d| (d - r) as f32);
        let (h, dims, values) = bounds.sample_grid_culled(spacing, max_nodes, skip, |p| query.signed_distance(p) as f32);
        DistanceGrid { origin: bounds.min, spacing: h, dims, values }
    }

    /// Largest difference between the interpolated and the true distance
    /// inside the grid: a 1-Lipschitz function differs from each corner
    /// value by at most the distance to that corner (<= sqrt(3) h), plus the
    /// f32 rounding of the node values.
    pub fn error_bound(&self) -> f64 {
        3f64.sqrt() * self.spacing + 1e-6 * self.spacing.max(self.origin.abs().max_element())
    }

    fn value(&self, x: u32, y: u32, z: u32) -> f64 {
        self.values[(x + self.dims[0] * (y + self.dims[1] * z)) as usize] as f64
    }

    /// Trilinear signed distance at `p` (clamped to the grid).
    pub fn at(&self, p: DVec3) -> f64 {
        self.at_with_gradient(p).0
    }

    /// Trilinear signed distance and its gradient (of the interpolant) at
    /// `p`.
    pub fn at_with_gradient(&self, p: DVec3) -> (f64, DVec3) {
        let max = DVec3::new((self.dims[0] - 1) as f64, (self.dims[1] - 1) as f64, (self.dims[2] - 1) as f64);
        let c = ((p - self.origin) / self.spacing).clamp(DVec3::ZERO, max);
        let b = c.floor().min((max - DVec3::ONE).max(DVec3::ZERO));
        let f = (c - b).min(DVec3::ONE);
        let (x0, y0, z0) = (b.x as u32, b.y as u32, b.z as u32);
        let (x1, y1, z1) = ((x0 + 1).min(self.dims[0] - 1), (y0 + 1).min(self.dims[1] - 1), (z0 + 1).min(self.dims[2] - 1));
        let v = |x, y, z| self.value(x, y, z);
        let (c000, c100, c010, c110) = (v(x0, y0, z0), v(x1, y0, z0), v(x0, y1, z0), v(x1, y1, z0));
        let (c001, c101, c011, c111) = (v(x0, y0, z1), v(x1, y0, z1), v(x0, y1, z1), v(x1, y1, z1));
        let lerp = |a: f64, b: f64, t: f64| a + (b - a) * t;
        let c00 = lerp(c000, c100, f.x);
        let c10 = lerp(c010, c110, f.x);
        let c01 = lerp(c001, c101, f.x);
        let c11 = lerp(c011, c111, f.x);
        let c0 = lerp(c00, c10, f.y);
        let c1 = lerp(c01, c11, f.y);
        let value = lerp(c0, c1, f.z);
        let gx = lerp(lerp(c100 - c000, c110 - c010, f.y), lerp(c101 - c001, c111 - c011, f.y), f.z);
        let gy = lerp(c10 - c00, c11 - c01, f.z);
        let gz = c1 - c0;
        (value, DVec3::new(gx, gy, gz) / self.spacing)
    }

    /// Bytes of the value buffer, as uploaded to the GPU.
    pub fn as_bytes(&self) -> &[u8] {
        bytemuck::cast_slice(&self.values)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::{shapes, Geometry, GeometryOptions};

    #[test]
    fn distance_grid_is_exact_near_flat_walls_and_within_its_bound_elsewhere() {
        let g = Geometry::from_soup(&shapes::cuboid(DVec3::ZERO, DVec3::new(2.0, 1.0, 1.0)), &GeometryOptions::default()).unwrap();
        let q = g.query();
        let grid = DistanceGrid::sample(q, g.surface.bbox().expanded(0.2), 0.05, 1 << 20);
        let bound = grid.error_bound();
        let mut worst_flat: f64 = 0.0;
        for i in 0..2000 {
            let t = i as f64 / 2000.0;
            let p = DVec3::new(0.1 + 1.8 * t, 0.05 + 0.9 * ((7.0 * t).sin() * 0.5 + 0.5), 0.03 + 0.02 * (13.0 * t).cos());
            let exact = q.signed_distance(p);
            let (approx, grad) = grid.at_with_gradient(p);
            assert!((approx - exact).abs() <= bound, "{p}: {approx} vs {exact}");
            // Next to the bottom face (z = 0) and away from the others the
            // signed distance is -z: linear, so the interpolant is exact and
            // its gradient is the outward normal.
            if p.z < 0.05 && p.x > 0.2 && p.x < 1.8 && p.y > 0.2 && p.y < 0.8 {
                worst_flat = worst_flat.max((approx - exact).abs());
                assert!((grad - DVec3::new(0.0, 0.0, -1.0)).length() < 1e-4, "{grad}");
            }
        }
        assert!(worst_flat < 1e-6, "{worst_flat}");
    }
}
