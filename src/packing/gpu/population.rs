//! Population control on the GPU (wgsl/population.wgsl): the statistics
//! the staged packing needs between batches of iterations (paper Section
//! 6: convergence, where cells are crowded, where the packing is sparse),
//! computed over the resident cell buffer so the host reads back a few
//! counters and the flagged cells, never the whole buffer; and the edits
//! that follow (deletion marks, appended cells).

use super::kernels::{self, Kernel};
use super::layout::{Candidate, CrowdRecord, GpuCell, PopParams};
use super::stepper::{GpuStepper, Sides};
use crate::gpu::dispatch::groups;
use crate::gpu::resources::storage;
use crate::gpu::GpuError;
use bytemuck::Pod;
use glam::DVec3;

/// Quarter-octave bins of the relative-speed histogram (wgsl/population.wgsl).
const HIST_BINS: usize = 160;
/// Counters before the histogram in the counter buffer.
const STAT_HEAD: usize = 4;

/// Speeds of the moving cells after a batch.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SpeedStats {
    /// Moving cells.
    pub moving: u32,
    /// Of those, how many are slower than the tolerance asked for.
    pub below: u32,
    /// Mean relative speed |v| dt / d.
    pub mean: f64,
    /// The median, to a quarter octave (the histogram bin's geometric
    /// centre); whether it is below the tolerance is exact: `converged`.
    pub median: f64,
}

impl SpeedStats {
    /// Whether the median speed is below the tolerance: more than half the
    /// moving cells are (the CPU takes element len/2 of the sorted speeds).
    pub fn converged(&self) -> bool {
        self.below > self.moving / 2
    }
}

/// The population kernels' buffers, made on first use.
pub(super) struct PopBuffers {
    pub params: wgpu::Buffer,
    pub counters: wgpu::Buffer,
    pub crowd: wgpu::Buffer,
    pub cands: wgpu::Buffer,
    pub partials: wgpu::Buffer,
    pub dead: wgpu::Buffer,
    crowd_cap: u32,
    cand_cap: u32,
    /// Slots the deletion buffer holds.
    dead_cap: u32,
}

impl GpuStepper {
    fn pop_buffers(&mut self) -> &PopBuffers {
        if self.res.pop.is_none() {
            let d = &self.k.ctx.device;
            let capacity = self.res.bufs.capacity;
            let crowd_cap = (capacity / 8).max(4096);
            let cand_cap = (capacity / 4).max(8192);
            let (x, y) = groups(capacity);
            self.res.pop = Some(PopBuffers {
                params: d.create_buffer(&wgpu::BufferDescriptor {
                    label: Some("pop-params"),
                    size: std::mem::size_of::<PopParams>() as u64,
                    usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
                    mapped_at_creation: false,
                }),
                counters: storage(d, "pop-counters", ((STAT_HEAD + HIST_BINS) * 4) as u64),
                crowd: storage(d, "crowd", crowd_cap as u64 * std::mem::size_of::<CrowdRecord>() as u64),
                cands: storage(d, "candidates", cand_cap as u64 * std::mem::size_of::<Candidate>() as u64),
                partials: storage(d, "speed-sums", x as u64 * y as u64 * 4),
                dead: storage(d, "dead-slots", crowd_cap as u64 * 4),
                crowd_cap,
                cand_cap,
                dead_cap: crowd_cap,
            });
        }
        self.res.pop.as_ref().expect("made above")
    }

    /// Runs kernel `which` over `threads` threads after writing `prm`
    /// and clearing the counters (the candidates read the grids too).
    fn run_pop(&mut self, which: &Kernel, prm: PopParams, threads: u32) {
        self.pop_buffers();
        let q = &self.k.ctx.queue;
        let pop = self.res.pop.as_ref().expect("made above");
        q.write_buffer(&pop.params, 0, bytemuck::bytes_of(&prm));
        let sides = Sides { cells: self.cur, ids: self.id_cur };
        let group = self.k.bind(which, |x| self.res.buffer(x, sides));
        let mut enc = self.k.ctx.device.create_command_encoder(&Default::default());
        enc.clear_buffer(&pop.counters, 0, None);
        {
            let mut p = enc.begin_compute_pass(&Default::default());
            p.set_pipeline(self.k.pipe(which));
            p.set_bind_group(0, &group, &[]);
            if which.entry == kernels::CANDIDATES.entry {
                p.set_bind_group(1, &self.cand_grids, &[]);
            }
            let (x, y) = groups(threads);
            p.dispatch_workgroups(x, y, 1);
        }
        q.submit([enc.finish()]);
    }

    fn counters(&self, words: usize) -> Result<Vec<u32>, GpuError> {
        let pop = self.res.pop.as_ref().expect("population buffers exist");
        Ok(bytemuck::pod_collect_to_vec::<u8, u32>(&self.read(&pop.counters, words as u64 * 4)?))
    }

    /// Speeds of the moving cells; `tolerance` is the relative speed
    /// counted as converged.
    pub fn speed_stats(&mut self, tolerance: f64) -> Result<SpeedStats, GpuError> {
        let n = self.params.n;
        self.run_pop(&kernels::SPEED_STATS, PopParams { tolerance: tolerance as f32, ..Default::default() }, n);
        let c = self.counters(STAT_HEAD + HIST_BINS)?;
        let (x, y) = groups(n);
        let pop = self.res.pop.as_ref().expect("population buffers exist");
        let sums = self.read(&pop.partials, x as u64 * y as u64 * 4)?;
        let sum: f64 = bytemuck::pod_collect_to_vec::<u8, f32>(&sums).iter().map(|&v| v as f64).sum();
        let moving = c[0];
        let hist = &c[STAT_HEAD..];
        let mut median = 0.0;
        let mut seen = 0u64;
        for (bin, &count) in hist.iter().enumerate() {
            seen += count as u64;
            if seen > moving as u64 / 2 {
                median = 2f64.powf((bin as f64 - HIST_BINS as f64 + 0.5) / 4.0);
                break;
            }
        }
        Ok(SpeedStats { moving, below: c[1], mean: sum / moving.max(1) as f64, median })
    }

    /// The moving cells closer than `spacing` times the mean size to a
    /// fixed cell or an older one, with their blockers, in no particular
    /// order (sort by id for the CPU's order).
    pub fn crowded(&mut self, spacing: f64) -> Result<Vec<CrowdRecord>, GpuError> {
        let prm = PopParams { spacing: spacing as f32, ..Default::default() };
        self.collect(Pop::Crowding, prm, 0, self.next_id)
    }

    /// Sparse spots: for every live cell with id >= `from_id`, the lattice
    /// points one size away along +-u, +-v, +-w (midpoint rule) at least
    /// `min_clear` d inside (less `slack`, the distance grid's error) with
    /// no cell closer than `spacing` times the mean size, in no particular
    /// order (sort by source and direction for a fixed one). Needs the
    /// field and distance grids.
    pub fn candidates(&mut self, spacing: f64, min_clear: f64, slack: f64, from_id: u32) -> Result<Vec<Candidate>, GpuError> {
        let prm = PopParams { spacing: spacing as f32, min_clear: min_clear as f32, slack: slack as f32, ..Default::default() };
        self.collect(Pop::Candidates, prm, from_id, self.next_id)
    }

    /// Every record `which` (crowding or candidates) makes for the cells
    /// with ids in `[from, to)`. All of them, so the set is the same on
    /// every run: the kernel counts the records that do not fit its buffer,
    /// and then the buffer grows to the count (within the adapter's binding
    /// size) and the kernel runs again, or, past that size, the ids are
    /// taken in halves.
    fn collect<T: Pod>(&mut self, which: Pop, prm: PopParams, from: u32, to: u32) -> Result<Vec<T>, GpuError> {
        let record = std::mem::size_of::<T>() as u64;
        let most = (self.k.ctx.max_binding() / record).min(u32::MAX as u64) as u32;
        let most = self.record_limit.map_or(most, |l| l.min(most));
        let mut cap = self.record_cap(which).min(most);
        loop {
            self.run_pop(which.kernel(), PopParams { from_id: from, to_id: to, cap, ..prm }, self.params.n);
            let total = self.counters(1)?[0];
            if total <= cap {
                let pop = self.res.pop.as_ref().expect("population buffers exist");
                let buf = if which == Pop::Crowding { &pop.crowd } else { &pop.cands };
                return Ok(bytemuck::pod_collect_to_vec::<u8, T>(&self.read(buf, total as u64 * record)?));
            }
            if total <= most {
                cap = total.max(cap.saturating_mul(2)).min(most);
                self.grow_records(which, cap);
            } else if to - from > 1 {
                let mid = from + (to - from) / 2;
                let mut out = self.collect(which, prm, from, mid)?;
                out.extend(self.collect::<T>(which, prm, mid, to)?);
                return Ok(out);
            } else {
                return Err(GpuError::Execution(format!("one cell makes {total} population records, more than a {most}-record buffer")));
            }
        }
    }

    /// Caps the population record buffers at `records` records (at least
    /// one), as if the adapter's binding size allowed no more: the records
    /// are then collected over halves of the ids. For tests of that path.
    #[doc(hidden)]
    pub fn limit_records(&mut self, records: u32) {
        self.record_limit = Some(records.max(1));
    }

    /// Records the buffer of `which` holds.
    fn record_cap(&mut self, which: Pop) -> u32 {
        let pop = self.pop_buffers();
        if which == Pop::Crowding {
            pop.crowd_cap
        } else {
            pop.cand_cap
        }
    }

    /// Makes the record buffer of `which` hold `cap` records.
    fn grow_records(&mut self, which: Pop, cap: u32) {
        let d = self.k.ctx.device.clone();
        let pop = self.res.pop.as_mut().expect("population buffers exist");
        if which == Pop::Crowding {
            pop.crowd = storage(&d, "crowd", cap as u64 * std::mem::size_of::<CrowdRecord>() as u64);
            pop.crowd_cap = cap;
        } else {
            pop.cands = storage(&d, "candidates", cap as u64 * std::mem::size_of::<Candidate>() as u64);
            pop.cand_cap = cap;
        }
    }

    /// Deletes the cells in `slots` (slots of the current order, as
    /// [`Self::crowded`] gave them) and re-sorts them out of range.
    pub fn delete(&mut self, slots: &[u32]) -> Result<(), GpuError> {
        let cap = self.pop_buffers().dead_cap as usize;
        let live = self.params.n;
        if slots.iter().any(|&s| s >= live) {
            return Err(GpuError::Execution("deletion of a slot past the live cells".into()));
        }
        for chunk in slots.chunks(cap) {
            let pop = self.res.pop.as_ref().expect("population buffers exist");
            self.k.ctx.queue.write_buffer(&pop.dead, 0, bytemuck::cast_slice(chunk));
            self.run_pop(&kernels::MARK_DEAD, PopParams { count: chunk.len() as u32, ..Default::default() }, chunk.len() as u32);
        }
        // The sort runs over all slots; the deleted ones land past the
        // live ones, which the count then ends before.
        self.sort_now();
        self.params.n = live - slots.len() as u32;
        self.write_params();
        Ok(())
    }

    /// A local relaxation: the moving and held cells closer than `reach`
    /// to one of `points` move, the others are held still (velocity zero)
    /// until a later call takes them in again.
    pub fn hold_far(&mut self, points: &[DVec3], reach: f64) -> Result<(), GpuError> {
        let records: Vec<Candidate> =
            points.iter().map(|p| Candidate { pos: [p.x as f32, p.y as f32, p.z as f32], ..Default::default() }).collect();
        let cap = records.len().max(1) as u32;
        if self.record_cap(Pop::Candidates) < cap {
            self.grow_records(Pop::Candidates, cap);
        }
        let pop = self.res.pop.as_ref().expect("population buffers exist");
        self.k.ctx.queue.write_buffer(&pop.cands, 0, bytemuck::cast_slice(&records));
        let prm = PopParams { spacing: reach as f32, count: records.len() as u32, ..Default::default() };
        self.run_pop(&kernels::HOLD_ALL, prm, self.params.n);
        self.run_pop(&kernels::RELEASE_NEAR, prm, records.len() as u32);
        self.run_pop(&kernels::ZERO_HELD, prm, self.params.n);
        Ok(())
    }

    /// Appends `cells` (new ids from `next_id` on, in order) and re-sorts;
    /// returns the first new id. Grows the buffers when they are full.
    pub fn append(&mut self, cells: &[GpuCell]) -> Result<u32, GpuError> {
        let first = self.next_id;
        if cells.is_empty() {
            return Ok(first);
        }
        self.reserve(cells.len() as u32)?;
        let n = self.params.n as u64;
        let ids: Vec<u32> = (first..first + cells.len() as u32).collect();
        let q = &self.k.ctx.queue;
        q.write_buffer(&self.res.bufs.cells[self.cur], n * std::mem::size_of::<GpuCell>() as u64, bytemuck::cast_slice(cells));
        q.write_buffer(&self.res.bufs.ids[self.id_cur], n * 4, bytemuck::cast_slice(&ids));
        self.params.n += cells.len() as u32;
        self.next_id += cells.len() as u32;
        self.write_params();
        self.sort_now();
        Ok(first)
    }
}

/// The population kernels that make records.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Pop {
    Crowding,
    Candidates,
}

impl Pop {
    fn kernel(self) -> &'static Kernel {
        match self {
            Pop::Crowding => &kernels::CROWDING,
            Pop::Candidates => &kernels::CANDIDATES,
        }
    }
}
