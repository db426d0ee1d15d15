//! The per-cell and grid buffers of the packing kernels on a device.

use super::layout::{GpuCell, GridInfo};
use crate::field::FieldGrid;
use crate::geometry::DistanceGrid;
use crate::gpu::resources::{storage, storage_init, uniform};
use glam::DVec3;

/// The neighbour lists' skin by default, times the largest d: a list then
/// holds about 1.8 times the 32 cells within reach of the lattice packing
/// (the shell at sqrt(5) d), and lasts while no cell has moved 0.1 d
/// (other skins: benches/RESULTS.md).
pub const DEFAULT_SKIN: f64 = 0.2;
/// Most neighbour-list halves (16-bit steps, wgsl/lists.wgsl) a cell gets
/// room for: 80 in the first segment (the cells within reach at the
/// build), 48 in the second (those within the skin only); the lattice
/// packing with a 0.2 d skin needs about 36 and 28.
pub const MAX_LIST_WIDTH: u32 = 128;
/// Fewest halves worth keeping lists for (below it the step walks).
pub const MIN_LIST_WIDTH: u32 = 32;

/// The room (in halves, even) for a list's first segment, the cells within
/// reach at the build, out of `width`: 5/8 of it (the lattice packing has
/// 32 cells within reach and, with a skin of 0.2 d, about 24 beyond;
/// the first slot's escape and the rows' steps past 16 bits take a few
/// more halves in the first).
pub fn near_room(width: u32) -> u32 {
    (width * 5 / 8) & !1
}

/// The neighbour lists (wgsl/lists.wgsl) of `capacity` cells.
pub struct ListBuffers {
    /// Halves a cell has room for (even).
    pub width: u32,
    /// Halves 2m, 2m + 1 of slot i's list at word m * capacity + i.
    pub entries: wgpu::Buffer,
    pub counts: wgpu::Buffer,
    /// Centre and size of each cell at the last build.
    pub built_at: wgpu::Buffer,
    /// The slots whose lists overflowed at the last build.
    pub overflowed: wgpu::Buffer,
}

/// The per-cell buffers (sized for `capacity` cells); pairs ping-pong.
pub struct CellBuffers {
    pub capacity: u32,
    pub cells: [wgpu::Buffer; 2],
    /// Centre and size of each cell (what the distance tests read).
    pub pos: [wgpu::Buffer; 2],
    /// Each cell's centre, size and frame quaternion in one 32-byte record
    /// (`CellView` in wgsl/shared/cells.wgsl: what the pair force reads of
    /// a neighbour).
    pub view: [wgpu::Buffer; 2],
    pub ids: [wgpu::Buffer; 2],
    pub keys: wgpu::Buffer,
    /// The stable scatter's old slot of each new slot (wgsl/sort.wgsl,
    /// perm).
    pub perm: wgpu::Buffer,
    pub forces: wgpu::Buffer,
    pub lists: Option<ListBuffers>,
}

impl CellBuffers {
    /// Buffers for `capacity` cells; neighbour lists of up to `halves`
    /// halves a cell too (none for 0) when a list buffer of at least
    /// [`MIN_LIST_WIDTH`] halves a cell fits in `max_binding` bytes.
    pub fn new(d: &wgpu::Device, capacity: u32, halves: u32, max_binding: u64) -> Self {
        let c = capacity as u64;
        let cell = std::mem::size_of::<GpuCell>() as u64;
        let width = ((max_binding / (2 * c.max(1))).min(halves.min(MAX_LIST_WIDTH) as u64) as u32) & !1;
        let lists = (halves > 0 && width >= MIN_LIST_WIDTH).then(|| ListBuffers {
            width,
            entries: storage(d, "list-entries", c * width as u64 * 2),
            counts: storage(d, "list-counts", c * 4),
            built_at: storage(d, "list-built-at", c * 16),
            overflowed: storage(d, "list-overflowed", c * 4),
        });
        Self {
            lists,
            capacity,
            cells: [storage(d, "cells-a", c * cell), storage(d, "cells-b", c * cell)],
            pos: [storage(d, "pos-a", c * 16), storage(d, "pos-b", c * 16)],
            view: [storage(d, "view-a", c * 32), storage(d, "view-b", c * 32)],
            ids: [storage(d, "ids-a", c * 4), storage(d, "ids-b", c * 4)],
            keys: storage(d, "keys", c * 4),
            perm: storage(d, "perm", c * 4),
            forces: storage(d, "forces", c * 16),
        }
    }

    /// Bytes in all.
    pub fn bytes(&self) -> u64 {
        let lists = self.lists.as_ref().map_or(0, |l| l.width as u64 * 2 + 4 + 16 + 4);
        self.capacity as u64 * (2 * std::mem::size_of::<GpuCell>() as u64 + 2 * 16 + 2 * 32 + 4 * 4 + 16 + lists)
    }

    /// The lists' width, 0 without lists.
    pub fn list_width(&self) -> u32 {
        self.lists.as_ref().map_or(0, |l| l.width)
    }
}

/// The field and distance grids the kernels sample (group 1); one-node
/// stand-ins where there is none.
pub struct GridBuffers {
    pub nodes: wgpu::Buffer,
    pub info: wgpu::Buffer,
    pub dist: wgpu::Buffer,
    pub dist_info: wgpu::Buffer,
    pub bytes: u64,
}

impl GridBuffers {
    pub fn new(d: &wgpu::Device, field: Option<&FieldGrid>, distance: Option<&DistanceGrid>) -> Self {
        let (nodes_bytes, info) = match field {
            Some(f) => (f.as_bytes().to_vec(), GridInfo::new(f.origin, f.spacing, f.dims)),
            None => (vec![0u8; 32], GridInfo::new(DVec3::ZERO, 1.0, [1, 1, 1])),
        };
        let (dist_bytes, dist_info) = match distance {
            Some(g) => (g.as_bytes().to_vec(), GridInfo::new(g.origin, g.spacing, g.dims)),
            None => (vec![0u8; 16], GridInfo::new(DVec3::ZERO, 1.0, [1, 1, 1])),
        };
        Self {
            bytes: (nodes_bytes.len() + dist_bytes.len()) as u64,
            nodes: storage_init(d, "field-nodes", &nodes_bytes),
            info: uniform(d, "field-info", &info),
            dist: storage_init(d, "distance", &dist_bytes),
            dist_info: uniform(d, "distance-info", &dist_info),
        }
    }
}
