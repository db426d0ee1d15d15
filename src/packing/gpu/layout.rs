//! Every host struct and word layout the packing kernels share with the
//! host, defined once: `#[repr(C)]` + bytemuck twins of the WGSL structs
//! (layouts checked against naga in tests/gpu.rs), and the lists' state
//! words, from which the WGSL constants are generated
//! ([`ListState::wgsl`]).

use crate::field::Metric;
use crate::packing::kernel::CellSet;
use crate::packing::model::ForceModel;
use bytemuck::{Pod, Zeroable};
use glam::DVec3;

/// A cell as the shaders see it (`Cell` in wgsl/shared/cells.wgsl).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct GpuCell {
    pub pos: [f32; 3],
    pub size: f32,
    pub vel: [f32; 3],
    /// 0 fixed, 1 moving, 2 deleted by population control.
    pub mobile: u32,
    /// Frame axis u (w component unused).
    pub u: [f32; 4],
    /// Frame axis v; w = u x v.
    pub v: [f32; 4],
}

impl GpuCell {
    /// A cell at rest at `x` with M's size and frame there.
    pub fn new(x: DVec3, metric: &Metric, mobile: bool) -> Self {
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
            ..Self::new(cells.x[i], &Metric { frame: cells.frame[i], size: cells.size[i] }, cells.mobile[i])
        }
    }

    pub fn position(&self) -> DVec3 {
        DVec3::new(self.pos[0] as f64, self.pos[1] as f64, self.pos[2] as f64)
    }

    pub fn velocity(&self) -> DVec3 {
        DVec3::new(self.vel[0] as f64, self.vel[1] as f64, self.vel[2] as f64)
    }
}

/// Grid, dynamics and list shape (`PackParams` in wgsl/shared/cells.wgsl).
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
    /// [`model_code`] of the force model.
    pub model: u32,
    /// Grid buckets; bucket `buckets` holds the deleted cells (sorted last).
    pub buckets: u32,
    /// Bit 0: re-sample frame and size from the field grid each step;
    /// bit 1: keep moving cells `wall_margin` d inside by the distance
    /// grid.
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
    pub pad: u32,
}

/// The force model's number in `PackParams::model`.
pub fn model_code(m: ForceModel) -> u32 {
    match m {
        ForceModel::Paper => 0,
        ForceModel::Reciprocal => 1,
        ForceModel::MainOnly => 2,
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

impl GridInfo {
    pub fn new(origin: DVec3, spacing: f64, dims: [u32; 3]) -> Self {
        GridInfo { origin: origin.as_vec3().to_array(), spacing: spacing as f32, dims, pad: 0 }
    }
}

/// Length of one scan level (`ScanInfo` in wgsl/scan.wgsl).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct ScanInfo {
    pub len: u32,
    pub pad: [u32; 3],
}

/// Parameters of one population kernel (`PopParams` in
/// wgsl/population.wgsl).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct PopParams {
    pub tolerance: f32,
    pub spacing: f32,
    pub min_clear: f32,
    pub slack: f32,
    pub from_id: u32,
    pub cap: u32,
    pub count: u32,
    pub to_id: u32,
}

/// Most blockers a crowding record lists.
pub const MAX_BLOCKERS: usize = 8;

/// A moving cell closer than the crowding spacing to fixed or older cells
/// (`CrowdRecord` in wgsl/population.wgsl).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct CrowdRecord {
    /// Its slot in the current order (valid until the next sort).
    pub slot: u32,
    pub id: u32,
    /// Blockers found; the first `MAX_BLOCKERS` are listed.
    pub count: u32,
    pub pad: u32,
    pub blockers: [u32; MAX_BLOCKERS],
    /// Its centre.
    pub pos: [f32; 3],
    pub pad1: u32,
}

impl CrowdRecord {
    /// The listed blockers' ids.
    pub fn listed(&self) -> &[u32] {
        &self.blockers[..(self.count as usize).min(MAX_BLOCKERS)]
    }
}

/// A lattice point next to a cell with no cell near it (`Candidate` in
/// wgsl/population.wgsl).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct Candidate {
    pub pos: [f32; 3],
    /// M's size at `pos`.
    pub size: f32,
    /// Id of the cell it grows from.
    pub source: u32,
    /// 2 axis + 1 if along the negative axis (axes u, v, w).
    pub dir: u32,
    /// Size of that cell.
    pub source_size: f32,
    pub pad: u32,
}

/// The words of the neighbour lists' state buffer (`lstate` in
/// wgsl/lists.wgsl and wgsl/bubbles.wgsl): the host reads them, the
/// kernels get them as WGSL constants made here.
pub struct ListState;

impl ListState {
    /// Words 0 .. E_SLOTS: the step's max e per workgroup (spread over
    /// slots against atomic contention; f32 bits).
    pub const E_SLOTS: u32 = 32;
    /// Builds so far.
    pub const BUILDS: u32 = 32;
    /// Lists that overflowed their room at the last build.
    pub const OVERFLOWS: u32 = 33;
    /// A bound on how far any cell has moved since the last re-sort (f32
    /// bits).
    pub const DRIFT: u32 = 34;
    /// Whether the coming step writes whole records (after a re-sort or a
    /// growth).
    pub const WHOLE: u32 = 35;
    /// Words in all.
    pub const WORDS: u32 = 36;

    /// The words as WGSL constants, prepended to the kernels that read
    /// them.
    pub fn wgsl() -> String {
        let words = [
            ("E_SLOTS", Self::E_SLOTS),
            ("BUILDS", Self::BUILDS),
            ("OVERFLOWS", Self::OVERFLOWS),
            ("DRIFT", Self::DRIFT),
            ("WHOLE", Self::WHOLE),
            ("LSTATE_WORDS", Self::WORDS),
        ];
        let mut s = String::from("// The lists' state words (src/packing/gpu/layout.rs, ListState).\n");
        for (name, value) in words {
            s.push_str(&format!("const {name}: u32 = {value}u;\n"));
        }
        s
    }
}
