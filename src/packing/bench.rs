//! The product's packing benchmark (`hexpack bench`): the interior kernel
//! on the GPU and on the CPU over the same cells (a jittered cubic
//! lattice, its outer layer fixed), in the layout the pipeline's interior
//! stage runs ([`StepperSetup::stage`]), reported as cell-iterations per
//! second and their ratio, taken in one run.

use super::gpu::{GpuStepper, Kernels, StepperSetup};
use super::kernel::{CellSet, CpuStepper};
use super::{Dynamics, NeighbourSearch};
use crate::gpu::{AdapterChoice, GpuContext, GpuError};
use serde::Serialize;
use std::time::Instant;

/// What to measure.
#[derive(Clone, Debug, PartialEq)]
pub struct BenchOptions {
    /// About how many cells each case has (a lattice of the nearest cube
    /// side, plus the fixed outer layer).
    pub cells: Vec<u64>,
    pub gpu: bool,
    pub cpu: bool,
    /// The CPU runs only the cases up to this many cells.
    pub cpu_max: u64,
    /// Timed iterations a case and backend.
    pub iterations: u32,
    /// Untimed iterations before (the lattice relaxes, lists settle).
    pub warmup: u32,
    /// Accept a software adapter (lavapipe) for the GPU.
    pub allow_software: bool,
}

impl Default for BenchOptions {
    fn default() -> Self {
        Self { cells: vec![100_000, 1_000_000], gpu: true, cpu: true, cpu_max: 1_000_000, iterations: 20, warmup: 4, allow_software: false }
    }
}

/// One backend's figures on one case.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct BackendTiming {
    /// The adapter, or the CPU and its threads.
    pub device: String,
    pub ms_per_iteration: f64,
    pub cell_iterations_per_second: f64,
    /// Upload and first sort (GPU), or the first step with its lists (CPU).
    pub setup_seconds: f64,
    /// One re-sort alone (GPU).
    pub sort_ms: Option<f64>,
    /// Device memory the cells and grid take (GPU).
    pub memory_mib: Option<f64>,
    /// Neighbour-list builds in the timed iterations, and lists
    /// overflowing at the last (GPU).
    pub list_builds: Option<u32>,
    pub list_overflows: Option<u32>,
}

/// One case.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct BenchCase {
    pub cells: usize,
    pub moving: usize,
    pub gpu: Option<BackendTiming>,
    pub cpu: Option<BackendTiming>,
    /// GPU rate over CPU rate.
    pub ratio: Option<f64>,
}

/// The whole benchmark.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct BenchReport {
    pub iterations: u32,
    pub warmup: u32,
    /// Why the GPU did not run, where it was asked for.
    pub gpu_unavailable: Option<String>,
    pub cases: Vec<BenchCase>,
}

/// Runs the benchmark.
pub fn bench(opts: &BenchOptions) -> Result<BenchReport, GpuError> {
    let iterations = opts.iterations.max(1);
    let mut unavailable = None;
    let mut kernels = None;
    if opts.gpu {
        let choice = if opts.allow_software { AdapterChoice::Any } else { AdapterChoice::HardwareOnly };
        match GpuContext::new(choice) {
            Ok(ctx) => kernels = Some(Kernels::compile(ctx)),
            Err(e) => unavailable = Some(e.to_string()),
        }
    }
    let dynamics = Dynamics::default();
    let mut cases = Vec::new();
    for &target in &opts.cells {
        let on_cpu = opts.cpu && target <= opts.cpu_max;
        if kernels.is_none() && !on_cpu {
            continue;
        }
        let side = ((target as f64).cbrt().round() as usize).max(3) + 2;
        let cells = CellSet::jittered_lattice(side, 1.0, 0.1, 7);
        let n = cells.len();
        let moving = cells.mobile.iter().filter(|&&m| m).count();
        let mut gpu = None;
        if let Some(k) = kernels.take() {
            let (timing, k) = time_gpu(k, &cells, &dynamics, opts.warmup, iterations)?;
            gpu = Some(timing);
            kernels = Some(k);
        }
        let cpu = on_cpu.then(|| time_cpu(&cells, &dynamics, opts.warmup, iterations));
        let ratio = match (&gpu, &cpu) {
            (Some(g), Some(c)) => Some(g.cell_iterations_per_second / c.cell_iterations_per_second),
            _ => None,
        };
        cases.push(BenchCase { cells: n, moving, gpu, cpu, ratio });
    }
    Ok(BenchReport { iterations, warmup: opts.warmup, gpu_unavailable: unavailable, cases })
}

fn time_gpu(k: Kernels, cells: &CellSet, dynamics: &Dynamics, warmup: u32, iterations: u32) -> Result<(BackendTiming, Kernels), GpuError> {
    let device = k.describe();
    let t = Instant::now();
    let mut g = GpuStepper::create(k, cells, dynamics, &StepperSetup::stage())?;
    g.finish()?;
    let setup_seconds = t.elapsed().as_secs_f64();
    g.step(warmup);
    g.finish()?;
    let before = g.list_stats()?;
    let t = Instant::now();
    g.step(iterations);
    g.finish()?;
    let per = t.elapsed().as_secs_f64() / iterations as f64;
    let after = g.list_stats()?;
    let t = Instant::now();
    g.resort(iterations);
    g.finish()?;
    let sort = t.elapsed().as_secs_f64() / iterations as f64;
    let timing = BackendTiming {
        device,
        ms_per_iteration: per * 1e3,
        cell_iterations_per_second: cells.len() as f64 / per,
        setup_seconds,
        sort_ms: Some(sort * 1e3),
        memory_mib: Some(g.memory.total as f64 / (1u64 << 20) as f64),
        list_builds: after.zip(before).map(|(a, b)| a.builds - b.builds),
        list_overflows: after.map(|a| a.overflows),
    };
    Ok((timing, g.into_kernels()))
}

fn time_cpu(cells: &CellSet, dynamics: &Dynamics, warmup: u32, iterations: u32) -> BackendTiming {
    let mut c = cells.clone();
    let mut s = CpuStepper::new(NeighbourSearch::Grid, 0.6);
    let t = Instant::now();
    s.step(&mut c, dynamics);
    let setup_seconds = t.elapsed().as_secs_f64();
    for _ in 1..warmup {
        s.step(&mut c, dynamics);
    }
    let t = Instant::now();
    for _ in 0..iterations {
        s.step(&mut c, dynamics);
    }
    let per = t.elapsed().as_secs_f64() / iterations as f64;
    BackendTiming {
        device: format!("CPU ({} threads)", rayon::current_num_threads()),
        ms_per_iteration: per * 1e3,
        cell_iterations_per_second: cells.len() as f64 / per,
        setup_seconds,
        sort_ms: None,
        memory_mib: None,
        list_builds: None,
        list_overflows: None,
    }
}
