//! Initial placement and growth of cells: corners, equal-size spacing along
//! curves, and lattice growth on patches and in the interior.
//!
//! Growth is breadth-first from the cells already placed: a cell proposes
//! new cells one edge length d away along its frame axes (the two axes most
//! tangent to the patch on a face, all six in the interior); a proposal is
//! accepted where it lands on the right patch (or inside the domain, clear of
//! the surface) and no cell is closer than `accept_spacing` times the mean
//! size. The result is a lattice seeded from M, which the simulation then
//! relaxes. The same growth fills sparse regions during population control.

use super::sim::{Constraint, Sim};
use super::CellKind;
use crate::field::Metric;
use glam::DVec3;
use rayon::prelude::*;

/// Bucket lists for proximity tests while cells are being added: a dense
/// grid of cubes of side `h` over the part's box (and the cells'), each
/// bucket a linked list through `next`. Insertion and lookup are array
/// reads, not hashing; a test asks whether any cell qualifies, so the
/// order within a bucket does not matter.
struct Proximity {
    h: f64,
    origin: DVec3,
    dims: [i64; 3],
    /// First cell of each bucket (`NONE` when empty).
    head: Vec<u32>,
    /// The next cell in the same bucket, by cell index.
    next: Vec<u32>,
}

/// A face cell that growth may add: its point on the patch, the size the
/// crowding test takes (the size field there), the patch normal and the
/// metric the cell gets.
#[derive(Clone, Copy)]
struct FaceCandidate {
    x: DVec3,
    size: f64,
    normal: DVec3,
    metric: Metric,
}

/// An interior cell that growth may add: its point, a lower bound on its
/// distance to the surface (exact where it was queried) and the metric
/// there.
#[derive(Clone, Copy)]
struct InteriorCandidate {
    x: DVec3,
    clearance: f64,
    metric: Metric,
}

/// When growth takes an interior candidate to be crowded.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Crowding {
    /// Closer than `interior_spacing` times the mean size to any cell: the
    /// population control's growth, on both backends (the GPU's rule).
    Ball,
    /// Inside some cell's frame box of half-side [`SEED_BOX`] times the
    /// mean size, or inside the ball: the seeding. The box refuses the
    /// body centre of another lattice ((0.5, 0.5, 0.5) d away, 0.87 d,
    /// which the ball of 0.8 takes), the ball a cell offset along one axis
    /// (0.7-0.8 d, which the box takes), and neither a lattice neighbour
    /// (d away on one axis), so where lattices grown from different walls
    /// meet out of phase they stop instead of filling each other's gaps.
    FrameBox,
}

/// Half-side of the seeding's crowding box, times the mean size.
const SEED_BOX: f64 = 0.7;

/// End of a bucket list.
const NONE: u32 = u32::MAX;

/// The most buckets a proximity grid allocates; a coarser grid keeps every
/// guarantee (a walk covers the buckets a ball meets at any side).
const MAX_BUCKETS: f64 = (1u64 << 24) as f64;

impl Proximity {
    fn new(sim: &Sim, h: f64) -> Self {
        let mut bounds = sim.geometry.surface.bbox();
        for &x in &sim.x {
            bounds.min = bounds.min.min(x);
            bounds.max = bounds.max.max(x);
        }
        let ext = bounds.max - bounds.min;
        let h = h.max((ext.x * ext.y * ext.z / MAX_BUCKETS).cbrt()).max(1e-12);
        let dims = [ext.x, ext.y, ext.z].map(|e| (e / h).floor() as i64 + 1);
        let buckets = (dims[0] * dims[1] * dims[2]) as usize;
        let mut p = Proximity { h, origin: bounds.min, dims, head: vec![NONE; buckets], next: Vec::with_capacity(sim.x.len()) };
        for i in 0..sim.x.len() {
            p.insert(sim.x[i], i as u32);
        }
        p
    }

    /// The bucket coordinates of `x`, clamped to the grid: a cell just
    /// outside it goes to a border bucket, which a walk around any point
    /// within reach of it also visits (clamping keeps the order).
    fn key(&self, x: DVec3) -> [i64; 3] {
        let c = ((x - self.origin) / self.h).floor();
        let k = |v: f64, n: i64| (v.max(0.0).min((n - 1) as f64) as i64).clamp(0, n - 1);
        [k(c.x, self.dims[0]), k(c.y, self.dims[1]), k(c.z, self.dims[2])]
    }

    fn bucket(&self, k: [i64; 3]) -> usize {
        (k[0] + self.dims[0] * (k[1] + self.dims[1] * k[2])) as usize
    }

    /// Adds cell `i` (the next index) at `x`.
    fn insert(&mut self, x: DVec3, i: u32) {
        debug_assert_eq!(i as usize, self.next.len());
        let b = self.bucket(self.key(x));
        self.next.push(self.head[b]);
        self.head[b] = i;
    }

    /// True when `hit` holds for some cell in the buckets that the cube of
    /// half-side `r` around `x` meets.
    fn any_within(&self, x: DVec3, r: f64, mut hit: impl FnMut(usize) -> bool) -> bool {
        let (lo, hi) = (self.key(x - DVec3::splat(r)), self.key(x + DVec3::splat(r)));
        for kz in lo[2]..=hi[2] {
            for ky in lo[1]..=hi[1] {
                for kx in lo[0]..=hi[0] {
                    let mut j = self.head[self.bucket([kx, ky, kz])];
                    while j != NONE {
                        if hit(j as usize) {
                            return true;
                        }
                        j = self.next[j as usize];
                    }
                }
            }
        }
        false
    }

    /// How far a test reaches whose range is `factor` times the mean of
    /// the candidate's `size` and a cell's (at most `h`, with room for the
    /// f32 rounding of grid-sampled sizes): two or three buckets a side
    /// instead of always three, and any factor.
    fn reach(&self, size: f64, factor: f64) -> f64 {
        factor * 0.5 * (size + self.h) * (1.0 + 1e-5)
    }

    /// True when a cell accepted by `blocks` is closer to `x` than `spacing`
    /// times the mean of the sizes (`size` for the candidate).
    fn crowded(&self, sim: &Sim, x: DVec3, size: f64, spacing: f64, blocks: impl Fn(usize) -> bool) -> bool {
        self.any_within(x, self.reach(size, spacing), |j| in_ball(sim, x, size, spacing, j) && blocks(j))
    }

    /// True when some cell's frame box of half-side `half` (times the mean
    /// of the sizes) holds `x`, or some cell is within `spacing` of it as
    /// in [`Self::crowded`]: one walk of the buckets the larger test meets.
    fn boxed_or_crowded(&self, sim: &Sim, x: DVec3, size: f64, half: f64, spacing: f64) -> bool {
        let r = self.reach(size, (3f64.sqrt() * half).max(spacing));
        self.any_within(x, r, |j| in_box(sim, x, size, half, j) || in_ball(sim, x, size, spacing, j))
    }
}

/// Whether cell `j` is closer to `x` than `spacing` times the mean of the
/// sizes (`size` for the candidate).
fn in_ball(sim: &Sim, x: DVec3, size: f64, spacing: f64, j: usize) -> bool {
    x.distance(sim.x[j]) < spacing * 0.5 * (size + sim.size[j])
}

/// Whether `x` lies in cell `j`'s frame box: |R_j^T (x - x_j)| below `half`
/// times the mean of the sizes on all three of its axes.
fn in_box(sim: &Sim, x: DVec3, size: f64, half: f64, j: usize) -> bool {
    let (d, f) = (x - sim.x[j], sim.frame[j]);
    let lim = half * 0.5 * (size + sim.size[j]);
    d.dot(f.u).abs() < lim && d.dot(f.v).abs() < lim && d.dot(f.w).abs() < lim
}

impl<'a> Sim<'a> {
    fn max_size(&self) -> f64 {
        self.field.size.max()
    }

    /// One fixed cell on every corner vertex.
    pub(super) fn seed_corners(&mut self) -> usize {
        let corners = self.geometry.features.corners.clone();
        for v in &corners {
            let x = self.geometry.surface.vertices[*v as usize];
            self.push(x, CellKind::Corner, Constraint::Fixed, *v);
        }
        corners.len()
    }

    /// Cells along every curve, spaced so that the integral of ds / d between
    /// neighbours is one (the count is round(integral of ds / d)).
    pub(super) fn seed_edges(&mut self) -> usize {
        let mut added = 0;
        for ci in 0..self.paths.len() {
            let path = self.paths[ci].clone();
            let len = path.length();
            let samples = ((8.0 * len / self.field.size.min()).ceil() as usize).max(16);
            let mut cum = vec![0.0; samples + 1];
            for k in 0..samples {
                let (p0, _) = path.at(len * k as f64 / samples as f64);
                let (p1, _) = path.at(len * (k + 1) as f64 / samples as f64);
                let d = 0.5 * (self.field.size.at(p0) + self.field.size.at(p1));
                cum[k + 1] = cum[k] + len / samples as f64 / d;
            }
            let total = cum[samples];
            let min_segments = if path.closed() { 3 } else { 1 };
            let segments = (total.round() as usize).max(min_segments);
            let (first, last) = if path.closed() { (0, segments) } else { (1, segments) };
            for k in first..last {
                let target = total * k as f64 / segments as f64;
                let idx = cum.partition_point(|&c| c < target).clamp(1, samples);
                let frac = (target - cum[idx - 1]) / (cum[idx] - cum[idx - 1]).max(1e-300);
                let s = len * ((idx - 1) as f64 + frac) / samples as f64;
                let (x, _) = path.at(s);
                self.push(x, CellKind::Edge, Constraint::Curve { curve: ci as u32, s }, ci as u32);
                added += 1;
            }
        }
        added
    }

    /// Patches bordering an existing corner or edge cell (a face cell's own).
    pub(super) fn boundary_patches(&self, i: usize) -> Vec<u32> {
        let f = &self.geometry.features;
        match self.kind[i] {
            CellKind::Edge => {
                let p = f.curves[self.owner[i] as usize].patches;
                if p[0] == p[1] {
                    vec![p[0]]
                } else {
                    p.to_vec()
                }
            }
            CellKind::Corner => self.corner_patches.get(&self.owner[i]).cloned().unwrap_or_default(),
            CellKind::Face => vec![self.owner[i]],
            CellKind::Interior => Vec::new(),
        }
    }

    /// True when cell `j` lies on `patch`: a face cell of it, or an edge or
    /// corner cell on its boundary.
    pub(super) fn on_patch(&self, j: usize, patch: u32) -> bool {
        match self.kind[j] {
            CellKind::Face => self.owner[j] == patch,
            CellKind::Edge | CellKind::Corner => self.boundary_patches(j).contains(&patch),
            CellKind::Interior => false,
        }
    }

    /// Seeds face cells on every patch.
    pub(super) fn seed_faces(&mut self) -> usize {
        self.grow_faces(true)
    }

    /// Grows face cells from the corner, edge and face cells on each patch.
    /// With `initial`, a patch with no boundary cells (a sphere) is started
    /// from the centroid of its largest triangle.
    ///
    /// Breadth first, one wave at a time (as [`Self::grow_interior`]): a
    /// wave's candidates depend only on their source cells and the
    /// geometry (the projections onto the patch and the field's samples
    /// are the cost), so they are found in parallel, and accepted one by
    /// one in queue order against the cells placed so far: the cells a
    /// first-in first-out queue of single cells gives, in its order. A
    /// candidate already crowded by the cells before its wave is refused
    /// before its normal and metric are looked up (cells are only added,
    /// so it would be refused at its turn too).
    pub(super) fn grow_faces(&mut self, initial: bool) -> usize {
        let spacing = self.opts.accept_spacing;
        let mut prox = Proximity::new(self, self.max_size());
        let npatches = self.geometry.features.patches.len();
        let mut sources: Vec<Vec<u32>> = vec![Vec::new(); npatches];
        for i in 0..self.x.len() {
            for p in self.boundary_patches(i) {
                sources[p as usize].push(i as u32);
            }
        }
        let before = self.x.len();
        for patch in 0..npatches as u32 {
            let mut wave = std::mem::take(&mut sources[patch as usize]);
            if initial && wave.is_empty() {
                let s = &self.geometry.surface;
                let tris = &self.geometry.features.patches[patch as usize].triangles;
                let area = |t: u32| {
                    let [a, b, c] = s.corners(t);
                    (b - a).cross(c - a).length()
                };
                let t = tris.iter().copied().fold(tris[0], |best, t| if area(t) > area(best) { t } else { best });
                let [a, b, c] = s.corners(t);
                let sp = self.query.closest_in_patch((a + b + c) / 3.0, patch);
                let (x, normal) = (sp.point, self.query.normal(&sp));
                let i = self.push(x, CellKind::Face, Constraint::Face { patch, normal }, patch);
                prox.insert(x, i);
                wave.push(i);
            }
            // Only this patch's cells and its boundary block: the other
            // side of a thin wall keeps its own nodes.
            while !wave.is_empty() {
                let found: Vec<[Option<FaceCandidate>; 4]> = {
                    let (sim, prox) = (&*self, &prox);
                    let blocks = |j: usize| sim.kind[j] == CellKind::Interior || sim.on_patch(j, patch);
                    wave.par_iter().map(|&i| sim.face_candidates(i, patch, |x, d| prox.crowded(sim, x, d, spacing, blocks))).collect()
                };
                let mut next = Vec::new();
                for c in found.into_iter().flatten().flatten() {
                    let blocks = |j: usize| self.kind[j] == CellKind::Interior || self.on_patch(j, patch);
                    if prox.crowded(self, c.x, c.size, spacing, blocks) {
                        continue;
                    }
                    let j = self.push_with(c.x, CellKind::Face, Constraint::Face { patch, normal: c.normal }, patch, c.metric);
                    prox.insert(c.x, j);
                    next.push(j);
                }
                wave = next;
            }
        }
        self.x.len() - before
    }

    /// The lattice steps from face cell (or boundary cell) `i` along the
    /// two frame axes most tangent to `patch`, both ways, projected onto
    /// the patch: the points not on a feature, within 0.5 d of the step's
    /// end and not `crowded` (given the point and its size), in step
    /// order.
    fn face_candidates(&self, i: u32, patch: u32, crowded: impl Fn(DVec3, f64) -> bool) -> [Option<FaceCandidate>; 4] {
        let mut out = [None; 4];
        let iu = i as usize;
        let (xi, di, fi) = (self.x[iu], self.size[iu], self.frame[iu]);
        // The source is on the patch (or its boundary), the steps one step
        // off it: the searches start from those radii.
        let n = self.query.normal(&self.query.closest_in_patch_near(xi, patch, 0.0));
        let mut axes = [fi.u, fi.v, fi.w];
        axes.sort_by(|a, b| a.dot(n).abs().total_cmp(&b.dot(n).abs()));
        for (k, axis) in axes[..2].iter().enumerate() {
            let t = (*axis - n * axis.dot(n)).normalize_or_zero();
            if t == DVec3::ZERO {
                continue;
            }
            for (s, dir) in [t, -t].into_iter().enumerate() {
                let step = self.midpoint_step(xi, dir, di, CellKind::Face);
                let step = (step - n * step.dot(n)).normalize_or_zero() * di;
                let sp = self.query.closest_in_patch_near(xi + step, patch, step.length());
                if self.query.on_feature(&sp) || sp.distance > 0.5 * di {
                    continue;
                }
                let x = sp.point;
                let size = self.field.size.at(x);
                if crowded(x, size) {
                    continue;
                }
                out[2 * k + s] = Some(FaceCandidate { x, size, normal: self.query.normal(&sp), metric: self.metric(x, CellKind::Face) });
            }
        }
        out
    }

    /// A lattice step of length `d` from `x` roughly along `dir`, taken along
    /// the axis of M at the step's midpoint closest to `dir` (a midpoint
    /// rule: in a rotating field, e.g. the circumferential frames around a
    /// cylinder, successive steps follow the rotation and close into rings
    /// instead of drifting off tangentially).
    fn midpoint_step(&self, x: DVec3, dir: DVec3, d: f64, kind: CellKind) -> DVec3 {
        // A boundary cell's midpoint is within half a step of the surface.
        let bound = if kind == CellKind::Interior { f64::INFINITY } else { 0.5 * d };
        let m = self.metric_near(x + dir * (0.5 * d), kind, bound).frame;
        let best = [m.u, m.v, m.w]
            .into_iter()
            .map(|a| if a.dot(dir) < 0.0 { -a } else { a })
            .max_by(|a, b| a.dot(dir).total_cmp(&b.dot(dir)))
            .unwrap_or(dir);
        best * d
    }

    /// Seeds the interior (Sec. 3.2, the third stage): lattices grown
    /// breadth first from every boundary cell at once, each in phase with
    /// its wall, tested for crowding with the frame box and the ball
    /// ([`Crowding::FrameBox`]). Where the fronts from different walls
    /// meet out of phase, the ball test of `interior_spacing` (0.8) took a
    /// step landing at the body centre of the other lattice's cube (0.87 d
    /// from its cells): the lattices interpenetrated, and at some sizes
    /// the interior was seeded far denser than it settles (19 666 cells
    /// for 13 528 at 20k on the mechanical part), which population control
    /// deleted over many iterations. The box refuses that step and takes
    /// every lattice neighbour. (A single lattice grown from one start
    /// seeds no surplus either, but it is out of phase with most walls and
    /// strained by a turning frame, and relaxes far slower on large parts:
    /// benches/RESULTS.md.)
    pub(super) fn seed_interior(&mut self) -> usize {
        let mut prox = Proximity::new(self, self.max_size());
        let before = self.x.len();
        let boundary: Vec<u32> = (0..self.x.len() as u32).collect();
        self.grow_interior_waves(&mut prox, boundary, Crowding::FrameBox);
        self.x.len() - before
    }

    /// Grows interior cells from every cell (or those `sources` flags)
    /// along +-u, +-v, +-w, breadth first: the "add where sparse" step of
    /// population control (Sec. 3.3).
    pub(super) fn grow_interior(&mut self, sources: Option<&[bool]>) -> usize {
        let mut prox = Proximity::new(self, self.max_size());
        let before = self.x.len();
        let wave: Vec<u32> = (0..self.x.len() as u32).filter(|&i| sources.is_none_or(|s| s[i as usize])).collect();
        self.grow_interior_waves(&mut prox, wave, Crowding::Ball);
        self.x.len() - before
    }

    /// Breadth-first growth from `wave` until a wave adds nothing. A wave's
    /// candidate points depend only on their source cells and the geometry,
    /// so they are found in parallel (the exact surface projection is the
    /// cost); they are then accepted one by one in queue order against the
    /// cells placed so far: the same cells in the same order as one cell at
    /// a time.
    fn grow_interior_waves(&mut self, prox: &mut Proximity, mut wave: Vec<u32>, rule: Crowding) {
        while !wave.is_empty() {
            let found = self.interior_candidates(prox, &wave, rule);
            wave = found.into_iter().filter_map(|c| self.accept_interior(prox, c, rule)).collect();
        }
    }

    /// The interior cells the cells of `wave` propose, in wave order (six
    /// per cell, one lattice step along each frame axis), that lie at least
    /// 0.45 d inside. A candidate already crowded by the cells placed before
    /// its wave would be refused when accepted too (cells are only added
    /// here), so it is dropped before its projection: about half of the
    /// candidates of a lattice wave point back at the wave before.
    fn interior_candidates(&self, prox: &Proximity, wave: &[u32], rule: Crowding) -> Vec<InteriorCandidate> {
        let found: Vec<[Option<InteriorCandidate>; 6]> = wave
            .par_iter()
            .map(|&i| {
                let iu = i as usize;
                let (xi, di, fi) = (self.x[iu], self.size[iu], self.frame[iu]);
                // A lower bound on the source's distance to the surface:
                // its clearance less its travel since (boundary cells: 0).
                let source_clear = if self.kind[iu] == CellKind::Interior { (self.clearance[iu] - self.travel[iu]).max(0.0) } else { 0.0 };
                let dirs = [fi.u, -fi.u, fi.v, -fi.v, fi.w, -fi.w];
                dirs.map(|dir| {
                    let x = xi + self.midpoint_step(xi, dir, di, CellKind::Interior);
                    let metric = self.metric(x, CellKind::Interior);
                    if self.interior_crowded(prox, x, metric.size, rule) {
                        return None;
                    }
                    // The distance is 1-Lipschitz: a candidate inside the
                    // source's empty ball is inside, at least this clear, and
                    // needs no closest-point query when that is enough.
                    let bound = source_clear - x.distance(xi);
                    if bound >= 0.45 * di {
                        return Some(InteriorCandidate { x, clearance: bound, metric });
                    }
                    let (sp, inside) = self.query.project(x);
                    (inside && sp.distance >= 0.45 * di).then_some(InteriorCandidate { x, clearance: sp.distance, metric })
                })
            })
            .collect();
        found.into_iter().flatten().flatten().collect()
    }

    fn interior_crowded(&self, prox: &Proximity, x: DVec3, size: f64, rule: Crowding) -> bool {
        match rule {
            Crowding::Ball => prox.crowded(self, x, size, self.opts.interior_spacing, |_| true),
            Crowding::FrameBox => prox.boxed_or_crowded(self, x, size, SEED_BOX, self.opts.interior_spacing),
        }
    }

    /// Adds `c` as an interior cell unless the cells placed so far crowd it;
    /// returns its index.
    fn accept_interior(&mut self, prox: &mut Proximity, c: InteriorCandidate, rule: Crowding) -> Option<u32> {
        if self.interior_crowded(prox, c.x, c.metric.size, rule) {
            return None;
        }
        let j = self.push_with(c.x, CellKind::Interior, Constraint::Interior, 0, c.metric);
        self.clearance[j as usize] = c.clearance;
        self.travel[j as usize] = 0.0;
        prox.insert(c.x, j);
        Some(j)
    }
}
