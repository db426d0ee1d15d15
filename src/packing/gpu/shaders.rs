//! The packing kernels' WGSL, embedded at build time (one file per kernel
//! family in wgsl/), and each module as compiled: its file with the shared
//! parts it uses prepended.

use super::layout::ListState;

/// Shared packing types (`Cell`, `PackParams`, `CellView`) and helpers.
pub const CELLS: &str = include_str!("../../../wgsl/shared/cells.wgsl");
/// Shared neighbourhood walk over the sorted cell buffer.
pub const BUCKETS: &str = include_str!("../../../wgsl/shared/buckets.wgsl");
/// Shared field-grid types and lookup (`field::GridNode`).
pub const FIELD_GRID: &str = include_str!("../../../wgsl/shared/field_grid.wgsl");
/// Shared distance-grid lookup (containment).
pub const DISTANCE_GRID: &str = include_str!("../../../wgsl/shared/distance_grid.wgsl");
/// Bucket keys and the stable scatter of the sorted cell buffer.
pub const SORT: &str = include_str!("../../../wgsl/sort.wgsl");
/// Exclusive prefix scan.
pub const SCAN: &str = include_str!("../../../wgsl/scan.wgsl");
/// Bubble forces and integration.
pub const BUBBLES: &str = include_str!("../../../wgsl/bubbles.wgsl");
/// Neighbour lists: build, rebuild decision, invalidation.
pub const LISTS: &str = include_str!("../../../wgsl/lists.wgsl");
/// Population statistics: speeds, crowding, sparse-spot candidates.
pub const POPULATION: &str = include_str!("../../../wgsl/population.wgsl");

/// The packing's shader modules.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Module {
    Sort,
    Scan,
    Bubbles,
    Lists,
    Population,
}

impl Module {
    pub const ALL: [Module; 5] = [Module::Sort, Module::Scan, Module::Bubbles, Module::Lists, Module::Population];

    /// Its main file's name under wgsl/.
    pub fn file(self) -> &'static str {
        match self {
            Module::Sort => "sort.wgsl",
            Module::Scan => "scan.wgsl",
            Module::Bubbles => "bubbles.wgsl",
            Module::Lists => "lists.wgsl",
            Module::Population => "population.wgsl",
        }
    }

    /// Its main file's text alone.
    pub fn body(self) -> &'static str {
        match self {
            Module::Sort => SORT,
            Module::Scan => SCAN,
            Module::Bubbles => BUBBLES,
            Module::Lists => LISTS,
            Module::Population => POPULATION,
        }
    }

    /// The source as compiled: the shared parts it uses, then its body.
    pub fn source(self) -> String {
        let body = self.body();
        match self {
            Module::Sort => format!("{CELLS}\n{body}"),
            Module::Scan => body.to_string(),
            Module::Bubbles => format!("{CELLS}\n{BUCKETS}\n{FIELD_GRID}\n{DISTANCE_GRID}\n{}\n{body}", ListState::wgsl()),
            Module::Lists => format!("{CELLS}\n{BUCKETS}\n{}\n{body}", ListState::wgsl()),
            Module::Population => format!("{CELLS}\n{BUCKETS}\n{FIELD_GRID}\n{DISTANCE_GRID}\n{body}"),
        }
    }
}
