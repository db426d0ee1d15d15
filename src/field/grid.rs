//! The field sampled on a regular background grid, for the GPU kernels (and
//! for CPU code that must compute exactly what the GPU computes).
//!
//! Frames are looked up by zeroth-order (nearest node) interpolation, the
//! paper's choice for the interior (Section 5): frames cannot be blended
//! linearly without breaking orthonormality. Sizes are trilinear.

use super::{Field, Frame, Metric};
use crate::geometry::Aabb;
use bytemuck::{Pod, Zeroable};
use glam::DVec3;

/// One grid node. Twin of the WGSL struct `GridNode` in
/// `wgsl/shared/field_grid.wgsl`: `u` holds (u.x, u.y, u.z, d) and `v`
/// holds (v.x, v.y, v.z, 0); w = u x v is recomputed where needed.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Pod, Zeroable)]
pub struct GridNode {
    pub u: [f32; 4],
    pub v: [f32; 4],
}

/// M sampled at the nodes of a regular grid.
#[derive(Clone, Debug)]
pub struct FieldGrid {
    /// Position of node (0, 0, 0).
    pub origin: DVec3,
    /// Node spacing (the same on every axis).
    pub spacing: f64,
    /// Nodes per axis.
    pub dims: [u32; 3],
    /// Nodes, x fastest, then y, then z.
    pub nodes: Vec<GridNode>,
    /// The size of every node when all are equal (a uniform size field):
    /// the trilinear blend of equal values is that value exactly, so
    /// [`FieldGrid::size_at`] returns it without reading eight nodes.
    uniform_size: Option<f64>,
}

impl FieldGrid {
    /// Samples `field` on a grid covering `bounds` at about `spacing`
    /// (coarsened so the grid has at most `max_nodes` nodes). Parallel and
    /// deterministic.
    pub fn sample(field: &Field, bounds: Aabb, spacing: f64, max_nodes: usize) -> Self {
        Self::sample_culled(field, bounds, spacing, max_nodes, |_, _| false)
    }

    /// [`FieldGrid::sample`] with the blocks of nodes that are never read
    /// left out: where `unread(centre, radius)` says so of a block's ball
    /// ([`Aabb::sample_grid_culled`]), its nodes all take M at the centre,
    /// one query for the block. The other nodes are as `sample`'s.
    pub fn sample_culled(field: &Field, bounds: Aabb, spacing: f64, max_nodes: usize, unread: impl Fn(DVec3, f64) -> bool + Sync) -> Self {
        let node = |p: DVec3| {
            let m = field.at(p);
            GridNode {
                u: [m.frame.u.x as f32, m.frame.u.y as f32, m.frame.u.z as f32, m.size as f32],
                v: [m.frame.v.x as f32, m.frame.v.y as f32, m.frame.v.z as f32, 0.0],
            }
        };
        let skip = |c: DVec3, r: f64| unread(c, r).then(|| node(c));
        let (h, dims, nodes) = bounds.sample_grid_culled(spacing, max_nodes, skip, node);
        let first = nodes.first().map(|n| n.u[3]);
        let uniform_size = first.filter(|&d| nodes.iter().all(|n| n.u[3] == d)).map(f64::from);
        FieldGrid { origin: bounds.min, spacing: h, dims, nodes, uniform_size }
    }

    fn index(&self, x: u32, y: u32, z: u32) -> usize {
        (x + self.dims[0] * (y + self.dims[1] * z)) as usize
    }

    /// Grid coordinates of `p`, clamped to the grid.
    fn coords(&self, p: DVec3) -> DVec3 {
        let max = DVec3::new((self.dims[0] - 1) as f64, (self.dims[1] - 1) as f64, (self.dims[2] - 1) as f64);
        ((p - self.origin) / self.spacing).clamp(DVec3::ZERO, max)
    }

    /// The node nearest to `p` (zeroth-order interpolation).
    pub fn nearest_node(&self, p: DVec3) -> &GridNode {
        let c = (self.coords(p) + DVec3::splat(0.5)).floor();
        let c = c.min(DVec3::new((self.dims[0] - 1) as f64, (self.dims[1] - 1) as f64, (self.dims[2] - 1) as f64));
        &self.nodes[self.index(c.x as u32, c.y as u32, c.z as u32)]
    }

    /// M at `p`: the nearest node's frame and the trilinear size.
    pub fn at(&self, p: DVec3) -> Metric {
        let n = self.nearest_node(p);
        let u = DVec3::new(n.u[0] as f64, n.u[1] as f64, n.u[2] as f64);
        let v = DVec3::new(n.v[0] as f64, n.v[1] as f64, n.v[2] as f64);
        Metric { frame: Frame::from_uv(u, v), size: self.size_at(p) }
    }

    /// Trilinearly interpolated edge length at `p`.
    pub fn size_at(&self, p: DVec3) -> f64 {
        if let Some(d) = self.uniform_size {
            return d;
        }
        let c = self.coords(p);
        let base = c.floor();
        let f = c - base;
        let (x0, y0, z0) = (base.x as u32, base.y as u32, base.z as u32);
        let x1 = (x0 + 1).min(self.dims[0] - 1);
        let y1 = (y0 + 1).min(self.dims[1] - 1);
        let z1 = (z0 + 1).min(self.dims[2] - 1);
        let s = |x, y, z| self.nodes[self.index(x, y, z)].u[3] as f64;
        let lerp = |a: f64, b: f64, t: f64| a + (b - a) * t;
        let c00 = lerp(s(x0, y0, z0), s(x1, y0, z0), f.x);
        let c10 = lerp(s(x0, y1, z0), s(x1, y1, z0), f.x);
        let c01 = lerp(s(x0, y0, z1), s(x1, y0, z1), f.x);
        let c11 = lerp(s(x0, y1, z1), s(x1, y1, z1), f.x);
        lerp(lerp(c00, c10, f.y), lerp(c01, c11, f.y), f.z)
    }

    /// Bytes of the node buffer, as uploaded to the GPU.
    pub fn as_bytes(&self) -> &[u8] {
        bytemuck::cast_slice(&self.nodes)
    }
}
