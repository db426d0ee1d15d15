//! Tetrahedral mesh stage (paper Section 7): the packed nodes are connected
//! into tetrahedra.
//!
//! 1. [`surface`]: each surface patch is triangulated with exactly its
//!    packed nodes, conforming along feature curves.
//! 2. [`front`]: the boundary triangulation is the initial front of a 3D
//!    advancing front; each front face takes the node that makes a
//!    Delaunay (empty-circumsphere) tet on its inner side, provided the tet
//!    contains no live node and crosses no front face. When every boundary
//!    triangle is a Delaunay face ([`conform`] checks it) this is gift
//!    wrapping and cannot stall; otherwise stalls are recovered by waiting,
//!    a wider search, cone fill, backtracking, and only then by inserting
//!    a node (counted).
//! 3. [`flips`]: local transformations (2-3, 3-2, 4-4; Joe 1995) that raise
//!    the worst tet quality, boundary untouched.
//!
//! Every sign that decides topology comes from exact predicates
//! ([`predicates`]) with one symbolic tie-break, so co-spherical lattice
//! cubes split into clean 5- or 6-tet patterns. [`check`] validates a mesh
//! by exact arithmetic; the result is always a valid mesh or an error.

pub mod canonical;
mod cavities;
pub mod check;
pub mod conform;
pub mod delaunay;
pub mod flips;
pub mod front;
pub mod lattice;
pub mod predicates;
pub mod quality;
pub(crate) mod spatial;
pub mod surface;
mod team;

use crate::geometry::Geometry;
use crate::packing::{CellKind, Packing};
use glam::DVec3;
use serde::Serialize;

pub use check::{validate, Validation};
pub use quality::{radius_ratio, triangle_min_angle, AngleHistogram, RadiusRatioHistogram};
pub use surface::BoundaryMesh;

/// Where a node lies, as the packing placed it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum NodePlace {
    /// On a corner (surface vertex id).
    Corner(u32),
    /// On a feature curve (curve id).
    Curve(u32),
    /// On a surface patch (patch id).
    Face(u32),
    /// Inside the domain (packed, or inserted by stall recovery).
    Interior,
}

/// The nodes to connect.
#[derive(Clone, Debug, Default)]
pub struct MeshNodes {
    pub x: Vec<DVec3>,
    /// Local edge length d.
    pub size: Vec<f64>,
    pub place: Vec<NodePlace>,
}

impl MeshNodes {
    /// The packed cell centres.
    pub fn from_packing(p: &Packing) -> Self {
        let mut n = MeshNodes::default();
        for c in &p.cells {
            n.x.push(c.x);
            n.size.push(c.size);
            n.place.push(match c.kind {
                CellKind::Corner => NodePlace::Corner(c.owner),
                CellKind::Edge => NodePlace::Curve(c.owner),
                CellKind::Face => NodePlace::Face(c.owner),
                CellKind::Interior => NodePlace::Interior,
            });
        }
        n
    }
}

/// A boundary triangle of the tet mesh with its patch.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct BoundaryFace {
    /// Node ids, counter-clockwise seen from outside.
    pub nodes: [u32; 3],
    pub patch: u32,
}

/// What the mesher did, for the report.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct TetStats {
    /// Boundary triangles.
    pub boundary_triangles: usize,
    /// Boundary triangles that are not faces of the Delaunay
    /// tetrahedralization of the nodes (`conform`): 0 means the front is
    /// plain gift wrapping and cannot stall.
    pub boundary_not_delaunay: usize,
    /// Tets made by the advancing front (before flips).
    pub front_tets: usize,
    /// Surface front edges that needed the wider search.
    pub surface_relaxed: usize,
    /// Front faces that had to wait for a later pass.
    pub postponed: usize,
    /// Rounds of the parallel front (each advances one face per block).
    pub front_rounds: usize,
    /// Picks made again in a round because an earlier tet of the round
    /// changed what they read.
    pub repicked: usize,
    /// Front faces closed only with the wider search.
    pub relaxed: usize,
    /// With the Delaunay kernel, where boundary triangles are missing from
    /// its mesh: the tets it cut out around them, the nodes of the
    /// cavities left, and the tets the front made there.
    pub cavity_cut: usize,
    pub cavity_nodes: usize,
    pub cavity_tets: usize,
    /// Nodes inserted by the last-resort recovery.
    pub inserted_nodes: usize,
    /// Tets taken out again by backtracking (stall recovery).
    pub backtracked_tets: usize,
    /// Flips done, by kind.
    pub flips_23: usize,
    pub flips_32: usize,
    pub flips_44: usize,
    /// Edge removals with rings of 5 to 7 tets.
    pub edge_removals: usize,
    /// Seconds per step.
    pub seconds_surface: f64,
    pub seconds_front: f64,
    pub seconds_flips: f64,
    /// The stage's exact check of the mesh it returns
    /// ([`check::validate`]), so that callers need not run it again (in
    /// the report beside the stats, not in them).
    #[serde(skip)]
    pub validation: check::Validation,
    /// With `TetAlgorithm::Delaunay`, why the front made the mesh instead
    /// (`None`: the kernel made it, or the front was asked for).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub delaunay_fallback: Option<String>,
    /// How the Delaunay kernel's insertions went, when it made the mesh.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub kernel: Option<delaunay::KernelStats>,
}

/// A tetrahedral mesh as plain data.
#[derive(Clone, Debug, Default)]
pub struct TetMesh {
    /// Node positions (the packed nodes, then any inserted ones).
    pub nodes: Vec<DVec3>,
    /// Where each node lies.
    pub place: Vec<NodePlace>,
    /// Local edge length at each node.
    pub size: Vec<f64>,
    /// Tets, positively oriented: `orient3d(t[0], t[1], t[2], t[3]) > 0`
    /// (Shewchuk's convention; `t[3]` lies below `t[0] t[1] t[2]` seen
    /// counter-clockwise).
    pub tets: Vec<[u32; 4]>,
    /// The tet across the face opposite each corner, `u32::MAX` on the
    /// boundary.
    pub neighbours: Vec<[u32; 4]>,
    /// The boundary triangulation.
    pub boundary: Vec<BoundaryFace>,
    pub stats: TetStats,
}

/// No neighbour (boundary face).
pub const NONE: u32 = u32::MAX;

impl TetMesh {
    /// Fills `neighbours` from `tets`.
    pub fn build_adjacency(&mut self) {
        self.neighbours = adjacency(&self.tets);
    }

    /// Radius ratios of all tets.
    pub fn radius_ratios(&self) -> RadiusRatioHistogram {
        RadiusRatioHistogram::new(self.tets.iter().map(|t| radius_ratio(t.map(|i| self.nodes[i as usize]))))
    }

    /// Smallest angles of the boundary triangles.
    pub fn boundary_angles(&self) -> AngleHistogram {
        AngleHistogram::new(self.boundary.iter().map(|b| triangle_min_angle(b.nodes.map(|i| self.nodes[i as usize]))))
    }

    /// Signed volume of tet `t` (positive for a valid tet).
    pub fn volume(&self, t: usize) -> f64 {
        tet_volume(self.tets[t].map(|i| self.nodes[i as usize]))
    }
}

/// Volume of a tet in the orientation of [`TetMesh::tets`].
pub fn tet_volume(p: [DVec3; 4]) -> f64 {
    // orient3d > 0 <=> (a - d) . ((b - d) x (c - d)) > 0.
    (p[0] - p[3]).dot((p[1] - p[3]).cross(p[2] - p[3])) / 6.0
}

/// The three corners of the face opposite corner `k`, ordered so that the
/// face is seen counter-clockwise from outside the tet.
pub fn face_of(t: [u32; 4], k: usize) -> [u32; 3] {
    match k {
        0 => [t[1], t[3], t[2]],
        1 => [t[0], t[2], t[3]],
        2 => [t[0], t[3], t[1]],
        _ => [t[0], t[1], t[2]],
    }
}

pub(crate) fn sorted3(mut f: [u32; 3]) -> [u32; 3] {
    f.sort_unstable();
    f
}

/// Grows `v` to `len` items of `value`, written in parallel: the stage's
/// arrays grow by millions of slots at a time (a million nodes make 7M
/// tets), and a fill of a value that is not zero is a serial pass over
/// fresh memory otherwise (page faults included) that holds up every
/// other thread.
pub(crate) fn grow<T: Copy + Send + Sync>(v: &mut Vec<T>, len: usize, value: T) {
    use rayon::prelude::*;
    if len > v.len() {
        let extra = len - v.len();
        v.par_extend(rayon::iter::repeat_n(value, extra));
    }
}

/// `len` items of `value`, written in parallel ([`grow`]).
pub(crate) fn filled<T: Copy + Send + Sync>(len: usize, value: T) -> Vec<T> {
    let mut v = Vec::new();
    grow(&mut v, len, value);
    v
}

/// Slots of a chunk in [`kept_slots`]: fixed, so the numbering is the same
/// on any thread count.
const KEEP_CHUNK: usize = 4096;

/// The slots a compaction keeps, in order, and each slot's new number.
pub(crate) struct Kept {
    /// Each slot's number among the kept ones ([`NONE`]: dropped).
    pub index: Vec<u32>,
    /// The kept slots, in order.
    pub slots: Vec<u32>,
}

/// Numbers the slots with `keep` set, in order: prefix sums over fixed
/// chunks, in parallel (a serial pass over the tens of millions of slots
/// of a large mesh would hold up every other thread).
pub(crate) fn kept_slots(keep: &[bool]) -> Kept {
    use rayon::prelude::*;
    let counts: Vec<u32> = keep.par_chunks(KEEP_CHUNK).map(|c| c.iter().filter(|&&k| k).count() as u32).collect();
    let firsts: Vec<u32> = counts
        .iter()
        .scan(0u32, |sum, &c| {
            let first = *sum;
            *sum += c;
            Some(first)
        })
        .collect();
    let mut index = filled(keep.len(), NONE);
    index.par_chunks_mut(KEEP_CHUNK).zip(keep.par_chunks(KEEP_CHUNK)).zip(&firsts).for_each(|((index, keep), &first)| {
        let mut next = first;
        for (i, &k) in index.iter_mut().zip(keep) {
            if k {
                *i = next;
                next += 1;
            }
        }
    });
    let slots = (0..keep.len() as u32).into_par_iter().filter(|&t| keep[t as usize]).collect();
    Kept { index, slots }
}

/// Face-adjacency of a tet list (sort-based, deterministic).
pub fn adjacency(tets: &[[u32; 4]]) -> Vec<[u32; 4]> {
    use rayon::prelude::*;
    let mut faces: Vec<([u32; 3], u32, u8)> = Vec::with_capacity(tets.len() * 4);
    for (t, tet) in tets.iter().enumerate() {
        for k in 0..4 {
            faces.push((sorted3(face_of(*tet, k)), t as u32, k as u8));
        }
    }
    // Entries are distinct (tet, corner), so any sort gives this order.
    faces.par_sort_unstable();
    let mut nb = vec![[NONE; 4]; tets.len()];
    for run in faces.chunk_by(|a, b| a.0 == b.0) {
        if let [a, b] = run {
            nb[a.1 as usize][a.2 as usize] = b.1;
            nb[b.1 as usize][b.2 as usize] = a.1;
        }
    }
    nb
}

/// How the tets are made.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum TetAlgorithm {
    /// The advancing front (paper Section 7): Delaunay picks face by face;
    /// the reference, and the kernel's fallback.
    Front,
    /// Bowyer-Watson insertion of every node, restricted to the domain
    /// ([`delaunay`]; parallel): the same tets as the front under the same
    /// tie-break, or the front where the kernel cannot make them.
    #[default]
    Delaunay,
}

/// Options of the tetrahedral mesh stage.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TetOptions {
    /// The advancing front or the Delaunay kernel.
    pub algorithm: TetAlgorithm,
    /// Run the local transformations.
    pub flips: bool,
    /// Flip passes at most.
    pub max_flip_passes: u32,
    /// Order of the advancing front.
    pub front_order: front::FrontOrder,
    /// Nodes per block of the parallel front ([`front::advance`]): each
    /// round advances one face of every block, the picks in parallel. 0,
    /// or more than half the nodes, makes one block: the sequential front.
    /// The mesh depends on this value, never on the thread count.
    pub front_block_nodes: usize,
    /// Most blocks of the parallel front, however many nodes
    /// ([`front::DEFAULT_MAX_BLOCKS`]): more blocks make more picks a
    /// round, for more threads, at the price of each thread's cache
    /// locality. The mesh depends on it as on `front_block_nodes`.
    pub front_max_blocks: usize,
}

impl Default for TetOptions {
    fn default() -> Self {
        Self {
            algorithm: TetAlgorithm::Delaunay,
            flips: true,
            max_flip_passes: 8,
            front_order: front::FrontOrder::default(),
            front_block_nodes: front::DEFAULT_BLOCK_NODES,
            front_max_blocks: front::DEFAULT_MAX_BLOCKS,
        }
    }
}

/// Why no tet mesh was made.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum TetError {
    #[error("no packed corner node at the curve end {at}")]
    MissingCorner { at: DVec3 },
    #[error("feature loop {curve} (length {length:.4}) has only {nodes} nodes; it needs 3 to be triangulated: choose a smaller size")]
    ShortLoop { curve: u32, nodes: usize, length: f64 },
    #[error("the boundary triangulation of patch {patch} stalled near {at} with {open_edges} front edges left")]
    SurfaceStalled { patch: u32, at: DVec3, open_edges: usize },
    #[error("the boundary triangulation is not a closed 2-manifold: {0}")]
    OpenBoundary(String),
    #[error("the advancing front stalled near {at} with {open_faces} faces left after {inserted} inserted nodes")]
    FrontStalled { at: DVec3, open_faces: usize, inserted: usize },
    #[error("internal check failed, the tet mesh is invalid: {0}")]
    Invalid(String),
}

/// Runs the stage: boundary triangulation, advancing front, flips; then
/// validates the result exactly.
pub fn tetrahedralize(geometry: &Geometry, nodes: &MeshNodes, opts: &TetOptions) -> Result<TetMesh, TetError> {
    tetrahedralize_with_progress(geometry, nodes, opts, &mut |_| {})
}

/// Progress of the tet stage, for a progress display: the front reports
/// every few thousand rounds, then the flips and the check announce
/// themselves.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TetProgress {
    /// The advancing front has reached `reached` of the `nodes` nodes
    /// (the boundary's from the start) and made `tets` tets; `open_faces`
    /// faces are on the front.
    Front { reached: usize, nodes: usize, tets: usize, open_faces: usize },
    /// The front is done; the flips run.
    Flips,
    /// The flips are done; the mesh is checked.
    Check,
}

/// [`tetrahedralize`], reporting its progress to `progress` (called on
/// the calling thread).
pub fn tetrahedralize_with_progress(
    geometry: &Geometry,
    nodes: &MeshNodes,
    opts: &TetOptions,
    progress: &mut dyn FnMut(TetProgress),
) -> Result<TetMesh, TetError> {
    let t0 = std::time::Instant::now();
    let boundary = surface::triangulate_boundary(geometry, nodes)?;
    check::boundary_is_closed(&boundary.triangles).map_err(TetError::OpenBoundary)?;
    let seconds_surface = t0.elapsed().as_secs_f64();
    let t1 = std::time::Instant::now();
    // Boundary triangles that are no Delaunay faces: none where the kernel
    // made the mesh (it holds every one); the census otherwise.
    let census = || {
        let c = conform::encroaching_nodes(&nodes.x, &nodes.place, &nodes.size, &boundary.triangles);
        c.by_removal + c.by_boundary
    };
    let blocks = front::Blocks { nodes: opts.front_block_nodes, max: opts.front_max_blocks };
    let kernel = match opts.algorithm {
        TetAlgorithm::Front => None,
        TetAlgorithm::Delaunay => Some(delaunay::mesh(nodes, &boundary)),
    };
    // The kernel's mesh with its cavities (if any) filled by the front, or
    // why the front must mesh the whole part.
    let made =
        kernel.map(|k| k.map_err(|why| format!("{why:?}")).and_then(|m| cavities::fill(m, nodes, opts.front_order, blocks, progress)));
    let mut mesh = match made {
        Some(Ok(m)) => m,
        front_made => {
            let not_delaunay = census();
            let mut m = front::advance(nodes, &boundary, opts.front_order, blocks, progress)?;
            m.stats.boundary_not_delaunay = not_delaunay;
            m.stats.delaunay_fallback = front_made.and_then(Result::err);
            m
        }
    };
    mesh.stats.seconds_surface = seconds_surface;
    mesh.stats.surface_relaxed = boundary.relaxed;
    mesh.stats.seconds_front = t1.elapsed().as_secs_f64();
    mesh.stats.front_tets = mesh.tets.len();
    canonical::canonical(&mut mesh.tets, &mut mesh.neighbours, &mesh.nodes);
    if mesh.neighbours.is_empty() {
        mesh.build_adjacency();
    }
    debug_assert!(mesh.neighbours == adjacency(&mesh.tets), "the tet stage's adjacency");
    if opts.flips {
        progress(TetProgress::Flips);
        let t2 = std::time::Instant::now();
        flips::improve(&mut mesh, opts.max_flip_passes);
        mesh.stats.seconds_flips = t2.elapsed().as_secs_f64();
    }
    progress(TetProgress::Check);
    let v = validate(&mesh);
    if !v.ok() {
        return Err(TetError::Invalid(v.summary()));
    }
    mesh.stats.validation = v;
    Ok(mesh)
}
