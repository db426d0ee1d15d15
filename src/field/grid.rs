//! The field sampled on a regular background grid, for the GPU kernels (and
//! for CPU code that must compute exactly what the GPU computes).
//!
//! Frames are looked up by zeroth-order (nearest node) interpolation, the
//! paper's choice for the interior (Section 5): frames cannot be blended
//! linearly without breaking orthonormality. Sizes are trilinear.
//!
//! [`FieldGrid`] samples every node up front (the GPU uploads them all);
//! [`LazyFieldGrid`] samples a node the first time it is read, with the
//! same value, for the CPU, whose cells read the nearest node of a grid
//! that has about eight per cell and more outside the domain (with the
//! seeding's lookups, about one node in five is ever read).

use super::{Field, Frame, Metric};
use crate::geometry::{cull_block, Aabb};
use bytemuck::{Pod, Zeroable};
use glam::DVec3;
use std::sync::OnceLock;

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

/// Origin, spacing and node counts of a grid, and the lookups both grids
/// share: which node is nearest, which eight surround a point.
#[derive(Clone, Copy, Debug)]
struct Lattice {
    origin: DVec3,
    spacing: f64,
    dims: [u32; 3],
}

impl Lattice {
    fn index(&self, x: u32, y: u32, z: u32) -> usize {
        (x + self.dims[0] * (y + self.dims[1] * z)) as usize
    }

    fn max(&self) -> DVec3 {
        DVec3::new((self.dims[0] - 1) as f64, (self.dims[1] - 1) as f64, (self.dims[2] - 1) as f64)
    }

    /// Grid coordinates of `p`, clamped to the grid.
    fn coords(&self, p: DVec3) -> DVec3 {
        ((p - self.origin) / self.spacing).clamp(DVec3::ZERO, self.max())
    }

    /// The index of the node nearest to `p`. (The coordinates are at
    /// least 0, so truncation is the floor.)
    fn nearest(&self, p: DVec3) -> usize {
        let c = self.coords(p) + DVec3::splat(0.5);
        let [nx, ny, nz] = self.dims.map(|n| n - 1);
        self.index((c.x as u32).min(nx), (c.y as u32).min(ny), (c.z as u32).min(nz))
    }

    /// M at `p` from the nodes `node` returns: the nearest node's frame and
    /// the trilinear size (`uniform` where every node has that size).
    fn metric(&self, p: DVec3, uniform: Option<f64>, node: impl Fn(usize) -> GridNode) -> Metric {
        let n = node(self.nearest(p));
        let u = DVec3::new(n.u[0] as f64, n.u[1] as f64, n.u[2] as f64);
        let v = DVec3::new(n.v[0] as f64, n.v[1] as f64, n.v[2] as f64);
        Metric { frame: Frame::from_uv(u, v), size: uniform.unwrap_or_else(|| self.trilinear_size(p, node)) }
    }

    fn trilinear_size(&self, p: DVec3, node: impl Fn(usize) -> GridNode) -> f64 {
        let c = self.coords(p);
        let (x0, y0, z0) = (c.x as u32, c.y as u32, c.z as u32);
        let f = c - DVec3::new(x0 as f64, y0 as f64, z0 as f64);
        let x1 = (x0 + 1).min(self.dims[0] - 1);
        let y1 = (y0 + 1).min(self.dims[1] - 1);
        let z1 = (z0 + 1).min(self.dims[2] - 1);
        let s = |x, y, z| node(self.index(x, y, z)).u[3] as f64;
        let lerp = |a: f64, b: f64, t: f64| a + (b - a) * t;
        let c00 = lerp(s(x0, y0, z0), s(x1, y0, z0), f.x);
        let c10 = lerp(s(x0, y1, z0), s(x1, y1, z0), f.x);
        let c01 = lerp(s(x0, y0, z1), s(x1, y0, z1), f.x);
        let c11 = lerp(s(x0, y1, z1), s(x1, y1, z1), f.x);
        lerp(lerp(c00, c10, f.y), lerp(c01, c11, f.y), f.z)
    }
}

/// A grid node's value: M at `p`, frame and size in f32.
fn grid_node(field: &Field, p: DVec3) -> GridNode {
    let m = field.at(p);
    GridNode {
        u: [m.frame.u.x as f32, m.frame.u.y as f32, m.frame.u.z as f32, m.size as f32],
        v: [m.frame.v.x as f32, m.frame.v.y as f32, m.frame.v.z as f32, 0.0],
    }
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
        let skip = |c: DVec3, r: f64| unread(c, r).then(|| grid_node(field, c));
        let (h, dims, nodes) = bounds.sample_grid_culled(spacing, max_nodes, skip, |p| grid_node(field, p));
        let first = nodes.first().map(|n| n.u[3]);
        let uniform_size = first.filter(|&d| nodes.iter().all(|n| n.u[3] == d)).map(f64::from);
        FieldGrid { origin: bounds.min, spacing: h, dims, nodes, uniform_size }
    }

    fn lattice(&self) -> Lattice {
        Lattice { origin: self.origin, spacing: self.spacing, dims: self.dims }
    }

    /// The node nearest to `p` (zeroth-order interpolation).
    pub fn nearest_node(&self, p: DVec3) -> &GridNode {
        &self.nodes[self.lattice().nearest(p)]
    }

    /// M at `p`: the nearest node's frame and the trilinear size.
    pub fn at(&self, p: DVec3) -> Metric {
        self.lattice().metric(p, self.uniform_size, |i| self.nodes[i])
    }

    /// The index of the node nearest to `p`: the node [`Self::at`] takes
    /// the frame from.
    pub fn node_of(&self, p: DVec3) -> u32 {
        self.lattice().nearest(p) as u32
    }

    /// Trilinearly interpolated edge length at `p`.
    pub fn size_at(&self, p: DVec3) -> f64 {
        self.uniform_size.unwrap_or_else(|| self.lattice().trilinear_size(p, |i| self.nodes[i]))
    }

    /// Bytes of the node buffer, as uploaded to the GPU.
    pub fn as_bytes(&self) -> &[u8] {
        bytemuck::cast_slice(&self.nodes)
    }
}

/// [`FieldGrid::sample_culled`]'s grid with each node (and each block's
/// cull test) sampled the first time it is read: the same values, from any
/// thread, at the cost of the nodes read only.
#[derive(Debug)]
pub struct LazyFieldGrid<'f> {
    field: &'f Field,
    bounds: Aabb,
    lattice: Lattice,
    nodes: Vec<OnceLock<GridNode>>,
    /// Per cull block: `Some(node)` where the block is unread (all its
    /// nodes take M at its centre), `None` where its nodes are sampled.
    fills: Vec<OnceLock<Option<GridNode>>>,
    uniform_size: Option<f64>,
}

impl<'f> LazyFieldGrid<'f> {
    /// The grid [`FieldGrid::sample_culled`] would sample with the same
    /// arguments, nothing sampled yet; the cull test is passed to each
    /// lookup ([`Self::at`]).
    pub fn new(field: &'f Field, bounds: Aabb, spacing: f64, max_nodes: usize) -> Self {
        let (h, dims) = bounds.grid_shape(spacing, max_nodes);
        let total = dims[0] as usize * dims[1] as usize * dims[2] as usize;
        let blocks = dims.map(|n| n.div_ceil(crate::geometry::CULL_BLOCK) as usize);
        // Every node of a uniform size field holds the same f32 size, the
        // value `FieldGrid` finds by comparing them.
        let uniform_size = match field.size {
            super::Size::Uniform(d) => Some(f64::from(d as f32)),
            super::Size::Graded { .. } => None,
        };
        LazyFieldGrid {
            field,
            bounds,
            lattice: Lattice { origin: bounds.min, spacing: h, dims },
            nodes: (0..total).map(|_| OnceLock::new()).collect(),
            fills: (0..blocks[0] * blocks[1] * blocks[2]).map(|_| OnceLock::new()).collect(),
            uniform_size,
        }
    }

    /// Node `i`, sampled now if it has not been.
    fn node(&self, i: usize, unread: &impl Fn(DVec3, f64) -> bool) -> GridNode {
        *self.nodes[i].get_or_init(|| {
            let l = &self.lattice;
            let [nx, ny, _] = l.dims;
            let c = [i as u32 % nx, (i as u32 / nx) % ny, i as u32 / (nx * ny)];
            let b = cull_block(l.dims, c) as usize;
            let fill = self.fills[b].get_or_init(|| {
                let (centre, radius) = self.bounds.cull_block_ball(l.spacing, l.dims, b as u32);
                unread(centre, radius).then(|| grid_node(self.field, centre))
            });
            fill.unwrap_or_else(|| grid_node(self.field, l.origin + DVec3::new(c[0] as f64, c[1] as f64, c[2] as f64) * l.spacing))
        })
    }

    /// M at `p`, as [`FieldGrid::at`] gives it; `unread` is the cull test
    /// the grid stands for (the same on every call).
    pub fn at(&self, p: DVec3, unread: impl Fn(DVec3, f64) -> bool) -> Metric {
        self.lattice.metric(p, self.uniform_size, |i| self.node(i, &unread))
    }

    /// The index of the node nearest to `p` (see [`FieldGrid::node_of`]).
    pub fn node_of(&self, p: DVec3) -> u32 {
        self.lattice.nearest(p) as u32
    }

    /// The trilinear size at `p`, as [`Self::at`] gives it.
    pub fn size_at(&self, p: DVec3, unread: impl Fn(DVec3, f64) -> bool) -> f64 {
        self.uniform_size.unwrap_or_else(|| self.lattice.trilinear_size(p, |i| self.node(i, &unread)))
    }

    /// Nodes sampled so far.
    pub fn sampled(&self) -> usize {
        self.nodes.iter().filter(|n| n.get().is_some()).count()
    }
}
