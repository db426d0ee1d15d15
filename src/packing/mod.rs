//! Packing stage (paper Section 6): rectangular solid cells are seeded on
//! the corners, feature curves, surface patches and interior of the domain
//! and moved by the bubble simulation of [`model`] until they settle; their
//! centres become the mesh nodes.
//!
//! Stages run as the paper's: edge cells first (moving along their curve,
//! corners fixed), then face cells (moving tangentially and projected back
//! onto their patch, curve cells fixed), then interior cells (kept inside the
//! domain, boundary cells fixed). Each stage seeds its cells by growing a
//! lattice from the cells already placed (steps of d along the frame axes of
//! M), and periodically deletes cells where the packing is crowded and grows
//! new ones where it is sparse, until the count settles.
//!
//! This CPU path is the reference for the GPU backend: forces are gathered
//! per cell in a fixed order (no order-dependent reductions), so the result
//! is deterministic whatever the thread count.

pub mod bench;
mod curves;
pub mod gpu;
mod grid;
pub mod kernel;
mod lanes;
pub mod metrics;
pub mod model;
mod neighbours;
mod population;
mod seed;
mod sim;

pub use curves::CurvePath;
pub use grid::UniformGrid;
pub use model::{bubble_force, pair_force, Dynamics, ForceModel, REACH, SUB_DIAMETER};
pub use neighbours::{NeighbourLists, NeighbourSearch, PairScratch};
pub use sim::pack;

use crate::field::Frame;
use glam::DVec3;
use serde::Serialize;

/// Where a cell lives, which decides how it may move.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
#[repr(u8)]
pub enum CellKind {
    /// On a corner vertex; never moves.
    Corner = 0,
    /// On a feature curve; moves along it.
    Edge = 1,
    /// On a surface patch; moves on it.
    Face = 2,
    /// Inside the domain.
    Interior = 3,
}

/// A packed cell: its centre becomes a mesh node.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Cell {
    /// Centre.
    pub x: DVec3,
    /// Corner, edge, face or interior.
    pub kind: CellKind,
    /// Orientation R at the centre.
    pub frame: Frame,
    /// Edge length d at the centre.
    pub size: f64,
    /// The curve (edge cells) or patch (face cells) it lives on; the corner
    /// vertex id for corner cells; unused (0) for interior cells.
    pub owner: u32,
    /// Displacement in the last iteration relative to d (|v| dt / d).
    pub speed: f64,
}

/// The three simulated stages.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub enum PackStage {
    Edges,
    Faces,
    Interior,
}

impl PackStage {
    /// The kind of cell this stage moves.
    pub fn kind(self) -> CellKind {
        match self {
            PackStage::Edges => CellKind::Edge,
            PackStage::Faces => CellKind::Face,
            PackStage::Interior => CellKind::Interior,
        }
    }
}

/// Where interior cells read M from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum InteriorField {
    /// The exact field.
    Exact,
    /// The background grid (what the GPU kernels read).
    Grid,
}

/// Where the interior stage's forces and integration run.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub enum Backend {
    /// Rayon over the cores (deterministic).
    #[default]
    Cpu,
    /// WGSL kernels (`packing::gpu::GpuStepper`), the cells resident on
    /// the device for the whole interior stage: forces, integration,
    /// containment by a distance grid and M from the field grid every step;
    /// speed statistics every `PackOptions::gpu_batch` iterations and
    /// population control from the device's crowding and sparse-spot
    /// records (`packing::gpu`). Any Vulkan adapter, software ones
    /// (lavapipe) too. If no device can be opened, or one fails, the stage
    /// runs on the CPU with a warning.
    Gpu,
    /// A hardware GPU if Vulkan finds one, else the CPU
    /// ([`Backend::resolve`]).
    Auto,
}

/// The backend a run takes, and why, in words.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct BackendChoice {
    /// `Cpu` or `Gpu`, never `Auto`.
    pub backend: Backend,
    pub description: String,
}

impl Backend {
    /// The backend that runs: `Auto` becomes `Gpu` where a hardware
    /// adapter opens, else `Cpu`; the description names the adapter or
    /// why there is none.
    pub fn resolve(self) -> BackendChoice {
        use crate::gpu::{AdapterChoice, GpuContext};
        let threads = rayon::current_num_threads();
        let (backend, description) = match self {
            Backend::Cpu => (Backend::Cpu, format!("CPU ({threads} threads)")),
            Backend::Gpu => match GpuContext::new(AdapterChoice::Any) {
                Ok(c) => (Backend::Gpu, format!("GPU, {}", c.describe())),
                Err(e) => (Backend::Gpu, format!("GPU asked for, but {e}; the packing will fall back to the CPU")),
            },
            Backend::Auto => match GpuContext::new(AdapterChoice::HardwareOnly) {
                Ok(c) => (Backend::Gpu, format!("GPU (auto), {}", c.describe())),
                Err(e) => (Backend::Cpu, format!("CPU (auto: {e}; {threads} threads)")),
            },
        };
        BackendChoice { backend, description }
    }
}

/// Options of the packing stage.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PackOptions {
    /// Where the interior stage runs.
    pub backend: Backend,
    /// Interior iterations per GPU batch (the speed statistics, and so the
    /// convergence test, are read after each batch).
    pub gpu_batch: u32,
    /// Mass, damping, time step.
    pub dynamics: Dynamics,
    /// Iteration cap per stage.
    pub max_iterations: u32,
    /// A stage runs at least this many iterations.
    pub min_iterations: u32,
    /// A stage has converged when population control has settled and the
    /// median cell displacement per iteration, relative to the cell size, is
    /// below this. The median, not the mean: the paper notes (Section 6) that
    /// small vibrations remain indefinitely; here they are confined to the few
    /// cells at discontinuities of the boundary-aligned frame field, which
    /// would hold the mean up long after the bulk has stopped.
    pub tolerance: f64,
    /// Population control runs every this many iterations...
    pub population_interval: u32,
    /// ...during this fraction of `max_iterations`.
    pub population_until: f64,
    /// A new cell is grown only where no cell is closer than this times the
    /// mean of the two sizes.
    pub accept_spacing: f64,
    /// The same for interior cells grown along the frame axes (the seeding
    /// refuses a frame box around each cell as well, see `seed.rs`). Below
    /// sqrt(3)/2 = 0.866 a lattice step from one cell can land on the body
    /// centre of another lattice's cube. A wider spacing (0.9) converges
    /// faster but raises the non-conforming gap volume on coarse curved
    /// parts, so it is not the default (benches/RESULTS.md, "Design
    /// figures").
    pub interior_spacing: f64,
    /// Cells closer than this times the mean of their sizes are crowded: one
    /// of them is deleted.
    pub crowd_spacing: f64,
    /// Where interior cells sample M.
    pub interior_field: InteriorField,
    /// How neighbour lists are built.
    pub neighbours: NeighbourSearch,
    /// Verlet skin of the neighbour lists, in units of d.
    pub skin: f64,
    /// Refuse to pack when the field asks for more cells than this (a size
    /// typed in the wrong unit should be an error, not an exhausted machine).
    pub max_cells: u64,
}

impl Default for PackOptions {
    fn default() -> Self {
        Self {
            backend: Backend::Cpu,
            gpu_batch: 10,
            dynamics: Dynamics::default(),
            max_iterations: 500,
            min_iterations: 40,
            tolerance: 1e-3,
            population_interval: 20,
            population_until: 0.6,
            accept_spacing: 0.8,
            interior_spacing: 0.8,
            crowd_spacing: 0.6,
            interior_field: InteriorField::Grid,
            neighbours: NeighbourSearch::Auto,
            skin: 0.6,
            max_cells: 50_000_000,
        }
    }
}

/// What one stage did.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct StageReport {
    pub stage: PackStage,
    /// Iterations run.
    pub iterations: u32,
    /// True when it stopped on the tolerance, false on the cap.
    pub converged: bool,
    /// Cells seeded at the start of the stage.
    pub seeded: usize,
    /// Cells added and removed by population control.
    pub added: usize,
    pub removed: usize,
    /// Cells of this stage's kind at the end.
    pub cells: usize,
    /// Wall time of the iterations (with population control).
    pub seconds: f64,
    /// Wall time of the seeding before them (for the interior, the field
    /// grid the stage samples M from too).
    pub seed_seconds: f64,
}

/// One iteration of the history (the paper's Figure 8).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct IterationStat {
    pub stage: PackStage,
    /// Iteration number counted over all stages.
    pub iteration: u32,
    /// Mean displacement per iteration over the moving cells, relative to
    /// their size (mean |v| dt / d), as the paper's Figure 8 plots it.
    pub mean_speed: f64,
    /// The median of the same, which decides convergence.
    pub median_speed: f64,
    /// Moving cells.
    pub cells: usize,
}

/// The packed cells with the record of how they got there.
#[derive(Clone, Debug)]
pub struct Packing {
    pub cells: Vec<Cell>,
    pub stages: Vec<StageReport>,
    pub history: Vec<IterationStat>,
    /// Things the user should know (features thinner than the cell size).
    pub warnings: Vec<String>,
    /// The GPU adapter the interior stage ran on, if it ran on one.
    pub gpu: Option<String>,
}

impl Packing {
    /// Number of cells of a kind.
    pub fn count(&self, kind: CellKind) -> usize {
        self.cells.iter().filter(|c| c.kind == kind).count()
    }

    /// Total iterations over all stages.
    pub fn iterations(&self) -> u32 {
        self.stages.iter().map(|s| s.iterations).sum()
    }
}

/// Why packing did not run.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum PackError {
    #[error(
        "the edge length {size} would need about {estimate:.3e} cells, more than the limit of {limit}; choose a larger size (the part's bbox diagonal is {diagonal})"
    )]
    TooManyCells { size: f64, estimate: f64, limit: u64, diagonal: f64 },
}

/// Progress events, for a progress bar.
#[derive(Clone, Copy, Debug)]
pub enum Progress {
    /// A stage starts with this many moving cells.
    StageStart { stage: PackStage, cells: usize },
    /// An iteration of a stage finished (`iteration` counts within the
    /// stage, `max` is the stage's cap; clean-up relaxation may run past it).
    Iteration { stage: PackStage, iteration: u32, max: u32, mean_speed: f64, cells: usize },
}
