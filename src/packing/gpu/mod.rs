//! The packing's interior stage on the GPU (paper Section 6 in WGSL
//! compute kernels, wgsl/): the cells resident on the device for the whole
//! stage, in a buffer sorted by uniform-grid bucket.
//!
//! - [`layout`]: the host twins of the shaders' structs and the lists'
//!   state words, defined once;
//! - [`shaders`]: the WGSL sources and each module as compiled;
//! - [`kernels`]: every entry point with its binding table, compiled once;
//! - [`buffers`]: the per-cell and grid buffers;
//! - [`sort`]: the stable counting sort into bucket order;
//! - [`stepper`]: [`GpuStepper`], the step (neighbour lists, forces,
//!   integration, field and containment);
//! - [`population`]: speed statistics, crowding and sparse-spot records,
//!   deletion and appending;
//! - `stage`: the stage driver (`Backend::Gpu`), the CPU's loop with the
//!   cells on the device.

pub mod buffers;
pub mod kernels;
pub mod layout;
pub mod population;
pub mod shaders;
pub mod sort;
mod stage;
pub mod stepper;

pub use buffers::{DEFAULT_SKIN, MAX_LIST_WIDTH, MIN_LIST_WIDTH};
pub use kernels::Kernels;
pub use layout::{Candidate, CrowdRecord, GpuCell, GridInfo, ListState, PackParams, PopParams, ScanInfo, MAX_BLOCKERS};
pub use population::SpeedStats;
pub use stepper::{GpuMemory, GpuStepper, ListStats, StepperSetup};
