//! The staged simulation: state, the per-iteration gather / integrate /
//! constrain / re-orient loop and the stage loop; population control is
//! in `population.rs`.

use super::curves::CurvePath;
use super::grid::UniformGrid;
use super::kernel::pair_forces;
use super::model::{ForceModel, REACH};
use super::neighbours::{NeighbourLists, PairScratch};
use super::population::Moved;
use super::{Cell, CellKind, InteriorField, IterationStat, PackError, PackOptions, PackStage, Packing, Progress, StageReport};
use crate::field::{lattice_nodes, Field, FieldGrid, Frame, LazyFieldGrid, Metric};
use crate::geometry::{Geometry, SurfaceQuery};
use glam::DVec3;
use rayon::prelude::*;
use std::collections::HashMap;
use std::time::Instant;

/// How a cell is constrained.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) enum Constraint {
    Fixed,
    Curve {
        curve: u32,
        s: f64,
    },
    /// On a patch; `normal` is the patch normal at the cell's position,
    /// kept from the last projection so each step projects once.
    Face {
        patch: u32,
        normal: DVec3,
    },
    Interior,
}

/// Once a stage's bulk has settled, a population pass relaxes only the
/// cells this many d (the largest size) from a cell it added or deleted:
/// two interaction reaches, the cells the change pushes and the cells
/// those push (benches/RESULTS.md, "Speed, fourth step").
pub(super) const LOCAL_REACH: f64 = 2.0 * REACH;

/// Iterations of relaxation after each clean-up deletion.
const CLEANUP_RELAX: u32 = 30;

/// A face cell re-samples M (the exact field: a closest-point and a
/// closest-edge query) once it has moved this fraction of d since the last
/// sample; the frame turns by a small fraction of a degree over such a
/// step. The stage ends with an exact sample of every face cell.
const FACE_RESAMPLE: f64 = 0.02;

/// Most nodes of the interior stage's field grid.
const GRID_NODES: usize = 1 << 24;

/// The field grid interior cells read M from: every node sampled for the
/// GPU, which uploads them, or each node when first read on the CPU (the
/// same values; the cells and their seeding read about one node in
/// five: 10 395 of about 46 000 at 2k on the mechanical part).
pub(super) enum InteriorGrid<'a> {
    Sampled(FieldGrid),
    Lazy(LazyFieldGrid<'a>),
}

/// A field-grid node and its frame (see `Sim::node_frame`).
#[derive(Clone, Copy, Debug)]
pub(super) struct NodeFrame {
    node: u32,
    frame: Frame,
}

impl InteriorGrid<'_> {
    /// M at `p` ([`FieldGrid::at`]); `unread` is the lazy grid's cull test.
    fn at(&self, p: DVec3, unread: impl Fn(DVec3, f64) -> bool) -> Metric {
        match self {
            InteriorGrid::Sampled(g) => g.at(p),
            InteriorGrid::Lazy(g) => g.at(p, unread),
        }
    }

    /// The node [`Self::at`] takes `p`'s frame from.
    fn node_of(&self, p: DVec3) -> u32 {
        match self {
            InteriorGrid::Sampled(g) => g.node_of(p),
            InteriorGrid::Lazy(g) => g.node_of(p),
        }
    }

    /// The size [`Self::at`] gives at `p`.
    fn size_at(&self, p: DVec3, unread: impl Fn(DVec3, f64) -> bool) -> f64 {
        match self {
            InteriorGrid::Sampled(g) => g.size_at(p),
            InteriorGrid::Lazy(g) => g.size_at(p, unread),
        }
    }
}

impl NodeFrame {
    /// No node read yet.
    const NONE: NodeFrame = NodeFrame { node: u32::MAX, frame: Frame::IDENTITY };
}

/// Interior cells are kept at least this fraction of d inside the surface.
pub(super) const WALL_MARGIN: f64 = 0.1;

pub(super) struct Sim<'a> {
    pub(super) geometry: &'a Geometry,
    pub(super) field: &'a Field,
    pub(super) grid_field: Option<InteriorGrid<'a>>,
    pub(super) query: &'a SurfaceQuery,
    pub(super) paths: Vec<CurvePath>,
    pub(super) opts: PackOptions,
    pub(super) x: Vec<DVec3>,
    pub(super) v: Vec<DVec3>,
    pub(super) frame: Vec<Frame>,
    pub(super) size: Vec<f64>,
    pub(super) kind: Vec<CellKind>,
    pub(super) con: Vec<Constraint>,
    pub(super) owner: Vec<u32>,
    /// Interior cells: distance to the surface when last checked, and the
    /// distance moved since (the distance is 1-Lipschitz, so no re-check is
    /// needed while `travel < clearance - margin`).
    pub(super) clearance: Vec<f64>,
    pub(super) travel: Vec<f64>,
    /// Where each cell's M was last sampled (face cells re-sample the
    /// exact field only after moving [`FACE_RESAMPLE`] d from there).
    pub(super) sampled: Vec<DVec3>,
    /// Interior cells: the field-grid node the frame was last read from,
    /// and its frame (a cell that stays nearest to the same node keeps it
    /// without a lookup; [`Sim::interior_metric`]).
    pub(super) node_frame: Vec<NodeFrame>,
    /// Patches around each corner vertex.
    pub(super) corner_patches: HashMap<u32, Vec<u32>>,
    /// Neighbour lists, rebuilt when stale or when cells are added/removed.
    pub(super) lists: Option<NeighbourLists>,
    /// The stage whose moving cells the lists were built for, and the
    /// pair-force buffers.
    lists_stage: Option<PackStage>,
    scratch: PairScratch,
    pub(super) history: Vec<IterationStat>,
    reports: Vec<StageReport>,
    pub(super) iteration: u32,
    /// The adapter the interior stage ran on (`Backend::Gpu`).
    pub(super) gpu_name: Option<String>,
    pub(super) notes: Vec<String>,
}

/// Packs cells for `geometry` under `field` (paper Section 6).
pub fn pack(geometry: &Geometry, field: &Field, opts: &PackOptions, progress: &mut dyn FnMut(Progress)) -> Result<Packing, PackError> {
    let estimate = lattice_nodes(geometry, field.size.min());
    if estimate > opts.max_cells as f64 {
        return Err(PackError::TooManyCells {
            size: field.size.min(),
            estimate,
            limit: opts.max_cells,
            diagonal: geometry.surface.bbox().diagonal(),
        });
    }
    let paths = geometry.features.curves.iter().map(|c| CurvePath::new(&geometry.surface, c)).collect();
    let mut sim = Sim {
        geometry,
        field,
        grid_field: None,
        query: geometry.query(),
        paths,
        // Auto picks here; Cpu and Gpu are taken as given.
        opts: PackOptions {
            backend: if opts.backend == super::Backend::Auto { opts.backend.resolve().backend } else { opts.backend },
            ..*opts
        },
        x: Vec::new(),
        v: Vec::new(),
        frame: Vec::new(),
        size: Vec::new(),
        kind: Vec::new(),
        con: Vec::new(),
        owner: Vec::new(),
        clearance: Vec::new(),
        travel: Vec::new(),
        sampled: Vec::new(),
        node_frame: Vec::new(),
        corner_patches: corner_patches(geometry),
        lists: None,
        lists_stage: None,
        scratch: PairScratch::default(),
        history: Vec::new(),
        reports: Vec::new(),
        iteration: 0,
        gpu_name: None,
        notes: Vec::new(),
    };
    let t = Instant::now();
    sim.seed_corners();
    let seeded = sim.seed_edges();
    sim.run_stage(PackStage::Edges, seeded, t.elapsed().as_secs_f64(), progress);
    let t = Instant::now();
    let seeded = sim.seed_faces();
    sim.run_stage(PackStage::Faces, seeded, t.elapsed().as_secs_f64(), progress);
    let t = Instant::now();
    // The GPU kernels sample M from the grid, so the GPU backend always
    // has one (and the CPU parts of that stage read it too).
    if opts.interior_field == InteriorField::Grid || sim.opts.backend == super::Backend::Gpu {
        let bbox = geometry.surface.bbox().expanded(field.size.max());
        let spacing = 0.5 * field.size.min();
        sim.grid_field = Some(if sim.opts.backend == super::Backend::Gpu {
            InteriorGrid::Sampled(FieldGrid::sample_culled(field, bbox, spacing, GRID_NODES, |c, r| sim.grid_unread(c, r)))
        } else {
            InteriorGrid::Lazy(LazyFieldGrid::new(field, bbox, spacing, GRID_NODES))
        });
    }
    let first = sim.x.len();
    let seeded = sim.seed_interior();
    sim.morton_order(first);
    sim.run_stage(PackStage::Interior, seeded, t.elapsed().as_secs_f64(), progress);
    Ok(sim.finish())
}

/// How far outside the domain the background grids (M, and the GPU's
/// signed distance) must be exact: 2 d_max. Whatever reads them is within
/// about d of the domain (interior cells move at most 0.1 d a step before
/// they are put back; seeding and growth candidates are a lattice step
/// from a cell), and a point reads the nodes of its grid cube, within
/// sqrt(3) h < d of it. Farther out, blocks of nodes are filled from one
/// query ([`crate::geometry::Aabb::sample_grid_culled`]).
pub(super) fn grid_reach(field: &Field) -> f64 {
    2.0 * field.size.max()
}

/// The patches around every corner vertex, in one pass over the triangles.
fn corner_patches(geometry: &Geometry) -> HashMap<u32, Vec<u32>> {
    let mut out: HashMap<u32, Vec<u32>> = geometry.features.corners.iter().map(|&v| (v, Vec::new())).collect();
    for (t, tri) in geometry.surface.triangles.iter().enumerate() {
        for v in tri {
            if let Some(list) = out.get_mut(v) {
                let p = geometry.features.patch_of[t];
                if !list.contains(&p) {
                    list.push(p);
                }
            }
        }
    }
    for list in out.values_mut() {
        list.sort_unstable();
    }
    out
}

impl<'a> Sim<'a> {
    /// M for a cell of `kind` at `p`: an interior cell's from the field
    /// grid, a boundary cell's (on the surface) from the exact field.
    pub(super) fn metric(&self, p: DVec3, kind: CellKind) -> Metric {
        let on_surface = if kind == CellKind::Interior { f64::INFINITY } else { 0.0 };
        self.metric_near(p, kind, on_surface)
    }

    /// [`Self::metric`] at `p`, known to be within `bound` of the surface
    /// (0 for a boundary cell, half a step for a step's midpoint): the
    /// exact field's closest-point search starts from that radius, with
    /// the same result.
    pub(super) fn metric_near(&self, p: DVec3, kind: CellKind, bound: f64) -> Metric {
        match (&self.grid_field, kind) {
            (Some(g), CellKind::Interior) => g.at(p, |c, r| self.grid_unread(c, r)),
            _ => self.field.at_near(p, bound),
        }
    }

    /// The field grid's cull test: whether the ball about `c` of radius `r`
    /// lies farther than [`grid_reach`] outside the domain, where no cell
    /// reads the grid (its nodes then take M at the ball's centre).
    fn grid_unread(&self, c: DVec3, r: f64) -> bool {
        self.query.ball_is_outside(c, r + grid_reach(self.field)).is_some()
    }

    /// M for interior cell `i` at `p`, and the grid node its frame is
    /// from: the frame kept when `p`'s nearest node is the one it was last
    /// read from (the same frame a lookup gives), the size looked up.
    fn interior_metric(&self, i: usize, p: DVec3) -> (Metric, NodeFrame) {
        let Some(g) = &self.grid_field else {
            return (self.field.at(p), NodeFrame::NONE);
        };
        let unread = |c: DVec3, r: f64| self.grid_unread(c, r);
        let (node, last) = (g.node_of(p), self.node_frame[i]);
        let m = if node == last.node { Metric { frame: last.frame, size: g.size_at(p, unread) } } else { g.at(p, unread) };
        (m, NodeFrame { node, frame: m.frame })
    }

    pub(super) fn push(&mut self, x: DVec3, kind: CellKind, con: Constraint, owner: u32) -> u32 {
        let m = self.metric(x, kind);
        self.push_with(x, kind, con, owner, m)
    }

    /// [`Self::push`] with the metric at `x` already looked up.
    pub(super) fn push_with(&mut self, x: DVec3, kind: CellKind, con: Constraint, owner: u32, m: Metric) -> u32 {
        self.x.push(x);
        self.v.push(DVec3::ZERO);
        self.frame.push(m.frame);
        self.size.push(m.size);
        self.kind.push(kind);
        self.con.push(con);
        self.owner.push(owner);
        self.clearance.push(0.0);
        self.travel.push(f64::INFINITY);
        self.sampled.push(x);
        self.node_frame.push(NodeFrame::NONE);
        self.lists = None;
        self.x.len() as u32 - 1
    }

    pub(super) fn mobile(&self, stage: PackStage) -> Vec<u32> {
        let kind = stage.kind();
        (0..self.x.len() as u32).filter(|&i| self.kind[i as usize] == kind).collect()
    }

    pub(super) fn neighbour_grid(&self) -> UniformGrid {
        let dmax = self.size.iter().copied().fold(0.0, f64::max);
        UniformGrid::build(&self.x, REACH * dmax)
    }

    /// Current pair lists of the stage's moving cells (of `only` of them,
    /// in a local relaxation), rebuilt if cells moved too far (or were
    /// added or removed, or the stage or `only` changed).
    fn refresh_lists(&mut self, stage: PackStage, only: Option<&[u32]>) {
        let fresh =
            self.lists_stage == Some(stage) && matches!(&self.lists, Some(l) if l.built_for() == only && l.complete(&self.x, &self.size));
        if !fresh {
            let kind = stage.kind();
            let active: Vec<bool> = self.kind.iter().map(|&k| k == kind).collect();
            self.lists = Some(match only {
                Some(cells) => NeighbourLists::build_for(&self.x, &self.size, &active, cells, self.opts.skin),
                None => NeighbourLists::build(&self.x, &self.size, &active, self.opts.neighbours, self.opts.skin),
            });
            self.lists_stage = Some(stage);
        }
    }

    /// Integrates one cell and applies its constraint. Returns the new
    /// position, velocity, constraint, clearance and travel.
    fn advance(&self, i: u32, force: DVec3) -> (DVec3, DVec3, Constraint, f64, f64) {
        let iu = i as usize;
        let (x, v, d) = (self.x[iu], self.v[iu], self.size[iu]);
        let dynamics = &self.opts.dynamics;
        match self.con[iu] {
            Constraint::Fixed => (x, DVec3::ZERO, Constraint::Fixed, 0.0, 0.0),
            Constraint::Curve { curve, s } => {
                let path = &self.paths[curve as usize];
                let (_, t) = path.at(s);
                let (x1, v1) = dynamics.step(x, t * v.dot(t), t * force.dot(t), d);
                let s1 = path.normalise(s + (x1 - x).dot(t), 0.05 * d);
                let (p, t1) = path.at(s1);
                (p, t1 * v1.dot(t), Constraint::Curve { curve, s: s1 }, 0.0, 0.0)
            }
            Constraint::Face { patch, normal: n } => {
                let ft = force - n * force.dot(n);
                let vt = v - n * v.dot(n);
                let (x1, v1) = dynamics.step(x, vt, ft, d);
                // x was on the patch: x1 is within |x1 - x| of it.
                let sp = self.query.closest_in_patch_near(x1, patch, x1.distance(x));
                let n1 = self.query.normal(&sp);
                (sp.point, v1 - n1 * v1.dot(n1), Constraint::Face { patch, normal: n1 }, 0.0, 0.0)
            }
            Constraint::Interior => {
                let (mut x1, mut v1) = dynamics.step(x, v, force, d);
                let margin = WALL_MARGIN * d;
                let travel = self.travel[iu] + x1.distance(x);
                let mut clearance = self.clearance[iu];
                let mut moved = travel;
                if travel >= clearance - margin {
                    // The surface was `clearance` away where last checked
                    // and the cell has gone `travel` since.
                    (x1, v1, clearance) = self.keep_inside_near(x1, v1, margin, clearance + travel);
                    moved = 0.0;
                }
                (x1, v1, Constraint::Interior, clearance, moved)
            }
        }
    }

    /// An interior cell at `x` moving at `v`, kept `margin` inside: where
    /// it is outside or closer to the wall it goes to the closest surface
    /// point less `margin` along the normal and loses its outward velocity.
    /// Returns the position, velocity and exact clearance.
    pub(super) fn keep_inside(&self, x: DVec3, v: DVec3, margin: f64) -> (DVec3, DVec3, f64) {
        self.keep_inside_near(x, v, margin, f64::INFINITY)
    }

    /// [`Self::keep_inside`] for a cell known to be within `bound` of the
    /// surface (the closest-point search starts with that radius).
    fn keep_inside_near(&self, x: DVec3, v: DVec3, margin: f64, bound: f64) -> (DVec3, DVec3, f64) {
        let sp = self.query.closest_near(x, bound);
        let inside = self.query.is_inside_from(x, &sp);
        if !inside || sp.distance < margin {
            let n = self.query.normal(&sp);
            (sp.point - n * margin, v - n * v.dot(n).max(0.0), margin)
        } else {
            (x, v, sp.distance)
        }
    }

    /// Samples M exactly at `cells` where it was last sampled elsewhere.
    fn resample(&mut self, cells: &[u32]) {
        let stale: Vec<u32> = cells.iter().copied().filter(|&i| self.sampled[i as usize] != self.x[i as usize]).collect();
        let metrics: Vec<Metric> = stale.par_iter().map(|&i| self.metric(self.x[i as usize], self.kind[i as usize])).collect();
        for (&i, m) in stale.iter().zip(metrics) {
            let i = i as usize;
            (self.frame[i], self.size[i], self.sampled[i]) = (m.frame, m.size, self.x[i]);
        }
    }

    /// Records `steps` iterations ending at stage iteration `it` with the
    /// moving cells' relative speeds (history, progress); returns the
    /// median speed.
    fn record(&mut self, stage: PackStage, it: u32, steps: u32, speeds: &mut [f64], progress: &mut dyn FnMut(Progress)) -> f64 {
        let cells = speeds.len();
        let mean_speed = speeds.iter().sum::<f64>() / cells.max(1) as f64;
        let median_speed = if speeds.is_empty() {
            0.0
        } else {
            let mid = speeds.len() / 2;
            *speeds.select_nth_unstable_by(mid, f64::total_cmp).1
        };
        self.record_speeds(stage, it, steps, cells, mean_speed, median_speed, progress);
        median_speed
    }

    /// Records `steps` iterations ending at stage iteration `it` from
    /// speed statistics already taken.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn record_speeds(
        &mut self,
        stage: PackStage,
        it: u32,
        steps: u32,
        cells: usize,
        mean_speed: f64,
        median_speed: f64,
        progress: &mut dyn FnMut(Progress),
    ) {
        self.iteration += steps;
        self.history.push(IterationStat { stage, iteration: self.iteration, mean_speed, median_speed, cells });
        progress(Progress::Iteration { stage, iteration: it, max: self.opts.max_iterations, mean_speed, cells });
    }

    /// One iteration over the moving cells: gather forces, integrate,
    /// constrain, re-sample M. Returns the median relative speed.
    fn iterate(&mut self, stage: PackStage, it: u32, mobile: &[u32], local: bool, progress: &mut dyn FnMut(Progress)) -> f64 {
        let dt = self.opts.dynamics.dt;
        self.refresh_lists(stage, local.then_some(mobile));
        let lists = self.lists.as_ref().expect("lists were just built");
        // Spacing along a curve is a 1-D problem: a curve cell feels the main
        // bubbles of its own curve's cells and end corners only. Cells of other
        // curves meeting at a corner, projected onto the tangent, would pull it
        // off the even spacing.
        let edges = stage == PackStage::Edges;
        let model = if edges { ForceModel::MainOnly } else { self.opts.dynamics.model };
        let mut scratch = std::mem::take(&mut self.scratch);
        let mut forces = Vec::with_capacity(mobile.len());
        let accept = |i: usize, j: usize| !edges || self.competes(i, j);
        pair_forces(lists, mobile, &self.x, &self.size, &self.frame, model, accept, &mut scratch, &mut forces);
        self.scratch = scratch;
        let next: Vec<_> = mobile
            .par_iter()
            .zip(&forces)
            .map(|(&i, &f)| {
                let (x, v, c, clear, travel) = self.advance(i, f);
                let iu = i as usize;
                let kind = self.kind[iu];
                let stay = kind == CellKind::Face && x.distance_squared(self.sampled[iu]) < (FACE_RESAMPLE * self.size[iu]).powi(2);
                let m = match kind {
                    CellKind::Interior => Some(self.interior_metric(iu, x)),
                    _ => (!stay).then(|| (self.metric(x, kind), NodeFrame::NONE)),
                };
                (x, v, c, clear, travel, m)
            })
            .collect();
        let mut speeds = Vec::with_capacity(mobile.len());
        for (&i, (x, v, c, clear, travel, m)) in mobile.iter().zip(next) {
            let i = i as usize;
            self.x[i] = x;
            self.v[i] = v;
            self.con[i] = c;
            self.clearance[i] = clear;
            self.travel[i] = travel;
            if let Some((m, node)) = m {
                self.frame[i] = m.frame;
                self.size[i] = m.size;
                self.sampled[i] = x;
                self.node_frame[i] = node;
            }
            let rel = v.length() * dt / self.size[i];
            speeds.push(rel);
        }
        self.record(stage, it, 1, &mut speeds, progress)
    }

    /// Runs a stage seeded with `seeded` cells (seeding took
    /// `seed_seconds`).
    fn run_stage(&mut self, stage: PackStage, seeded: usize, seed_seconds: f64, progress: &mut dyn FnMut(Progress)) {
        let t0 = Instant::now();
        let mut report =
            StageReport { stage, iterations: 0, converged: false, seeded, added: 0, removed: 0, cells: 0, seconds: 0.0, seed_seconds };
        progress(Progress::StageStart { stage, cells: self.mobile(stage).len() });
        let mut done = false;
        if stage == PackStage::Interior && self.opts.backend == super::Backend::Gpu {
            let (history, iteration) = (self.history.len(), self.iteration);
            match self.run_interior_gpu(&mut report, progress) {
                Ok(()) => done = true,
                Err(e) => {
                    // The cells are as the stage found them (the GPU stage
                    // writes back only at its end): start again on the CPU.
                    self.notes.push(format!("GPU packing failed ({e}); the interior stage ran on the CPU"));
                    self.opts.backend = super::Backend::Cpu;
                    self.history.truncate(history);
                    self.iteration = iteration;
                    report = StageReport { iterations: 0, converged: false, added: 0, removed: 0, ..report };
                }
            }
        }
        if !done {
            self.run_stage_cpu(stage, &mut report, progress);
        }
        if stage == PackStage::Faces {
            self.resample(&self.mobile(stage));
        }
        report.cells = self.mobile(stage).len();
        report.seconds = t0.elapsed().as_secs_f64();
        self.reports.push(report);
    }

    /// Iterations of relaxation after each of the (up to three) clean-up
    /// deletions: CLEANUP_RELAX, less under a small cap, so the clean-up
    /// takes at most half of `max_iterations`.
    pub(super) fn cleanup_relax(&self) -> u32 {
        CLEANUP_RELAX.min(self.opts.max_iterations / 6)
    }

    /// The iteration cap before the clean-up, which may relax for up to 3
    /// `cleanup_relax()` iterations after it: together they stay inside
    /// `max_iterations`, so a stage never runs past its cap (the cap wins
    /// over `min_iterations`).
    pub(super) fn main_cap(&self) -> u32 {
        self.opts.max_iterations - 3 * self.cleanup_relax()
    }

    /// The stage's loop on the CPU: iterate, population control until
    /// quiet, convergence on the median speed, then the crowding clean-up.
    fn run_stage_cpu(&mut self, stage: PackStage, report: &mut StageReport, progress: &mut dyn FnMut(Progress)) {
        let opts = self.opts;
        let mut all = self.mobile(stage);
        // The cells that move: all of the stage's, or, once the bulk has
        // settled (`local`), those near the last population pass's changes.
        let mut moving = all.clone();
        let mut local = false;
        // Where the cells of the current local relaxation started.
        let mut local_start: Option<Vec<DVec3>> = None;
        let population_until = (opts.population_until * opts.max_iterations as f64) as u32;
        // Population control runs until a pass changes (almost) nothing.
        let mut population_settled = stage == PackStage::Edges;
        let main_cap = self.main_cap();
        let mut it = 0;
        let mut next_population = opts.population_interval;
        let mut last_changed = None;
        while it < main_cap && !moving.is_empty() {
            let median_speed = self.iterate(stage, it + 1, &moving, local, progress);
            it += 1;
            if !population_settled && it >= next_population {
                next_population = it + opts.population_interval;
                local |= it >= opts.min_iterations && median_speed < opts.tolerance;
                let moved = local_start.take().map(|start| Moved { start, end: moving.iter().map(|&i| self.x[i as usize]).collect() });
                let mut changed = Vec::new();
                let (added, removed) = self.population(stage, &mut changed, moved.as_ref());
                report.added += added;
                report.removed += removed;
                if added + removed > 0 {
                    all = self.mobile(stage);
                }
                moving = if local { self.near(&all, &changed) } else { all.clone() };
                if local {
                    local_start = Some(moving.iter().map(|&i| self.x[i as usize]).collect());
                }
                population_settled = Self::population_quiet(added + removed, last_changed, all.len()) || it >= population_until;
                last_changed = Some(added + removed);
            }
            if it >= opts.min_iterations && population_settled && median_speed < opts.tolerance {
                report.converged = true;
                break;
            }
        }
        // A local relaxation with nothing left to move has converged.
        report.converged |= local && moving.is_empty();
        // Clean-up: no two cells closer than `crowd_spacing`; relax briefly
        // after each deletion so the neighbours close the gap.
        for _ in 0..3 {
            let mut gone = Vec::new();
            let removed = self.remove_crowded(stage.kind(), &mut gone, None);
            report.removed += removed;
            if removed == 0 {
                break;
            }
            all = self.mobile(stage);
            moving = if local { self.near(&all, &gone) } else { all.clone() };
            for _ in 0..self.cleanup_relax() {
                if moving.is_empty() {
                    break;
                }
                it += 1;
                self.iterate(stage, it, &moving, local, progress);
            }
        }
        report.removed += self.remove_crowded(stage.kind(), &mut Vec::new(), None);
        report.iterations = it;
    }

    /// Boundary cells closer than half the mean size that were kept because
    /// they sit on different features (a wall thinner than d).
    fn thin_feature_warning(&self) -> Option<String> {
        let grid = self.neighbour_grid();
        let mut count = 0;
        let mut example = None;
        for i in 0..self.x.len() {
            if self.kind[i] == CellKind::Interior {
                continue;
            }
            grid.for_each_candidate(self.x[i], |j| {
                let j = j as usize;
                if j > i && self.kind[j] != CellKind::Interior && self.x[i].distance(self.x[j]) < 0.25 * (self.size[i] + self.size[j]) {
                    count += 1;
                    example.get_or_insert(self.x[i]);
                }
            });
        }
        example.map(|p| {
            format!(
                "{count} pair(s) of boundary cells are closer than 0.5 d, on features closer together than d (e.g. near ({:.4}, {:.4}, {:.4})); a smaller size resolves them",
                p.x, p.y, p.z
            )
        })
    }

    /// Puts the cells from `first` on in Morton order of their centres (on
    /// a grid of the largest size; ties in index order), so that cells
    /// near in space are near in memory: breadth-first growth leaves them
    /// in shells spread over the whole part, and the pair gathers then
    /// miss the caches.
    pub(super) fn morton_order(&mut self, first: usize) {
        let h = self.size[first..].iter().copied().fold(self.field.size.max(), f64::max);
        let origin = self.x[first..].iter().fold(DVec3::splat(f64::INFINITY), |m, &x| m.min(x));
        let code = |x: DVec3| {
            let c = ((x - origin) / h).floor();
            let spread = |v: f64| {
                let mut b = (v.max(0.0) as u64).min((1 << 21) - 1);
                b = (b | (b << 32)) & 0x1f00000000ffff;
                b = (b | (b << 16)) & 0x1f0000ff0000ff;
                b = (b | (b << 8)) & 0x100f00f00f00f00f;
                b = (b | (b << 4)) & 0x10c30c30c30c30c3;
                (b | (b << 2)) & 0x1249249249249249
            };
            spread(c.x) | (spread(c.y) << 1) | (spread(c.z) << 2)
        };
        let mut order: Vec<(u64, usize)> = (first..self.x.len()).map(|i| (code(self.x[i]), i)).collect();
        order.sort_unstable();
        let index: Vec<usize> = (0..first).chain(order.into_iter().map(|(_, i)| i)).collect();
        macro_rules! permute {
            ($($f:ident),*) => {$(
                self.$f = index.iter().map(|&i| self.$f[i]).collect();
            )*};
        }
        permute!(x, v, frame, size, kind, con, owner, clearance, travel, sampled, node_frame);
        self.lists = None;
    }

    pub(super) fn retain(&mut self, alive: &[bool]) {
        macro_rules! keep {
            ($($f:ident),*) => {$(
                let mut k = alive.iter();
                self.$f.retain(|_| *k.next().unwrap());
            )*};
        }
        keep!(x, v, frame, size, kind, con, owner, clearance, travel, sampled, node_frame);
        self.lists = None;
    }

    fn finish(self) -> Packing {
        let mut warnings: Vec<String> = self.thin_feature_warning().into_iter().collect();
        warnings.extend(self.notes.iter().cloned());
        let cells = (0..self.x.len())
            .map(|i| Cell {
                x: self.x[i],
                kind: self.kind[i],
                frame: self.frame[i],
                size: self.size[i],
                owner: self.owner[i],
                speed: self.v[i].length() * self.opts.dynamics.dt / self.size[i],
            })
            .collect();
        Packing { cells, stages: self.reports, history: self.history, warnings, gpu: self.gpu_name }
    }
}
