//! The packing kernels: each entry point with its declared binding table
//! ([`KernelDef`]: slot, WGSL name, host resource), compiled once into
//! [`Kernels`]. Bind groups are made from these tables alone
//! ([`Kernels::bind`]), and tests/gpu.rs checks every table against the
//! shader through naga (each name at its slot, exactly the globals the
//! entry point uses).

use super::shaders::Module;
use crate::gpu::resources::{self, Binding, KernelDef};
use crate::gpu::GpuContext;
use std::collections::HashMap;

/// Which buffer of a ping-pong pair: the one read (current) or the one
/// written (next).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Side {
    Cur,
    Next,
}

/// What the host binds at a slot: the stepper's buffers by role.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Res {
    Params,
    Cells(Side),
    Pos(Side),
    View(Side),
    Ids(Side),
    Keys,
    Counts,
    Starts,
    Perm,
    Forces,
    ListEntries,
    ListCounts,
    BuiltAt,
    Overflowed,
    ListState,
    ListArgs,
    PopParams,
    Counters,
    Crowd,
    Candidates,
    Partials,
    Dead,
    ScanInfo,
    ScanData,
    ScanSums,
    GridNodes,
    GridInfo,
    DistValues,
    DistInfo,
}

/// A packing kernel's definition.
pub type Kernel = KernelDef<Module, Res>;

const fn b(slot: u32, name: &'static str, res: Res) -> Binding<Res> {
    Binding { slot, name, res }
}

use Res::*;
use Side::{Cur, Next};

/// Group 1 of the kernels that sample the field and distance grids.
pub const GRIDS: &[Binding<Res>] =
    &[b(0, "grid_nodes", GridNodes), b(1, "grid_info", GridInfo), b(2, "dist_values", DistValues), b(3, "dist_info", DistInfo)];

pub const CELL_KEYS: Kernel = Kernel {
    module: Module::Sort,
    entry: "cell_keys",
    bindings: &[b(0, "prm", Params), b(1, "cells_in", Cells(Cur)), b(2, "keys", Keys), b(3, "counts", Counts)],
};
pub const SCATTER_SLOTS: Kernel = Kernel {
    module: Module::Sort,
    entry: "scatter_slots",
    bindings: &[b(0, "prm", Params), b(2, "keys", Keys), b(3, "counts", Counts), b(4, "starts", Starts), b(12, "perm", Perm)],
};
pub const BUCKET_ORDER: Kernel =
    Kernel { module: Module::Sort, entry: "bucket_order", bindings: &[b(0, "prm", Params), b(4, "starts", Starts), b(12, "perm", Perm)] };
pub const GATHER: Kernel = Kernel {
    module: Module::Sort,
    entry: "gather",
    bindings: &[
        b(0, "prm", Params),
        b(1, "cells_in", Cells(Cur)),
        b(5, "dst", Cells(Next)),
        b(6, "src_ids", Ids(Cur)),
        b(7, "dst_ids", Ids(Next)),
        b(8, "dst_pos", Pos(Next)),
        b(9, "dst_view", View(Next)),
        b(12, "perm", Perm),
    ],
};
pub const SCAN_BLOCKS: Kernel = Kernel {
    module: Module::Scan,
    entry: "scan_blocks",
    bindings: &[b(0, "scan_info", ScanInfo), b(1, "data", ScanData), b(2, "sums", ScanSums)],
};
pub const ADD_BLOCK_SUMS: Kernel = Kernel { entry: "add_block_sums", ..SCAN_BLOCKS };
pub const STEP: Kernel = Kernel {
    module: Module::Bubbles,
    entry: "step",
    bindings: &[
        b(0, "prm", Params),
        b(1, "cur", Cells(Cur)),
        b(2, "starts", Starts),
        b(3, "next", Cells(Next)),
        b(5, "cur_pos", Pos(Cur)),
        b(6, "next_pos", Pos(Next)),
        b(7, "cur_view", View(Cur)),
        b(8, "next_view", View(Next)),
    ],
};
pub const STEP_LISTED: Kernel = Kernel {
    module: Module::Bubbles,
    entry: "step_listed",
    bindings: &[
        b(0, "prm", Params),
        b(1, "cur", Cells(Cur)),
        b(3, "next", Cells(Next)),
        b(4, "force_out", Forces),
        b(6, "next_pos", Pos(Next)),
        b(7, "cur_view", View(Cur)),
        b(8, "next_view", View(Next)),
        b(9, "nlist", ListEntries),
        b(10, "ncount", ListCounts),
        b(11, "build_pos", BuiltAt),
        b(12, "lstate", ListState),
    ],
};
pub const FORCES: Kernel = Kernel {
    module: Module::Bubbles,
    entry: "forces",
    bindings: &[
        b(0, "prm", Params),
        b(1, "cur", Cells(Cur)),
        b(2, "starts", Starts),
        b(4, "force_out", Forces),
        b(5, "cur_pos", Pos(Cur)),
        b(7, "cur_view", View(Cur)),
    ],
};
pub const OVERFLOW_FORCES: Kernel = Kernel {
    module: Module::Bubbles,
    entry: "overflow_forces",
    bindings: &[
        b(0, "prm", Params),
        b(1, "cur", Cells(Cur)),
        b(2, "starts", Starts),
        b(4, "force_out", Forces),
        b(5, "cur_pos", Pos(Cur)),
        b(7, "cur_view", View(Cur)),
        b(12, "lstate", ListState),
        b(13, "overflowed", Overflowed),
    ],
};
pub const BUILD_LISTS: Kernel = Kernel {
    module: Module::Lists,
    entry: "build_lists",
    bindings: &[
        b(0, "prm", Params),
        b(1, "cur_pos", Pos(Cur)),
        b(2, "starts", Starts),
        b(3, "nlist", ListEntries),
        b(4, "ncount", ListCounts),
        b(5, "build_pos", BuiltAt),
        b(6, "lstate", ListState),
        b(7, "cur_cells", Cells(Cur)),
        b(11, "overflowed", Overflowed),
    ],
};
pub const DECIDE: Kernel = Kernel {
    module: Module::Lists,
    entry: "decide",
    bindings: &[b(0, "prm", Params), b(6, "lstate", ListState), b(10, "build_args", ListArgs)],
};
pub const INVALIDATE: Kernel = Kernel { module: Module::Lists, entry: "invalidate", bindings: &[b(6, "lstate", ListState)] };
pub const OVERFLOW_ARGS: Kernel =
    Kernel { module: Module::Lists, entry: "overflow_args", bindings: &[b(6, "lstate", ListState), b(10, "build_args", ListArgs)] };
pub const SPEED_STATS: Kernel = Kernel {
    module: Module::Population,
    entry: "speed_stats",
    bindings: &[
        b(0, "prm", Params),
        b(1, "cells", Cells(Cur)),
        b(5, "pop", PopParams),
        b(6, "counters", Counters),
        b(9, "partial_sums", Partials),
    ],
};
pub const CROWDING: Kernel = Kernel {
    module: Module::Population,
    entry: "crowding",
    bindings: &[
        b(0, "prm", Params),
        b(1, "cells", Cells(Cur)),
        b(2, "starts", Starts),
        b(3, "pos", Pos(Cur)),
        b(4, "ids", Ids(Cur)),
        b(5, "pop", PopParams),
        b(6, "counters", Counters),
        b(7, "crowd_out", Crowd),
    ],
};
pub const CANDIDATES: Kernel = Kernel {
    module: Module::Population,
    entry: "candidates",
    bindings: &[
        b(0, "prm", Params),
        b(1, "cells", Cells(Cur)),
        b(2, "starts", Starts),
        b(3, "pos", Pos(Cur)),
        b(4, "ids", Ids(Cur)),
        b(5, "pop", PopParams),
        b(6, "counters", Counters),
        b(8, "cand_out", Candidates),
    ],
};
pub const MARK_DEAD: Kernel = Kernel {
    module: Module::Population,
    entry: "mark_dead",
    bindings: &[b(5, "pop", PopParams), b(10, "dead_slots", Dead), b(11, "cells_rw", Cells(Cur))],
};

/// Every packing kernel, with the group-1 table of those that sample the
/// grids.
pub const ALL: [(Kernel, Option<&[Binding<Res>]>); 18] = [
    (CELL_KEYS, None),
    (SCATTER_SLOTS, None),
    (BUCKET_ORDER, None),
    (GATHER, None),
    (SCAN_BLOCKS, None),
    (ADD_BLOCK_SUMS, None),
    (STEP, Some(GRIDS)),
    (STEP_LISTED, Some(GRIDS)),
    (FORCES, None),
    (OVERFLOW_FORCES, None),
    (BUILD_LISTS, None),
    (DECIDE, None),
    (INVALIDATE, None),
    (OVERFLOW_ARGS, None),
    (SPEED_STATS, None),
    (CROWDING, None),
    (CANDIDATES, Some(GRIDS)),
    (MARK_DEAD, None),
];

/// The compiled kernels (compiled once; buffers come and go).
pub struct Kernels {
    pub ctx: GpuContext,
    pipes: HashMap<&'static str, wgpu::ComputePipeline>,
}

impl Kernels {
    /// Compiles every packing kernel on `ctx`.
    pub fn compile(ctx: GpuContext) -> Self {
        let d = &ctx.device;
        let modules: HashMap<Module, wgpu::ShaderModule> =
            Module::ALL.iter().map(|&m| (m, resources::module(d, m.file(), m.source()))).collect();
        let pipes = ALL.iter().map(|(k, _)| (k.entry, resources::pipeline(d, &modules[&k.module], k.entry))).collect();
        Self { ctx, pipes }
    }

    /// The adapter, in words.
    pub fn describe(&self) -> String {
        self.ctx.describe()
    }

    /// The device back.
    pub fn into_context(self) -> GpuContext {
        self.ctx
    }

    /// The pipeline of `k`.
    pub fn pipe(&self, k: &Kernel) -> &wgpu::ComputePipeline {
        &self.pipes[k.entry]
    }

    /// `k`'s group-0 bind group, each binding bound to `resolve`'s buffer.
    pub fn bind<'a>(&self, k: &Kernel, resolve: impl Fn(Res) -> &'a wgpu::Buffer) -> wgpu::BindGroup {
        resources::bind_table(&self.ctx.device, self.pipe(k), 0, k.bindings, resolve)
    }

    /// `k`'s group-1 bind group (the grids).
    pub fn bind_grids<'a>(&self, k: &Kernel, resolve: impl Fn(Res) -> &'a wgpu::Buffer) -> wgpu::BindGroup {
        resources::bind_table(&self.ctx.device, self.pipe(k), 1, GRIDS, resolve)
    }
}
