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

// The bindings of each module: a slot always binds one WGSL variable of
// its module, so the kernels' tables below list these.
mod sort {
    use super::*;
    pub const PRM: Binding<Res> = b(0, "prm", Params);
    pub const CELLS_IN: Binding<Res> = b(1, "cells_in", Cells(Cur));
    pub const KEYS: Binding<Res> = b(2, "keys", Keys);
    pub const COUNTS: Binding<Res> = b(3, "counts", Counts);
    pub const STARTS: Binding<Res> = b(4, "starts", Starts);
    pub const DST: Binding<Res> = b(5, "dst", Cells(Next));
    pub const SRC_IDS: Binding<Res> = b(6, "src_ids", Ids(Cur));
    pub const DST_IDS: Binding<Res> = b(7, "dst_ids", Ids(Next));
    pub const DST_POS: Binding<Res> = b(8, "dst_pos", Pos(Next));
    pub const DST_VIEW: Binding<Res> = b(9, "dst_view", View(Next));
    pub const PERM: Binding<Res> = b(12, "perm", Perm);
}

mod bubbles {
    use super::*;
    pub const PRM: Binding<Res> = b(0, "prm", Params);
    pub const CUR: Binding<Res> = b(1, "cur", Cells(Cur));
    pub const STARTS: Binding<Res> = b(2, "starts", Starts);
    pub const NEXT: Binding<Res> = b(3, "next", Cells(Next));
    pub const FORCE_OUT: Binding<Res> = b(4, "force_out", Forces);
    pub const CUR_POS: Binding<Res> = b(5, "cur_pos", Pos(Cur));
    pub const NEXT_POS: Binding<Res> = b(6, "next_pos", Pos(Next));
    pub const CUR_VIEW: Binding<Res> = b(7, "cur_view", View(Cur));
    pub const NEXT_VIEW: Binding<Res> = b(8, "next_view", View(Next));
    pub const NLIST: Binding<Res> = b(9, "nlist", ListEntries);
    pub const NCOUNT: Binding<Res> = b(10, "ncount", ListCounts);
    pub const BUILD_POS: Binding<Res> = b(11, "build_pos", BuiltAt);
    pub const LSTATE: Binding<Res> = b(12, "lstate", ListState);
    pub const OVERFLOWED: Binding<Res> = b(13, "overflowed", Overflowed);
}

mod lists {
    use super::*;
    pub const PRM: Binding<Res> = b(0, "prm", Params);
    pub const CUR_POS: Binding<Res> = b(1, "cur_pos", Pos(Cur));
    pub const STARTS: Binding<Res> = b(2, "starts", Starts);
    pub const NLIST: Binding<Res> = b(3, "nlist", ListEntries);
    pub const NCOUNT: Binding<Res> = b(4, "ncount", ListCounts);
    pub const BUILD_POS: Binding<Res> = b(5, "build_pos", BuiltAt);
    pub const LSTATE: Binding<Res> = b(6, "lstate", ListState);
    pub const CUR_CELLS: Binding<Res> = b(7, "cur_cells", Cells(Cur));
    pub const BUILD_ARGS: Binding<Res> = b(10, "build_args", ListArgs);
    pub const OVERFLOWED: Binding<Res> = b(11, "overflowed", Overflowed);
}

mod population {
    use super::*;
    pub const PRM: Binding<Res> = b(0, "prm", Params);
    pub const CELLS: Binding<Res> = b(1, "cells", Cells(Cur));
    pub const STARTS: Binding<Res> = b(2, "starts", Starts);
    pub const POS: Binding<Res> = b(3, "pos", Pos(Cur));
    pub const IDS: Binding<Res> = b(4, "ids", Ids(Cur));
    pub const POP: Binding<Res> = b(5, "pop", PopParams);
    pub const COUNTERS: Binding<Res> = b(6, "counters", Counters);
    pub const CROWD_OUT: Binding<Res> = b(7, "crowd_out", Crowd);
    pub const CAND_OUT: Binding<Res> = b(8, "cand_out", Candidates);
    pub const PARTIAL_SUMS: Binding<Res> = b(9, "partial_sums", Partials);
    pub const DEAD_SLOTS: Binding<Res> = b(10, "dead_slots", Dead);
    pub const CELLS_RW: Binding<Res> = b(11, "cells_rw", Cells(Cur));
}

pub const CELL_KEYS: Kernel =
    Kernel { module: Module::Sort, entry: "cell_keys", bindings: &[sort::PRM, sort::CELLS_IN, sort::KEYS, sort::COUNTS] };
pub const SCATTER_SLOTS: Kernel =
    Kernel { module: Module::Sort, entry: "scatter_slots", bindings: &[sort::PRM, sort::KEYS, sort::COUNTS, sort::STARTS, sort::PERM] };
pub const BUCKET_ORDER: Kernel = Kernel { module: Module::Sort, entry: "bucket_order", bindings: &[sort::PRM, sort::STARTS, sort::PERM] };
pub const GATHER: Kernel = Kernel {
    module: Module::Sort,
    entry: "gather",
    bindings: &[sort::PRM, sort::CELLS_IN, sort::DST, sort::SRC_IDS, sort::DST_IDS, sort::DST_POS, sort::DST_VIEW, sort::PERM],
};
pub const SCAN_BLOCKS: Kernel = Kernel {
    module: Module::Scan,
    entry: "scan_blocks",
    bindings: &[b(0, "scan_info", ScanInfo), b(1, "data", ScanData), b(2, "sums", ScanSums)],
};
pub const ADD_BLOCK_SUMS: Kernel = Kernel { entry: "add_block_sums", ..SCAN_BLOCKS };
pub const STEP: Kernel = {
    use bubbles::*;
    Kernel { module: Module::Bubbles, entry: "step", bindings: &[PRM, CUR, STARTS, NEXT, CUR_POS, NEXT_POS, CUR_VIEW, NEXT_VIEW] }
};
pub const STEP_LISTED: Kernel = {
    use bubbles::*;
    Kernel {
        module: Module::Bubbles,
        entry: "step_listed",
        bindings: &[PRM, CUR, NEXT, FORCE_OUT, NEXT_POS, CUR_VIEW, NEXT_VIEW, NLIST, NCOUNT, BUILD_POS, LSTATE],
    }
};
pub const FORCES: Kernel = {
    use bubbles::*;
    Kernel { module: Module::Bubbles, entry: "forces", bindings: &[PRM, CUR, STARTS, FORCE_OUT, CUR_POS, CUR_VIEW] }
};
pub const OVERFLOW_FORCES: Kernel = {
    use bubbles::*;
    Kernel {
        module: Module::Bubbles,
        entry: "overflow_forces",
        bindings: &[PRM, CUR, STARTS, FORCE_OUT, CUR_POS, CUR_VIEW, LSTATE, OVERFLOWED],
    }
};
pub const BUILD_LISTS: Kernel = {
    use lists::*;
    Kernel {
        module: Module::Lists,
        entry: "build_lists",
        bindings: &[PRM, CUR_POS, STARTS, NLIST, NCOUNT, BUILD_POS, LSTATE, CUR_CELLS, OVERFLOWED],
    }
};
pub const DECIDE: Kernel = Kernel { module: Module::Lists, entry: "decide", bindings: &[lists::PRM, lists::LSTATE, lists::BUILD_ARGS] };
pub const INVALIDATE: Kernel = Kernel { module: Module::Lists, entry: "invalidate", bindings: &[lists::LSTATE] };
pub const OVERFLOW_ARGS: Kernel = Kernel { module: Module::Lists, entry: "overflow_args", bindings: &[lists::LSTATE, lists::BUILD_ARGS] };
pub const SPEED_STATS: Kernel = {
    use population::*;
    Kernel { module: Module::Population, entry: "speed_stats", bindings: &[PRM, CELLS, POP, COUNTERS, PARTIAL_SUMS] }
};
pub const CROWDING: Kernel = {
    use population::*;
    Kernel { module: Module::Population, entry: "crowding", bindings: &[PRM, CELLS, STARTS, POS, IDS, POP, COUNTERS, CROWD_OUT] }
};
pub const CANDIDATES: Kernel = {
    use population::*;
    Kernel { module: Module::Population, entry: "candidates", bindings: &[PRM, CELLS, STARTS, POS, IDS, POP, COUNTERS, CAND_OUT] }
};
pub const MARK_DEAD: Kernel =
    Kernel { module: Module::Population, entry: "mark_dead", bindings: &[population::POP, population::DEAD_SLOTS, population::CELLS_RW] };
pub const HOLD_ALL: Kernel = Kernel { module: Module::Population, entry: "hold_all", bindings: &[population::PRM, population::CELLS_RW] };
pub const RELEASE_NEAR: Kernel = {
    use population::*;
    Kernel { module: Module::Population, entry: "release_near", bindings: &[PRM, STARTS, POS, POP, CAND_OUT, CELLS_RW] }
};
pub const ZERO_HELD: Kernel = Kernel { module: Module::Population, entry: "zero_held", bindings: &[population::PRM, population::CELLS_RW] };

/// Every packing kernel, with the group-1 table of those that sample the
/// grids.
pub const ALL: [(Kernel, Option<&[Binding<Res>]>); 21] = [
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
    (HOLD_ALL, None),
    (RELEASE_NEAR, None),
    (ZERO_HELD, None),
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
