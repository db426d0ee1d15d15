//! The interior packing kernel on the GPU (wgsl/sort.wgsl, scan.wgsl,
//! bubbles.wgsl): the same model as [`crate::packing::kernel::CpuStepper`]
//! (paper Section 6), in f32, over a cell buffer sorted by uniform-grid
//! bucket.
//!
//! Per re-sort: bucket keys and counts, an exclusive scan of the counts
//! into bucket starts, a scatter into bucket order (ids carried along so
//! results map back to the caller's order). Per iteration: one kernel that
//! sums, for each cell, the pair forces from the cells of the 27 buckets
//! around it and integrates m x'' = F - c x' (ping-pong buffers, so every
//! force sees the old positions); the candidates' distance test reads a
//! separate 16-byte centre+size buffer, the frames only for cells within
//! reach. The bucket side is the interaction reach
//! of the largest cell plus the drift allowed between re-sorts: a cell
//! moves at most `max_step` d per iteration (the integrator's cap), so
//! re-sorting every `resort_every` iterations needs no readback to stay
//! exact. Within a bucket the scatter's order depends on atomics, so the
//! summation order (and the last bits of the result) can differ from run to
//! run; the CPU path is the deterministic one.

use super::{shaders, GpuContext, GpuError};
use crate::field::FieldGrid;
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
    /// Bit 0: re-sample frame and size from the field grid each step.
    pub flags: u32,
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
fn groups(n: u32) -> (u32, u32) {
    let g = n.div_ceil(WG).max(1);
    if g <= MAX_GROUPS {
        (g, 1)
    } else {
        (MAX_GROUPS, g.div_ceil(MAX_GROUPS))
    }
}

/// One level of the scan: its info, its data buffer and block sums.
struct ScanLevel {
    blocks: u32,
    sums: wgpu::Buffer,
    bind_scan: wgpu::BindGroup,
    bind_add: Option<wgpu::BindGroup>,
}

/// GPU memory in use, in bytes.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct GpuMemory {
    pub cells: u64,
    pub grid: u64,
    pub total: u64,
}

/// The compiled kernels (compiled once; buffers come and go with
/// [`GpuStepper::reload`]).
pub struct Kernels {
    ctx: GpuContext,
    keys_pipe: wgpu::ComputePipeline,
    scatter_pipe: wgpu::ComputePipeline,
    scan_pipe: wgpu::ComputePipeline,
    add_pipe: wgpu::ComputePipeline,
    step_pipe: wgpu::ComputePipeline,
    force_pipe: wgpu::ComputePipeline,
}

impl Kernels {
    /// Compiles the packing kernels on `ctx`.
    pub fn compile(ctx: GpuContext) -> Self {
        let d = &ctx.device;
        let sort_m = module(d, "sort", format!("{}\n{}", shaders::CELLS, shaders::SORT));
        let scan_m = module(d, "scan", shaders::SCAN.to_string());
        let bub_m = module(d, "bubbles", format!("{}\n{}\n{}", shaders::CELLS, shaders::FIELD_GRID, shaders::BUBBLES));
        Self {
            keys_pipe: pipeline(d, &sort_m, "cell_keys"),
            scatter_pipe: pipeline(d, &sort_m, "scatter"),
            scan_pipe: pipeline(d, &scan_m, "scan_blocks"),
            add_pipe: pipeline(d, &scan_m, "add_block_sums"),
            step_pipe: pipeline(d, &bub_m, "step"),
            force_pipe: pipeline(d, &bub_m, "forces"),
            ctx,
        }
    }
}

/// The interior kernel on a device.
pub struct GpuStepper {
    params: PackParams,
    params_buf: wgpu::Buffer,
    cells: [wgpu::Buffer; 2],
    /// Centre and size of each cell (what the candidate test reads).
    pos: [wgpu::Buffer; 2],
    ids: [wgpu::Buffer; 2],
    keys: wgpu::Buffer,
    counts: wgpu::Buffer,
    starts: wgpu::Buffer,
    force_buf: wgpu::Buffer,
    /// Which of `cells` holds the current state, which of `ids` the
    /// current order's ids (they change only when re-sorting).
    cur: usize,
    id_cur: usize,
    /// Step bind groups reading `cells[i]`, writing `cells[1 - i]`.
    step_binds: [wgpu::BindGroup; 2],
    /// The field grid (step kernel, group 1) and its buffers.
    field_bind: wgpu::BindGroup,
    _field_buffers: [wgpu::Buffer; 2],
    k: Kernels,
    levels: Vec<ScanLevel>,
    /// Iterations between re-sorts.
    pub resort_every: u32,
    since_sort: u32,
    /// Re-sorts so far.
    pub sorts: u32,
    pub memory: GpuMemory,
}

fn module(d: &wgpu::Device, name: &str, src: String) -> wgpu::ShaderModule {
    d.create_shader_module(wgpu::ShaderModuleDescriptor {
        label: Some(name),
        source: wgpu::ShaderSource::Wgsl(Cow::Owned(src)),
    })
}

fn pipeline(d: &wgpu::Device, m: &wgpu::ShaderModule, entry: &str) -> wgpu::ComputePipeline {
    d.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
        label: Some(entry),
        layout: None,
        module: m,
        entry_point: Some(entry),
        compilation_options: Default::default(),
        cache: None,
    })
}

fn storage(d: &wgpu::Device, label: &str, size: u64) -> wgpu::Buffer {
    d.create_buffer(&wgpu::BufferDescriptor {
        label: Some(label),
        size: size.max(16),
        usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    })
}

fn bind(d: &wgpu::Device, p: &wgpu::ComputePipeline, entries: &[(u32, &wgpu::Buffer)]) -> wgpu::BindGroup {
    let e: Vec<wgpu::BindGroupEntry> = entries.iter().map(|(b, buf)| wgpu::BindGroupEntry { binding: *b, resource: buf.as_entire_binding() }).collect();
    d.create_bind_group(&wgpu::BindGroupDescriptor {
        label: None,
        layout: &p.get_bind_group_layout(0),
        entries: &e,
    })
}

impl GpuStepper {
    /// Uploads `cells` and prepares the kernels. `resort_every` sets how
    /// often the buffer is re-sorted (and so the bucket side).
    pub fn new(ctx: GpuContext, cells: &CellSet, dynamics: &Dynamics, resort_every: u32) -> Result<Self, GpuError> {
        Self::with_kernels(Kernels::compile(ctx), cells, dynamics, resort_every, None)
    }

    /// New cells (and dynamics) on the same kernels: the buffers are made
    /// afresh, the compiled pipelines kept. With `field`, the moving cells
    /// take their frame and size from that grid after every step.
    pub fn reload(self, cells: &CellSet, dynamics: &Dynamics, field: Option<&FieldGrid>) -> Result<Self, GpuError> {
        let every = self.resort_every;
        Self::with_kernels(self.k, cells, dynamics, every, field)
    }

    /// Like [`Self::new`], the moving cells re-oriented from `field`.
    pub fn with_field(ctx: GpuContext, cells: &CellSet, dynamics: &Dynamics, resort_every: u32, field: &FieldGrid) -> Result<Self, GpuError> {
        Self::with_kernels(Kernels::compile(ctx), cells, dynamics, resort_every, Some(field))
    }

    fn with_kernels(k: Kernels, cells: &CellSet, dynamics: &Dynamics, resort_every: u32, field: Option<&FieldGrid>) -> Result<Self, GpuError> {
        let ctx = &k.ctx;
        let n = cells.len() as u32;
        if n == 0 {
            return Err(GpuError::Execution("no cells".into()));
        }
        let resort_every = resort_every.max(1);
        // The largest size a cell can take: its own, or any the field grid
        // can give it.
        let grid_max = field.map(|f| f.nodes.iter().map(|g| g.u[3] as f64).fold(0.0, f64::max)).unwrap_or(0.0);
        let dmax = cells.size.iter().cloned().fold(grid_max, f64::max);
        // Two cells may each drift max_step d per iteration between sorts.
        let h = (REACH + 2.0 * dynamics.max_step * resort_every as f64) * dmax * (1.0 + 1e-6);
        let (mut lo, mut hi) = (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY));
        for p in &cells.x {
            lo = lo.min(*p);
            hi = hi.max(*p);
        }
        lo -= DVec3::splat(h);
        hi += DVec3::splat(h);
        let dims = ((hi - lo) / h).ceil().max(DVec3::ONE);
        let buckets = (dims.x * dims.y * dims.z) as u64;
        if buckets >= u32::MAX as u64 / 2 {
            return Err(GpuError::Execution(format!("{buckets} grid buckets are too many")));
        }
        let params = PackParams {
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
            flags: field.is_some() as u32,
        };
        let d = &ctx.device;
        let cell_bytes = n as u64 * std::mem::size_of::<GpuCell>() as u64;
        if cell_bytes > ctx.limits.max_storage_buffer_binding_size as u64 || cell_bytes > ctx.limits.max_buffer_size {
            return Err(GpuError::Execution(format!(
                "{n} cells need a {cell_bytes}-byte buffer; the adapter allows {}",
                ctx.limits.max_storage_buffer_binding_size
            )));
        }
        let host: Vec<GpuCell> = (0..cells.len())
            .map(|i| GpuCell {
                pos: cells.x[i].as_vec3().to_array(),
                size: cells.size[i] as f32,
                vel: cells.v[i].as_vec3().to_array(),
                mobile: cells.mobile[i] as u32,
                u: cells.frame[i].u.as_vec3().extend(0.0).to_array(),
                v: cells.frame[i].v.as_vec3().extend(0.0).to_array(),
            })
            .collect();
        let ids: Vec<u32> = (0..n).collect();
        // Allocation failures are reported as an error, not a panic.
        let oom = d.push_error_scope(wgpu::ErrorFilter::OutOfMemory);
        let usage = wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC | wgpu::BufferUsages::COPY_DST;
        let cells_a = d.create_buffer_init(&wgpu::util::BufferInitDescriptor { label: Some("cells-a"), contents: bytemuck::cast_slice(&host), usage });
        let cells_b = storage(d, "cells-b", cell_bytes);
        let pos_a = storage(d, "pos-a", n as u64 * 16);
        let pos_b = storage(d, "pos-b", n as u64 * 16);
        let ids_a = d.create_buffer_init(&wgpu::util::BufferInitDescriptor { label: Some("ids-a"), contents: bytemuck::cast_slice(&ids), usage });
        let ids_b = storage(d, "ids-b", n as u64 * 4);
        let keys = storage(d, "keys", n as u64 * 4);
        let counts = storage(d, "counts", (buckets + 1) * 4);
        let starts = storage(d, "starts", (buckets + 1) * 4);
        let force_buf = storage(d, "forces", n as u64 * 16);
        let params_buf = d.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("params"),
            contents: bytemuck::bytes_of(&params),
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
        });
        if let Some(e) = pollster::block_on(oom.pop()) {
            return Err(GpuError::Execution(format!("out of GPU memory for {n} cells ({cell_bytes} bytes a cell buffer): {e}")));
        }
        let (scan_pipe, add_pipe, step_pipe) = (&k.scan_pipe, &k.add_pipe, &k.step_pipe);
        // Scan levels over starts (buckets + 1 values), then over each
        // level's block sums until one block is left.
        let mut levels: Vec<ScanLevel> = Vec::new();
        let mut len = (buckets + 1) as u32;
        let mut grid_bytes = (buckets + 1) * 8;
        loop {
            let blocks = len.div_ceil(SCAN_BLOCK);
            let sums = storage(d, "scan-sums", blocks as u64 * 4);
            grid_bytes += blocks as u64 * 4;
            let info = d.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some("scan-info"),
                contents: bytemuck::bytes_of(&ScanInfo { len, pad: [0; 3] }),
                usage: wgpu::BufferUsages::UNIFORM,
            });
            let data = levels.last().map(|l| &l.sums).unwrap_or(&starts);
            let bind_scan = bind(d, scan_pipe, &[(0, &info), (1, data), (2, &sums)]);
            let bind_add = (blocks > 1).then(|| bind(d, add_pipe, &[(0, &info), (1, data), (2, &sums)]));
            levels.push(ScanLevel { blocks, sums, bind_scan, bind_add });
            if blocks <= 1 {
                break;
            }
            len = blocks;
        }
        let memory = GpuMemory {
            cells: 2 * cell_bytes + 3 * n as u64 * 4 + 3 * n as u64 * 16,
            grid: grid_bytes,
            total: 2 * cell_bytes + 3 * n as u64 * 4 + 3 * n as u64 * 16 + grid_bytes,
        };
        // The field grid (group 1); a one-node stand-in when there is none.
        let (nodes_bytes, info) = match field {
            Some(f) => (
                f.as_bytes().to_vec(),
                [f.origin.x as f32, f.origin.y as f32, f.origin.z as f32, f.spacing as f32, f32::from_bits(f.dims[0]), f32::from_bits(f.dims[1]), f32::from_bits(f.dims[2]), 0.0],
            ),
            None => (vec![0u8; 32], [0.0, 0.0, 0.0, 1.0, f32::from_bits(1), f32::from_bits(1), f32::from_bits(1), 0.0]),
        };
        let grid_nodes = d.create_buffer_init(&wgpu::util::BufferInitDescriptor { label: Some("field-nodes"), contents: &nodes_bytes, usage: wgpu::BufferUsages::STORAGE });
        let grid_info = d.create_buffer_init(&wgpu::util::BufferInitDescriptor { label: Some("field-info"), contents: bytemuck::cast_slice(&info), usage: wgpu::BufferUsages::UNIFORM });
        let field_bind = d.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("field"),
            layout: &step_pipe.get_bind_group_layout(1),
            entries: &[
                wgpu::BindGroupEntry { binding: 0, resource: grid_nodes.as_entire_binding() },
                wgpu::BindGroupEntry { binding: 1, resource: grid_info.as_entire_binding() },
            ],
        });
        let step_binds = [0usize, 1].map(|i| {
            let (c, p) = ([&cells_a, &cells_b], [&pos_a, &pos_b]);
            bind(d, step_pipe, &[(0, &params_buf), (1, c[i]), (2, &starts), (3, c[1 - i]), (5, p[i]), (6, p[1 - i])])
        });
        let mut s = Self {
            field_bind,
            _field_buffers: [grid_nodes, grid_info],
            step_binds,
            id_cur: 0,
            params,
            params_buf,
            cells: [cells_a, cells_b],
            pos: [pos_a, pos_b],
            ids: [ids_a, ids_b],
            keys,
            counts,
            starts,
            force_buf,
            cur: 0,
            levels,
            resort_every,
            since_sort: 0,
            sorts: 0,
            memory,
            k,
        };
        let mut enc = s.k.ctx.device.create_command_encoder(&Default::default());
        s.encode_sort(&mut enc);
        s.k.ctx.queue.submit([enc.finish()]);
        Ok(s)
    }

    /// The adapter, in words.
    pub fn describe(&self) -> String {
        self.k.ctx.describe()
    }

    /// Records a re-sort: keys and counts, scan, scatter into the other
    /// buffer (which becomes current).
    fn encode_sort(&mut self, enc: &mut wgpu::CommandEncoder) {
        let d = &self.k.ctx.device;
        let (src, dst) = (self.cur, 1 - self.cur);
        let (isrc, idst) = (self.id_cur, 1 - self.id_cur);
        let n = self.params.n;
        let buckets = self.params.buckets as u64;
        enc.clear_buffer(&self.counts, 0, None);
        let kb = bind(d, &self.k.keys_pipe, &[(0, &self.params_buf), (1, &self.cells[src]), (2, &self.keys), (3, &self.counts)]);
        {
            let mut p = enc.begin_compute_pass(&Default::default());
            p.set_pipeline(&self.k.keys_pipe);
            p.set_bind_group(0, &kb, &[]);
            let (x, y) = groups(n);
            p.dispatch_workgroups(x, y, 1);
        }
        enc.copy_buffer_to_buffer(&self.counts, 0, &self.starts, 0, (buckets + 1) * 4);
        {
            let mut p = enc.begin_compute_pass(&Default::default());
            p.set_pipeline(&self.k.scan_pipe);
            for l in &self.levels {
                p.set_bind_group(0, &l.bind_scan, &[]);
                p.dispatch_workgroups(l.blocks, 1, 1);
            }
            p.set_pipeline(&self.k.add_pipe);
            for l in self.levels.iter().rev() {
                if let Some(b) = &l.bind_add {
                    p.set_bind_group(0, b, &[]);
                    p.dispatch_workgroups(l.blocks, 1, 1);
                }
            }
        }
        enc.clear_buffer(&self.counts, 0, None);
        let sb = bind(
            d,
            &self.k.scatter_pipe,
            &[
                (0, &self.params_buf),
                (1, &self.cells[src]),
                (2, &self.keys),
                (3, &self.counts),
                (4, &self.starts),
                (5, &self.cells[dst]),
                (6, &self.ids[isrc]),
                (7, &self.ids[idst]),
                (8, &self.pos[dst]),
            ],
        );
        {
            let mut p = enc.begin_compute_pass(&Default::default());
            p.set_pipeline(&self.k.scatter_pipe);
            p.set_bind_group(0, &sb, &[]);
            let (x, y) = groups(n);
            p.dispatch_workgroups(x, y, 1);
        }
        self.cur = dst;
        self.id_cur = idst;
        self.since_sort = 0;
        self.sorts += 1;
    }

    /// Records `iterations` steps (re-sorting when due) and submits them.
    pub fn step(&mut self, iterations: u32) {
        let d = self.k.ctx.device.clone();
        let mut enc = d.create_command_encoder(&Default::default());
        for _ in 0..iterations {
            if self.since_sort >= self.resort_every {
                self.encode_sort(&mut enc);
            }
            {
                let mut p = enc.begin_compute_pass(&Default::default());
                p.set_pipeline(&self.k.step_pipe);
                p.set_bind_group(0, &self.step_binds[self.cur], &[]);
                p.set_bind_group(1, &self.field_bind, &[]);
                let (x, y) = groups(self.params.n);
                p.dispatch_workgroups(x, y, 1);
            }
            // The step keeps the order, so the ids stay valid.
            self.cur = 1 - self.cur;
            self.since_sort += 1;
        }
        self.k.ctx.queue.submit([enc.finish()]);
    }

    /// Waits for the queued work; an error if the device failed.
    pub fn finish(&self) -> Result<(), GpuError> {
        self.k.ctx
            .device
            .poll(wgpu::PollType::wait_indefinitely())
            .map(|_| ())
            .map_err(|e| GpuError::Execution(e.to_string()))?;
        self.k.ctx.check()
    }

    fn read(&self, buf: &wgpu::Buffer, bytes: u64) -> Result<Vec<u8>, GpuError> {
        let d = &self.k.ctx.device;
        let staging = d.create_buffer(&wgpu::BufferDescriptor {
            label: Some("readback"),
            size: bytes.max(16),
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let mut enc = d.create_command_encoder(&Default::default());
        enc.copy_buffer_to_buffer(buf, 0, &staging, 0, bytes);
        self.k.ctx.queue.submit([enc.finish()]);
        let (tx, rx) = std::sync::mpsc::channel();
        staging.map_async(wgpu::MapMode::Read, .., move |r| {
            let _ = tx.send(r);
        });
        d.poll(wgpu::PollType::wait_indefinitely()).map_err(|e| GpuError::Execution(e.to_string()))?;
        rx.recv().map_err(|e| GpuError::Execution(e.to_string()))?.map_err(|e| GpuError::Execution(e.to_string()))?;
        self.k.ctx.check()?;
        let view = staging.get_mapped_range(..).map_err(|e| GpuError::Execution(e.to_string()))?;
        let out = view[..bytes as usize].to_vec();
        drop(view);
        staging.unmap();
        Ok(out)
    }

    fn ids(&self) -> Result<Vec<u32>, GpuError> {
        let raw = self.read(&self.ids[self.id_cur], self.params.n as u64 * 4)?;
        Ok(bytemuck::cast_slice::<u8, u32>(&raw).to_vec())
    }

    /// The force (divided by k) on every cell, in the caller's order, from
    /// the current positions (zero for fixed cells).
    pub fn forces(&mut self) -> Result<Vec<DVec3>, GpuError> {
        let d = self.k.ctx.device.clone();
        let mut enc = d.create_command_encoder(&Default::default());
        if self.since_sort > 0 {
            self.encode_sort(&mut enc);
        }
        let b = bind(&d, &self.k.force_pipe, &[(0, &self.params_buf), (1, &self.cells[self.cur]), (2, &self.starts), (4, &self.force_buf), (5, &self.pos[self.cur])]);
        {
            let mut p = enc.begin_compute_pass(&Default::default());
            p.set_pipeline(&self.k.force_pipe);
            p.set_bind_group(0, &b, &[]);
            let (x, y) = groups(self.params.n);
            p.dispatch_workgroups(x, y, 1);
        }
        self.k.ctx.queue.submit([enc.finish()]);
        let raw = self.read(&self.force_buf, self.params.n as u64 * 16)?;
        let f: &[[f32; 4]] = bytemuck::cast_slice(&raw);
        let ids = self.ids()?;
        let mut out = vec![DVec3::ZERO; f.len()];
        for (slot, &id) in ids.iter().enumerate() {
            out[id as usize] = DVec3::new(f[slot][0] as f64, f[slot][1] as f64, f[slot][2] as f64);
        }
        Ok(out)
    }

    /// Positions and velocities into `cells` (same order as uploaded).
    pub fn download(&self, cells: &mut CellSet) -> Result<(), GpuError> {
        let raw = self.read(&self.cells[self.cur], self.params.n as u64 * std::mem::size_of::<GpuCell>() as u64)?;
        let c: &[GpuCell] = bytemuck::cast_slice(&raw);
        let ids = self.ids()?;
        for (slot, &id) in ids.iter().enumerate() {
            let g = &c[slot];
            cells.x[id as usize] = DVec3::new(g.pos[0] as f64, g.pos[1] as f64, g.pos[2] as f64);
            cells.v[id as usize] = DVec3::new(g.vel[0] as f64, g.vel[1] as f64, g.vel[2] as f64);
        }
        Ok(())
    }

    /// The grid and dynamics in use.
    pub fn params(&self) -> PackParams {
        self.params
    }
}
