//! The pair force of [`model`](super::model) (paper Section 6), eight pairs
//! at a time: what the CPU path evaluates for every pair.
//!
//! A row of pairs, one cell against its listed partners, is compacted
//! without a branch to the partners within reach and evaluated in lanes of
//! eight: the main bubble in f64, and the eight corner sub-bubbles of each
//! side in f32 (the offset to the pushing cell's centre, in its frame and
//! in units of the bubbles' radius sum, rounded once), with every corner
//! computed and masked rather than branched on. Lanes use IEEE add,
//! multiply, divide and square root only, in one order, so the result is
//! the same whether the lanes become AVX2 registers (chosen at run time
//! where the processor has them) or SSE2 or scalar code: the same bits on
//! every machine.

use super::model::{ForceModel, REACH, SUB_DIAMETER, W_MAX};
use crate::field::Frame;
use glam::DVec3;

/// Pairs evaluated together.
const LANES: usize = 8;

/// One f64 per lane.
type D = [f64; LANES];
/// A lane mask: all bits set where true.
type M = [u64; LANES];

/// The cells the pair kernel reads: centres, sizes and frames, borrowed
/// (the lanes gather what they need of each cell, so no copy is made).
#[derive(Clone, Copy, Debug)]
pub struct LaneCells<'a> {
    x: &'a [DVec3],
    d: &'a [f64],
    frame: &'a [Frame],
}

impl<'a> LaneCells<'a> {
    /// The kernel's view of the cells.
    pub fn new(x: &'a [DVec3], size: &'a [f64], frame: &'a [Frame]) -> Self {
        debug_assert!(x.len() == size.len() && x.len() == frame.len());
        LaneCells { x, d: size, frame }
    }
}

/// w^2 at the cut-off, in f32.
const W2_MAX: f32 = (W_MAX * W_MAX) as f32;

#[inline(always)]
fn max(a: f64, b: f64) -> f64 {
    if a > b {
        a
    } else {
        b
    }
}

#[inline(always)]
fn mask(b: bool) -> u64 {
    0u64.wrapping_sub(b as u64)
}

/// `v` where `m` is set, else +0.
#[inline(always)]
fn keep(m: u64, v: f64) -> f64 {
    f64::from_bits(v.to_bits() & m)
}

/// `v` where `m` is set, else +0 (an f32).
#[inline(always)]
fn keep32(m: u64, v: f32) -> f32 {
    f32::from_bits(v.to_bits() & m as u32)
}

#[inline(always)]
fn none(m: &M) -> bool {
    let mut any = 0;
    for &b in m {
        any |= b;
    }
    any == 0
}

/// The lanes' centres and sizes.
#[inline(always)]
fn pick_centres(cells: &LaneCells, idx: &[u32; LANES]) -> [D; 4] {
    let mut out = [[0.0; LANES]; 4];
    for l in 0..LANES {
        let i = idx[l] as usize;
        let p = cells.x[i];
        (out[0][l], out[1][l], out[2][l], out[3][l]) = (p.x, p.y, p.z, cells.d[i]);
    }
    out
}

/// Component `a` (u.x, u.y, u.z, v.x, ... w.z) of a frame.
#[inline(always)]
fn axis(f: &Frame, a: usize) -> f64 {
    [f.u, f.v, f.w][a / 3][a % 3]
}

/// One side of eight pairs: centre, size and frame axes per lane.
#[derive(Clone, Copy)]
struct Side {
    x: D,
    y: D,
    z: D,
    d: D,
    axes: [D; 9],
}

impl Side {
    #[inline(always)]
    fn gather(cells: &LaneCells, idx: &[u32; LANES]) -> Side {
        let [x, y, z, d] = pick_centres(cells, idx);
        let mut axes = [[0.0; LANES]; 9];
        for l in 0..LANES {
            let f = &cells.frame[idx[l] as usize];
            for (a, out) in axes.iter_mut().enumerate() {
                out[l] = axis(f, a);
            }
        }
        Side { x, y, z, d, axes }
    }

    #[inline(always)]
    fn splat(cells: &LaneCells, i: usize) -> Side {
        let mut axes = [[0.0; LANES]; 9];
        for (a, out) in axes.iter_mut().enumerate() {
            *out = [axis(&cells.frame[i], a); LANES];
        }
        let p = cells.x[i];
        Side { x: [p.x; LANES], y: [p.y; LANES], z: [p.z; LANES], d: [cells.d[i]; LANES], axes }
    }
}

/// The push (per unit k) of the eight corner sub-bubbles of a cell (size
/// `d_own`, frame `axes`) on a main bubble of size `d_recv` at offset `r`
/// from its centre, in world axes: the sum over corners s of f(w) along
/// the corner-to-bubble direction, w = l / rsum, rsum = d_recv / 2 +
/// SUB_DIAMETER d_own / 2. The offset q in the frame is taken in f64; the
/// corners work on q / rsum in f32. Lanes not in `need`, or whose nearest
/// corner is out of range, push nothing; with no lane left the corners are
/// skipped.
#[inline(always)]
fn sub_push(r: &[D; 3], d_recv: &D, d_own: &D, axes: &[D; 9], need: M) -> [D; 3] {
    let mut qs = [[0.0f32; LANES]; 3];
    let mut h = [0.0f32; LANES];
    let mut live = [0u64; LANES];
    for l in 0..LANES {
        let mut q = [0.0f64; 3];
        for (a, qa) in q.iter_mut().enumerate() {
            *qa = (r[0][l] * axes[3 * a][l] + r[1][l] * axes[3 * a + 1][l]) + r[2][l] * axes[3 * a + 2][l];
        }
        let half = 0.5 * d_own[l];
        let rsum = 0.5 * d_recv[l] + 0.5 * SUB_DIAMETER * d_own[l];
        let lim = W_MAX * rsum;
        let (nx, ny, nz) = ((q[0].abs() - half).abs(), (q[1].abs() - half).abs(), (q[2].abs() - half).abs());
        live[l] = need[l] & mask((nx * nx + ny * ny) + nz * nz < lim * lim);
        let inv = 1.0 / rsum;
        for a in 0..3 {
            qs[a][l] = (q[a] * inv) as f32;
        }
        h[l] = (half * inv) as f32;
    }
    if none(&live) {
        return [[0.0; LANES]; 3];
    }
    // Per axis, the offsets to the corners on its - side (m) and + side (p).
    let mut m = [[0.0f32; LANES]; 3];
    let mut p = [[0.0f32; LANES]; 3];
    for a in 0..3 {
        for l in 0..LANES {
            m[a][l] = qs[a][l] + h[l];
            p[a][l] = qs[a][l] - h[l];
        }
    }
    // The corners of one z side, in the order (x, y) sides = (-, -),
    // (+, -), (-, +), (+, +): their x and y offsets, and f(l) / l at each
    // for the - (gl) and + (gh) z sides.
    let dx = [&m[0], &p[0], &m[0], &p[0]];
    let dy = [&m[1], &m[1], &p[1], &p[1]];
    let (zl, zh) = (&m[2], &p[2]);
    let mut gl = [[0.0f32; LANES]; 4];
    let mut gh = [[0.0f32; LANES]; 4];
    for c in 0..4 {
        for l in 0..LANES {
            let dxy2 = dx[c][l] * dx[c][l] + dy[c][l] * dy[c][l];
            for (g, dz) in [(&mut gl, zl), (&mut gh, zh)] {
                let l2 = dxy2 + dz[l] * dz[l];
                let len = l2.sqrt();
                let v = (((1.25 * len - 2.375) * len) * len + 1.125) / len;
                g[c][l] = keep32(live[l] & mask(l2 < W2_MAX) & mask(l2 > 0.0), v);
            }
        }
    }
    let mut out = [[0.0f64; LANES]; 3];
    for l in 0..LANES {
        let g: [f32; 4] = [gl[0][l] + gh[0][l], gl[1][l] + gh[1][l], gl[2][l] + gh[2][l], gl[3][l] + gh[3][l]];
        // Each sum of four as (0 + 2) + (1 + 3).
        let x = ((g[0] * dx[0][l] + g[2] * dx[2][l]) + (g[1] * dx[1][l] + g[3] * dx[3][l])) as f64;
        let y = ((g[0] * dy[0][l] + g[2] * dy[2][l]) + (g[1] * dy[1][l] + g[3] * dy[3][l])) as f64;
        let sl = (gl[0][l] + gl[2][l]) + (gl[1][l] + gl[3][l]);
        let sh = (gh[0][l] + gh[2][l]) + (gh[1][l] + gh[3][l]);
        let z = (zl[l] * sl + zh[l] * sh) as f64;
        for (k, o) in out.iter_mut().enumerate() {
            o[l] = (axes[k][l] * x + axes[3 + k][l] * y) + axes[6 + k][l] * z;
        }
    }
    out
}

/// Forces (per unit k) on the lanes' cells A from their cells B, for the
/// lanes in `live` (+0 elsewhere and beyond reach): the main bubble f(w)
/// plus the sub-bubble term of `model` ([`ForceModel`]).
#[inline(always)]
fn pair_lanes(model: ForceModel, a: &Side, b: &Side, live: M) -> [D; 3] {
    let mut r = [[0.0f64; LANES]; 3];
    let mut main = [[0.0f64; LANES]; 3];
    let mut inr = [0u64; LANES];
    for l in 0..LANES {
        let (rx, ry, rz) = (a.x[l] - b.x[l], a.y[l] - b.y[l], a.z[l] - b.z[l]);
        let dist2 = (rx * rx + ry * ry) + rz * rz;
        let reach = REACH * max(a.d[l], b.d[l]);
        inr[l] = live[l] & mask(dist2 < reach * reach) & mask(dist2 > 0.0);
        let dist = dist2.sqrt();
        let w = dist / (0.5 * a.d[l] + 0.5 * b.d[l]);
        let f = keep(mask(w <= W_MAX), ((1.25 * w - 2.375) * w) * w + 1.125);
        let s = f / dist;
        (r[0][l], r[1][l], r[2][l]) = (rx, ry, rz);
        (main[0][l], main[1][l], main[2][l]) = (rx * s, ry * s, rz * s);
    }
    let mut out = [[0.0f64; LANES]; 3];
    if model == ForceModel::MainOnly {
        for k in 0..3 {
            for l in 0..LANES {
                out[k][l] = keep(inr[l], main[k][l]);
            }
        }
        return out;
    }
    let from_b = sub_push(&r, &a.d, &b.d, &b.axes, inr);
    // The reciprocal model's second push, A's corners on B, where the two
    // cells differ in size or frame (else it is the first one negated).
    let mut both = [0u64; LANES];
    if model == ForceModel::Reciprocal {
        for l in 0..LANES {
            let mut differ = mask(a.d[l] != b.d[l]);
            for k in 0..9 {
                differ |= mask(a.axes[k][l] != b.axes[k][l]);
            }
            both[l] = inr[l] & differ;
        }
    }
    let mut neg = [[0.0f64; LANES]; 3];
    for k in 0..3 {
        for l in 0..LANES {
            neg[k][l] = -r[k][l];
        }
    }
    let from_a = sub_push(&neg, &b.d, &a.d, &a.axes, both);
    for k in 0..3 {
        for l in 0..LANES {
            let (one, two) = (main[k][l] + from_b[k][l], main[k][l] + (from_b[k][l] - from_a[k][l]) * 0.5);
            let v = f64::from_bits((two.to_bits() & both[l]) | (one.to_bits() & !both[l]));
            out[k][l] = keep(inr[l], v);
        }
    }
    out
}

/// Writes lane results for the pairs `slots` of a row into `out`.
#[inline(always)]
fn scatter(f: &[D; 3], slots: &[u32], out: &mut [DVec3]) {
    for (l, &k) in slots.iter().enumerate() {
        out[k as usize] = DVec3::new(f[0][l], f[1][l], f[2][l]);
    }
}

/// One row of pairs: the cell `fixed` against the listed cells `others`,
/// as A (the force on `fixed`) or, with `column`, as B (the force on
/// each listed cell).
struct Batch<'a, 'c, A> {
    cells: &'a LaneCells<'c>,
    model: ForceModel,
    fixed: usize,
    others: &'a [u32],
    column: bool,
    accept: &'a A,
}

impl<A: Fn(usize, usize) -> bool> Batch<'_, '_, A> {
    /// The forces into `out` (one a listed cell): the pairs within reach
    /// and accepted, eight at a time, and zero for the others.
    #[inline(always)]
    fn eval_impl(&self, out: &mut [DVec3]) {
        let (cells, fixed) = (self.cells, self.fixed);
        let one = Side::splat(cells, fixed);
        let mut idx = [fixed as u32; LANES];
        let mut slots = [0u32; LANES];
        let mut n = 0;
        for (c, chunk) in self.others.chunks(LANES).enumerate() {
            // The reach test for eight partners at once (the offset's sign
            // does not change its square, so rows and columns take the same).
            let mut part = [fixed as u32; LANES];
            part[..chunk.len()].copy_from_slice(chunk);
            let [px, py, pz, pd] = pick_centres(cells, &part);
            let mut near = [false; LANES];
            for l in 0..LANES {
                let (rx, ry, rz) = (one.x[l] - px[l], one.y[l] - py[l], one.z[l] - pz[l]);
                let dist2 = (rx * rx + ry * ry) + rz * rz;
                let reach = REACH * max(one.d[l], pd[l]);
                near[l] = (dist2 < reach * reach) & (dist2 > 0.0);
            }
            // Compacted without a branch: half the listed pairs are beyond
            // reach, at random, which a branch would guess wrong.
            for (l, &j) in chunk.iter().enumerate() {
                let k = c * LANES + l;
                let (ia, ib) = if self.column { (j as usize, fixed) } else { (fixed, j as usize) };
                out[k] = DVec3::ZERO;
                idx[n] = j;
                slots[n] = k as u32;
                n += (near[l] & (self.accept)(ia, ib)) as usize;
                if n == LANES {
                    self.flush(&one, &idx, &slots, out);
                    n = 0;
                }
            }
        }
        if n > 0 {
            for s in idx.iter_mut().skip(n) {
                *s = fixed as u32;
            }
            self.flush(&one, &idx, &slots[..n], out);
        }
    }

    /// Evaluates the gathered lanes `idx` against `one` and writes the
    /// first `slots.len()` results to their slots of `out`.
    #[inline(always)]
    fn flush(&self, one: &Side, idx: &[u32; LANES], slots: &[u32], out: &mut [DVec3]) {
        let many = Side::gather(self.cells, idx);
        let mut live = [0u64; LANES];
        for (l, b) in live.iter_mut().enumerate() {
            *b = mask(l < slots.len());
        }
        let f = if self.column { pair_lanes(self.model, &many, one, live) } else { pair_lanes(self.model, one, &many, live) };
        scatter(&f, slots, out);
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn eval_avx2(&self, out: &mut [DVec3]) {
        self.eval_impl(out)
    }

    /// [`Self::eval_impl`] in AVX2 registers where the processor has them.
    fn eval(&self, out: &mut [DVec3]) {
        debug_assert_eq!(self.others.len(), out.len());
        #[cfg(target_arch = "x86_64")]
        if std::is_x86_feature_detected!("avx2") {
            // SAFETY: the processor has AVX2 (checked just above).
            return unsafe { self.eval_avx2(out) };
        }
        self.eval_impl(out)
    }
}

/// Force on cell `i` from each cell of `js` into `out` (one each): zero
/// beyond reach and where `accept(i, j)` is false.
pub fn row<A: Fn(usize, usize) -> bool>(cells: &LaneCells, model: ForceModel, i: usize, js: &[u32], accept: &A, out: &mut [DVec3]) {
    Batch { cells, model, fixed: i, others: js, column: false, accept }.eval(out)
}

/// Force on each cell of `from` from cell `j` into `out` (one each).
pub fn column<A: Fn(usize, usize) -> bool>(cells: &LaneCells, model: ForceModel, from: &[u32], j: usize, accept: &A, out: &mut [DVec3]) {
    Batch { cells, model, fixed: j, others: from, column: true, accept }.eval(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn random_cells(n: usize, seed: u64) -> (Vec<DVec3>, Vec<f64>, Vec<Frame>) {
        let mut s = seed;
        let mut rnd = move || {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64
        };
        let x: Vec<DVec3> = (0..n).map(|_| DVec3::new(rnd(), rnd(), rnd()) * 4.0 + DVec3::splat(100.0)).collect();
        // Half the cells share one size and frame, the rest vary.
        let size: Vec<f64> = (0..n).map(|i| if i % 2 == 0 { 1.0 } else { 0.7 + 0.6 * rnd() }).collect();
        let frame: Vec<Frame> = (0..n)
            .map(|i| {
                if i % 2 == 0 {
                    Frame::IDENTITY
                } else {
                    Frame::from_uv(DVec3::new(1.0, rnd() - 0.5, rnd() - 0.5), DVec3::new(rnd() - 0.5, 1.0, rnd() - 0.5))
                }
            })
            .collect();
        (x, size, frame)
    }

    /// The AVX2 lanes and the plain ones give the same bits, rows and
    /// columns alike, for every model.
    #[test]
    fn every_target_gives_the_same_bits() {
        let (x, size, frame) = random_cells(300, 5);
        let cells = LaneCells::new(&x, &size, &frame);
        let all: Vec<u32> = (0..300).collect();
        let accept = |i: usize, j: usize| (i + j) % 7 != 0;
        let mut nonzero = 0;
        for model in [ForceModel::Paper, ForceModel::Reciprocal, ForceModel::MainOnly] {
            for i in 0..40 {
                let (mut a, mut b) = (vec![DVec3::ZERO; 300], vec![DVec3::ZERO; 300]);
                Batch { cells: &cells, model, fixed: i, others: &all, column: false, accept: &accept }.eval_impl(&mut a);
                row(&cells, model, i, &all, &accept, &mut b);
                assert_eq!(a, b);
                Batch { cells: &cells, model, fixed: i, others: &all, column: true, accept: &accept }.eval_impl(&mut a);
                column(&cells, model, &all, i, &accept, &mut b);
                assert_eq!(a, b);
                nonzero += a.iter().filter(|f| **f != DVec3::ZERO).count();
            }
        }
        assert!(nonzero > 1000, "{nonzero} pairs in reach");
    }

    /// A pair evaluated in a full row, alone, or from the other side as a
    /// column gives the same bits: the lanes do not depend on their
    /// neighbours.
    #[test]
    fn a_pair_is_the_same_in_any_batch() {
        let (x, size, frame) = random_cells(200, 9);
        let cells = LaneCells::new(&x, &size, &frame);
        let js: Vec<u32> = (0..200).collect();
        let yes = |_: usize, _: usize| true;
        for i in [0usize, 1, 17, 120] {
            let mut full = vec![DVec3::ZERO; 200];
            row(&cells, ForceModel::Reciprocal, i, &js, &yes, &mut full);
            for j in (0..200).step_by(3) {
                let mut one = [DVec3::ZERO];
                row(&cells, ForceModel::Reciprocal, i, &[j as u32], &yes, &mut one);
                assert_eq!(one[0], full[j]);
                column(&cells, ForceModel::Reciprocal, &[i as u32], j, &yes, &mut one);
                assert_eq!(one[0], full[j], "column");
            }
        }
    }

    /// The corner sub-bubbles summed directly in f64, as paper Section 6
    /// states them: the reference the lanes' f32 corners must match.
    fn reference(model: ForceModel, xa: DVec3, da: f64, fa: &Frame, xb: DVec3, db: f64, fb: &Frame) -> DVec3 {
        use crate::packing::model::bubble_force;
        let rel = xa - xb;
        let dist = rel.length();
        if dist == 0.0 || dist >= REACH * da.max(db) {
            return DVec3::ZERO;
        }
        let main = rel / dist * bubble_force(dist / (0.5 * da + 0.5 * db));
        let sub = |rel: DVec3, d_recv: f64, d_own: f64, f: &Frame| {
            let rsum = 0.5 * d_recv + 0.5 * SUB_DIAMETER * d_own;
            let mut push = DVec3::ZERO;
            for c in 0..8 {
                let sign = |bit: usize| if c >> bit & 1 == 1 { 0.5 } else { -0.5 };
                let corner = (f.u * sign(0) + f.v * sign(1) + f.w * sign(2)) * d_own;
                let off = rel - corner;
                let w = off.length() / rsum;
                if w > 0.0 && w < W_MAX {
                    push += off.normalize() * bubble_force(w);
                }
            }
            push
        };
        match model {
            ForceModel::MainOnly => main,
            ForceModel::Paper => main + sub(rel, da, db, fb),
            ForceModel::Reciprocal if da == db && fa == fb => main + sub(rel, da, db, fb),
            ForceModel::Reciprocal => main + (sub(rel, da, db, fb) - sub(-rel, db, da, fa)) * 0.5,
        }
    }

    #[test]
    fn the_lanes_match_the_model_summed_in_f64() {
        let (x, size, frame) = random_cells(300, 13);
        let cells = LaneCells::new(&x, &size, &frame);
        let js: Vec<u32> = (0..300).collect();
        let mut out = vec![DVec3::ZERO; 300];
        let mut compared = 0;
        for model in [ForceModel::Paper, ForceModel::Reciprocal, ForceModel::MainOnly] {
            for i in 0..30 {
                row(&cells, model, i, &js, &|_, _| true, &mut out);
                for (j, got) in out.iter().enumerate() {
                    let want = reference(model, x[i], size[i], &frame[i], x[j], size[j], &frame[j]);
                    assert!((*got - want).length() <= 1e-5 * (1.0 + want.length()), "{model:?} {i} {j}: {got} against {want}");
                    compared += (want != DVec3::ZERO) as usize;
                }
            }
        }
        assert!(compared > 1000, "{compared} pairs in reach");
    }
}
