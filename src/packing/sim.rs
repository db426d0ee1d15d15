//! The staged simulation: state, the per-iteration gather / integrate /
//! constrain / re-orient loop, and population control.

use super::curves::CurvePath;
use super::grid::UniformGrid;
use super::neighbours::NeighbourLists;
use super::kernel::gather_force;
use super::model::{ForceModel, REACH};
use super::{Cell, CellKind, InteriorField, IterationStat, PackError, PackOptions, PackStage, Packing, Progress, StageReport};
use crate::field::{lattice_nodes, Field, FieldGrid, Frame, Metric};
use crate::geometry::{Geometry, SurfaceQuery};
use glam::DVec3;
use rayon::prelude::*;
use std::collections::HashMap;
use std::time::Instant;

/// How a cell is constrained.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) enum Constraint {
    Fixed,
    Curve { curve: u32, s: f64 },
    /// On a patch; `normal` is the patch normal at the cell's position,
    /// kept from the last projection so each step projects once.
    Face { patch: u32, normal: DVec3 },
    Interior,
}

/// A population pass that adds and removes at most this fraction of the
/// moving cells ends population control for the stage.
const POPULATION_QUIET: f64 = 0.002;

/// Iterations of relaxation after each clean-up deletion.
const CLEANUP_RELAX: u32 = 30;

/// Interior cells are kept at least this fraction of d inside the surface.
const WALL_MARGIN: f64 = 0.1;

pub(super) struct Sim<'a> {
    pub(super) geometry: &'a Geometry,
    pub(super) field: &'a Field,
    pub(super) grid_field: Option<FieldGrid>,
    pub(super) query: SurfaceQuery,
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
    /// Patches around each corner vertex.
    pub(super) corner_patches: HashMap<u32, Vec<u32>>,
    /// Neighbour lists, rebuilt when stale or when cells are added/removed.
    lists: Option<NeighbourLists>,
    history: Vec<IterationStat>,
    reports: Vec<StageReport>,
    iteration: u32,
    /// The GPU kernels once opened (interior stage, `Backend::Gpu`).
    gpu: Option<crate::gpu::packing::GpuStepper>,
    gpu_name: Option<String>,
    notes: Vec<String>,
}

/// Packs cells for `geometry` under `field` (paper Section 6).
pub fn pack(
    geometry: &Geometry,
    field: &Field,
    opts: &PackOptions,
    progress: &mut dyn FnMut(Progress),
) -> Result<Packing, PackError> {
    let estimate = lattice_nodes(geometry, field.size.min());
    if estimate > opts.max_cells as f64 {
        return Err(PackError::TooManyCells {
            size: field.size.min(),
            estimate,
            limit: opts.max_cells,
            diagonal: geometry.surface.bbox().diagonal(),
        });
    }
    let paths = geometry
        .features
        .curves
        .iter()
        .map(|c| CurvePath::new(&geometry.surface, c))
        .collect();
    let mut sim = Sim {
        geometry,
        field,
        grid_field: None,
        query: geometry.query(),
        paths,
        opts: *opts,
        x: Vec::new(),
        v: Vec::new(),
        frame: Vec::new(),
        size: Vec::new(),
        kind: Vec::new(),
        con: Vec::new(),
        owner: Vec::new(),
        clearance: Vec::new(),
        travel: Vec::new(),
        corner_patches: corner_patches(geometry),
        lists: None,
        history: Vec::new(),
        reports: Vec::new(),
        iteration: 0,
        gpu: None,
        gpu_name: None,
        notes: Vec::new(),
    };
    sim.seed_corners();
    let seeded = sim.seed_edges();
    sim.run_stage(PackStage::Edges, seeded, progress);
    let seeded = sim.seed_faces();
    sim.run_stage(PackStage::Faces, seeded, progress);
    if opts.interior_field == InteriorField::Grid {
        let bbox = geometry.surface.bbox().expanded(field.size.max());
        sim.grid_field = Some(FieldGrid::sample(field, bbox, 0.5 * field.size.min(), 1 << 24));
    }
    let seeded = sim.grow_interior();
    sim.run_stage(PackStage::Interior, seeded, progress);
    Ok(sim.finish())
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
    pub(super) fn metric(&self, p: DVec3, kind: CellKind) -> Metric {
        match (&self.grid_field, kind) {
            (Some(g), CellKind::Interior) => g.at(p),
            _ => self.field.at(p),
        }
    }

    pub(super) fn push(&mut self, x: DVec3, kind: CellKind, con: Constraint, owner: u32) -> u32 {
        let m = self.metric(x, kind);
        self.x.push(x);
        self.v.push(DVec3::ZERO);
        self.frame.push(m.frame);
        self.size.push(m.size);
        self.kind.push(kind);
        self.con.push(con);
        self.owner.push(owner);
        self.clearance.push(0.0);
        self.travel.push(f64::INFINITY);
        self.lists = None;
        self.x.len() as u32 - 1
    }

    fn mobile(&self, stage: PackStage) -> Vec<u32> {
        let kind = stage.kind();
        (0..self.x.len() as u32).filter(|&i| self.kind[i as usize] == kind).collect()
    }

    pub(super) fn neighbour_grid(&self) -> UniformGrid {
        let dmax = self.size.iter().copied().fold(0.0, f64::max);
        UniformGrid::build(&self.x, REACH * dmax)
    }

    /// Current neighbour lists, rebuilt if cells moved too far.
    fn refresh_lists(&mut self) {
        let fresh = matches!(&self.lists, Some(l) if !l.stale(&self.x, &self.size));
        if !fresh {
            self.lists = Some(NeighbourLists::build(&self.x, &self.size, self.opts.neighbours, self.opts.skin));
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
                let sp = self.query.closest_in_patch(x1, patch);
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
                    let (sp, inside) = self.query.project(x1);
                    if !inside || sp.distance < margin {
                        let n = self.query.normal(&sp);
                        x1 = sp.point - n * margin;
                        v1 -= n * v1.dot(n).max(0.0);
                        clearance = margin;
                    } else {
                        clearance = sp.distance;
                    }
                    moved = 0.0;
                }
                (x1, v1, Constraint::Interior, clearance, moved)
            }
        }
    }

    /// Iterations of the stage, at most `left`: one on the CPU, a batch of
    /// `gpu_batch` on the GPU (interior stage, `Backend::Gpu`). Returns the
    /// median relative speed and the number of iterations done.
    fn iterate_some(&mut self, stage: PackStage, it: u32, left: u32, mobile: &[u32], progress: &mut dyn FnMut(Progress)) -> (f64, u32) {
        if stage == PackStage::Interior && self.opts.backend == super::Backend::Gpu {
            let steps = self.opts.gpu_batch.clamp(1, left.max(1));
            match self.iterate_gpu(stage, it + steps, steps, mobile, progress) {
                Ok(median) => return (median, steps),
                Err(e) => {
                    self.notes.push(format!("GPU packing failed ({e}); the interior stage continues on the CPU"));
                    self.opts.backend = super::Backend::Cpu;
                    self.gpu = None;
                }
            }
        }
        (self.iterate(stage, it + 1, mobile, progress), 1)
    }

    /// `steps` interior iterations on the GPU (forces and integration of
    /// the mobile cells against all cells), then, on the CPU, the interior
    /// constraint (projected back inside where a cell got closer than the
    /// wall margin or left) and M re-sampled.
    fn iterate_gpu(&mut self, stage: PackStage, it: u32, steps: u32, mobile: &[u32], progress: &mut dyn FnMut(Progress)) -> Result<f64, crate::gpu::GpuError> {
        use crate::gpu::packing::GpuStepper;
        use crate::gpu::{AdapterChoice, GpuContext};
        let n = self.x.len();
        let mut is_mobile = vec![false; n];
        for &i in mobile {
            is_mobile[i as usize] = true;
        }
        let mut cells = super::kernel::CellSet {
            x: self.x.clone(),
            v: self.v.clone(),
            frame: self.frame.clone(),
            size: self.size.clone(),
            mobile: is_mobile,
        };
        let dynamics = self.opts.dynamics;
        // Interior cells take M from the field grid (as `metric` does on
        // the CPU), so the kernel re-samples it every step.
        let field = self.grid_field.as_ref().filter(|_| stage == PackStage::Interior);
        let mut stepper = match self.gpu.take() {
            Some(s) => s.reload(&cells, &dynamics, field)?,
            None => {
                let ctx = GpuContext::new(AdapterChoice::Any)?;
                self.gpu_name = Some(ctx.describe());
                match field {
                    Some(f) => GpuStepper::with_field(ctx, &cells, &dynamics, 4, f)?,
                    None => GpuStepper::new(ctx, &cells, &dynamics, 4)?,
                }
            }
        };
        stepper.step(steps);
        stepper.download(&mut cells)?;
        self.gpu = Some(stepper);
        // The surface distance is 1-Lipschitz and a cell moves at most
        // max_step d per iteration, so a cell whose clearance exceeds that
        // bound (summed since its last check) plus the margin cannot have
        // reached the wall: only the others are projected (as the CPU path
        // does per step).
        let bound = steps as f64 * dynamics.max_step;
        let next: Vec<(DVec3, DVec3, f64, f64, Metric)> = mobile
            .par_iter()
            .map(|&i| {
                let i = i as usize;
                let (mut x1, mut v1) = (cells.x[i], cells.v[i]);
                let margin = WALL_MARGIN * self.size[i];
                let travel = self.travel[i] + bound * self.size[i];
                let (clearance, travel) = if travel >= self.clearance[i] - margin {
                    let (sp, inside) = self.query.project(x1);
                    if !inside || sp.distance < margin {
                        let nrm = self.query.normal(&sp);
                        x1 = sp.point - nrm * margin;
                        v1 -= nrm * v1.dot(nrm).max(0.0);
                        (margin, 0.0)
                    } else {
                        (sp.distance, 0.0)
                    }
                } else {
                    (self.clearance[i], travel)
                };
                (x1, v1, clearance, travel, self.metric(x1, self.kind[i]))
            })
            .collect();
        let dt = dynamics.dt;
        let mut speeds = Vec::with_capacity(mobile.len());
        for (&i, (x, v, clear, travel, m)) in mobile.iter().zip(next) {
            let i = i as usize;
            self.x[i] = x;
            self.v[i] = v;
            self.clearance[i] = clear;
            self.travel[i] = travel;
            self.frame[i] = m.frame;
            self.size[i] = m.size;
            speeds.push(v.length() * dt / m.size);
        }
        self.lists = None;
        Ok(self.record(stage, it, steps, &mut speeds, progress))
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
        self.iteration += steps;
        self.history.push(IterationStat {
            stage,
            iteration: self.iteration,
            mean_speed,
            median_speed,
            cells,
        });
        progress(Progress::Iteration {
            stage,
            iteration: it,
            max: self.opts.max_iterations,
            mean_speed,
            cells,
        });
        median_speed
    }

    /// One iteration over the moving cells: gather forces, integrate,
    /// constrain, re-sample M. Returns the median relative speed.
    fn iterate(&mut self, stage: PackStage, it: u32, mobile: &[u32], progress: &mut dyn FnMut(Progress)) -> f64 {
        let dt = self.opts.dynamics.dt;
        self.refresh_lists();
        let lists = self.lists.as_ref().expect("lists were just built");
        // Spacing along a curve is a 1-D problem: a curve cell feels the main
        // bubbles of its own curve's cells and end corners only. Cells of other
        // curves meeting at a corner, projected onto the tangent, would pull it
        // off the even spacing.
        let edges = stage == PackStage::Edges;
        let model = if edges { ForceModel::MainOnly } else { self.opts.dynamics.model };
        let forces: Vec<DVec3> = mobile
            .par_iter()
            .map(|&i| {
                let i = i as usize;
                gather_force(lists, i, &self.x, &self.size, &self.frame, model, |j| !edges || self.competes(i, j))
            })
            .collect();
        let next: Vec<_> = mobile
            .par_iter()
            .zip(&forces)
            .map(|(&i, &f)| {
                let (x, v, c, clear, travel) = self.advance(i, f);
                let m = self.metric(x, self.kind[i as usize]);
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
            self.frame[i] = m.frame;
            self.size[i] = m.size;
            let rel = v.length() * dt / m.size;
            speeds.push(rel);
        }
        self.record(stage, it, 1, &mut speeds, progress)
    }

    fn run_stage(&mut self, stage: PackStage, seeded: usize, progress: &mut dyn FnMut(Progress)) {
        let t0 = Instant::now();
        let opts = self.opts;
        let mut report = StageReport {
            stage,
            iterations: 0,
            converged: false,
            seeded,
            added: 0,
            removed: 0,
            cells: 0,
            seconds: 0.0,
        };
        let mut mobile = self.mobile(stage);
        progress(Progress::StageStart {
            stage,
            cells: mobile.len(),
        });
        let population_until = (opts.population_until * opts.max_iterations as f64) as u32;
        // Population control runs until a pass changes (almost) nothing.
        let mut population_settled = stage == PackStage::Edges;
        // The clean-up below may relax for up to 3 CLEANUP_RELAX iterations;
        // keep them inside the cap so a stage never runs past it.
        let main_cap = opts.max_iterations.saturating_sub(3 * CLEANUP_RELAX).max(opts.min_iterations);
        let mut it = 0;
        let mut next_population = opts.population_interval;
        while it < main_cap && !mobile.is_empty() {
            let (median_speed, steps) = self.iterate_some(stage, it, main_cap - it, &mobile, progress);
            it += steps;
            if !population_settled && it >= next_population {
                next_population = it + opts.population_interval;
                let (added, removed) = self.population(stage);
                report.added += added;
                report.removed += removed;
                if added + removed > 0 {
                    mobile = self.mobile(stage);
                }
                let quiet = (added + removed) as f64 <= (POPULATION_QUIET * mobile.len() as f64).max(1.0);
                population_settled = quiet || it >= population_until;
            }
            if it >= opts.min_iterations && population_settled && median_speed < opts.tolerance {
                report.converged = true;
                break;
            }
        }
        // Clean-up: no two cells closer than `crowd_spacing`; relax briefly
        // after each deletion so the neighbours close the gap.
        for _ in 0..3 {
            let removed = self.remove_crowded(stage.kind());
            report.removed += removed;
            if removed == 0 {
                break;
            }
            mobile = self.mobile(stage);
            let mut relaxed = 0;
            while relaxed < CLEANUP_RELAX {
                let (_, steps) = self.iterate_some(stage, it, CLEANUP_RELAX - relaxed, &mobile, progress);
                relaxed += steps;
                it += steps;
            }
        }
        report.removed += self.remove_crowded(stage.kind());
        mobile = self.mobile(stage);
        report.iterations = it;
        report.cells = mobile.len();
        report.seconds = t0.elapsed().as_secs_f64();
        self.reports.push(report);
    }

    /// Deletes cells of `kind` that are closer than `crowd_spacing` times
    /// the mean size to an older cell or to a cell of an earlier stage.
    /// Returns how many were deleted.
    fn remove_crowded(&mut self, kind: CellKind) -> usize {
        let grid = self.neighbour_grid();
        let n = self.x.len();
        let mut alive = vec![true; n];
        let mut removed = 0;
        for i in 0..n {
            if self.kind[i] != kind {
                continue;
            }
            let (xi, di) = (self.x[i], self.size[i]);
            let mut crowded = false;
            grid.for_each_candidate(xi, |j| {
                let j = j as usize;
                if j != i
                    && alive[j]
                    && (self.kind[j] != kind || j < i)
                    && xi.distance(self.x[j]) < self.opts.crowd_spacing * 0.5 * (di + self.size[j])
                    && self.competes(i, j)
                {
                    crowded = true;
                }
            });
            if crowded {
                alive[i] = false;
                removed += 1;
            }
        }
        if removed > 0 {
            self.retain(&alive);
        }
        removed
    }

    /// Whether cell `j` can crowd out cell `i`. Boundary cells compete only
    /// with cells of their own feature: an edge cell with its curve's cells
    /// and end corners, a face cell with its patch's cells and the edge and
    /// corner cells bounding that patch. Across a wall thinner than d both
    /// sides keep their nodes (the surface must be represented); interior
    /// cells compete with everything.
    fn competes(&self, i: usize, j: usize) -> bool {
        match self.kind[i] {
            CellKind::Interior | CellKind::Corner => true,
            CellKind::Edge => {
                let curve = &self.geometry.features.curves[self.owner[i] as usize];
                match self.kind[j] {
                    CellKind::Edge => self.owner[j] == self.owner[i],
                    CellKind::Corner => {
                        !curve.closed
                            && (curve.vertices[0] == self.owner[j] || curve.vertices.last() == Some(&self.owner[j]))
                    }
                    _ => false,
                }
            }
            CellKind::Face => self.on_patch(j, self.owner[i]),
        }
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
                if j > i
                    && self.kind[j] != CellKind::Interior
                    && self.x[i].distance(self.x[j]) < 0.25 * (self.size[i] + self.size[j])
                {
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

    /// Deletes crowded cells of the stage's kind, then grows new ones where
    /// the packing is sparse. Returns (added, removed).
    fn population(&mut self, stage: PackStage) -> (usize, usize) {
        let removed = self.remove_crowded(stage.kind());
        let before = self.x.len();
        match stage {
            PackStage::Faces => {
                self.grow_faces(false);
            }
            PackStage::Interior => {
                self.grow_interior();
            }
            PackStage::Edges => {}
        }
        (self.x.len() - before, removed)
    }

    fn retain(&mut self, alive: &[bool]) {
        macro_rules! keep {
            ($($f:ident),*) => {$(
                let mut k = alive.iter();
                self.$f.retain(|_| *k.next().unwrap());
            )*};
        }
        keep!(x, v, frame, size, kind, con, owner, clearance, travel);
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
        Packing {
            cells,
            stages: self.reports,
            history: self.history,
            warnings,
            gpu: self.gpu_name,
        }
    }
}
