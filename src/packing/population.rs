//! Population control (paper Section 6: cells are deleted where the
//! packing is crowded and grown where it is sparse), the crowding clean-up
//! at a stage's end, and the local relaxation's choice of cells: what the
//! CPU stage loop (`sim.rs`) calls between iterations.

use super::grid::UniformGrid;
use super::sim::{Sim, LOCAL_REACH};
use super::{CellKind, PackStage};
use glam::DVec3;

/// A population pass that adds and removes at most this fraction of the
/// moving cells ends population control for the stage.
const POPULATION_QUIET: f64 = 0.002;

/// ...or at most this many cells: on a stage of a few hundred cells (a
/// 2 000-node part's faces) passes of one or two cells would otherwise
/// each buy 20 more iterations of the whole stage (benches/RESULTS.md,
/// "Speed, third step").
const POPULATION_QUIET_CELLS: f64 = 4.0;

/// A pass that changes at most this fraction, and no fewer cells than the
/// pass before it, ends population control too: the churn has reached its
/// floor. Where the domain's thickness is not a whole number of cells (the
/// mechanical part's 5.5-unit plate at d = 1/3 holds 16.5 layers) the
/// lattices grown from opposite walls meet half a layer apart, and cells at
/// that stacking fault keep doubling up and being deleted, a small share of
/// the cells every pass, for as long as population control runs
/// (benches/RESULTS.md, "Design figures"). The fault stays either way.
const POPULATION_FLOOR: f64 = 0.01;

/// The cells of a local relaxation where it began and where they are at
/// the population pass that ends it.
pub(super) struct Moved {
    pub(super) start: Vec<DVec3>,
    pub(super) end: Vec<DVec3>,
}

impl Sim<'_> {
    /// Whether a population pass that changed `changed` of `mobile` cells,
    /// after one that changed `before` (`None` for the first pass), ends
    /// population control.
    pub(super) fn population_quiet(changed: usize, before: Option<usize>, mobile: usize) -> bool {
        let fraction = changed as f64 / (mobile as f64).max(1.0);
        changed as f64 <= (POPULATION_QUIET * mobile as f64).max(POPULATION_QUIET_CELLS)
            || (fraction <= POPULATION_FLOOR && before.is_some_and(|b| changed >= b))
    }

    /// Flags the cells closer than `r` to one of `points`.
    pub(super) fn near_points(&self, points: &[DVec3], r: f64) -> Vec<bool> {
        let mut flag = vec![false; self.x.len()];
        if points.is_empty() {
            return flag;
        }
        let grid = UniformGrid::build(&self.x, r);
        for p in points {
            grid.for_each_candidate(*p, |j| {
                if self.x[j as usize].distance_squared(*p) < r * r {
                    flag[j as usize] = true;
                }
            });
        }
        flag
    }

    /// The cells of `cells` within [`LOCAL_REACH`] times the largest size
    /// of a point of `changed`; the others are held still (velocity zero)
    /// until a later call takes them in again. Once the bulk of a stage has
    /// settled, a population pass disturbs the packing only around what it
    /// added and deleted, and only there does it need relaxing.
    pub(super) fn near(&mut self, cells: &[u32], changed: &[DVec3]) -> Vec<u32> {
        let dmax = cells.iter().map(|&i| self.size[i as usize]).fold(0.0, f64::max);
        let flag = self.near_points(changed, LOCAL_REACH * dmax);
        let (near, held): (Vec<u32>, Vec<u32>) = cells.iter().partition(|&&i| flag[i as usize]);
        for i in held {
            self.v[i as usize] = DVec3::ZERO;
        }
        near
    }

    /// Deletes cells of `kind` that are closer than `crowd_spacing` times
    /// the mean size to an older cell or to a cell of an earlier stage.
    /// Returns how many were deleted.
    /// With `suspects`, only the flagged cells are tested (the others are
    /// known not to be crowded).
    pub(super) fn remove_crowded(&mut self, kind: CellKind, gone: &mut Vec<DVec3>, suspects: Option<&[bool]>) -> usize {
        // Buckets of the crowding distance, not of the interaction reach:
        // the 27 around a cell still hold every cell close enough to crowd
        // it, about (0.6 / REACH)^3 as many candidates.
        let dmax = self.size.iter().copied().fold(0.0, f64::max);
        let grid = UniformGrid::build(&self.x, self.opts.crowd_spacing * dmax * (1.0 + 1e-9));
        let n = self.x.len();
        let mut alive = vec![true; n];
        let mut removed = 0;
        for i in 0..n {
            if self.kind[i] != kind || suspects.is_some_and(|s| !s[i]) {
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
                gone.push(xi);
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
    pub(super) fn competes(&self, i: usize, j: usize) -> bool {
        match self.kind[i] {
            CellKind::Interior | CellKind::Corner => true,
            CellKind::Edge => {
                let curve = &self.geometry.features.curves[self.owner[i] as usize];
                match self.kind[j] {
                    CellKind::Edge => self.owner[j] == self.owner[i],
                    CellKind::Corner => {
                        !curve.closed && (curve.vertices[0] == self.owner[j] || curve.vertices.last() == Some(&self.owner[j]))
                    }
                    _ => false,
                }
            }
            CellKind::Face => self.on_patch(j, self.owner[i]),
        }
    }

    /// Deletes crowded cells of the stage's kind, then grows new ones where
    /// the packing is sparse. Returns (added, removed), and pushes where
    /// cells went and came onto `changed`.
    ///
    /// After a local relaxation (`moved`) the pass looks only where it can
    /// find something new, with the same result as looking everywhere. The
    /// pass before left no two cells crowded and every growth step refused;
    /// since then only the relaxed cells moved. So a cell can be crowded
    /// now only within the crowding distance of where a relaxed cell is,
    /// and a cell can grow only where one of its lattice steps (d away)
    /// meets, within the acceptance distance, a place a relaxed cell left
    /// or reached or a cell this pass deleted.
    pub(super) fn population(&mut self, stage: PackStage, changed: &mut Vec<DVec3>, moved: Option<&Moved>) -> (usize, usize) {
        let dmax = self.size.iter().copied().fold(self.field.size.max(), f64::max) * (1.0 + 1e-9);
        let suspects = moved.map(|m| self.near_points(&m.end, self.opts.crowd_spacing * dmax));
        let first_gone = changed.len();
        let removed = self.remove_crowded(stage.kind(), changed, suspects.as_deref());
        let before = self.x.len();
        match stage {
            PackStage::Faces => {
                self.grow_faces(false);
            }
            PackStage::Interior => {
                let sources = moved.map(|m| {
                    let points: Vec<DVec3> = m.start.iter().chain(&m.end).chain(&changed[first_gone..]).copied().collect();
                    self.near_points(&points, (1.0 + self.opts.interior_spacing) * dmax)
                });
                self.grow_interior(sources.as_deref());
            }
            PackStage::Edges => {}
        }
        changed.extend_from_slice(&self.x[before..]);
        (self.x.len() - before, removed)
    }
}

#[cfg(test)]
mod tests {
    use super::Sim;

    #[test]
    fn population_control_ends_when_quiet_or_at_its_floor() {
        // 0.2 % of the cells or fewer: quiet, whatever came before.
        assert!(Sim::population_quiet(200, None, 100_000));
        assert!(!Sim::population_quiet(201, None, 100_000));
        // Below 1 % and no fewer changes than the pass before: the churn of
        // a stacking fault, which further passes do not reduce.
        assert!(Sim::population_quiet(282, Some(250), 81_000));
        assert!(!Sim::population_quiet(250, Some(294), 81_000));
        // Still shrinking, or above 1 %: population control goes on.
        assert!(!Sim::population_quiet(1_200, Some(1_000), 100_000));
        // A handful of cells is always quiet (small stages).
        assert!(Sim::population_quiet(4, None, 800));
        assert!(!Sim::population_quiet(5, None, 800));
    }
}
