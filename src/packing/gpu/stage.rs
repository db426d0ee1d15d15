//! The interior stage on the GPU (`Backend::Gpu`): the same loop as the
//! CPU's `run_stage_cpu` (iterate, population control until quiet,
//! convergence on the median speed, crowding clean-up), with the cells
//! resident on the device for the whole stage.
//!
//! Per batch of `gpu_batch` iterations the host reads back the speed
//! statistics only (a few hundred numbers). The kernels keep the cells
//! inside by a distance grid and re-sample M from the field grid every
//! step. Population control reads back only the flagged cells: the crowded
//! ones with their blockers (the host replays the CPU's in-order deletion
//! on them exactly) and the sparse spots (checked against the exact
//! surface on the host, accepted in the CPU's order, appended). The cells
//! come back once, at the end of the stage, where the ones the distance
//! grid cannot vouch for are projected exactly, as on the CPU.

use super::{GpuCell, GpuStepper, Kernels, StepperSetup, MAX_BLOCKERS};
use crate::geometry::DistanceGrid;
use crate::gpu::{AdapterChoice, GpuContext, GpuError};
use crate::packing::kernel::CellSet;
use crate::packing::sim::{grid_reach, Constraint, InteriorGrid, Sim, LOCAL_REACH, WALL_MARGIN};
use crate::packing::{CellKind, PackStage, Progress, StageReport};
use glam::DVec3;
use rayon::prelude::*;
use std::collections::HashMap;

/// Rounds of growth per population pass, each growing from the cells the
/// last one added (the CPU's breadth-first growth, a layer a round).
const GROWTH_ROUNDS: u32 = 32;

/// A grown cell lies at least this times its source's size inside (as
/// `grow_interior` on the CPU).
const GROW_CLEAR: f64 = 0.45;

/// Distance-grid spacing, times the smallest cell size, and its node cap.
const DISTANCE_SPACING: f64 = 0.5;
const DISTANCE_NODES: usize = 1 << 22;

/// Crowding state of a cell id during one deletion pass.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Crowd {
    Unflagged,
    Kept,
    Deleted,
}

impl Sim<'_> {
    /// Runs the interior stage on the GPU. On an error the cells are as
    /// the stage found them (they are written back only at the end).
    pub(in crate::packing) fn run_interior_gpu(
        &mut self,
        report: &mut StageReport,
        progress: &mut dyn FnMut(Progress),
    ) -> Result<(), GpuError> {
        let stage = PackStage::Interior;
        let opts = self.opts;
        let Some(InteriorGrid::Sampled(field)) = self.grid_field.as_ref() else {
            return Err(GpuError::Execution("the GPU stage needs the sampled field grid".into()));
        };
        let bbox = self.geometry.surface.bbox().expanded(self.field.size.max());
        let distance =
            DistanceGrid::sample_near(self.query, bbox, DISTANCE_SPACING * self.field.size.min(), DISTANCE_NODES, grid_reach(self.field));
        let n0 = self.x.len();
        let cells = CellSet {
            x: self.x.clone(),
            v: self.v.clone(),
            frame: self.frame.clone(),
            size: self.size.clone(),
            mobile: self.kind.iter().map(|&k| k == CellKind::Interior).collect(),
        };
        let mut moving = cells.mobile.iter().filter(|&&m| m).count();
        if moving == 0 {
            return Ok(());
        }
        // The stage's cells, held ones included.
        let mut total = moving;
        let ctx = GpuContext::new(AdapterChoice::Any)?;
        self.gpu_name = Some(ctx.describe());
        let setup = StepperSetup {
            field: Some(field),
            distance: Some(&distance),
            wall_margin: WALL_MARGIN,
            spare: (n0 / 4).max(4096),
            ..StepperSetup::stage()
        };
        let mut g = GpuStepper::create(Kernels::compile(ctx), &cells, &opts.dynamics, &setup)?;
        let batch = opts.gpu_batch.max(1);
        let population_until = (opts.population_until * opts.max_iterations as f64) as u32;
        let mut settled = false;
        // Once the bulk has settled, passes relax only near their changes
        // (the CPU's local relaxation, `run_stage_cpu`).
        let mut local = false;
        let reach = LOCAL_REACH * self.field.size.max();
        let main_cap = self.main_cap();
        let mut it = 0;
        let mut next_population = opts.population_interval;
        let mut last_changed = None;
        while it < main_cap && moving > 0 {
            let steps = batch.min(main_cap - it);
            g.step(steps);
            it += steps;
            let speeds = g.speed_stats(opts.tolerance)?;
            moving = speeds.moving as usize;
            self.record_speeds(stage, it, steps, moving, speeds.mean, speeds.median, progress);
            if !settled && it >= next_population {
                next_population = it + opts.population_interval;
                local |= it >= opts.min_iterations && speeds.converged();
                let mut changed = Vec::new();
                let removed = self.gpu_remove_crowded(&mut g, &mut changed)?;
                let added = self.gpu_grow(&mut g, &distance, &mut changed)?;
                report.added += added;
                report.removed += removed;
                total = total + added - removed;
                moving = if local {
                    g.hold_far(&changed, reach)?;
                    g.speed_stats(opts.tolerance)?.moving as usize
                } else {
                    total
                };
                settled = Self::population_quiet(added + removed, last_changed, total) || it >= population_until;
                last_changed = Some(added + removed);
            }
            if it >= opts.min_iterations && settled && speeds.converged() {
                report.converged = true;
                break;
            }
        }
        report.converged |= local && moving == 0;
        for _ in 0..3 {
            let mut gone = Vec::new();
            let removed = self.gpu_remove_crowded(&mut g, &mut gone)?;
            report.removed += removed;
            if removed == 0 {
                break;
            }
            if local {
                g.hold_far(&gone, reach)?;
            }
            let (mut relaxed, relax) = (0, self.cleanup_relax());
            while relaxed < relax {
                let steps = batch.min(relax - relaxed);
                g.step(steps);
                relaxed += steps;
                it += steps;
                let speeds = g.speed_stats(opts.tolerance)?;
                self.record_speeds(stage, it, steps, speeds.moving as usize, speeds.mean, speeds.median, progress);
            }
        }
        report.removed += self.gpu_remove_crowded(&mut g, &mut Vec::new())?;
        report.iterations = it;
        self.take_back(&g, n0, &distance)
    }

    /// Deletes, on the device, the moving cells closer than
    /// `crowd_spacing` to a fixed or older live cell, in the CPU's order
    /// (`remove_crowded`): a flagged cell goes when any blocker is still
    /// there. Returns how many went.
    /// The deleted cells' centres go onto `gone`.
    fn gpu_remove_crowded(&mut self, g: &mut GpuStepper, gone: &mut Vec<DVec3>) -> Result<usize, GpuError> {
        let mut records = g.crowded(self.opts.crowd_spacing)?;
        if records.is_empty() {
            return Ok(0);
        }
        records.sort_unstable_by_key(|r| r.id);
        let mut state = vec![Crowd::Unflagged; g.next_id() as usize];
        for r in &records {
            state[r.id as usize] = Crowd::Kept;
        }
        let mut slots = Vec::new();
        for r in &records {
            // Unflagged blockers (fixed cells among them) are never deleted;
            // flagged ones are older, so already decided. Past the listed
            // blockers the rest are unknown: taken as present.
            let blocked = r.count as usize > MAX_BLOCKERS || r.listed().iter().any(|&b| state[b as usize] != Crowd::Deleted);
            if blocked {
                state[r.id as usize] = Crowd::Deleted;
                slots.push(r.slot);
                gone.push(DVec3::new(r.pos[0] as f64, r.pos[1] as f64, r.pos[2] as f64));
            }
        }
        g.delete(&slots)?;
        Ok(slots.len())
    }

    /// Grows cells into the sparse spots the device finds (the CPU's
    /// `grow_interior`: lattice steps along the frame axes, at least
    /// `GROW_CLEAR` d inside by the exact surface, no cell closer than
    /// `interior_spacing`), round after round from the cells just added.
    /// Returns how many were added; their centres go onto `grown`.
    fn gpu_grow(&mut self, g: &mut GpuStepper, distance: &DistanceGrid, grown: &mut Vec<DVec3>) -> Result<usize, GpuError> {
        let spacing = self.opts.interior_spacing;
        let slack = 0.5 * distance.spacing;
        let h = self.field.size.max();
        let key = |p: DVec3| {
            let c = (p / h).floor();
            [c.x as i64, c.y as i64, c.z as i64]
        };
        let mut from = 0;
        let mut added = 0;
        for _ in 0..GROWTH_ROUNDS {
            let mut found = g.candidates(spacing, GROW_CLEAR, slack, from)?;
            found.sort_unstable_by_key(|c| (c.source, c.dir));
            let checked: Vec<Option<(DVec3, crate::field::Metric)>> = found
                .par_iter()
                .map(|c| {
                    let p = DVec3::new(c.pos[0] as f64, c.pos[1] as f64, c.pos[2] as f64);
                    let (sp, inside) = self.query.project(p);
                    (inside && sp.distance >= GROW_CLEAR * c.source_size as f64).then(|| (p, self.metric(p, CellKind::Interior)))
                })
                .collect();
            // In order, against the cells accepted this round (the device
            // checked the others).
            let mut near: HashMap<[i64; 3], Vec<usize>> = HashMap::new();
            let mut accepted: Vec<(DVec3, crate::field::Metric)> = Vec::new();
            for (p, m) in checked.into_iter().flatten() {
                let k = key(p);
                let mut crowded = false;
                'search: for dz in -1..=1 {
                    for dy in -1..=1 {
                        for dx in -1..=1 {
                            for &a in near.get(&[k[0] + dx, k[1] + dy, k[2] + dz]).map(Vec::as_slice).unwrap_or(&[]) {
                                let (q, mq) = &accepted[a];
                                if p.distance(*q) < spacing * 0.5 * (m.size + mq.size) {
                                    crowded = true;
                                    break 'search;
                                }
                            }
                        }
                    }
                }
                if !crowded {
                    near.entry(k).or_default().push(accepted.len());
                    accepted.push((p, m));
                }
            }
            if accepted.is_empty() {
                break;
            }
            grown.extend(accepted.iter().map(|(p, _)| *p));
            let cells: Vec<GpuCell> = accepted.iter().map(|(p, m)| GpuCell::new(*p, m, true)).collect();
            from = g.append(&cells)?;
            added += cells.len();
        }
        Ok(added)
    }

    /// Takes the cells back from the device: positions and velocities of
    /// the moving cells (fixed ones keep their exact positions), deleted
    /// ones dropped, added ones appended in id order; then, on the host,
    /// the exact projection for every cell the distance grid cannot place
    /// more than the wall margin inside, and M re-sampled in f64.
    fn take_back(&mut self, g: &GpuStepper, n0: usize, distance: &DistanceGrid) -> Result<(), GpuError> {
        let live = g.download_live()?;
        let mut alive: Vec<bool> = self.kind.iter().map(|&k| k != CellKind::Interior).collect();
        let mut added: Vec<Option<GpuCell>> = vec![None; (g.next_id() as usize).saturating_sub(n0)];
        for (id, c) in live {
            let id = id as usize;
            if id < n0 {
                if self.kind[id] == CellKind::Interior {
                    alive[id] = true;
                    self.x[id] = c.position();
                    self.v[id] = c.velocity();
                }
            } else {
                added[id - n0] = Some(c);
            }
        }
        self.retain(&alive);
        for c in added.into_iter().flatten() {
            let j = self.push(c.position(), CellKind::Interior, Constraint::Interior, 0) as usize;
            self.v[j] = c.velocity();
        }
        let bound = distance.error_bound();
        let fixed: Vec<(usize, DVec3, DVec3, f64, crate::field::Metric)> = (0..self.x.len())
            .into_par_iter()
            .filter(|&i| self.kind[i] == CellKind::Interior)
            .map(|i| {
                let (x, v) = (self.x[i], self.v[i]);
                let margin = WALL_MARGIN * self.size[i];
                let grid_clearance = -distance.at(x);
                let (x, v, clearance) =
                    if grid_clearance - bound > margin { (x, v, grid_clearance - bound) } else { self.keep_inside(x, v, margin) };
                (i, x, v, clearance, self.metric(x, CellKind::Interior))
            })
            .collect();
        for (i, x, v, clearance, m) in fixed {
            self.x[i] = x;
            self.v[i] = v;
            self.clearance[i] = clearance;
            self.travel[i] = 0.0;
            self.frame[i] = m.frame;
            self.size[i] = m.size;
        }
        self.lists = None;
        Ok(())
    }
}
