//! Geometry stage: read a closed triangulated surface, validate it, and find
//! its features (corners, feature curves, patches). Also the surface queries
//! (closest point, normal, inside/outside) the later stages sample.
//!
//! Data flow: file -> [`TriangleSoup`] -> [`Surface`] -> [`Features`], then
//! [`SurfaceQuery`] / [`SegmentIndex`] for the field and packing stages.

mod bvh;
mod distance_grid;
mod error;
mod features;
mod io;
pub mod predicates;
mod primitives;
mod query;
pub mod shapes;
mod summary;
mod surface;

pub use bvh::{Bvh, Nearest};
pub use distance_grid::DistanceGrid;
pub use error::{DegenerateReport, EdgeReport, Pt, SourceKind, SurfaceError, TriSource};
pub use features::{FeatureCurve, FeatureOptions, FeatureSegment, Features, Patch};
pub use io::{parse_obj, parse_stl, parse_stl_ascii, read_surface, write_stl_binary, TriangleSoup};
pub use primitives::{closest_on_segment, closest_on_triangle, TriClosest, TriRegion};
pub use query::{SegmentHit, SegmentIndex, SurfacePoint, SurfaceQuery};
pub use summary::{CurveSummary, PatchSummary, ShellSummary, SurfaceSummary};
pub use surface::{Edge, Shell, Surface, SurfaceOptions};

use glam::DVec3;
use std::path::Path;
use std::sync::{Arc, OnceLock};

/// An axis-aligned bounding box.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Aabb {
    pub min: DVec3,
    pub max: DVec3,
}

impl Aabb {
    /// The empty box (union identity).
    pub const EMPTY: Aabb = Aabb { min: DVec3::splat(f64::INFINITY), max: DVec3::splat(f64::NEG_INFINITY) };

    /// Smallest box holding the points.
    pub fn from_points(points: impl IntoIterator<Item = DVec3>) -> Self {
        points.into_iter().fold(Self::EMPTY, |b, p| Aabb { min: b.min.min(p), max: b.max.max(p) })
    }

    /// Smallest box holding both.
    pub fn union(&self, o: &Aabb) -> Aabb {
        Aabb { min: self.min.min(o.min), max: self.max.max(o.max) }
    }

    /// Centre point.
    pub fn centre(&self) -> DVec3 {
        (self.min + self.max) * 0.5
    }

    /// Edge lengths.
    pub fn extent(&self) -> DVec3 {
        self.max - self.min
    }

    /// Length of the diagonal.
    pub fn diagonal(&self) -> f64 {
        self.extent().length()
    }

    /// Index of the longest axis.
    pub fn longest_axis(&self) -> usize {
        let e = self.extent();
        if e.x >= e.y && e.x >= e.z {
            0
        } else if e.y >= e.z {
            1
        } else {
            2
        }
    }

    /// Squared distance from `p` to the box (0 inside).
    pub fn distance2(&self, p: DVec3) -> f64 {
        let d = (self.min - p).max(p - self.max).max(DVec3::ZERO);
        d.length_squared()
    }

    /// True when the boxes intersect (touching counts).
    pub fn overlaps(&self, o: &Aabb) -> bool {
        self.min.cmple(o.max).all() && o.min.cmple(self.max).all()
    }

    /// The spacing and nodes per axis of [`Aabb::sample_grid`]'s grid:
    /// `spacing`, coarsened by 10 % steps until there are at most
    /// `max_nodes` nodes; the first node at `min`, the last at or past `max`.
    pub fn grid_shape(&self, spacing: f64, max_nodes: usize) -> (f64, [u32; 3]) {
        let ext = self.extent().max(DVec3::splat(1e-12));
        let count = |h: f64| [(ext.x / h).ceil() as u32 + 1, (ext.y / h).ceil() as u32 + 1, (ext.z / h).ceil() as u32 + 1];
        let total = |d: [u32; 3]| d[0] as usize * d[1] as usize * d[2] as usize;
        let mut h = spacing.max(1e-12);
        while total(count(h)) > max_nodes.max(8) {
            h *= 1.1;
        }
        (h, count(h))
    }

    /// Samples `f` at the nodes of a regular grid over the box, in
    /// parallel, x fastest, then y, then z. Returns the node spacing and
    /// the nodes per axis ([`Aabb::grid_shape`]) and the values.
    pub fn sample_grid<T: Send + Sync + Clone>(
        &self,
        spacing: f64,
        max_nodes: usize,
        f: impl Fn(DVec3) -> T + Sync,
    ) -> (f64, [u32; 3], Vec<T>) {
        self.sample_grid_culled(spacing, max_nodes, |_, _| None, f)
    }

    /// [`Aabb::sample_grid`], block by block: the nodes are taken in blocks
    /// of [`CULL_BLOCK`]^3, and where `skip(centre, radius)` (the ball
    /// holding the block's nodes) gives a value every node of the block
    /// takes it without calling `f`. For grids whose far-outside nodes are
    /// never read: one query a block instead of one a node there. The other
    /// nodes' values are `f`'s, at the same points as `sample_grid`'s.
    pub fn sample_grid_culled<T: Send + Sync + Clone>(
        &self,
        spacing: f64,
        max_nodes: usize,
        skip: impl Fn(DVec3, f64) -> Option<T> + Sync,
        f: impl Fn(DVec3) -> T + Sync,
    ) -> (f64, [u32; 3], Vec<T>) {
        use rayon::prelude::*;
        let (h, dims) = self.grid_shape(spacing, max_nodes);
        let blocks = dims.map(|n| n.div_ceil(CULL_BLOCK));
        let fills: Vec<Option<T>> = (0..blocks[0] as usize * blocks[1] as usize * blocks[2] as usize)
            .into_par_iter()
            .map(|b| {
                let (centre, radius) = self.cull_block_ball(h, dims, b as u32);
                skip(centre, radius)
            })
            .collect();
        let values = (0..dims[0] as usize * dims[1] as usize * dims[2] as usize)
            .into_par_iter()
            .map(|i| {
                let x = i as u32 % dims[0];
                let y = (i as u32 / dims[0]) % dims[1];
                let z = i as u32 / (dims[0] * dims[1]);
                match &fills[cull_block(dims, [x, y, z]) as usize] {
                    Some(v) => v.clone(),
                    None => f(self.min + DVec3::new(x as f64, y as f64, z as f64) * h),
                }
            })
            .collect();
        (h, dims, values)
    }

    /// The ball holding the nodes of block `b` of a culled grid of spacing
    /// `h` and `dims` nodes over this box ([`Aabb::sample_grid_culled`]):
    /// its centre and radius.
    pub fn cull_block_ball(&self, h: f64, dims: [u32; 3], b: u32) -> (DVec3, f64) {
        let blocks = dims.map(|n| n.div_ceil(CULL_BLOCK));
        let lo = [b % blocks[0], (b / blocks[0]) % blocks[1], b / (blocks[0] * blocks[1])].map(|c| c * CULL_BLOCK);
        let hi = [0, 1, 2].map(|k| (lo[k] + CULL_BLOCK).min(dims[k]) - 1);
        let lo = DVec3::new(lo[0] as f64, lo[1] as f64, lo[2] as f64);
        let hi = DVec3::new(hi[0] as f64, hi[1] as f64, hi[2] as f64);
        (self.min + 0.5 * (lo + hi) * h, 0.5 * (hi - lo).length() * h)
    }

    /// The box grown by `margin` on every side.
    pub fn expanded(&self, margin: f64) -> Aabb {
        Aabb { min: self.min - DVec3::splat(margin), max: self.max + DVec3::splat(margin) }
    }
}

/// Nodes per side of the blocks that [`Aabb::sample_grid_culled`] tests
/// at once (one query a block: 1/64 of a query a node).
pub const CULL_BLOCK: u32 = 4;

/// The block of [`Aabb::sample_grid_culled`] holding the node at grid
/// coordinates `node` of a grid of `dims` nodes.
pub fn cull_block(dims: [u32; 3], node: [u32; 3]) -> u32 {
    let blocks = dims.map(|n| n.div_ceil(CULL_BLOCK));
    node[0] / CULL_BLOCK + blocks[0] * (node[1] / CULL_BLOCK + blocks[1] * (node[2] / CULL_BLOCK))
}

/// Options of the whole geometry stage.
#[derive(Clone, Copy, Debug, Default)]
pub struct GeometryOptions {
    pub surface: SurfaceOptions,
    pub features: FeatureOptions,
}

/// The output of the geometry stage: a validated surface and its features.
#[derive(Clone, Debug)]
pub struct Geometry {
    pub surface: Surface,
    pub features: Features,
    /// The query structure, built on first use and shared by the later
    /// stages (the field, the packing and the tet mesh each asked for one).
    query: OnceLock<Arc<SurfaceQuery>>,
}

impl Geometry {
    /// Validates a soup and detects its features.
    pub fn from_soup(soup: &TriangleSoup, opts: &GeometryOptions) -> Result<Self, SurfaceError> {
        let surface = Surface::from_soup(soup, &opts.surface)?;
        let features = Features::detect(&surface, opts.features);
        Ok(Self { surface, features, query: OnceLock::new() })
    }

    /// Reads, validates and analyses a surface file.
    pub fn load(path: &Path, opts: &GeometryOptions) -> Result<Self, SurfaceError> {
        Self::from_soup(&read_surface(path)?, opts)
    }

    /// The query structure for later stages (built once).
    pub fn query(&self) -> &SurfaceQuery {
        self.shared_query()
    }

    /// [`Self::query`], for a stage that keeps it beyond the geometry's
    /// borrow.
    pub fn shared_query(&self) -> &Arc<SurfaceQuery> {
        self.query.get_or_init(|| Arc::new(SurfaceQuery::new(&self.surface, &self.features)))
    }

    /// Builds the nearest-feature-edge index for later stages.
    pub fn segment_index(&self) -> SegmentIndex {
        SegmentIndex::new(self.features.segments(&self.surface))
    }

    /// Summary for `hexpack info`.
    pub fn summary(&self) -> SurfaceSummary {
        SurfaceSummary::of(self)
    }
}
