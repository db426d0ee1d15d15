//! The interior packing kernel as plain data: cells moving under the bubble
//! forces with no geometric constraint. This is the computation the GPU
//! backend implements and benchmarks against, and what the Warp reference
//! kernels check; the staged CPU packing calls the same [`pair_forces`].

use super::lanes::{self, LaneCells};
use super::model::{Dynamics, ForceModel};
use super::neighbours::{NeighbourLists, NeighbourSearch, PairEval, PairScratch};
use crate::field::Frame;
use glam::DVec3;
use rayon::prelude::*;

/// Cells as structure-of-arrays.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct CellSet {
    pub x: Vec<DVec3>,
    pub v: Vec<DVec3>,
    pub frame: Vec<Frame>,
    pub size: Vec<f64>,
    /// Fixed cells push but never move.
    pub mobile: Vec<bool>,
}

impl CellSet {
    /// An `n x n x n` cubic lattice of spacing `d` in the world frame,
    /// jittered by up to `jitter * d` per axis (seeded, reproducible); the
    /// outer layer is fixed, as boundary cells are during the interior stage.
    pub fn jittered_lattice(n: usize, d: f64, jitter: f64, seed: u64) -> Self {
        let mut s = seed;
        let mut rnd = move || {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        };
        let mut cells = CellSet::default();
        for k in 0..n {
            for j in 0..n {
                for i in 0..n {
                    let edge = [i, j, k].iter().any(|&c| c == 0 || c == n - 1);
                    let mut p = DVec3::new(i as f64, j as f64, k as f64) * d;
                    if !edge {
                        p += DVec3::new(rnd(), rnd(), rnd()) * (jitter * d);
                    }
                    cells.x.push(p);
                    cells.v.push(DVec3::ZERO);
                    cells.frame.push(Frame::IDENTITY);
                    cells.size.push(d);
                    cells.mobile.push(!edge);
                }
            }
        }
        cells
    }

    /// Number of cells.
    pub fn len(&self) -> usize {
        self.x.len()
    }

    /// True when empty.
    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }
}

/// Forces (divided by k) on `cells` from the pairs of `lists` that
/// `accept(i, j)`: each pair's force (the pair kernel of [`lanes`])
/// evaluated once where `model` is antisymmetric, summed in a fixed order
/// (reproducible).
#[allow(clippy::too_many_arguments)]
pub fn pair_forces(
    lists: &NeighbourLists,
    cells: &[u32],
    x: &[DVec3],
    size: &[f64],
    frame: &[Frame],
    model: ForceModel,
    accept: impl Fn(usize, usize) -> bool + Sync,
    scratch: &mut PairScratch,
    out: &mut Vec<DVec3>,
) {
    let eval = LaneEval { cells: LaneCells::new(x, size, frame), model, accept };
    lists.pair_forces(cells, model.antisymmetric(), &eval, scratch, out);
}

/// The pair kernel on the cells, as [`NeighbourLists::pair_forces`] asks for it.
struct LaneEval<'a, A> {
    cells: LaneCells<'a>,
    model: ForceModel,
    accept: A,
}

impl<A: Fn(usize, usize) -> bool + Sync> PairEval for LaneEval<'_, A> {
    fn row(&self, i: usize, js: &[u32], out: &mut [DVec3]) {
        lanes::row(&self.cells, self.model, i, js, &self.accept, out)
    }

    fn column(&self, from: &[u32], j: usize, out: &mut [DVec3]) {
        lanes::column(&self.cells, self.model, from, j, &self.accept, out)
    }
}

/// Steps a [`CellSet`] on the CPU, keeping Verlet neighbour lists.
#[derive(Clone, Debug)]
pub struct CpuStepper {
    pub search: NeighbourSearch,
    pub skin: f64,
    lists: Option<NeighbourLists>,
    scratch: PairScratch,
    /// Number of list builds so far.
    pub builds: u32,
}

impl CpuStepper {
    /// A stepper with the given neighbour search and skin (units of d).
    pub fn new(search: NeighbourSearch, skin: f64) -> Self {
        Self { search, skin, lists: None, scratch: PairScratch::default(), builds: 0 }
    }

    fn refresh(&mut self, cells: &CellSet) {
        let fresh = matches!(&self.lists, Some(l) if l.complete(&cells.x, &cells.size));
        if !fresh {
            self.lists = Some(NeighbourLists::build(&cells.x, &cells.size, &cells.mobile, self.search, self.skin));
            self.builds += 1;
        }
    }

    /// Force on every cell (zero for fixed cells).
    pub fn forces(&mut self, cells: &CellSet, model: ForceModel) -> Vec<DVec3> {
        self.refresh(cells);
        let lists = self.lists.as_ref().expect("built");
        let moving: Vec<u32> = (0..cells.len() as u32).filter(|&i| cells.mobile[i as usize]).collect();
        let mut f = Vec::new();
        pair_forces(lists, &moving, &cells.x, &cells.size, &cells.frame, model, |_, _| true, &mut self.scratch, &mut f);
        let mut all = vec![DVec3::ZERO; cells.len()];
        for (&i, f) in moving.iter().zip(f) {
            all[i as usize] = f;
        }
        all
    }

    /// One step of m x'' = F - c x' for the mobile cells. Returns the mean
    /// relative speed |v| dt / d over them.
    pub fn step(&mut self, cells: &mut CellSet, dynamics: &Dynamics) -> f64 {
        let f = self.forces(cells, dynamics.model);
        let moved: Vec<(DVec3, DVec3)> = (0..cells.len())
            .into_par_iter()
            .map(|i| if cells.mobile[i] { dynamics.step(cells.x[i], cells.v[i], f[i], cells.size[i]) } else { (cells.x[i], DVec3::ZERO) })
            .collect();
        let (mut sum, mut n) = (0.0, 0usize);
        for (i, (x, v)) in moved.into_iter().enumerate() {
            if cells.mobile[i] {
                sum += v.length() * dynamics.dt / cells.size[i];
                n += 1;
            }
            cells.x[i] = x;
            cells.v[i] = v;
        }
        sum / n.max(1) as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_jittered_lattice_relaxes_and_both_searches_agree() {
        let mut a = CellSet::jittered_lattice(8, 1.0, 0.15, 1);
        let mut b = a.clone();
        let dynamics = Dynamics::default();
        let mut sa = CpuStepper::new(NeighbourSearch::Grid, 0.6);
        let mut sb = CpuStepper::new(NeighbourSearch::KdTree, 0.6);
        let first = sa.step(&mut a, &dynamics);
        sb.step(&mut b, &dynamics);
        let mut last = first;
        for _ in 0..150 {
            last = sa.step(&mut a, &dynamics);
            sb.step(&mut b, &dynamics);
        }
        assert_eq!(a, b, "grid and kd-tree lists give bit-identical trajectories");
        assert!(last < 0.05 * first, "speed {first} -> {last}");
        // Back on the lattice.
        for (i, p) in a.x.iter().enumerate() {
            let r = p.round();
            assert!(p.distance(r) < 0.05, "cell {i} at {p}");
        }
    }
}
