//! The interior packing kernel on the GPU (wgsl/sort.wgsl, scan.wgsl,
//! bubbles.wgsl): the same model as [`crate::packing::kernel::CpuStepper`]
//! (paper Section 6), in f32, over a cell buffer sorted by uniform-grid
//! bucket.
//!
//! Per re-sort: bucket keys and counts, an exclusive scan of the counts
//! into bucket starts, a scatter into bucket order (ids carried along so
//! results map back to the caller's order). Per iteration: one kernel that
//! finds each cell's neighbours, sums their pair forces (reading each
//! neighbour's centre, size and frame quaternion as one 32-byte record)
//! and integrates m x'' = F - c x' (ping-pong buffers, so every force sees
//! the old positions). The neighbours come from lists (wgsl/lists.wgsl:
//! built on the device when a re-sort or the cells' motion since the last
//! build needs it, read in order) or, without lists, from a walk over the
//! rows of the (2 span + 1)^3 buckets around the cell that the ball of
//! reach can touch, listing the cells within reach (the distance test
//! reads a separate 16-byte centre+size buffer). `span` bucket sides cover
//! the interaction reach of the largest cell (plus the lists' skin) plus
//! the drift a neighbour may make since the last sort: a
//! cell moves at most `max_step` d per iteration (the integrator's cap), so
//! re-sorting every `resort_every` iterations needs no readback to stay
//! exact. Within a bucket the scatter's order depends on atomics, so the
//! summation order (and the last bits of the result) can differ from run to
//! run; the CPU path is the deterministic one.
//!
//! The cells stay on the device for a whole stage: containment by the
//! distance grid in the step kernel, and population control through the
//! statistics kernels of wgsl/population.wgsl (`super::population`):
//! deleted cells are marked and sorted out of range, added cells are
//! appended into spare capacity.

use super::readback::Snapshots;
use super::{shaders, GpuContext, GpuError};
use crate::field::FieldGrid;
use crate::geometry::DistanceGrid;
use crate::packing::kernel::CellSet;
use crate::packing::model::{Dynamics, ForceModel, REACH};
use bytemuck::{Pod, Zeroable};
use glam::DVec3;
use std::borrow::Cow;
use wgpu::util::DeviceExt;

/// A cell as the shaders see it (`Cell` in wgsl/shared/cells.wgsl).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct GpuCell {
    pub pos: [f32; 3],
    pub size: f32,
    pub vel: [f32; 3],
    /// 1 if the cell moves.
    pub mobile: u32,
    /// Frame axis u (w component unused).
    pub u: [f32; 4],
    /// Frame axis v; w = u x v.
    pub v: [f32; 4],
}

/// Grid and dynamics (`PackParams` in wgsl/shared/cells.wgsl).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct PackParams {
    pub origin: [f32; 3],
    pub h: f32,
    pub dims: [u32; 3],
    pub n: u32,
    pub k: f32,
    pub mass: f32,
    pub damping: f32,
    pub dt: f32,
    pub max_step: f32,
    /// 0 paper, 1 reciprocal, 2 main only.
    pub model: u32,
    pub buckets: u32,
    /// Bit 0: re-sample frame and size from the field grid each step;
    /// bit 1: keep moving cells `wall_margin` d inside by the distance
    /// grid; bit 2: each pair once (wgsl/pairs.wgsl); bit 3: the listed
    /// kernels' threads in tile order (`tile`).
    pub flags: u32,
    pub wall_margin: f32,
    /// Buckets searched on either side (the bucket side is the reach
    /// divided by it): 1 searches 27 buckets, 2 searches 125 smaller ones,
    /// about half the volume.
    pub span: u32,
    /// Neighbour-list halves (16-bit steps) each cell has room for (0: no
    /// lists; the step walks the buckets).
    pub list_width: u32,
    /// Words between a cell's consecutive list words (the capacity).
    pub list_stride: u32,
    /// How far beyond its reach a cell's list reaches (absolute length).
    pub skin: f32,
    /// Halves of the room for the list's first segment, the cells within
    /// reach at the build (the rest holds those within the skin only).
    pub list_near: u32,
    /// The interaction reach of the largest cell the stage can have
    /// (REACH times its size; with the skin and the measured drift, how far
    /// the list build walks).
    pub reach_max: f32,
    /// Sub-buckets per axis in the sort key (1: none): within a bucket the
    /// cells go in sub-bucket order, so a wave's cells are compact at a
    /// finer scale than the bucket.
    pub sub: u32,
    /// With flags bit 3, the side in buckets of the tiles by which the
    /// listed kernels' threads take the cells (wgsl/shared/order.wgsl);
    /// 0 otherwise.
    pub tile: u32,
    pub pad: [u32; 3],
}

impl PackParams {
    /// Keys of the tile order (wgsl/sort.wgsl, order_keys): the tiles of
    /// `tile`^3 buckets covering the grid, times the buckets a tile has
    /// room for (the deleted cells' key is the next one).
    pub fn order_keys(&self) -> u64 {
        let t = self.tile.max(1) as u64;
        self.dims.iter().map(|&d| (d as u64).div_ceil(t)).product::<u64>() * t.pow(3)
    }

    /// Sort keys of `buckets` buckets of `sub`^3 sub-buckets each (the
    /// deleted cells' key is the next one).
    fn sort_keys_of(buckets: u64, sub: u32) -> u64 {
        buckets * (sub as u64).pow(3)
    }

    /// The sort keys of the grid (wgsl/shared/cells.wgsl, sort_key).
    pub fn sort_keys(&self) -> u64 {
        Self::sort_keys_of(self.buckets as u64, self.sub)
    }
}

/// Origin, spacing and node counts of a sampled grid (`FieldGridInfo` in
/// wgsl/shared/field_grid.wgsl, `DistanceGridInfo` in
/// wgsl/shared/distance_grid.wgsl).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct GridInfo {
    pub origin: [f32; 3],
    pub spacing: f32,
    pub dims: [u32; 3],
    pub pad: u32,
}

/// Length of one scan level (`ScanInfo` in wgsl/scan.wgsl).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct ScanInfo {
    pub len: u32,
    pub pad: [u32; 3],
}

/// Values per scan block (wgsl/scan.wgsl).
const SCAN_BLOCK: u32 = 1024;
/// Threads per workgroup of the 1-D kernels.
const WG: u32 = 64;
/// Most workgroups per dispatch dimension.
const MAX_GROUPS: u32 = 65535;

fn model_code(m: ForceModel) -> u32 {
    match m {
        ForceModel::Paper => 0,
        ForceModel::Reciprocal => 1,
        ForceModel::MainOnly => 2,
    }
}

/// A 2-D workgroup grid for `n` threads of `WG` (the shaders index rows of
/// `nwg.x * 64`).
pub(super) fn groups(n: u32) -> (u32, u32) {
    workgroup_grid(n.div_ceil(WG), MAX_GROUPS)
}

/// `g` workgroups (at least one) as a 2-D grid of rows of at most `row`
/// (the shaders number them `wid.x + wid.y * nwg.x` and skip those past
/// the last).
fn workgroup_grid(g: u32, row: u32) -> (u32, u32) {
    let g = g.max(1);
    if g <= row {
        (g, 1)
    } else {
        (row, g.div_ceil(row))
    }
}

/// One level of the scan: its info, its data buffer and block sums.
struct ScanLevel {
    blocks: u32,
    sums: wgpu::Buffer,
    bind_scan: wgpu::BindGroup,
    bind_add: Option<wgpu::BindGroup>,
}

/// The exclusive prefix scan of a u32 buffer in place (wgsl/scan.wgsl):
/// a level over the data, then one over each level's block sums until one
/// block is left; the block sums are added back level by level.
struct Scan {
    levels: Vec<ScanLevel>,
    /// Bytes of the block sums.
    bytes: u64,
}

impl Scan {
    /// The levels for the first `len` values of `data`.
    fn new(d: &wgpu::Device, k: &Kernels, data: &wgpu::Buffer, len: u32) -> Self {
        let mut levels: Vec<ScanLevel> = Vec::new();
        let mut len = len;
        let mut bytes = 0;
        loop {
            let blocks = len.div_ceil(SCAN_BLOCK);
            let sums = storage(d, "scan-sums", blocks as u64 * 4);
            bytes += blocks as u64 * 4;
            let info = uniform(d, "scan-info", &ScanInfo { len, pad: [0; 3] });
            let data = levels.last().map(|l| &l.sums).unwrap_or(data);
            let bind_scan = bind(d, &k.scan_pipe, 0, &[(0, &info), (1, data), (2, &sums)]);
            let bind_add = (blocks > 1).then(|| bind(d, &k.add_pipe, 0, &[(0, &info), (1, data), (2, &sums)]));
            levels.push(ScanLevel { blocks, sums, bind_scan, bind_add });
            if blocks <= 1 {
                break;
            }
            len = blocks;
        }
        Self { levels, bytes }
    }

    /// Records the scan in a pass, at most `row` workgroups a dispatch row
    /// (MAX_GROUPS but in tests).
    fn encode(&self, p: &mut wgpu::ComputePass, k: &Kernels, row: u32) {
        p.set_pipeline(&k.scan_pipe);
        for l in &self.levels {
            p.set_bind_group(0, &l.bind_scan, &[]);
            let (x, y) = workgroup_grid(l.blocks, row);
            p.dispatch_workgroups(x, y, 1);
        }
        p.set_pipeline(&k.add_pipe);
        for l in self.levels.iter().rev() {
            if let Some(b) = &l.bind_add {
                p.set_bind_group(0, b, &[]);
                let (x, y) = workgroup_grid(l.blocks, row);
                p.dispatch_workgroups(x, y, 1);
            }
        }
    }
}

/// The listed kernels' tile order (wgsl/sort.wgsl, order_counts and
/// order_fill; wgsl/shared/order.wgsl): each order key's cell count, its
/// scan, then the slots in tile order, after each re-sort's scatter.
struct OrderSort {
    /// Order keys, the deleted cells' included.
    keys: u32,
    starts: wgpu::Buffer,
    scan: Scan,
    counts: wgpu::BindGroup,
    fill: wgpu::BindGroup,
}

impl OrderSort {
    fn new(d: &wgpu::Device, k: &Kernels, params: &wgpu::Buffer, starts: &wgpu::Buffer, b: &CellBuffers, keys: u32) -> Self {
        let order_starts = storage(d, "order-starts", keys as u64 * 4);
        let scan = Scan::new(d, k, &order_starts, keys);
        let counts = bind(d, &k.order_counts_pipe, 0, &[(0, params), (4, starts), (10, &order_starts)]);
        let fill = Self::fill_group(d, k, params, starts, &order_starts, b);
        Self { keys, starts: order_starts, scan, counts, fill }
    }

    /// The fill's bind group on `b`'s order buffer (again when it grows).
    fn fill_bind(&self, d: &wgpu::Device, k: &Kernels, params: &wgpu::Buffer, starts: &wgpu::Buffer, b: &CellBuffers) -> wgpu::BindGroup {
        Self::fill_group(d, k, params, starts, &self.starts, b)
    }

    fn fill_group(
        d: &wgpu::Device,
        k: &Kernels,
        params: &wgpu::Buffer,
        starts: &wgpu::Buffer,
        order_starts: &wgpu::Buffer,
        b: &CellBuffers,
    ) -> wgpu::BindGroup {
        let order = &b.lists.as_ref().expect("the tile order comes with lists").order;
        bind(d, &k.order_fill_pipe, 0, &[(0, params), (4, starts), (10, order_starts), (11, order)])
    }

    fn bytes(&self) -> u64 {
        self.keys as u64 * 4 + self.scan.bytes
    }

    /// Records the counts, their scan and the fill in `p`.
    fn encode(&self, p: &mut wgpu::ComputePass, k: &Kernels) {
        let (x, y) = groups(self.keys);
        p.set_pipeline(&k.order_counts_pipe);
        p.set_bind_group(0, &self.counts, &[]);
        p.dispatch_workgroups(x, y, 1);
        self.scan.encode(p, k, MAX_GROUPS);
        p.set_pipeline(&k.order_fill_pipe);
        p.set_bind_group(0, &self.fill, &[]);
        p.dispatch_workgroups(x, y, 1);
    }
}

/// GPU memory in use, in bytes.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct GpuMemory {
    pub cells: u64,
    pub grid: u64,
    pub total: u64,
}

/// The compiled kernels (compiled once; buffers come and go).
pub struct Kernels {
    pub(super) ctx: GpuContext,
    keys_pipe: wgpu::ComputePipeline,
    scatter_pipe: wgpu::ComputePipeline,
    scatter_slots_pipe: wgpu::ComputePipeline,
    bucket_order_pipe: wgpu::ComputePipeline,
    gather_pipe: wgpu::ComputePipeline,
    order_counts_pipe: wgpu::ComputePipeline,
    order_fill_pipe: wgpu::ComputePipeline,
    scan_pipe: wgpu::ComputePipeline,
    add_pipe: wgpu::ComputePipeline,
    step_pipe: wgpu::ComputePipeline,
    step_list_pipe: wgpu::ComputePipeline,
    build_pipe: wgpu::ComputePipeline,
    decide_pipe: wgpu::ComputePipeline,
    overflow_args_pipe: wgpu::ComputePipeline,
    overflow_pipe: wgpu::ComputePipeline,
    invalidate_pipe: wgpu::ComputePipeline,
    force_pipe: wgpu::ComputePipeline,
    pub(super) stats_pipe: wgpu::ComputePipeline,
    pub(super) crowd_pipe: wgpu::ComputePipeline,
    pub(super) cand_pipe: wgpu::ComputePipeline,
    pub(super) dead_pipe: wgpu::ComputePipeline,
    /// The pair-once step's kernels (wgsl/pairs.wgsl), where the adapter
    /// has float atomics.
    pairs: Option<PairPipes>,
}

/// The kernels of the step that finds each pair's force once.
struct PairPipes {
    forces: wgpu::ComputePipeline,
    integrate: wgpu::ComputePipeline,
    overflow: wgpu::ComputePipeline,
}

impl Kernels {
    /// The adapter, in words.
    pub fn describe(&self) -> String {
        self.ctx.describe()
    }

    /// Compiles the packing kernels on `ctx`, with the default options.
    pub fn compile(ctx: GpuContext) -> Self {
        Self::compile_with(ctx, &KernelOptions::default())
    }

    /// Compiles the packing kernels on `ctx`.
    pub fn compile_with(ctx: GpuContext, opts: &KernelOptions) -> Self {
        let d = &ctx.device;
        let checks = opts.checks;
        let sort_m = module(d, "sort", shaders::sort(), checks);
        let scan_m = module(d, "scan", shaders::SCAN.to_string(), checks);
        let bub_m = module(d, "bubbles", shaders::bubbles(), checks);
        let pop_m = module(d, "population", shaders::population(), checks);
        let list_m = module(d, "lists", shaders::lists(), checks);
        let bub_constants = [
            ("PROBE", opts.probe as f64),
            ("PREFETCH", if opts.prefetch { 1.0 } else { 0.0 }),
            ("SKIP_CORNERS", if opts.skip_corners { 1.0 } else { 0.0 }),
            ("SAME_FRAMES", if opts.same_frames { 1.0 } else { 0.0 }),
            ("OWN_QUAT", if opts.own_quat { 1.0 } else { 0.0 }),
        ];
        let pairs = ctx.float_atomics.then(|| {
            let m = module(d, "pairs", shaders::pairs(), checks);
            PairPipes {
                forces: pipeline(d, &m, "pair_forces", &bub_constants),
                integrate: pipeline(d, &m, "integrate_pairs", &bub_constants),
                overflow: pipeline(d, &m, "overflow_pairs", &bub_constants),
            }
        });
        Self {
            pairs,
            keys_pipe: pipeline(d, &sort_m, "cell_keys", &[]),
            scatter_pipe: pipeline(d, &sort_m, "scatter", &[]),
            scatter_slots_pipe: pipeline(d, &sort_m, "scatter_slots", &[]),
            bucket_order_pipe: pipeline(d, &sort_m, "bucket_order", &[]),
            gather_pipe: pipeline(d, &sort_m, "gather", &[]),
            order_counts_pipe: pipeline(d, &sort_m, "order_counts", &[]),
            order_fill_pipe: pipeline(d, &sort_m, "order_fill", &[]),
            scan_pipe: pipeline(d, &scan_m, "scan_blocks", &[]),
            add_pipe: pipeline(d, &scan_m, "add_block_sums", &[]),
            step_pipe: pipeline(d, &bub_m, "step", &bub_constants),
            step_list_pipe: pipeline(d, &bub_m, "step_listed", &bub_constants),
            build_pipe: pipeline(d, &list_m, "build_lists", &[]),
            decide_pipe: pipeline(d, &list_m, "decide", &[]),
            overflow_args_pipe: pipeline(d, &list_m, "overflow_args", &[]),
            overflow_pipe: pipeline(d, &bub_m, "overflow_forces", &bub_constants),
            invalidate_pipe: pipeline(d, &list_m, "invalidate", &[]),
            force_pipe: pipeline(d, &bub_m, "forces", &bub_constants),
            stats_pipe: pipeline(d, &pop_m, "speed_stats", &[]),
            crowd_pipe: pipeline(d, &pop_m, "crowding", &[]),
            cand_pipe: pipeline(d, &pop_m, "candidates", &[]),
            dead_pipe: pipeline(d, &pop_m, "mark_dead", &[]),
            ctx,
        }
    }

    /// What the pair-once step (`StepperSetup::pair_once`) would lack with
    /// `setup` and `model` on these kernels, in words; `None` where it can
    /// run (the adapter's binding size, checked when the buffers are made,
    /// aside).
    pub fn pair_once_lacks(&self, setup: &StepperSetup, model: ForceModel) -> Option<&'static str> {
        if setup.skin.is_none() {
            Some("neighbour lists (a skin)")
        } else if model == ForceModel::Paper {
            Some("equal and opposite pair forces (the reciprocal or main-only model, not the paper's)")
        } else if self.pairs.is_none() {
            Some("float atomics (SHADER_FLOAT32_ATOMIC), which this adapter lacks")
        } else {
            None
        }
    }

    /// The exclusive prefix scan the re-sort runs over the bucket counts,
    /// of `values`, dispatched in rows of at most `row` workgroups (the
    /// re-sort's limit is 65535 a dimension; a smaller one tests the 2-D
    /// numbering on small inputs).
    pub fn exclusive_scan(&self, values: &[u32], row: u32) -> Result<Vec<u32>, GpuError> {
        let d = &self.ctx.device;
        let data = d.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("scan-data"),
            contents: if values.is_empty() { &[0u8; 4] } else { bytemuck::cast_slice(values) },
            usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC,
        });
        let scan = Scan::new(d, self, &data, values.len() as u32);
        let mut enc = d.create_command_encoder(&Default::default());
        {
            let mut p = enc.begin_compute_pass(&Default::default());
            scan.encode(&mut p, self, row.max(1));
        }
        self.ctx.queue.submit([enc.finish()]);
        let out = self.ctx.read_buffer(&data, values.len() as u64 * 4)?;
        Ok(bytemuck::pod_collect_to_vec::<u8, u32>(&out))
    }

    /// The device back (to compile the kernels again with other options).
    pub fn into_context(self) -> GpuContext {
        self.ctx
    }
}

/// What wgpu's shader translation adds to the kernels at run time.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ShaderChecks {
    /// wgpu's defaults: buffer bounds checks, a guard on every loop
    /// against running forever, guarded integer division.
    Full,
    /// Bounds checks only: every loop of the kernels counts over a finite
    /// range and every divisor is a nonzero bucket or row count, so the
    /// loop guards and division guards protect nothing.
    Bounds,
    /// None (for measuring what the bounds checks cost).
    None,
}

/// How the kernels are compiled.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct KernelOptions {
    pub checks: ShaderChecks,
    /// Measurement probe in the force kernels: 0 computes the model; 1
    /// walks the neighbourhood and lists the cells within reach but sums
    /// no pair force; 2 walks and tests distances, listing nothing; 4
    /// reads the lists and the listed cells' records but sums no pair
    /// force; 5 reads no list, each cell's own records alone, and
    /// integrates (the bench times the parts apart this way; 3, the pair-once
    /// step without its atomic adds, is gone: without the other cells'
    /// shares the cells fly apart and the lists overflow).
    pub probe: u32,
    /// Whether the listed steps load the next list entry's record before
    /// the current pair force (overlapping the load's latency, for the
    /// registers that record holds). Off by default: on an H100 at 10M
    /// cells (both ways, slot order, axes) the step took 5.11 ms with it
    /// and 4.22 ms without (the registers it holds cost more threads in
    /// flight than the overlap buys; benches/RESULTS.md, 2026-12-21).
    pub prefetch: bool,
    /// Whether the sub-bubble push skips the corners out of range (exact:
    /// a skipped corner pushes nothing); on by default, off to measure
    /// what its branches cost.
    pub skip_corners: bool,
    /// Whether the reciprocal model takes the paper's single push between
    /// cells of one frame and size, as the CPU's `pair_force` does (exact:
    /// the two pushes are opposite there); on by default, off to measure
    /// what it saves.
    pub same_frames: bool,
    /// Whether the kernels rotate into and out of a cell's own frame by its
    /// quaternion instead of its axes (the same rotation to rounding: 5
    /// fewer numbers held through the list loop, a few more multiplies a
    /// pair). On by default: on an H100 at 10M cells (prefetch off, both
    /// ways, slot order) a settled iteration took 4.05 ms with it and 4.33
    /// ms by the axes (benches/RESULTS.md, 2026-12-21).
    pub own_quat: bool,
}

impl Default for KernelOptions {
    fn default() -> Self {
        Self { checks: ShaderChecks::Bounds, probe: 0, prefetch: false, skip_corners: true, same_frames: true, own_quat: true }
    }
}

/// How a [`GpuStepper`] is set up beyond the cells and the dynamics.
#[derive(Clone, Copy, Debug)]
pub struct StepperSetup<'a> {
    /// Iterations between re-sorts (sets the bucket side).
    pub resort_every: u32,
    /// Re-sample each moving cell's frame and size from this grid after
    /// every step (as the CPU's interior stage does).
    pub field: Option<&'a FieldGrid>,
    /// Keep moving cells `wall_margin` d inside the domain by this grid.
    pub distance: Option<&'a DistanceGrid>,
    /// Interior cells' least distance to the wall, times d.
    pub wall_margin: f64,
    /// Room for this many added cells before the buffers must grow.
    pub spare: usize,
    /// Buckets searched on either side (`PackParams::span`).
    pub span: u32,
    /// Neighbour lists (wgsl/lists.wgsl) reaching this far beyond the
    /// reach, times the largest d; `None` walks the buckets every step.
    /// Lists are left out too where the adapter's binding size leaves
    /// room for fewer than [`MIN_LIST_WIDTH`] halves (16-bit entries) a
    /// cell.
    pub skin: Option<f64>,
    /// Sub-buckets per axis in the sort key (`PackParams::sub`; 1 to 4).
    pub sub_order: u32,
    /// 0: re-sort every `resort_every` iterations, whatever the cells did.
    /// N > 0 (with lists; without, the interval holds): re-sort only when
    /// the cells' measured drift needs it, read back every N iterations
    /// (at most `resort_every`). The bucket side still allows
    /// `resort_every - 1` iterations' drift; the stepper re-sorts before a
    /// batch of N steps could take a cell past that allowance, so settled
    /// cells are not re-sorted at all (issue 6: "re-sort only as often as
    /// cells move enough to need it").
    pub resort_check: u32,
    /// Each pair's force found once and added to both cells (Newton's
    /// third law; wgsl/pairs.wgsl): half the pair forces, for three float
    /// atomic adds a pair. Needs lists, the reciprocal or main-only model
    /// (the paper's pair forces are not equal and opposite) and an adapter
    /// with float atomics; [`GpuStepper::create`] says which is missing.
    pub pair_once: bool,
    /// Most halves (16-bit list entries) a cell's list gets room for
    /// (even, at least [`MIN_LIST_WIDTH`]; the adapter's binding size may
    /// allow fewer). `None`: [`MAX_LIST_WIDTH`], [`HALF_LIST_WIDTH`] for
    /// the pair-once step's lists (each pair once: half the entries). Less
    /// makes lists overflow (tests of the overflow path).
    pub list_room: Option<u32>,
    /// The listed kernels' threads take the cells tile by tile (tiles of
    /// about 64 cells' buckets; wgsl/shared/order.wgsl) instead of in
    /// slot order, a line of cells: the cells a workgroup's lists name
    /// then fill a compact box, about half as many to read. With lists
    /// only; the order is made at each re-sort.
    pub tiles: bool,
    /// Each re-sort keeps the cells of a bucket in their previous order (a
    /// stable counting sort: wgsl/sort.wgsl, scatter_slots, bucket_order,
    /// gather), so a run is the same on every run of one build and
    /// adapter. Off, the one-pass scatter places them in the order the
    /// threads arrive (a little faster; the last bits of the force sums,
    /// and so the packing, then vary from run to run). With
    /// `resort_check`, when the re-sorts come depends on when the drift
    /// read-backs arrive, so runs can differ there too (the GPU stage
    /// re-sorts on the interval).
    pub stable_sort: bool,
}

impl Default for StepperSetup<'_> {
    fn default() -> Self {
        Self {
            resort_every: 4,
            field: None,
            distance: None,
            wall_margin: 0.1,
            spare: 0,
            span: 1,
            skin: Some(DEFAULT_SKIN),
            sub_order: 1,
            resort_check: 0,
            pair_once: false,
            list_room: None,
            tiles: false,
            stable_sort: true,
        }
    }
}

/// The neighbour lists' skin by default, times the largest d: a list then
/// holds about 1.8 times the 32 cells within reach of the lattice packing
/// (the shell at sqrt(5) d), and lasts while no cell has moved 0.1 d. On
/// the H200 at 10M cells, 0.3 (the shell at sqrt(6) d too, about 80
/// entries) made the step 36 % slower and 0.1 saved 2 % on the step but
/// rebuilt twice as often (benches/RESULTS.md).
pub const DEFAULT_SKIN: f64 = 0.2;
/// Most neighbour-list halves (16-bit steps, wgsl/lists.wgsl) a cell gets
/// room for: 80 in the first segment (the cells within reach at the
/// build), 48 in the second (those within the skin only); the lattice
/// packing with a 0.2 d skin needs about 36 and 28.
pub const MAX_LIST_WIDTH: u32 = 128;
/// Room for the pair-once step's lists (each pair once, in the lower
/// slot's list: about half the entries): 50 halves in the first segment,
/// 30 in the second. Half of [`MAX_LIST_WIDTH`] overflowed 2 % of the
/// lists of a lattice of spacing 1 with sizes up to 1.2 (about 37 of
/// the 74 cells within reach in a half list).
pub const HALF_LIST_WIDTH: u32 = 80;
/// Fewest halves worth keeping lists for (below it the step walks).
pub const MIN_LIST_WIDTH: u32 = 32;

/// The room (in halves, even) for a list's first segment, the cells within
/// reach at the build, out of `width`: 5/8 of it (the lattice packing has
/// 32 cells within reach and, with a skin of 0.2 d, about 24 beyond;
/// the first slot's escape and the rows' steps past 16 bits take a few
/// more halves in the first).
fn near_room(width: u32) -> u32 {
    (width * 5 / 8) & !1
}

/// The neighbour lists (wgsl/lists.wgsl) of `capacity` cells.
struct ListBuffers {
    /// Halves a cell has room for (even).
    width: u32,
    /// Halves 2m, 2m + 1 of slot i's list at word m * capacity + i.
    entries: wgpu::Buffer,
    counts: wgpu::Buffer,
    /// Centre and size of each cell at the last build.
    built_at: wgpu::Buffer,
    /// The slots whose lists overflowed at the last build.
    overflowed: wgpu::Buffer,
    /// The pair-once step's accumulators (wgsl/pairs.wgsl, pair_acc).
    pair_acc: Option<wgpu::Buffer>,
    /// The listed kernels' thread order (wgsl/shared/order.wgsl): the
    /// slot of each thread's cell in tile order where `tiles` (else a
    /// 16-byte stand-in the kernels bind but do not read).
    order: wgpu::Buffer,
    tiles: bool,
}

/// What neighbour lists the buffers hold room for.
#[derive(Clone, Copy, Debug)]
struct ListRoom {
    /// Most halves a cell (0: no lists).
    halves: u32,
    /// The pair-once step's accumulators too.
    pairs: bool,
    /// The tile order's slots too.
    tiles: bool,
}

/// The per-cell buffers (sized for `capacity` cells).
pub(super) struct CellBuffers {
    pub(super) capacity: u32,
    pub(super) cells: [wgpu::Buffer; 2],
    /// Centre and size of each cell (what the candidate test reads).
    pub(super) pos: [wgpu::Buffer; 2],
    /// Each cell's centre, size and frame quaternion in one 32-byte record
    /// (`CellView` in wgsl/shared/cells.wgsl: what the pair force reads of
    /// a neighbour).
    view: [wgpu::Buffer; 2],
    pub(super) ids: [wgpu::Buffer; 2],
    keys: wgpu::Buffer,
    /// The stable scatter's old slot of each new slot (wgsl/sort.wgsl,
    /// perm).
    perm: wgpu::Buffer,
    forces: wgpu::Buffer,
    lists: Option<ListBuffers>,
}

impl CellBuffers {
    /// Buffers for `capacity` cells; neighbour lists of up to
    /// `room.halves` halves a cell too (and the pair-once accumulators
    /// where `room.pairs`) when a list buffer of at least
    /// [`MIN_LIST_WIDTH`] halves a cell fits in `max_binding` bytes.
    fn new(d: &wgpu::Device, capacity: u32, room: ListRoom, max_binding: u64) -> Self {
        let c = capacity as u64;
        let cell = std::mem::size_of::<GpuCell>() as u64;
        let (lists, pairs) = (room.halves > 0, room.pairs);
        let width = ((max_binding / (2 * c.max(1))).min(room.halves.min(MAX_LIST_WIDTH) as u64) as u32) & !1;
        let lists = (lists && width >= MIN_LIST_WIDTH).then(|| ListBuffers {
            width,
            entries: storage(d, "list-entries", c * width as u64 * 2),
            counts: storage(d, "list-counts", c * 4),
            built_at: storage(d, "list-built-at", c * 16),
            overflowed: storage(d, "list-overflowed", c * 4),
            pair_acc: pairs.then(|| storage(d, "pair-acc", c * 16)),
            order: storage(d, "thread-order", if room.tiles { c * 4 } else { 0 }),
            tiles: room.tiles,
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

    fn bytes(&self) -> u64 {
        let lists = self
            .lists
            .as_ref()
            .map_or(0, |l| l.width as u64 * 2 + 4 + 16 + 4 + if l.pair_acc.is_some() { 16 } else { 0 } + if l.tiles { 4 } else { 0 });
        self.capacity as u64 * (2 * std::mem::size_of::<GpuCell>() as u64 + 2 * 16 + 2 * 32 + 4 * 4 + 16 + lists)
    }

    /// The lists' width, 0 without lists.
    fn list_width(&self) -> u32 {
        self.lists.as_ref().map_or(0, |l| l.width)
    }
}

/// The field and distance grids the kernels sample (group 1).
struct GridBuffers {
    nodes: wgpu::Buffer,
    info: wgpu::Buffer,
    dist: wgpu::Buffer,
    dist_info: wgpu::Buffer,
    bytes: u64,
}

/// The interior kernel on a device: cells resident in GPU buffers, sorted
/// by bucket, stepped, counted and (population control) deleted and added
/// without leaving the device.
pub struct GpuStepper {
    pub(super) params: PackParams,
    pub(super) params_buf: wgpu::Buffer,
    pub(super) bufs: CellBuffers,
    counts: wgpu::Buffer,
    pub(super) starts: wgpu::Buffer,
    /// Which of `cells` holds the current state, which of `ids` the
    /// current order's ids (they change only when re-sorting).
    pub(super) cur: usize,
    pub(super) id_cur: usize,
    /// Step bind groups reading `cells[i]`, writing `cells[1 - i]` (the
    /// listed step's where there are lists).
    step_binds: [wgpu::BindGroup; 2],
    /// List builds reading `pos[i]`, and the decide / invalidate kernels'
    /// bind groups, where there are lists.
    list_binds: Option<ListBinds>,
    /// The lists' state (wgsl/lists.wgsl, lstate).
    list_state: wgpu::Buffer,
    /// The list build's indirect dispatch arguments (written by `decide`).
    list_args: wgpu::Buffer,
    /// The pair-once step's bind groups, where it is in use.
    pair_binds: Option<PairBinds>,
    /// The lists' room the buffers are made with (again when they grow).
    list_room: ListRoom,
    /// The field and distance grids for the step kernels (walking, listed)
    /// and the candidate kernel.
    step_grids: [wgpu::BindGroup; 2],
    pub(super) cand_grids: wgpu::BindGroup,
    _grids: GridBuffers,
    pub(super) k: Kernels,
    scan: Scan,
    /// The listed kernels' tile order, made at each re-sort (with
    /// `StepperSetup::tiles`).
    order: Option<OrderSort>,
    /// Id the next added cell gets (ids are the upload order, then the
    /// order of addition).
    pub(super) next_id: u32,
    /// Iterations between re-sorts (with `resort_check`, the drift the
    /// bucket side allows, in iterations' steps, plus one).
    pub resort_every: u32,
    /// Iterations between drift read-backs (0: re-sort on the interval).
    resort_check: u32,
    /// The drift since a sort the buckets allow, and the most a cell
    /// moves in one step (world units: max_step times the largest d).
    drift_allowance: f64,
    step_reach: f64,
    since_sort: u32,
    /// With `resort_check`: the lists' state as each batch of steps left
    /// it, read without draining the queue (the check reads the batch
    /// before last's while the last runs).
    drift_snaps: Option<Snapshots<DriftTag>>,
    /// How the drift checks so far were answered.
    pub drift_checks: DriftChecks,
    /// Re-sorts so far.
    pub sorts: u32,
    /// Whether re-sorts are stable (`StepperSetup::stable_sort`).
    stable_sort: bool,
    pub memory: GpuMemory,
    pub(super) pop: Option<super::population::PopBuffers>,
    /// Most population records a buffer may hold, below what the adapter
    /// allows (`GpuStepper::limit_records`; tests of the id halving).
    pub(super) record_limit: Option<u32>,
}

fn module(d: &wgpu::Device, name: &str, src: String, checks: ShaderChecks) -> wgpu::ShaderModule {
    let desc = wgpu::ShaderModuleDescriptor { label: Some(name), source: wgpu::ShaderSource::Wgsl(Cow::Owned(src)) };
    let runtime = match checks {
        ShaderChecks::Full => return d.create_shader_module(desc),
        ShaderChecks::Bounds => {
            // The kernels' loops all count over finite ranges (bucket slots,
            // rows, corners, scan levels) and their integer divisors are row
            // widths and bucket counts, never zero, so the loop and division
            // guards change no result.
            wgpu::ShaderRuntimeChecks { force_loop_bounding: false, int_div_checks: false, ..wgpu::ShaderRuntimeChecks::checked() }
        }
        // As above; and every index the kernels form is a slot below the
        // cell count, a bucket below the bucket count or a grid node clamped
        // into the grid (only `bench-pack --checks none` compiles this way).
        ShaderChecks::None => wgpu::ShaderRuntimeChecks::unchecked(),
    };
    // SAFETY: the checks left out guard against nothing these kernels do
    // (see each case above).
    unsafe { d.create_shader_module_trusted(desc, runtime) }
}

fn pipeline(d: &wgpu::Device, m: &wgpu::ShaderModule, entry: &str, constants: &[(&str, f64)]) -> wgpu::ComputePipeline {
    d.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
        label: Some(entry),
        layout: None,
        module: m,
        entry_point: Some(entry),
        compilation_options: wgpu::PipelineCompilationOptions { constants, ..Default::default() },
        cache: None,
    })
}

pub(super) fn storage(d: &wgpu::Device, label: &str, size: u64) -> wgpu::Buffer {
    d.create_buffer(&wgpu::BufferDescriptor {
        label: Some(label),
        size: size.max(16).next_multiple_of(4),
        usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    })
}

pub(super) fn bind(d: &wgpu::Device, p: &wgpu::ComputePipeline, group: u32, entries: &[(u32, &wgpu::Buffer)]) -> wgpu::BindGroup {
    let e: Vec<wgpu::BindGroupEntry> =
        entries.iter().map(|(b, buf)| wgpu::BindGroupEntry { binding: *b, resource: buf.as_entire_binding() }).collect();
    d.create_bind_group(&wgpu::BindGroupDescriptor { label: None, layout: &p.get_bind_group_layout(group), entries: &e })
}

fn uniform<T: Pod>(d: &wgpu::Device, label: &str, value: &T) -> wgpu::Buffer {
    d.create_buffer_init(&wgpu::util::BufferInitDescriptor {
        label: Some(label),
        contents: bytemuck::bytes_of(value),
        usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
    })
}

fn init(d: &wgpu::Device, label: &str, bytes: &[u8]) -> wgpu::Buffer {
    d.create_buffer_init(&wgpu::util::BufferInitDescriptor { label: Some(label), contents: bytes, usage: wgpu::BufferUsages::STORAGE })
}

impl GpuCell {
    /// A cell at rest at `x` with M's size and frame there.
    pub fn new(x: DVec3, metric: &crate::field::Metric, mobile: bool) -> Self {
        GpuCell {
            pos: x.as_vec3().to_array(),
            size: metric.size as f32,
            vel: [0.0; 3],
            mobile: mobile as u32,
            u: metric.frame.u.as_vec3().extend(0.0).to_array(),
            v: metric.frame.v.as_vec3().extend(0.0).to_array(),
        }
    }

    /// Cell `i` of `cells`.
    pub fn from_set(cells: &CellSet, i: usize) -> Self {
        GpuCell {
            vel: cells.v[i].as_vec3().to_array(),
            ..Self::new(cells.x[i], &crate::field::Metric { frame: cells.frame[i], size: cells.size[i] }, cells.mobile[i])
        }
    }

    pub fn position(&self) -> DVec3 {
        DVec3::new(self.pos[0] as f64, self.pos[1] as f64, self.pos[2] as f64)
    }

    pub fn velocity(&self) -> DVec3 {
        DVec3::new(self.vel[0] as f64, self.vel[1] as f64, self.vel[2] as f64)
    }
}

impl GridInfo {
    fn new(origin: DVec3, spacing: f64, dims: [u32; 3]) -> Self {
        GridInfo { origin: origin.as_vec3().to_array(), spacing: spacing as f32, dims, pad: 0 }
    }
}

impl GpuStepper {
    /// Uploads `cells` and prepares the kernels. `resort_every` sets how
    /// often the buffer is re-sorted (and so the bucket side).
    pub fn new(ctx: GpuContext, cells: &CellSet, dynamics: &Dynamics, resort_every: u32) -> Result<Self, GpuError> {
        Self::create(Kernels::compile(ctx), cells, dynamics, &StepperSetup { resort_every, ..Default::default() })
    }

    /// Like [`Self::new`], the moving cells re-oriented from `field`.
    pub fn with_field(
        ctx: GpuContext,
        cells: &CellSet,
        dynamics: &Dynamics,
        resort_every: u32,
        field: &FieldGrid,
    ) -> Result<Self, GpuError> {
        Self::create(Kernels::compile(ctx), cells, dynamics, &StepperSetup { resort_every, field: Some(field), ..Default::default() })
    }

    /// Uploads `cells` on compiled `k` as `setup` says.
    pub fn create(k: Kernels, cells: &CellSet, dynamics: &Dynamics, setup: &StepperSetup) -> Result<Self, GpuError> {
        let n = cells.len() as u32;
        if n == 0 {
            return Err(GpuError::Execution("no cells".into()));
        }
        let resort_every = setup.resort_every.max(1);
        // The largest size a cell can take: its own, or any the field grid
        // can give it.
        let grid_max = setup.field.map(|f| f.nodes.iter().map(|g| g.u[3] as f64).fold(0.0, f64::max)).unwrap_or(0.0);
        let dmax = cells.size.iter().cloned().fold(grid_max, f64::max);
        // A neighbour's bucket is where it was at the last sort: it may
        // have drifted max_step d per iteration since (the cell itself is
        // placed by its current position). The step right after a sort
        // sees no drift, the k-th after it k - 1 iterations'; the population
        // kernels, run after a step, see up to `resort_every` iterations',
        // one more than the allowance, which their radii (below one d, far
        // under the reach less max_step) leave room for. The list build
        // looks the skin further.
        let span = setup.span.clamp(1, 4);
        let skin = setup.skin.unwrap_or(0.0).max(0.0);
        let h = (REACH + skin + dynamics.max_step * (resort_every - 1) as f64) * dmax * (1.0 + 1e-6) / span as f64;
        let (mut lo, mut hi) = (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY));
        for p in &cells.x {
            lo = lo.min(*p);
            hi = hi.max(*p);
        }
        lo -= DVec3::splat(h);
        hi += DVec3::splat(h);
        let dims = ((hi - lo) / h).ceil().max(DVec3::ONE);
        let buckets = (dims.x * dims.y * dims.z) as u64;
        let sub = setup.sub_order.clamp(1, 4);
        let keys = PackParams::sort_keys_of(buckets, sub);
        if keys >= u32::MAX as u64 / 2 {
            return Err(GpuError::Execution(format!("{buckets} grid buckets ({keys} sort keys) are too many")));
        }
        let mut flags = 0;
        if setup.field.is_some() {
            flags |= 1;
        }
        if setup.distance.is_some() {
            flags |= 2;
        }
        if setup.pair_once {
            if let Some(m) = k.pair_once_lacks(setup, dynamics.model) {
                return Err(GpuError::Execution(format!("the pair-once step needs {m}")));
            }
            flags |= 4;
        }
        let mut params = PackParams {
            origin: lo.as_vec3().to_array(),
            h: h as f32,
            dims: [dims.x as u32, dims.y as u32, dims.z as u32],
            n,
            k: dynamics.k as f32,
            mass: dynamics.mass as f32,
            damping: dynamics.damping as f32,
            dt: dynamics.dt as f32,
            max_step: dynamics.max_step as f32,
            model: model_code(dynamics.model),
            buckets: buckets as u32,
            flags,
            wall_margin: setup.wall_margin as f32,
            span,
            list_width: 0,
            list_stride: 0,
            skin: (skin * dmax) as f32,
            list_near: 0,
            reach_max: (REACH * dmax * (1.0 + 1e-6)) as f32,
            sub,
            tile: 0,
            pad: [0; 3],
        };
        let capacity = n.saturating_add(setup.spare.min(u32::MAX as usize / 2) as u32);
        let ctx = &k.ctx;
        check_size(ctx, capacity)?;
        let d = &ctx.device;
        let max_binding = ctx.limits.max_storage_buffer_binding_size.min(ctx.limits.max_buffer_size);
        let host: Vec<GpuCell> = (0..cells.len()).map(|i| GpuCell::from_set(cells, i)).collect();
        let ids: Vec<u32> = (0..n).collect();
        // Allocation failures are reported as an error, not a panic.
        let oom = d.push_error_scope(wgpu::ErrorFilter::OutOfMemory);
        let list_room = ListRoom {
            halves: match (setup.skin, setup.list_room) {
                (None, _) => 0,
                (Some(_), Some(r)) => r.max(MIN_LIST_WIDTH),
                (Some(_), None) if setup.pair_once => HALF_LIST_WIDTH,
                (Some(_), None) => MAX_LIST_WIDTH,
            },
            pairs: setup.pair_once,
            tiles: setup.tiles,
        };
        let bufs = CellBuffers::new(d, capacity, list_room, max_binding);
        params.list_width = bufs.list_width();
        params.list_near = near_room(params.list_width);
        params.list_stride = capacity;
        if setup.tiles && bufs.lists.is_some() {
            // Tiles of about 64 cells' buckets (a workgroup's), at the
            // density of the upload.
            let per_bucket = n as f64 / buckets as f64;
            let side = ((64.0 / per_bucket).cbrt().round() as u32).clamp(1, 8);
            if side >= 2 {
                params.tile = side;
                params.flags |= 8;
            }
        }
        if params.tile > 0 && params.order_keys() >= u32::MAX as u64 / 2 {
            return Err(GpuError::Execution(format!("{} tile-order keys are too many", params.order_keys())));
        }
        ctx.queue.write_buffer(&bufs.cells[0], 0, bytemuck::cast_slice(&host));
        ctx.queue.write_buffer(&bufs.ids[0], 0, bytemuck::cast_slice(&ids));
        // One slot past the grid's keys for the deleted cells, one for the end.
        let slots = keys + 2;
        let counts = storage(d, "counts", slots * 4);
        let starts = storage(d, "starts", slots * 4);
        let params_buf = uniform(d, "params", &params);
        // The field grid and the distance grid; one-node stand-ins where
        // there is none.
        let (nodes_bytes, info) = match setup.field {
            Some(f) => (f.as_bytes().to_vec(), GridInfo::new(f.origin, f.spacing, f.dims)),
            None => (vec![0u8; 32], GridInfo::new(DVec3::ZERO, 1.0, [1, 1, 1])),
        };
        let (dist_bytes, dist_info) = match setup.distance {
            Some(g) => (g.as_bytes().to_vec(), GridInfo::new(g.origin, g.spacing, g.dims)),
            None => (vec![0u8; 16], GridInfo::new(DVec3::ZERO, 1.0, [1, 1, 1])),
        };
        let grids = GridBuffers {
            bytes: (nodes_bytes.len() + dist_bytes.len()) as u64,
            nodes: init(d, "field-nodes", &nodes_bytes),
            info: uniform(d, "field-info", &info),
            dist: init(d, "distance", &dist_bytes),
            dist_info: uniform(d, "distance-info", &dist_info),
        };
        let scan = Scan::new(d, &k, &starts, slots as u32);
        let order = (params.tile > 0).then(|| OrderSort::new(d, &k, &params_buf, &starts, &bufs, params.order_keys() as u32 + 1));
        let grid_bytes = slots * 8 + scan.bytes + order.as_ref().map_or(0, |o| o.bytes());
        if let Some(e) = pollster::block_on(oom.pop()) {
            return Err(GpuError::Execution(format!("out of GPU memory for {capacity} cells: {e}")));
        }
        let grid_group =
            |p: &wgpu::ComputePipeline| bind(d, p, 1, &[(0, &grids.nodes), (1, &grids.info), (2, &grids.dist), (3, &grids.dist_info)]);
        let step_grids = [grid_group(&k.step_pipe), grid_group(&k.step_list_pipe)];
        let cand_grids = grid_group(&k.cand_pipe);
        let list_state = storage(d, "list-state", LIST_STATE_WORDS * 4);
        let list_args = d.create_buffer(&wgpu::BufferDescriptor {
            label: Some("list-args"),
            size: 32,
            usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::INDIRECT,
            mapped_at_creation: false,
        });
        let step_binds = step_binds(d, &k, &params_buf, &starts, &bufs, &list_state);
        let list_binds = list_binds(d, &k, &params_buf, &starts, &bufs, [&list_state, &list_args]);
        let lists = list_binds.is_some();
        let pair_binds = pair_binds(d, &k, &params_buf, &starts, &bufs, &list_state, &grids);
        if setup.pair_once && pair_binds.is_none() {
            return Err(GpuError::Execution(format!("the pair-once step needs neighbour lists, for which the adapter's {max_binding}-byte bindings leave no room at {capacity} cells")));
        }
        let memory = GpuMemory { cells: bufs.bytes(), grid: grid_bytes + grids.bytes, total: bufs.bytes() + grid_bytes + grids.bytes };
        let mut s = Self {
            params,
            params_buf,
            bufs,
            counts,
            starts,
            cur: 0,
            id_cur: 0,
            step_binds,
            list_binds,
            list_state,
            list_args,
            pair_binds,
            list_room,
            step_grids,
            cand_grids,
            _grids: grids,
            scan,
            order,
            next_id: n,
            resort_every,
            resort_check: if lists { setup.resort_check.min(resort_every) } else { 0 },
            drift_allowance: dynamics.max_step * (resort_every - 1) as f64 * dmax,
            step_reach: dynamics.max_step * dmax,
            since_sort: 0,
            drift_snaps: (lists && setup.resort_check > 0).then(|| Snapshots::new(d, 3, LIST_STATE_WORDS * 4)),
            drift_checks: DriftChecks::default(),
            sorts: 0,
            stable_sort: setup.stable_sort,
            memory,
            pop: None,
            record_limit: None,
            k,
        };
        s.sort_now();
        Ok(s)
    }

    /// The adapter, in words.
    pub fn describe(&self) -> String {
        self.k.ctx.describe()
    }

    /// The compiled kernels back, for other cells (the buffers go).
    pub fn into_kernels(self) -> Kernels {
        self.k
    }

    /// Cells in the buffer (moving and fixed; deleted ones are dropped at
    /// the sort after their deletion).
    pub fn len(&self) -> u32 {
        self.params.n
    }

    /// The id the next added cell gets: every id below it was uploaded or
    /// added (and may since have been deleted).
    pub fn next_id(&self) -> u32 {
        self.next_id
    }

    /// True when no cell is left.
    pub fn is_empty(&self) -> bool {
        self.params.n == 0
    }

    /// Records `times` re-sorts in one submission (the bench times the
    /// sort apart from the step this way).
    pub fn resort(&mut self, times: u32) {
        let mut enc = self.k.ctx.device.create_command_encoder(&Default::default());
        for _ in 0..times {
            self.encode_sort(&mut enc);
        }
        self.k.ctx.queue.submit([enc.finish()]);
    }

    /// Records and submits a re-sort.
    pub(super) fn sort_now(&mut self) {
        let mut enc = self.k.ctx.device.create_command_encoder(&Default::default());
        self.encode_sort(&mut enc);
        self.k.ctx.queue.submit([enc.finish()]);
    }

    /// Records a re-sort: keys and counts, scan, scatter into the other
    /// buffer (which becomes current).
    fn encode_sort(&mut self, enc: &mut wgpu::CommandEncoder) {
        self.encode_sort_timed(enc, None);
    }

    /// [`Self::encode_sort`], its first pass's start and last pass's end
    /// written to queries `q, q + 1` of `ts` where given.
    fn encode_sort_timed(&mut self, enc: &mut wgpu::CommandEncoder, ts: Option<(&wgpu::QuerySet, u32)>) {
        let d = &self.k.ctx.device;
        let (src, dst) = (self.cur, 1 - self.cur);
        let (isrc, idst) = (self.id_cur, 1 - self.id_cur);
        let n = self.params.n;
        let slots = self.params.sort_keys() + 2;
        let b = &self.bufs;
        enc.clear_buffer(&self.counts, 0, None);
        let kb = bind(d, &self.k.keys_pipe, 0, &[(0, &self.params_buf), (1, &b.cells[src]), (2, &b.keys), (3, &self.counts)]);
        {
            let mut p = enc.begin_compute_pass(&timed(ts.map(|(q, i)| (q, Some(i), None))));
            p.set_pipeline(&self.k.keys_pipe);
            p.set_bind_group(0, &kb, &[]);
            let (x, y) = groups(n);
            p.dispatch_workgroups(x, y, 1);
        }
        enc.copy_buffer_to_buffer(&self.counts, 0, &self.starts, 0, slots * 4);
        {
            let mut p = enc.begin_compute_pass(&Default::default());
            self.scan.encode(&mut p, &self.k, MAX_GROUPS);
        }
        enc.clear_buffer(&self.counts, 0, None);
        let (cells_in, ids_in) = (&b.cells[src], &b.ids[isrc]);
        let placed = [(5, &b.cells[dst]), (7, &b.ids[idst]), (8, &b.pos[dst]), (9, &b.view[dst])];
        let (x, y) = groups(n);
        let mut p = enc.begin_compute_pass(&timed(ts.map(|(q, i)| (q, None, Some(i + 1)))));
        if self.stable_sort {
            let slots_b = bind(
                d,
                &self.k.scatter_slots_pipe,
                0,
                &[(0, &self.params_buf), (2, &b.keys), (3, &self.counts), (4, &self.starts), (12, &b.perm)],
            );
            let order_b = bind(d, &self.k.bucket_order_pipe, 0, &[(0, &self.params_buf), (4, &self.starts), (12, &b.perm)]);
            let mut gather = vec![(0, &self.params_buf), (1, cells_in), (6, ids_in), (12, &b.perm)];
            gather.extend(placed);
            let gather_b = bind(d, &self.k.gather_pipe, 0, &gather);
            p.set_pipeline(&self.k.scatter_slots_pipe);
            p.set_bind_group(0, &slots_b, &[]);
            p.dispatch_workgroups(x, y, 1);
            p.set_pipeline(&self.k.bucket_order_pipe);
            p.set_bind_group(0, &order_b, &[]);
            let (kx, ky) = groups(self.params.sort_keys() as u32);
            p.dispatch_workgroups(kx, ky, 1);
            p.set_pipeline(&self.k.gather_pipe);
            p.set_bind_group(0, &gather_b, &[]);
            p.dispatch_workgroups(x, y, 1);
        } else {
            let mut scatter = vec![(0, &self.params_buf), (1, cells_in), (2, &b.keys), (3, &self.counts), (4, &self.starts), (6, ids_in)];
            scatter.extend(placed);
            let sb = bind(d, &self.k.scatter_pipe, 0, &scatter);
            p.set_pipeline(&self.k.scatter_pipe);
            p.set_bind_group(0, &sb, &[]);
            p.dispatch_workgroups(x, y, 1);
        }
        if let Some(o) = &self.order {
            o.encode(&mut p, &self.k);
        }
        drop(p);
        self.encode_invalidate(enc);
        self.cur = dst;
        self.id_cur = idst;
        self.since_sort = 0;
        self.sorts += 1;
    }

    /// Records the lists' invalidation (after their slots moved): the next
    /// step rebuilds them.
    fn encode_invalidate(&self, enc: &mut wgpu::CommandEncoder) {
        if let Some(lb) = &self.list_binds {
            let mut p = enc.begin_compute_pass(&Default::default());
            p.set_pipeline(&self.k.invalidate_pipe);
            p.set_bind_group(0, &lb.invalidate, &[]);
            p.dispatch_workgroups(1, 1, 1);
        }
    }

    /// Neighbour-list builds so far and the lists that overflowed their
    /// room at the last one (`None` without lists).
    pub fn list_stats(&self) -> Result<Option<ListStats>, GpuError> {
        if self.list_binds.is_none() {
            return Ok(None);
        }
        let raw = self.read(&self.list_state, LIST_STATE_WORDS * 4)?;
        Ok(Some(ListStats::from_state(&raw, self.params.list_width)))
    }

    /// Writes the params (after a change of the cell count) for the next
    /// submission.
    pub(super) fn write_params(&self) {
        self.k.ctx.queue.write_buffer(&self.params_buf, 0, bytemuck::bytes_of(&self.params));
    }

    /// Makes room for `extra` more cells: new, larger buffers, the live
    /// cells and their ids copied over on the device.
    pub(super) fn reserve(&mut self, extra: u32) -> Result<(), GpuError> {
        let need = self.params.n as u64 + extra as u64;
        if need <= self.bufs.capacity as u64 {
            return Ok(());
        }
        let capacity =
            u32::try_from(need + need / 2).map_err(|_| GpuError::Execution(format!("{need} cells are too many for one buffer")))?;
        check_size(&self.k.ctx, capacity)?;
        let d = self.k.ctx.device.clone();
        let oom = d.push_error_scope(wgpu::ErrorFilter::OutOfMemory);
        let lim = &self.k.ctx.limits;
        let max_binding = lim.max_storage_buffer_binding_size.min(lim.max_buffer_size);
        let fresh = CellBuffers::new(&d, capacity, self.list_room, max_binding);
        if self.list_room.pairs && fresh.lists.is_none() {
            return Err(GpuError::Execution(format!(
                "the pair-once step needs neighbour lists, for which the adapter's bindings leave no room at {capacity} cells"
            )));
        }
        if let Some(e) = pollster::block_on(oom.pop()) {
            return Err(GpuError::Execution(format!("out of GPU memory growing to {capacity} cells: {e}")));
        }
        let n = self.params.n as u64;
        let mut enc = d.create_command_encoder(&Default::default());
        enc.copy_buffer_to_buffer(&self.bufs.cells[self.cur], 0, &fresh.cells[0], 0, n * std::mem::size_of::<GpuCell>() as u64);
        enc.copy_buffer_to_buffer(&self.bufs.pos[self.cur], 0, &fresh.pos[0], 0, n * 16);
        enc.copy_buffer_to_buffer(&self.bufs.view[self.cur], 0, &fresh.view[0], 0, n * 32);
        enc.copy_buffer_to_buffer(&self.bufs.ids[self.id_cur], 0, &fresh.ids[0], 0, n * 4);
        if let (Some(old), Some(new)) = (self.bufs.lists.as_ref().filter(|l| l.tiles), &fresh.lists) {
            // The slots stay, so the tile order made at the last sort does.
            enc.copy_buffer_to_buffer(&old.order, 0, &new.order, 0, n * 4);
        }
        self.k.ctx.queue.submit([enc.finish()]);
        self.memory.cells = fresh.bytes();
        self.memory.total = self.memory.cells + self.memory.grid;
        self.bufs = fresh;
        self.cur = 0;
        self.id_cur = 0;
        self.params.list_width = self.bufs.list_width();
        self.params.list_near = near_room(self.params.list_width);
        self.params.list_stride = capacity;
        self.write_params();
        self.step_binds = step_binds(&d, &self.k, &self.params_buf, &self.starts, &self.bufs, &self.list_state);
        self.list_binds = list_binds(&d, &self.k, &self.params_buf, &self.starts, &self.bufs, [&self.list_state, &self.list_args]);
        self.pair_binds = pair_binds(&d, &self.k, &self.params_buf, &self.starts, &self.bufs, &self.list_state, &self._grids);
        if let Some(o) = &mut self.order {
            o.fill = o.fill_bind(&d, &self.k, &self.params_buf, &self.starts, &self.bufs);
        }
        // The fresh lists are empty.
        let mut enc = d.create_command_encoder(&Default::default());
        self.encode_invalidate(&mut enc);
        self.k.ctx.queue.submit([enc.finish()]);
        self.pop = None;
        Ok(())
    }

    /// Records `iterations` steps (re-sorting when due) and submits them:
    /// in one submission on the interval; with `resort_check`, in batches,
    /// each preceded by a re-sort only where the drift read back says the
    /// batch could outrun the buckets' allowance.
    pub fn step(&mut self, iterations: u32) {
        let d = self.k.ctx.device.clone();
        let mut left = iterations;
        while left > 0 {
            let batch = if self.resort_check > 0 { left.min(self.resort_check) } else { left };
            let mut enc = d.create_command_encoder(&Default::default());
            if self.resort_check > 0 && self.since_sort + batch > self.resort_every && self.drift_needs_sort(batch) {
                self.encode_sort(&mut enc);
            }
            for _ in 0..batch {
                if self.resort_check == 0 && self.since_sort >= self.resort_every {
                    self.encode_sort(&mut enc);
                }
                self.encode_step(&mut enc, None);
            }
            let snap = self.drift_snaps.as_mut().map(|s| s.record(&d, &mut enc, &self.list_state));
            let submission = self.k.ctx.queue.submit([enc.finish()]);
            if let (Some(s), Some(slot)) = (self.drift_snaps.as_mut(), snap) {
                s.submitted(slot, submission, DriftTag { sorts: self.sorts, since_sort: self.since_sort });
            }
            left -= batch;
        }
    }

    /// Whether `batch` more steps could take a neighbour further from
    /// where it was sorted than the buckets allow. A bound on the drift
    /// when a batch ended is the lists' DRIFT word then (the motion summed
    /// over the builds since the sort) plus that step's max e (the motion
    /// since the last build; both count a size change REACH-fold, so they
    /// bound the centres' motion). Each step since, and the k - 1 before
    /// the batch's k-th step, add at most `step_reach`.
    ///
    /// The copies each batch took (`drift_snaps`) are tried oldest first:
    /// the device has finished the earlier batches while it runs the last,
    /// so an early copy whose bound is tight enough answers without
    /// waiting for the queue to drain (checks every 2 steps with re-sorts
    /// every 8 leave 4 steps' room). Only copies taken since the last sort,
    /// a step or more after it (so the max e slots hold a step's motion,
    /// not the sort's infinity), count. Where none answers, a re-sort (the
    /// safe answer; a failed read's device error shows at the next
    /// `finish`). Asked only past the interval's own guarantee
    /// (`since_sort + batch > resort_every` with `batch <= resort_every`).
    fn drift_needs_sort(&mut self, batch: u32) -> bool {
        debug_assert!(self.since_sort > 0 && batch <= self.resort_every);
        let (sorts, since) = (self.sorts, self.since_sort);
        let d = self.k.ctx.device.clone();
        let width = self.params.list_width;
        let Some(snaps) = self.drift_snaps.as_mut() else {
            return true;
        };
        let usable: Vec<_> =
            snaps.taken().into_iter().filter(|(_, t)| t.sorts == sorts && t.since_sort >= 1 && t.since_sort <= since).collect();
        let newest = usable.last().map(|(slot, _)| *slot);
        for (slot, tag) in usable {
            let Ok(raw) = snaps.read(&d, slot) else {
                continue;
            };
            let lists = ListStats::from_state(raw, width);
            let ahead = (since - tag.since_sort + batch - 1) as f64;
            // f32 sums on the device: a relative margin for their rounding
            // (drift is never NaN, so the comparison decides).
            if (lists.drift + lists.motion) * (1.0 + 1e-5) + ahead * self.step_reach <= self.drift_allowance {
                if Some(slot) == newest {
                    self.drift_checks.waited += 1;
                } else {
                    self.drift_checks.early += 1;
                }
                return false;
            }
        }
        if newest.is_none() {
            self.drift_checks.blind += 1;
        }
        true
    }

    /// Records one step: where there are lists, a pass that rebuilds them
    /// where the last step's max e (or a re-sort) says so and finds the
    /// forces of the cells whose lists overflowed, then the step pass.
    /// Each pass's start and end go to queries `q .. q + 4` of `ts` where
    /// given.
    fn encode_step(&mut self, enc: &mut wgpu::CommandEncoder, ts: Option<(&wgpu::QuerySet, u32)>) {
        let (x, y) = groups(self.params.n);
        let (step_pipe, grids) = if let Some(lb) = &self.list_binds {
            let mut p = enc.begin_compute_pass(&timed(ts.map(|(q, i)| (q, Some(i), Some(i + 1)))));
            p.set_pipeline(&self.k.decide_pipe);
            p.set_bind_group(0, &lb.decide, &[]);
            p.dispatch_workgroups(1, 1, 1);
            p.set_pipeline(&self.k.build_pipe);
            p.set_bind_group(0, &lb.build[self.cur], &[]);
            p.dispatch_workgroups_indirect(&self.list_args, 0);
            // The overflowed lists' forces by the walk (usually no thread).
            p.set_pipeline(&self.k.overflow_args_pipe);
            p.set_bind_group(0, &lb.overflow_args, &[]);
            p.dispatch_workgroups(1, 1, 1);
            match (&self.pair_binds, &self.k.pairs) {
                (Some(pb), Some(pp)) => {
                    p.set_pipeline(&pp.overflow);
                    p.set_bind_group(0, &pb.overflow[self.cur], &[]);
                }
                _ => {
                    p.set_pipeline(&self.k.overflow_pipe);
                    p.set_bind_group(0, &lb.overflow[self.cur], &[]);
                }
            }
            p.dispatch_workgroups_indirect(&self.list_args, 16);
            (&self.k.step_list_pipe, &self.step_grids[1])
        } else {
            (&self.k.step_pipe, &self.step_grids[0])
        };
        {
            let mut p = enc.begin_compute_pass(&timed(ts.map(|(q, i)| (q, Some(i + 2), Some(i + 3)))));
            match (&self.pair_binds, &self.k.pairs) {
                (Some(pb), Some(pp)) => {
                    // The pairs' forces, then the integration that adds
                    // each cell's two shares.
                    p.set_pipeline(&pp.forces);
                    p.set_bind_group(0, &pb.forces[self.cur], &[]);
                    p.dispatch_workgroups(x, y, 1);
                    p.set_pipeline(&pp.integrate);
                    p.set_bind_group(0, &pb.integrate[self.cur], &[]);
                    p.set_bind_group(1, &pb.grids, &[]);
                }
                _ => {
                    p.set_pipeline(step_pipe);
                    p.set_bind_group(0, &self.step_binds[self.cur], &[]);
                    p.set_bind_group(1, grids, &[]);
                }
            }
            p.dispatch_workgroups(x, y, 1);
        }
        // The step keeps the order, so the ids stay valid.
        self.cur = 1 - self.cur;
        self.since_sort += 1;
    }

    /// Device times of the parts of an iteration, in ms, where the adapter
    /// times passes: a re-sort, the list build it forces and the step
    /// after it, then `more` steps' list checks (and any builds motion
    /// needs) and steps, summed. `None` where passes cannot be timed.
    pub fn profile(&mut self, more: u32) -> Result<Option<IterationSplit>, GpuError> {
        if !self.k.ctx.timestamps {
            return Ok(None);
        }
        let d = self.k.ctx.device.clone();
        let count = 6 + 4 * more;
        let qs = d.create_query_set(&wgpu::QuerySetDescriptor { label: Some("profile"), ty: wgpu::QueryType::Timestamp, count });
        let resolved = d.create_buffer(&wgpu::BufferDescriptor {
            label: Some("profile-resolved"),
            size: count as u64 * 8,
            usage: wgpu::BufferUsages::QUERY_RESOLVE | wgpu::BufferUsages::COPY_SRC,
            mapped_at_creation: false,
        });
        let mut enc = d.create_command_encoder(&Default::default());
        self.encode_sort_timed(&mut enc, Some((&qs, 0)));
        self.encode_step(&mut enc, Some((&qs, 2)));
        for k in 0..more {
            self.encode_step(&mut enc, Some((&qs, 6 + 4 * k)));
        }
        enc.resolve_query_set(&qs, 0..count, &resolved, 0);
        self.k.ctx.queue.submit([enc.finish()]);
        let raw = self.read(&resolved, count as u64 * 8)?;
        let t: Vec<u64> = bytemuck::pod_collect_to_vec(&raw);
        let ms = |a: usize| t[a + 1].saturating_sub(t[a]) as f64 * self.k.ctx.queue.get_timestamp_period() as f64 * 1e-6;
        let lists = self.list_binds.is_some();
        Ok(Some(IterationSplit {
            sort: ms(0),
            forced_build: if lists { ms(2) } else { 0.0 },
            first_step: ms(4),
            checks: (0..more as usize).map(|k| if lists { ms(6 + 4 * k) } else { 0.0 }).sum(),
            steps: (0..more as usize).map(|k| ms(8 + 4 * k)).sum(),
            more,
        }))
    }

    /// Waits for the queued work; an error if the device failed.
    pub fn finish(&self) -> Result<(), GpuError> {
        self.k.ctx.device.poll(wgpu::PollType::wait_indefinitely()).map(|_| ()).map_err(|e| GpuError::Execution(e.to_string()))?;
        self.k.ctx.check()
    }

    /// The first `bytes` of `buf`, read back.
    pub(super) fn read(&self, buf: &wgpu::Buffer, bytes: u64) -> Result<Vec<u8>, GpuError> {
        self.k.ctx.read_buffer(buf, bytes)
    }

    fn ids(&self) -> Result<Vec<u32>, GpuError> {
        let raw = self.read(&self.bufs.ids[self.id_cur], self.params.n as u64 * 4)?;
        Ok(bytemuck::pod_collect_to_vec::<u8, u32>(&raw))
    }

    /// The force (divided by k) on every cell, by id, from the current
    /// positions (zero for fixed and deleted cells).
    pub fn forces(&mut self) -> Result<Vec<DVec3>, GpuError> {
        let d = self.k.ctx.device.clone();
        let mut enc = d.create_command_encoder(&Default::default());
        if self.since_sort > 0 {
            self.encode_sort(&mut enc);
        }
        let b = &self.bufs;
        let fb = bind(
            &d,
            &self.k.force_pipe,
            0,
            &[
                (0, &self.params_buf),
                (1, &b.cells[self.cur]),
                (2, &self.starts),
                (4, &b.forces),
                (5, &b.pos[self.cur]),
                (7, &b.view[self.cur]),
            ],
        );
        {
            let mut p = enc.begin_compute_pass(&Default::default());
            p.set_pipeline(&self.k.force_pipe);
            p.set_bind_group(0, &fb, &[]);
            let (x, y) = groups(self.params.n);
            p.dispatch_workgroups(x, y, 1);
        }
        self.k.ctx.queue.submit([enc.finish()]);
        let raw = self.read(&self.bufs.forces, self.params.n as u64 * 16)?;
        let f: Vec<[f32; 4]> = bytemuck::pod_collect_to_vec(&raw);
        let ids = self.ids()?;
        let mut out = vec![DVec3::ZERO; self.next_id as usize];
        for (slot, &id) in ids.iter().enumerate() {
            out[id as usize] = DVec3::new(f[slot][0] as f64, f[slot][1] as f64, f[slot][2] as f64);
        }
        Ok(out)
    }

    /// Every live cell with its id, in buffer order.
    pub fn download_live(&self) -> Result<Vec<(u32, GpuCell)>, GpuError> {
        let raw = self.read(&self.bufs.cells[self.cur], self.params.n as u64 * std::mem::size_of::<GpuCell>() as u64)?;
        let c: Vec<GpuCell> = bytemuck::pod_collect_to_vec(&raw);
        let ids = self.ids()?;
        Ok(ids.into_iter().zip(c.iter().copied()).collect())
    }

    /// Positions and velocities into `cells` (the cells uploaded, by id;
    /// added cells are skipped).
    pub fn download(&self, cells: &mut CellSet) -> Result<(), GpuError> {
        for (id, g) in self.download_live()? {
            if let Some(x) = cells.x.get_mut(id as usize) {
                *x = g.position();
                cells.v[id as usize] = g.velocity();
            }
        }
        Ok(())
    }

    /// The grid and dynamics in use.
    pub fn params(&self) -> PackParams {
        self.params
    }
}

/// An error unless one cell buffer of `capacity` cells fits the adapter's
/// binding limits.
fn check_size(ctx: &GpuContext, capacity: u32) -> Result<(), GpuError> {
    let bytes = capacity as u64 * std::mem::size_of::<GpuCell>() as u64;
    if bytes > ctx.limits.max_storage_buffer_binding_size || bytes > ctx.limits.max_buffer_size {
        return Err(GpuError::Execution(format!(
            "{capacity} cells need a {bytes}-byte buffer; the adapter allows {}",
            ctx.limits.max_storage_buffer_binding_size
        )));
    }
    Ok(())
}

/// A compute pass descriptor writing the given timestamps.
fn timed<'a>(ts: Option<(&'a wgpu::QuerySet, Option<u32>, Option<u32>)>) -> wgpu::ComputePassDescriptor<'a> {
    wgpu::ComputePassDescriptor {
        label: None,
        timestamp_writes: ts.map(|(query_set, b, e)| wgpu::ComputePassTimestampWrites {
            query_set,
            beginning_of_pass_write_index: b,
            end_of_pass_write_index: e,
        }),
    }
}

/// Device times of an iteration's parts ([`GpuStepper::profile`]), in ms.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct IterationSplit {
    /// One re-sort (keys, scan, scatter).
    pub sort: f64,
    /// The list build the re-sort forces.
    pub forced_build: f64,
    /// The step after it.
    pub first_step: f64,
    /// Steps timed after it.
    pub more: u32,
    /// Their list checks and any builds motion needed, summed.
    pub checks: f64,
    /// Their step passes, summed.
    pub steps: f64,
}

/// Words of the lists' state buffer (wgsl/lists.wgsl, lstate).
const LIST_STATE_WORDS: u64 = 36;
/// The words of the builds so far and of the lists that overflowed at the
/// last build (lists.wgsl, BUILDS and OVERFLOWS).
const LIST_BUILDS: usize = 32;
const LIST_OVERFLOWS: usize = 33;
/// The max e slots (lists.wgsl, E_SLOTS) and the drift bound's word (DRIFT).
const LIST_E_SLOTS: usize = 32;
const LIST_DRIFT: usize = 34;

/// The neighbour lists in numbers.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ListStats {
    /// 16-bit halves a cell's list has room for (about one a neighbour).
    pub width: u32,
    /// Builds so far (each re-sort forces one; so does motion past the
    /// skin).
    pub builds: u32,
    /// Lists longer than their room at the last build (those cells walk).
    pub overflows: u32,
    /// The device's bound on how far a cell had moved since the last
    /// re-sort, at the last build (absolute length; the build walks this
    /// far beyond the reach and skin).
    pub drift: f64,
    /// Max e (centre motion plus REACH times size change) over the cells
    /// in the last step since the last build (infinite right after a sort,
    /// and where a cell's state is NaN).
    pub motion: f64,
}

impl ListStats {
    /// From the lists' state words (`lstate`, wgsl/lists.wgsl) as bytes.
    fn from_state(raw: &[u8], width: u32) -> Self {
        let w: Vec<u32> = bytemuck::pod_collect_to_vec(raw);
        let word = |k: usize| w.get(k).copied().unwrap_or(0x7f800000);
        // NaN (a cell gone astray) counts as unbounded motion.
        let length = |b: u32| Some(f32::from_bits(b) as f64).filter(|x| !x.is_nan()).unwrap_or(f64::INFINITY);
        Self {
            width,
            builds: word(LIST_BUILDS),
            overflows: word(LIST_OVERFLOWS),
            drift: length(word(LIST_DRIFT)),
            motion: (0..LIST_E_SLOTS).map(|k| length(word(k))).fold(0.0, f64::max),
        }
    }
}

/// When a batch's copy of the lists' state was taken: after which re-sort
/// (the stepper's count) and how many steps past it.
#[derive(Clone, Copy, Debug)]
struct DriftTag {
    sorts: u32,
    since_sort: u32,
}

/// How the drift-checked re-sort's checks were answered (`GpuStepper::step`
/// with `StepperSetup::resort_check`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct DriftChecks {
    /// By the copy of a batch before the last, which the device had
    /// finished: no wait for the queue to drain.
    pub early: u32,
    /// By the last batch's copy, waiting for that batch to finish (the
    /// earlier copies' bounds were too loose to skip the re-sort).
    pub waited: u32,
    /// With no usable copy (a re-sort or a failed map since): a re-sort.
    pub blind: u32,
}

/// Bind groups of the list kernels.
struct ListBinds {
    /// Building from `pos[i]`.
    build: [wgpu::BindGroup; 2],
    decide: wgpu::BindGroup,
    invalidate: wgpu::BindGroup,
    overflow_args: wgpu::BindGroup,
    /// The overflowed lists' forces from `cells[i]` (bubbles.wgsl).
    overflow: [wgpu::BindGroup; 2],
}

/// Bind groups of the pair-once step (wgsl/pairs.wgsl), from `cells[i]`.
struct PairBinds {
    forces: [wgpu::BindGroup; 2],
    integrate: [wgpu::BindGroup; 2],
    overflow: [wgpu::BindGroup; 2],
    /// The field and distance grids for `integrate`.
    grids: wgpu::BindGroup,
}

/// The pair-once step's bind groups where `b` has its accumulators.
fn pair_binds(
    d: &wgpu::Device,
    k: &Kernels,
    params: &wgpu::Buffer,
    starts: &wgpu::Buffer,
    b: &CellBuffers,
    state: &wgpu::Buffer,
    g: &GridBuffers,
) -> Option<PairBinds> {
    let l = b.lists.as_ref()?;
    let acc = l.pair_acc.as_ref()?;
    let pp = k.pairs.as_ref()?;
    Some(PairBinds {
        forces: [0usize, 1]
            .map(|i| bind(d, &pp.forces, 0, &[(0, params), (7, &b.view[i]), (9, &l.entries), (10, &l.counts), (14, acc), (15, &l.order)])),
        integrate: [0usize, 1].map(|i| {
            bind(
                d,
                &pp.integrate,
                0,
                &[
                    (0, params),
                    (1, &b.cells[i]),
                    (3, &b.cells[1 - i]),
                    (4, &b.forces),
                    (6, &b.pos[1 - i]),
                    (7, &b.view[i]),
                    (8, &b.view[1 - i]),
                    (10, &l.counts),
                    (11, &l.built_at),
                    (12, state),
                    (14, acc),
                    (15, &l.order),
                ],
            )
        }),
        overflow: [0usize, 1].map(|i| {
            bind(
                d,
                &pp.overflow,
                0,
                &[
                    (0, params),
                    (1, &b.cells[i]),
                    (2, starts),
                    (4, &b.forces),
                    (5, &b.pos[i]),
                    (7, &b.view[i]),
                    (12, state),
                    (13, &l.overflowed),
                    (14, acc),
                ],
            )
        }),
        grids: bind(d, &pp.integrate, 1, &[(0, &g.nodes), (1, &g.info), (2, &g.dist), (3, &g.dist_info)]),
    })
}

/// The step's bind groups: the listed step where `b` has lists.
fn step_binds(
    d: &wgpu::Device,
    k: &Kernels,
    params: &wgpu::Buffer,
    starts: &wgpu::Buffer,
    b: &CellBuffers,
    state: &wgpu::Buffer,
) -> [wgpu::BindGroup; 2] {
    [0usize, 1].map(|i| {
        let mut e = vec![(0, params), (1, &b.cells[i]), (3, &b.cells[1 - i]), (6, &b.pos[1 - i]), (7, &b.view[i]), (8, &b.view[1 - i])];
        match &b.lists {
            Some(l) => {
                // No walk in the listed step: neither the bucket starts
                // nor the candidates' centres.
                e.extend([(4, &b.forces), (9, &l.entries), (10, &l.counts), (11, &l.built_at), (12, state), (15, &l.order)]);
                bind(d, &k.step_list_pipe, 0, &e)
            }
            None => {
                e.extend([(2, starts), (5, &b.pos[i])]);
                bind(d, &k.step_pipe, 0, &e)
            }
        }
    })
}

/// The list kernels' bind groups; `state` is the lists' state
/// and the build's indirect dispatch arguments.
fn list_binds(
    d: &wgpu::Device,
    k: &Kernels,
    params: &wgpu::Buffer,
    starts: &wgpu::Buffer,
    b: &CellBuffers,
    state: [&wgpu::Buffer; 2],
) -> Option<ListBinds> {
    let l = b.lists.as_ref()?;
    let [state, args] = state;
    Some(ListBinds {
        build: [0usize, 1].map(|i| {
            bind(
                d,
                &k.build_pipe,
                0,
                &[
                    (0, params),
                    (1, &b.pos[i]),
                    (2, starts),
                    (3, &l.entries),
                    (4, &l.counts),
                    (5, &l.built_at),
                    (6, state),
                    (7, &b.cells[i]),
                    (11, &l.overflowed),
                    (15, &l.order),
                ],
            )
        }),
        decide: bind(d, &k.decide_pipe, 0, &[(0, params), (6, state), (10, args)]),
        invalidate: bind(d, &k.invalidate_pipe, 0, &[(6, state)]),
        overflow_args: bind(d, &k.overflow_args_pipe, 0, &[(6, state), (10, args)]),
        overflow: [0usize, 1].map(|i| {
            bind(
                d,
                &k.overflow_pipe,
                0,
                &[
                    (0, params),
                    (1, &b.cells[i]),
                    (2, starts),
                    (4, &b.forces),
                    (5, &b.pos[i]),
                    (7, &b.view[i]),
                    (12, state),
                    (13, &l.overflowed),
                ],
            )
        }),
    })
}
