//! [`GpuStepper`]: the interior kernel on a device (paper Section 6, the
//! same model as `packing::kernel::CpuStepper`, in f32), the cells
//! resident in a buffer sorted by uniform-grid bucket.
//!
//! Per iteration: where there are neighbour lists, a one-thread `decide`
//! turns the last step's max e into the list build's indirect dispatch
//! (a build only when a cell may have moved past the skin, or after a
//! re-sort), the walk for the cells whose lists overflowed, then the step:
//! the pair forces over the list (main bubble f(w) plus the sub-bubbles),
//! m x'' = F - c x' by semi-implicit Euler with the step cap (ping-pong
//! buffers, so every force sees the old positions), frame and size from
//! the field grid and containment by the distance grid. Without lists
//! the step walks the (2 span + 1)^3 buckets around each cell. `span`
//! bucket sides cover the reach of the largest cell, the lists' skin and
//! the drift a neighbour may make between re-sorts (a cell moves at most
//! `max_step` d an iteration), so re-sorting every `resort_every`
//! iterations needs no read-back to stay exact.

use super::buffers::{near_room, CellBuffers, GridBuffers, DEFAULT_SKIN, MAX_LIST_WIDTH, MIN_LIST_WIDTH};
use super::kernels::{self, Kernels, Res, Side};
use super::layout::{model_code, GpuCell, ListState, PackParams};
use super::population::PopBuffers;
use super::sort::Scan;
use crate::field::FieldGrid;
use crate::geometry::DistanceGrid;
use crate::gpu::dispatch::groups;
use crate::gpu::resources::{storage, uniform};
use crate::gpu::{GpuContext, GpuError};
use crate::packing::kernel::CellSet;
use crate::packing::model::{Dynamics, REACH};
use glam::DVec3;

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
    /// Buckets searched on either side (`PackParams::span`, 1 to 4).
    pub span: u32,
    /// Neighbour lists (wgsl/lists.wgsl) reaching this far beyond the
    /// reach, times the largest d; `None` walks the buckets every step.
    /// Lists are left out too where the adapter's binding size leaves
    /// room for fewer than [`MIN_LIST_WIDTH`] halves (16-bit entries) a
    /// cell.
    pub skin: Option<f64>,
    /// Most halves a cell's list gets room for (even, at least
    /// [`MIN_LIST_WIDTH`]; the adapter's binding size may allow fewer).
    /// `None`: [`MAX_LIST_WIDTH`]. Less makes lists overflow (tests of the
    /// overflow path).
    pub list_room: Option<u32>,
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
            list_room: None,
        }
    }
}

impl StepperSetup<'_> {
    /// The interior stage's bucket layout (what the pipeline and `hexpack
    /// bench` run): buckets of about half the reach (the rows of 125
    /// searched, trimmed to the ball), re-sorted every 4 iterations, with
    /// neighbour lists (a re-sort forces a list build, so re-sorting every
    /// iteration would rebuild them every iteration).
    pub fn stage() -> Self {
        Self { resort_every: 4, span: 2, ..Self::default() }
    }
}

/// GPU memory in use, in bytes.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct GpuMemory {
    pub cells: u64,
    pub grid: u64,
    pub total: u64,
}

/// Which buffer of each ping-pong pair is current: the cells' (and their
/// centres' and views') and the ids' (the ids change only at a re-sort).
#[derive(Clone, Copy, Debug)]
pub(super) struct Sides {
    pub cells: usize,
    pub ids: usize,
}

/// The device buffers of a stepper, by role ([`Res`]).
pub(super) struct Resident {
    pub params: wgpu::Buffer,
    pub bufs: CellBuffers,
    pub counts: wgpu::Buffer,
    pub starts: wgpu::Buffer,
    /// The lists' state (`ListState` words).
    pub list_state: wgpu::Buffer,
    /// The list build's and the overflow walk's indirect dispatch
    /// arguments (written by `decide` and `overflow_args`).
    pub list_args: wgpu::Buffer,
    pub grids: GridBuffers,
    pub pop: Option<PopBuffers>,
}

impl Resident {
    /// The buffer bound for `r` with `sides` current.
    pub fn buffer(&self, r: Res, sides: Sides) -> &wgpu::Buffer {
        let b = &self.bufs;
        let side = |s: Side, cur: usize| if s == Side::Cur { cur } else { 1 - cur };
        let lists = || b.lists.as_ref().expect("a list kernel is bound only where there are lists");
        let pop = || self.pop.as_ref().expect("a population kernel is bound only after its buffers are made");
        match r {
            Res::Params => &self.params,
            Res::Cells(s) => &b.cells[side(s, sides.cells)],
            Res::Pos(s) => &b.pos[side(s, sides.cells)],
            Res::View(s) => &b.view[side(s, sides.cells)],
            Res::Ids(s) => &b.ids[side(s, sides.ids)],
            Res::Keys => &b.keys,
            Res::Counts => &self.counts,
            Res::Starts => &self.starts,
            Res::Perm => &b.perm,
            Res::Forces => &b.forces,
            Res::ListEntries => &lists().entries,
            Res::ListCounts => &lists().counts,
            Res::BuiltAt => &lists().built_at,
            Res::Overflowed => &lists().overflowed,
            Res::ListState => &self.list_state,
            Res::ListArgs => &self.list_args,
            Res::PopParams => &pop().params,
            Res::Counters => &pop().counters,
            Res::Crowd => &pop().crowd,
            Res::Candidates => &pop().cands,
            Res::Partials => &pop().partials,
            Res::Dead => &pop().dead,
            Res::GridNodes => &self.grids.nodes,
            Res::GridInfo => &self.grids.info,
            Res::DistValues => &self.grids.dist,
            Res::DistInfo => &self.grids.dist_info,
            Res::ScanInfo | Res::ScanData | Res::ScanSums => unreachable!("the scan binds its own buffers"),
        }
    }
}

/// Bind groups of the step and list kernels, per current cell buffer.
struct StepBinds {
    /// The step (listed where there are lists) reading `cells[i]`.
    step: [wgpu::BindGroup; 2],
    /// The step's grids (group 1).
    grids: wgpu::BindGroup,
    lists: Option<ListBinds>,
}

/// Bind groups of the list kernels.
struct ListBinds {
    build: [wgpu::BindGroup; 2],
    decide: wgpu::BindGroup,
    invalidate: wgpu::BindGroup,
    overflow_args: wgpu::BindGroup,
    /// The overflowed lists' forces from `cells[i]` (bubbles.wgsl).
    overflow: [wgpu::BindGroup; 2],
}

impl StepBinds {
    fn new(k: &Kernels, r: &Resident) -> Self {
        let at = |i: usize| Sides { cells: i, ids: 0 };
        let listed = r.bufs.lists.is_some();
        let step = if listed { &kernels::STEP_LISTED } else { &kernels::STEP };
        let lists = listed.then(|| ListBinds {
            build: [0, 1].map(|i| k.bind(&kernels::BUILD_LISTS, |x| r.buffer(x, at(i)))),
            decide: k.bind(&kernels::DECIDE, |x| r.buffer(x, at(0))),
            invalidate: k.bind(&kernels::INVALIDATE, |x| r.buffer(x, at(0))),
            overflow_args: k.bind(&kernels::OVERFLOW_ARGS, |x| r.buffer(x, at(0))),
            overflow: [0, 1].map(|i| k.bind(&kernels::OVERFLOW_FORCES, |x| r.buffer(x, at(i)))),
        });
        Self { step: [0, 1].map(|i| k.bind(step, |x| r.buffer(x, at(i)))), grids: k.bind_grids(step, |x| r.buffer(x, at(0))), lists }
    }
}

/// The interior kernel on a device: cells resident in GPU buffers, sorted
/// by bucket, stepped, counted and (population control) deleted and added
/// without leaving the device.
pub struct GpuStepper {
    pub(super) params: PackParams,
    pub(super) res: Resident,
    /// Which of the cell buffers holds the current state, which of the id
    /// buffers the current order's ids.
    pub(super) cur: usize,
    pub(super) id_cur: usize,
    binds: StepBinds,
    /// The candidates kernel's grids (group 1).
    pub(super) cand_grids: wgpu::BindGroup,
    /// Most halves a list may have (again when the buffers grow).
    list_halves: u32,
    pub(super) k: Kernels,
    pub(super) scan: Scan,
    /// Id the next added cell gets (ids are the upload order, then the
    /// order of addition).
    pub(super) next_id: u32,
    /// Iterations between re-sorts.
    pub resort_every: u32,
    pub(super) since_sort: u32,
    /// Re-sorts so far.
    pub sorts: u32,
    pub memory: GpuMemory,
    /// Most population records a buffer may hold, below what the adapter
    /// allows (`GpuStepper::limit_records`; tests of the id halving).
    pub(super) record_limit: Option<u32>,
}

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
    /// From the lists' state words as bytes.
    fn from_state(raw: &[u8], width: u32) -> Self {
        let w: Vec<u32> = bytemuck::pod_collect_to_vec(raw);
        let word = |k: u32| w.get(k as usize).copied().unwrap_or(0x7f800000);
        // NaN (a cell gone astray) counts as unbounded motion.
        let length = |b: u32| Some(f32::from_bits(b) as f64).filter(|x| !x.is_nan()).unwrap_or(f64::INFINITY);
        Self {
            width,
            builds: word(ListState::BUILDS),
            overflows: word(ListState::OVERFLOWS),
            drift: length(word(ListState::DRIFT)),
            motion: (0..ListState::E_SLOTS).map(|k| length(word(k))).fold(0.0, f64::max),
        }
    }
}

/// An error unless one cell buffer of `capacity` cells fits the adapter's
/// binding limits.
fn check_size(ctx: &GpuContext, capacity: u32) -> Result<(), GpuError> {
    let bytes = capacity as u64 * std::mem::size_of::<GpuCell>() as u64;
    if bytes > ctx.max_binding() {
        return Err(GpuError::Execution(format!("{capacity} cells need a {bytes}-byte buffer; the adapter allows {}", ctx.max_binding())));
    }
    Ok(())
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
        if buckets >= u32::MAX as u64 / 2 {
            return Err(GpuError::Execution(format!("{buckets} grid buckets are too many")));
        }
        let flags = setup.field.is_some() as u32 | (setup.distance.is_some() as u32) << 1;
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
            pad: 0,
        };
        let capacity = n.saturating_add(setup.spare.min(u32::MAX as usize / 2) as u32);
        let ctx = &k.ctx;
        check_size(ctx, capacity)?;
        let d = &ctx.device;
        let host: Vec<GpuCell> = (0..cells.len()).map(|i| GpuCell::from_set(cells, i)).collect();
        let ids: Vec<u32> = (0..n).collect();
        // Allocation failures are reported as an error, not a panic.
        let oom = d.push_error_scope(wgpu::ErrorFilter::OutOfMemory);
        let list_halves = match (setup.skin, setup.list_room) {
            (None, _) => 0,
            (Some(_), Some(r)) => r.max(MIN_LIST_WIDTH),
            (Some(_), None) => MAX_LIST_WIDTH,
        };
        let bufs = CellBuffers::new(d, capacity, list_halves, ctx.max_binding());
        params.list_width = bufs.list_width();
        params.list_near = near_room(params.list_width);
        params.list_stride = capacity;
        ctx.queue.write_buffer(&bufs.cells[0], 0, bytemuck::cast_slice(&host));
        ctx.queue.write_buffer(&bufs.ids[0], 0, bytemuck::cast_slice(&ids));
        // One slot past the grid's buckets for the deleted cells, one for
        // the end.
        let slots = buckets + 2;
        let res = Resident {
            params: uniform(d, "params", &params),
            bufs,
            counts: storage(d, "counts", slots * 4),
            starts: storage(d, "starts", slots * 4),
            list_state: storage(d, "list-state", ListState::WORDS as u64 * 4),
            list_args: d.create_buffer(&wgpu::BufferDescriptor {
                label: Some("list-args"),
                size: 32,
                usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::INDIRECT,
                mapped_at_creation: false,
            }),
            grids: GridBuffers::new(d, setup.field, setup.distance),
            pop: None,
        };
        let scan = Scan::new(&k, &res.starts, slots as u32);
        if let Some(e) = pollster::block_on(oom.pop()) {
            return Err(GpuError::Execution(format!("out of GPU memory for {capacity} cells: {e}")));
        }
        let grid_bytes = slots * 8 + scan.bytes + res.grids.bytes;
        let memory = GpuMemory { cells: res.bufs.bytes(), grid: grid_bytes, total: res.bufs.bytes() + grid_bytes };
        let binds = StepBinds::new(&k, &res);
        let cand_grids = k.bind_grids(&kernels::CANDIDATES, |x| res.buffer(x, Sides { cells: 0, ids: 0 }));
        let mut s = Self {
            params,
            res,
            cur: 0,
            id_cur: 0,
            binds,
            cand_grids,
            list_halves,
            k,
            scan,
            next_id: n,
            resort_every,
            since_sort: 0,
            sorts: 0,
            memory,
            record_limit: None,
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

    /// The grid and dynamics in use.
    pub fn params(&self) -> PackParams {
        self.params
    }

    /// Records the lists' invalidation (after their slots moved): the next
    /// step rebuilds them.
    pub(super) fn encode_invalidate(&self, enc: &mut wgpu::CommandEncoder) {
        if let Some(lb) = &self.binds.lists {
            let mut p = enc.begin_compute_pass(&Default::default());
            p.set_pipeline(self.k.pipe(&kernels::INVALIDATE));
            p.set_bind_group(0, &lb.invalidate, &[]);
            p.dispatch_workgroups(1, 1, 1);
        }
    }

    /// Neighbour-list builds so far and the lists that overflowed their
    /// room at the last one (`None` without lists).
    pub fn list_stats(&self) -> Result<Option<ListStats>, GpuError> {
        if self.binds.lists.is_none() {
            return Ok(None);
        }
        let raw = self.read(&self.res.list_state, ListState::WORDS as u64 * 4)?;
        Ok(Some(ListStats::from_state(&raw, self.params.list_width)))
    }

    /// Writes the params (after a change of the cell count) for the next
    /// submission.
    pub(super) fn write_params(&self) {
        self.k.ctx.queue.write_buffer(&self.res.params, 0, bytemuck::bytes_of(&self.params));
    }

    /// Makes room for `extra` more cells: new, larger buffers, the live
    /// cells and their ids copied over on the device.
    pub(super) fn reserve(&mut self, extra: u32) -> Result<(), GpuError> {
        let need = self.params.n as u64 + extra as u64;
        if need <= self.res.bufs.capacity as u64 {
            return Ok(());
        }
        let capacity =
            u32::try_from(need + need / 2).map_err(|_| GpuError::Execution(format!("{need} cells are too many for one buffer")))?;
        check_size(&self.k.ctx, capacity)?;
        let d = self.k.ctx.device.clone();
        let oom = d.push_error_scope(wgpu::ErrorFilter::OutOfMemory);
        let fresh = CellBuffers::new(&d, capacity, self.list_halves, self.k.ctx.max_binding());
        if let Some(e) = pollster::block_on(oom.pop()) {
            return Err(GpuError::Execution(format!("out of GPU memory growing to {capacity} cells: {e}")));
        }
        let n = self.params.n as u64;
        let old = &self.res.bufs;
        let mut enc = d.create_command_encoder(&Default::default());
        enc.copy_buffer_to_buffer(&old.cells[self.cur], 0, &fresh.cells[0], 0, n * std::mem::size_of::<GpuCell>() as u64);
        enc.copy_buffer_to_buffer(&old.pos[self.cur], 0, &fresh.pos[0], 0, n * 16);
        enc.copy_buffer_to_buffer(&old.view[self.cur], 0, &fresh.view[0], 0, n * 32);
        enc.copy_buffer_to_buffer(&old.ids[self.id_cur], 0, &fresh.ids[0], 0, n * 4);
        self.k.ctx.queue.submit([enc.finish()]);
        self.memory.cells = fresh.bytes();
        self.memory.total = self.memory.cells + self.memory.grid;
        self.res.bufs = fresh;
        self.cur = 0;
        self.id_cur = 0;
        self.params.list_width = self.res.bufs.list_width();
        self.params.list_near = near_room(self.params.list_width);
        self.params.list_stride = capacity;
        self.write_params();
        self.binds = StepBinds::new(&self.k, &self.res);
        // The fresh lists are empty.
        let mut enc = d.create_command_encoder(&Default::default());
        self.encode_invalidate(&mut enc);
        self.k.ctx.queue.submit([enc.finish()]);
        self.res.pop = None;
        Ok(())
    }

    /// Records `iterations` steps, re-sorting every `resort_every`, and
    /// submits them in one submission.
    pub fn step(&mut self, iterations: u32) {
        let mut enc = self.k.ctx.device.create_command_encoder(&Default::default());
        for _ in 0..iterations {
            if self.since_sort >= self.resort_every {
                self.encode_sort(&mut enc);
            }
            self.encode_step(&mut enc);
        }
        self.k.ctx.queue.submit([enc.finish()]);
    }

    /// Records one step: where there are lists, a pass that rebuilds them
    /// where the last step's max e (or a re-sort) says so and finds the
    /// forces of the cells whose lists overflowed, then the step pass.
    fn encode_step(&mut self, enc: &mut wgpu::CommandEncoder) {
        let (x, y) = groups(self.params.n);
        let k = &self.k;
        let (step, args) = (&self.binds, &self.res.list_args);
        if let Some(lb) = &step.lists {
            let mut p = enc.begin_compute_pass(&Default::default());
            p.set_pipeline(k.pipe(&kernels::DECIDE));
            p.set_bind_group(0, &lb.decide, &[]);
            p.dispatch_workgroups(1, 1, 1);
            p.set_pipeline(k.pipe(&kernels::BUILD_LISTS));
            p.set_bind_group(0, &lb.build[self.cur], &[]);
            p.dispatch_workgroups_indirect(args, 0);
            // The overflowed lists' forces by the walk (usually no thread).
            p.set_pipeline(k.pipe(&kernels::OVERFLOW_ARGS));
            p.set_bind_group(0, &lb.overflow_args, &[]);
            p.dispatch_workgroups(1, 1, 1);
            p.set_pipeline(k.pipe(&kernels::OVERFLOW_FORCES));
            p.set_bind_group(0, &lb.overflow[self.cur], &[]);
            p.dispatch_workgroups_indirect(args, 16);
        }
        {
            let kernel = if step.lists.is_some() { &kernels::STEP_LISTED } else { &kernels::STEP };
            let mut p = enc.begin_compute_pass(&Default::default());
            p.set_pipeline(k.pipe(kernel));
            p.set_bind_group(0, &step.step[self.cur], &[]);
            p.set_bind_group(1, &step.grids, &[]);
            p.dispatch_workgroups(x, y, 1);
        }
        // The step keeps the order, so the ids stay valid.
        self.cur = 1 - self.cur;
        self.since_sort += 1;
    }

    /// Waits for the queued work; an error if the device failed.
    pub fn finish(&self) -> Result<(), GpuError> {
        self.k.ctx.finish()
    }

    /// The first `bytes` of `buf`, read back.
    pub(super) fn read(&self, buf: &wgpu::Buffer, bytes: u64) -> Result<Vec<u8>, GpuError> {
        self.k.ctx.read_buffer(buf, bytes)
    }

    /// The current order's ids.
    fn ids(&self) -> Result<Vec<u32>, GpuError> {
        let raw = self.read(&self.res.bufs.ids[self.id_cur], self.params.n as u64 * 4)?;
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
        let sides = Sides { cells: self.cur, ids: self.id_cur };
        let fb = self.k.bind(&kernels::FORCES, |x| self.res.buffer(x, sides));
        {
            let mut p = enc.begin_compute_pass(&Default::default());
            p.set_pipeline(self.k.pipe(&kernels::FORCES));
            p.set_bind_group(0, &fb, &[]);
            let (x, y) = groups(self.params.n);
            p.dispatch_workgroups(x, y, 1);
        }
        self.k.ctx.queue.submit([enc.finish()]);
        let raw = self.read(&self.res.bufs.forces, self.params.n as u64 * 16)?;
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
        let raw = self.read(&self.res.bufs.cells[self.cur], self.params.n as u64 * std::mem::size_of::<GpuCell>() as u64)?;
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
}
