//! Smooth boundary-aligned frames: the "appropriate interpolation scheme"
//! for the interior that paper Section 5 asks for.
//!
//! The paper constrains a boundary-aligned field only on the boundary (one
//! principal vector along the surface normal; on feature edges one along the
//! edge tangent) and fills the rest by zeroth-order interpolation: the frame
//! of the closest surface point, turned by the closest suitable edge. Around
//! a cylindrical boss that gives polar frames in the boss and in a wide band
//! of the plate under it (v follows the junction circle out to where a box
//! edge becomes closer), and a polar lattice cannot be regular: every ring
//! has a different cell count, and the frame jumps by up to 45 degrees at the
//! medial interface: on the mechanical part half the interior cells carry
//! such frames, and a polar lattice mostly fails the 20-degree regularity
//! test (benches/RESULTS.md, "Design figures").
//!
//! This module keeps the boundary constraints and replaces the interior
//! interpolation by a smooth cube-frame field, the approach of the frame-field
//! literature (e.g. Huang et al. 2011, boundary-aligned smooth 3D
//! cross-frame fields), computed on a coarse background grid:
//!
//! - nodes within one spacing of the surface, inside or out, keep one axis on
//!   the closest surface normal and may turn about it (edge tangents are not
//!   imposed on the grid: measured, fixing the grid nodes next to feature
//!   edges to the paper's frame drags the junction circle's rotation into
//!   the plate and costs about one point of regularity);
//! - every other inside node is free;
//! - Jacobi iterations replace each movable frame by the average of itself
//!   and its six neighbours, each first turned to its closest equivalent under
//!   the 24 rotations of the cube (a cell is a cube: order and sign of the
//!   axes do not matter), then turned onto its constraint. Frames are unit
//!   quaternions: the closest equivalent is found from the relative turn's
//!   components in closed form, and the average is the normalised sum (the
//!   rotation minimising the summed squared chordal distances), a few
//!   dozen operations where a polar decomposition of summed matrices took
//!   Newton iterations (the field's time halved, the sweep's mean hex volume
//!   unchanged: benches/RESULTS.md);
//! - coarse to fine: each level starts from the one below it, the coarsest
//!   from the cube-average of all boundary frames (the part's dominant
//!   directions). Started from the zeroth-order field instead, the polar
//!   zones' winding survives as a local minimum (a less regular packing;
//!   benches/RESULTS.md, "Design figures").
//!
//! A query interpolates the eight surrounding nodes the same way (matched to
//! the nearest one), then turns the frame onto the exact normal and edge
//! tangent of the closest boundary, fully at the boundary and fading out over
//! one grid spacing, so the paper's two boundary conditions hold exactly.
//! Everything is deterministic (fixed order, no shared accumulators).

use super::{least_aligned_axis, Frame};
use crate::geometry::{Aabb, SegmentHit, SegmentIndex, SurfaceQuery};
use glam::{DMat3, DQuat, DVec3, DVec4};
use rayon::prelude::*;

/// cos(45 degrees): the 45-135 degree rule of Section 5.
pub(super) const COS_45: f64 = std::f64::consts::FRAC_1_SQRT_2;

/// Most nodes of the finest smoothing grid: the frame varies on the scale of
/// the part's features, not of the cells, so this need not follow d.
const MAX_NODES: f64 = 120_000.0;
/// Iteration cap per level.
const MAX_ITERATIONS: usize = 300;
/// A level has converged when no frame turned more than this (radians).
const TOLERANCE: f64 = 0.05 * std::f64::consts::PI / 180.0;
/// A node that, with its neighbours, turned less than this in an
/// iteration is settled and skipped until a neighbour turns more
/// (radians; 1/20 of [`TOLERANCE`]).
const SETTLED: f64 = TOLERANCE / 20.0;

/// The paper's zeroth-order frame at `x` (Section 5, rules 1 and 2).
pub(super) fn zeroth_order(surface: &SurfaceQuery, edges: &SegmentIndex, x: DVec3) -> Frame {
    let u = surface.normal(&surface.closest(x));
    frame_from_edge(u, qualifying_edge(edges, x, u))
}

/// Rule 2's edge: the feature-edge point closest to `x` whose tangent makes
/// 45 to 135 degrees with `u`.
pub(super) fn qualifying_edge(edges: &SegmentIndex, x: DVec3, u: DVec3) -> Option<SegmentHit> {
    edges.nearest_where(x, |t| t.dot(u).abs() < COS_45)
}

/// The zeroth-order frame from its normal `u` and rule 2's edge: v is the
/// edge tangent projected orthogonally to u, or without an edge the first
/// world axis (z, x, y) at 45 to 135 degrees to u, projected likewise.
pub(super) fn frame_from_edge(u: DVec3, hit: Option<SegmentHit>) -> Frame {
    let v = match hit {
        Some(h) => u.cross(h.tangent).cross(u),
        None => [DVec3::Z, DVec3::X, DVec3::Y].into_iter().find(|a| a.dot(u).abs() < COS_45).unwrap_or_else(|| least_aligned_axis(u)),
    };
    Frame::from_uv(u, v)
}

/// What a grid node's frame may do while smoothing.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Constraint {
    /// Outside the domain and away from the surface: not part of the field.
    Inactive,
    /// Near the surface: one axis on this normal.
    Normal(DVec3),
    /// Inside: anything.
    Free,
}

/// A smoothed frame field on a regular grid.
#[derive(Clone, Debug)]
pub struct FrameGrid {
    origin: DVec3,
    spacing: f64,
    dims: [usize; 3],
    active: Vec<bool>,
    /// Unit quaternions: a frame averages as a 4-vector (see [`align`]).
    frames: Vec<DQuat>,
    /// Jacobi iterations run, per level, coarsest first.
    pub iterations: Vec<usize>,
}

impl FrameGrid {
    /// Builds the smoothed field for a surface and its feature edges.
    ///
    /// `samples` are surface points with weights (e.g. triangle centroids
    /// and areas): the cube-average of their boundary frames is the start of
    /// the coarsest level, so the interior begins aligned with the part's
    /// dominant directions rather than with the zeroth-order polar zones
    /// (whose winding would otherwise survive the smoothing as a local
    /// minimum).
    pub fn build(surface: &SurfaceQuery, edges: &SegmentIndex, samples: &[(DVec3, f64)]) -> FrameGrid {
        let dominant = dominant_frame(surface, edges, samples);
        let bbox = surface.bbox();
        let ext = bbox.extent().max(DVec3::splat(1e-9 * bbox.diagonal().max(1e-300)));
        let fine = (ext.x * ext.y * ext.z / MAX_NODES).cbrt().max(bbox.diagonal() / 400.0);
        // Levels: the finest at `fine`, each coarser one twice the spacing,
        // down to about 8 nodes on the longest side.
        let mut spacings = vec![fine];
        while ext.max_element() / spacings[spacings.len() - 1] > 16.0 {
            let h = spacings[spacings.len() - 1] * 2.0;
            spacings.push(h);
        }
        let mut previous: Option<(FrameGrid, Vec<Side>)> = None;
        let mut iterations = Vec::new();
        for &h in spacings.iter().rev() {
            let coarser = previous.as_ref().map(|(grid, side)| Coarser { grid, side });
            let mut level = Level::new(surface, bbox, h, coarser.as_ref(), dominant);
            iterations.push(level.smooth());
            previous = Some(level.into_grid(iterations.clone()));
        }
        previous.expect("at least one level").0
    }

    fn node(&self, x: usize, y: usize, z: usize) -> usize {
        x + self.dims[0] * (y + self.dims[1] * z)
    }

    /// The grid spacing of the finest level.
    pub fn spacing(&self) -> f64 {
        self.spacing
    }

    /// The interpolated frame at `p` (matched to the nearest active node),
    /// or `None` where no surrounding node is active.
    pub fn at(&self, p: DVec3) -> Option<DMat3> {
        self.at_quat(p).map(DMat3::from_quat)
    }

    /// [`Self::at`] as a unit quaternion: the trilinear weights applied to
    /// the corner frames aligned to the heaviest active corner's.
    fn at_quat(&self, p: DVec3) -> Option<DQuat> {
        let max = DVec3::new((self.dims[0] - 1) as f64, (self.dims[1] - 1) as f64, (self.dims[2] - 1) as f64);
        let c = ((p - self.origin) / self.spacing).clamp(DVec3::ZERO, max);
        let base = c.floor().min((max - DVec3::ONE).max(DVec3::ZERO));
        let f = c - base;
        let (x0, y0, z0) = (base.x as usize, base.y as usize, base.z as usize);
        let mut corners = [(0usize, 0.0f64); 8];
        for (k, slot) in corners.iter_mut().enumerate() {
            let (dx, dy, dz) = (k & 1, (k >> 1) & 1, (k >> 2) & 1);
            let xi = (x0 + dx).min(self.dims[0] - 1);
            let yi = (y0 + dy).min(self.dims[1] - 1);
            let zi = (z0 + dz).min(self.dims[2] - 1);
            let wx = if dx == 1 { f.x } else { 1.0 - f.x };
            let wy = if dy == 1 { f.y } else { 1.0 - f.y };
            let wz = if dz == 1 { f.z } else { 1.0 - f.z };
            *slot = (self.node(xi, yi, zi), wx * wy * wz);
        }
        let reference = corners
            .iter()
            .filter(|(i, _)| self.active[*i])
            .fold(None, |best: Option<(usize, f64)>, &(i, w)| match best {
                Some((_, bw)) if bw >= w => best,
                _ => Some((i, w)),
            })?
            .0;
        let r = self.frames[reference];
        let mut sum = DVec4::ZERO;
        for &(i, w) in &corners {
            if self.active[i] && w > 0.0 {
                sum += DVec4::from(align(r, self.frames[i])) * w;
            }
        }
        Some(mean(sum, r))
    }
}

/// One level being smoothed.
struct Level {
    origin: DVec3,
    spacing: f64,
    dims: [usize; 3],
    constraint: Vec<Constraint>,
    frames: Vec<DQuat>,
    /// Per node, a lower bound on the distance to the surface (exact where
    /// the node was queried) and whether it is inside: what lets the next
    /// level skip the query of a node far from the surface.
    side: Vec<Side>,
}

/// A movable node's part of one Jacobi iteration: its movable neighbours
/// (positions in the compact array of movable nodes) and the normal it is
/// held to, if any.
struct Stencil {
    neighbours: [u32; 6],
    count: u8,
    normal: Option<DVec3>,
}

impl Stencil {
    /// The movable neighbours, in summation order.
    fn neighbours(&self) -> &[u32] {
        &self.neighbours[..self.count as usize]
    }
}

/// A grid node's distance bound and side of the surface.
#[derive(Clone, Copy, Debug)]
struct Side {
    distance: f64,
    inside: bool,
}

/// The coarser level a level starts from: its field and its nodes' sides.
struct Coarser<'a> {
    grid: &'a FrameGrid,
    side: &'a [Side],
}

impl Coarser<'_> {
    /// The side of `p` where a coarse node proves it: a coarse node c at
    /// least D from the surface, and |p - c| < D - `band`, put p on c's side
    /// (the segment from c to p is within D of c, so it meets no surface)
    /// and more than `band` from the surface (the distance is 1-Lipschitz),
    /// with D - |p - c| as p's bound: the largest such bound of the eight
    /// corners of the coarse cell around p (the nearest corner's alone
    /// left twice as many nodes to query as lie within `band`).
    fn side_of(&self, p: DVec3, band: f64) -> Option<Side> {
        let g = self.grid;
        let c = ((p - g.origin) / g.spacing).floor();
        let clamp = |v: f64, n: usize| (v.max(0.0) as usize).min(n - 1);
        let mut best: Option<Side> = None;
        for k in 0..8 {
            let x = clamp(c.x + (k & 1) as f64, g.dims[0]);
            let y = clamp(c.y + ((k >> 1) & 1) as f64, g.dims[1]);
            let z = clamp(c.z + ((k >> 2) & 1) as f64, g.dims[2]);
            let at = g.origin + DVec3::new(x as f64, y as f64, z as f64) * g.spacing;
            let s = self.side[g.node(x, y, z)];
            let distance = s.distance - p.distance(at);
            if distance > band && best.is_none_or(|b| distance > b.distance) {
                best = Some(Side { distance, inside: s.inside });
            }
        }
        best
    }
}

impl Level {
    fn new(surface: &SurfaceQuery, bbox: Aabb, h: f64, coarser: Option<&Coarser>, dominant: DQuat) -> Level {
        let bounds = bbox.expanded(h);
        let ext = bounds.extent();
        let dims = [(ext.x / h).ceil() as usize + 1, (ext.y / h).ceil() as usize + 1, (ext.z / h).ceil() as usize + 1];
        let origin = bounds.min;
        let total = dims[0] * dims[1] * dims[2];
        let nodes: Vec<(Constraint, DQuat, Side)> = (0..total)
            .into_par_iter()
            .map(|i| {
                let x = i % dims[0];
                let y = (i / dims[0]) % dims[1];
                let z = i / (dims[0] * dims[1]);
                let p = origin + DVec3::new(x as f64, y as f64, z as f64) * h;
                // Far from the surface the coarser level tells the side;
                // elsewhere one closest-point query serves the constraint
                // and the inside test. Either way the same constraint.
                let (c, side) = match coarser.and_then(|g| g.side_of(p, h)) {
                    Some(side) => (if side.inside { Constraint::Free } else { Constraint::Inactive }, side),
                    None => {
                        let sp = surface.closest(p);
                        let inside = surface.is_inside_from(p, &sp);
                        let c = if sp.distance <= h {
                            Constraint::Normal(surface.normal(&sp))
                        } else if inside {
                            Constraint::Free
                        } else {
                            Constraint::Inactive
                        };
                        (c, Side { distance: sp.distance, inside })
                    }
                };
                let start = match (c, coarser) {
                    // Never read: neither the smoothing nor a query uses
                    // an inactive node's frame.
                    (Constraint::Inactive, _) => DQuat::IDENTITY,
                    (_, Some(g)) => g.grid.at_quat(p).unwrap_or(dominant),
                    (_, None) => dominant,
                };
                let start = match c {
                    Constraint::Normal(n) => snap_quat(start, n),
                    _ => start,
                };
                (c, start, side)
            })
            .collect();
        let mut level = Level {
            origin,
            spacing: h,
            dims,
            constraint: Vec::with_capacity(total),
            frames: Vec::with_capacity(total),
            side: Vec::with_capacity(total),
        };
        for (c, f, s) in nodes {
            level.constraint.push(c);
            level.frames.push(f);
            level.side.push(s);
        }
        level
    }

    /// Jacobi iterations to convergence or the cap; returns the count.
    /// Only the movable nodes are visited, held compactly with their
    /// stencils (see [`Stencil`]); the convergence test compares the cosine
    /// form of each turn (`turn_cos`) with cos(TOLERANCE), as acos is
    /// decreasing.
    ///
    /// After the first iteration only the active nodes are updated: those
    /// that turned more than [`SETTLED`] in the last one and their
    /// neighbours. A node whose own turn and whose neighbours' turns were
    /// all below it keeps its frame until a neighbour turns more; most of a
    /// level settles in a few iterations while the turns near the
    /// constrained band die out slowly (on the mechanical part's finest
    /// level 17 % of the nodes still turn more than 0.005 degrees an
    /// iteration; benches/RESULTS.md).
    fn smooth(&mut self) -> usize {
        let (movable, stencils) = self.stencils();
        let mut frames: Vec<DQuat> = movable.iter().map(|&i| self.frames[i as usize]).collect();
        let cos_tolerance = TOLERANCE.cos();
        let cos_settled = SETTLED.cos();
        let mut active: Vec<u32> = (0..movable.len() as u32).collect();
        let mut mark = vec![false; movable.len()];
        let mut updated: Vec<(DQuat, f64)> = Vec::with_capacity(movable.len());
        let mut iterations = MAX_ITERATIONS;
        for it in 0..MAX_ITERATIONS {
            let current = &frames;
            active
                .par_iter()
                .map(|&k| {
                    let s = &stencils[k as usize];
                    let r = current[k as usize];
                    let mut sum = DVec4::from(r);
                    for &j in s.neighbours() {
                        sum += DVec4::from(align(r, current[j as usize]));
                    }
                    let mut m = mean(sum, r);
                    if let Some(n) = s.normal {
                        m = snap_quat(m, n);
                    }
                    (m, turn_cos(r, m))
                })
                .collect_into_vec(&mut updated);
            let mut least = 1.0f64;
            for (&k, &(m, c)) in active.iter().zip(&updated) {
                frames[k as usize] = m;
                least = least.min(c);
                if c < cos_settled {
                    let s = &stencils[k as usize];
                    mark[k as usize] = true;
                    for &j in s.neighbours() {
                        mark[j as usize] = true;
                    }
                }
            }
            if least > cos_tolerance {
                iterations = it + 1;
                break;
            }
            // The next active set, in index order.
            active.clear();
            for (k, m) in mark.iter_mut().enumerate() {
                if std::mem::take(m) {
                    active.push(k as u32);
                }
            }
        }
        for (&i, f) in movable.iter().zip(frames) {
            self.frames[i as usize] = f;
        }
        iterations
    }

    /// The movable nodes in index order, and for each its stencil: the
    /// positions (in that order) of its movable neighbours along -x, +x,
    /// -y, +y, -z, +z, the order in which the average sums them.
    fn stencils(&self) -> (Vec<u32>, Vec<Stencil>) {
        let dims = self.dims;
        let strides = [1isize, dims[0] as isize, (dims[0] * dims[1]) as isize];
        let movable: Vec<u32> = (0..self.frames.len() as u32).filter(|&i| self.constraint[i as usize] != Constraint::Inactive).collect();
        // Compact position of each node (u32::MAX for an inactive one).
        let mut position = vec![u32::MAX; self.frames.len()];
        for (k, &i) in movable.iter().enumerate() {
            position[i as usize] = k as u32;
        }
        let stencils = movable
            .par_iter()
            .map(|&i| {
                let i = i as usize;
                let coords = [i % dims[0], (i / dims[0]) % dims[1], i / (dims[0] * dims[1])];
                let mut s = Stencil { neighbours: [0; 6], count: 0, normal: None };
                for axis in 0..3 {
                    for dir in [-1isize, 1] {
                        let c2 = coords[axis] as isize + dir;
                        if c2 < 0 || c2 >= dims[axis] as isize {
                            continue;
                        }
                        let k = position[(i as isize + dir * strides[axis]) as usize];
                        if k != u32::MAX {
                            s.neighbours[s.count as usize] = k;
                            s.count += 1;
                        }
                    }
                }
                if let Constraint::Normal(n) = self.constraint[i] {
                    s.normal = Some(n);
                }
                s
            })
            .collect();
        (movable, stencils)
    }

    fn into_grid(self, iterations: Vec<usize>) -> (FrameGrid, Vec<Side>) {
        let grid = FrameGrid {
            origin: self.origin,
            spacing: self.spacing,
            dims: self.dims,
            active: self.constraint.iter().map(|c| *c != Constraint::Inactive).collect(),
            frames: self.frames,
            iterations,
        };
        (grid, self.side)
    }
}

/// The weighted cube-average of the boundary frames at `samples`: start
/// from the heaviest sample's frame, then repeatedly average the samples'
/// frames matched to the current estimate (sequential sums: deterministic).
fn dominant_frame(surface: &SurfaceQuery, edges: &SegmentIndex, samples: &[(DVec3, f64)]) -> DQuat {
    let frames: Vec<(DQuat, f64)> =
        samples.par_iter().map(|&(p, w)| (DQuat::from_mat3(&zeroth_order(surface, edges, p).rotation()), w)).collect();
    let Some(start) = frames.iter().fold(None, |best: Option<&(DQuat, f64)>, f| match best {
        Some(b) if b.1 >= f.1 => best,
        _ => Some(f),
    }) else {
        return DQuat::IDENTITY;
    };
    let mut r = start.0;
    for _ in 0..20 {
        let mut sum = DVec4::ZERO;
        for (f, w) in &frames {
            sum += DVec4::from(align(r, *f)) * *w;
        }
        let next = mean(sum, r);
        // A turn below 1e-7 rad: 1 - cos(turn / 2) < turn^2 / 8.
        let done = 1.0 - r.dot(next).abs() < 1.25e-15;
        r = next;
        if done {
            break;
        }
    }
    r
}

/// The 24 rotations of a cube onto itself, as unit quaternions (w, x, y, z)
/// up to sign, fall in three kinds: the identity and the half turns about
/// the axes (one component 1), the third turns about the body diagonals
/// (all four components 1/2), and the quarter turns about the axes and half
/// turns about the face diagonals (two components 1/sqrt 2). Of these,
/// the one t maximising |rel . t| has the largest component for the first
/// kind, the signs of all four for the second, the two largest for the
/// third; returned signed so that rel . t >= 0.
fn closest_symmetry(rel: DQuat) -> DQuat {
    let c = [rel.w, rel.x, rel.y, rel.z];
    let a = c.map(f64::abs);
    let sign = |k: usize| if c[k] < 0.0 { -1.0 } else { 1.0 };
    // The two largest components, the first index winning ties.
    let (mut k1, mut k2) = (0usize, 1usize);
    if a[1] > a[0] {
        (k1, k2) = (1, 0);
    }
    for k in 2..4 {
        if a[k] > a[k1] {
            (k1, k2) = (k, k1);
        } else if a[k] > a[k2] {
            k2 = k;
        }
    }
    let one = a[k1];
    let four = 0.5 * (a[0] + a[1] + a[2] + a[3]);
    let two = (a[k1] + a[k2]) * std::f64::consts::FRAC_1_SQRT_2;
    let mut t = [0.0f64; 4];
    if one >= four && one >= two {
        t[k1] = sign(k1);
    } else if four >= two {
        for (k, tk) in t.iter_mut().enumerate() {
            *tk = 0.5 * sign(k);
        }
    } else {
        t[k1] = sign(k1) * std::f64::consts::FRAC_1_SQRT_2;
        t[k2] = sign(k2) * std::f64::consts::FRAC_1_SQRT_2;
    }
    DQuat::from_xyzw(t[1], t[2], t[3], t[0])
}

/// `q` turned to the closest of its 24 cube-equivalent rotations to `r`
/// (a cell is a cube: order and sign of the axes do not matter), signed to
/// lie in `r`'s hemisphere, so that aligned frames average as 4-vectors:
/// q conj(t) with t the symmetry closest to conj(r) q.
pub(super) fn align(r: DQuat, q: DQuat) -> DQuat {
    // The relative turn's real part is r . q. Above cos 22.5 degrees (a
    // turn under 45 degrees) the identity is the closest symmetry:
    // |w| > (|w| + max(|x|, |y|, |z|)) / sqrt 2 and > (|w| + |x| + |y| + |z|) / 2
    // there. So q, signed, is what the search returns (neighbouring frames
    // nearly always take this path).
    let d = r.dot(q);
    if d.abs() > 0.9239 {
        return if d < 0.0 { -q } else { q };
    }
    q * closest_symmetry(r.conjugate() * q).conjugate()
}

/// The rotation a weighted sum of aligned unit quaternions stands for
/// (their normalised sum, the average that minimises the summed squared
/// chordal distances); `fallback` where the sum vanishes.
fn mean(sum: DVec4, fallback: DQuat) -> DQuat {
    let len = sum.length();
    if len.is_nan() || len < 1e-12 {
        return fallback;
    }
    DQuat::from_vec4(sum / len)
}

/// `q` turned by the smallest rotation that puts its axis most aligned
/// with `n` on `n`.
fn snap_quat(q: DQuat, n: DVec3) -> DQuat {
    (arc_to_normal(&DMat3::from_quat(q), n) * q).normalize()
}

/// Cosine of the angle of the rotation taking `a` to `b`: 2 (a . b)^2 - 1.
fn turn_cos(a: DQuat, b: DQuat) -> f64 {
    let d = a.dot(b);
    (2.0 * d * d - 1.0).clamp(-1.0, 1.0)
}

/// `m` turned (by `amount` of the smallest rotation) so that its axis most
/// aligned with `n` lies on `n`.
pub(super) fn snap_to_normal(m: &DMat3, n: DVec3, amount: f64) -> DMat3 {
    let q = DQuat::IDENTITY.slerp(arc_to_normal(m, n), amount.clamp(0.0, 1.0));
    DMat3::from_quat(q) * *m
}

/// The smallest rotation that puts the axis of `m` most aligned with `n`
/// (signed to match it) on `n`: what both snaps turn by.
fn arc_to_normal(m: &DMat3, n: DVec3) -> DQuat {
    let cols = [m.x_axis, m.y_axis, m.z_axis];
    let k = (0..3).max_by(|&a, &b| cols[a].dot(n).abs().total_cmp(&cols[b].dot(n).abs())).unwrap_or(0);
    let from = cols[k] * cols[k].dot(n).signum();
    DQuat::from_rotation_arc(from, n)
}

/// `m` turned about `n` (one of its axes) so that its in-plane axis most
/// aligned with the tangent `t` lies on `t` projected, by `amount`.
pub(super) fn snap_about(m: &DMat3, n: DVec3, t: DVec3, amount: f64) -> DMat3 {
    let t = t - n * n.dot(t);
    if t.length_squared() < 1e-20 {
        return *m;
    }
    let t = t.normalize();
    let cols = [m.x_axis, m.y_axis, m.z_axis];
    let k = (0..3).filter(|&a| cols[a].dot(n).abs() < COS_45).max_by(|&a, &b| cols[a].dot(t).abs().total_cmp(&cols[b].dot(t).abs()));
    let Some(k) = k else { return *m };
    let a = cols[k] - n * n.dot(cols[k]);
    if a.length_squared() < 1e-20 {
        return *m;
    }
    let from = a.normalize() * cols[k].dot(t).signum();
    let q = DQuat::IDENTITY.slerp(DQuat::from_rotation_arc(from, t), amount.clamp(0.0, 1.0));
    DMat3::from_quat(q) * *m
}

/// A frame whose u is the column of `m` most aligned with `n` (signed to
/// match it), v and w the other two in right-handed order.
pub(super) fn frame_with_u_along(m: &DMat3, n: DVec3) -> Frame {
    let cols = [m.x_axis, m.y_axis, m.z_axis];
    let k = (0..3).max_by(|&a, &b| cols[a].dot(n).abs().total_cmp(&cols[b].dot(n).abs())).unwrap_or(0);
    let s = if cols[k].dot(n) < 0.0 { -1.0 } else { 1.0 };
    let u = cols[k] * s;
    let v = cols[(k + 1) % 3] * s;
    Frame::from_uv(u, v)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rot(axis: DVec3, deg: f64) -> DMat3 {
        DMat3::from_quat(DQuat::from_axis_angle(axis.normalize(), deg.to_radians()))
    }

    fn angle(a: DQuat, b: DQuat) -> f64 {
        2.0 * a.dot(b).abs().min(1.0).acos()
    }

    #[test]
    fn align_finds_the_cube_equivalent() {
        let r = rot(DVec3::new(1.0, 2.0, 3.0), 17.0);
        // q = r times a cube symmetry, slightly perturbed.
        let sym = DMat3::from_cols(DVec3::Y, -DVec3::X, DVec3::Z) * DMat3::from_cols(DVec3::X, DVec3::Z, -DVec3::Y);
        let q = rot(DVec3::Z, 3.0) * r * sym;
        let (rq, qq) = (DQuat::from_mat3(&r), DQuat::from_mat3(&q));
        let a = align(rq, qq);
        assert!(angle(rq, a) < 3.0001f64.to_radians());
        assert!(rq.dot(a) > 0.0, "in r's hemisphere");
        // The same frame up to the cube's symmetry: the columns of a are
        // those of q, permuted and signed.
        let am = DMat3::from_quat(a);
        for col in [am.x_axis, am.y_axis, am.z_axis] {
            let best = [q.x_axis, q.y_axis, q.z_axis].iter().map(|c| c.dot(col).abs()).fold(0.0, f64::max);
            assert!((best - 1.0).abs() < 1e-12);
        }
    }

    #[test]
    fn align_matches_a_search_of_all_24_cube_rotations() {
        // Brute force: every signed permutation of determinant +1.
        let best_of_24 = |r: &DMat3, q: &DMat3| {
            let qc = [q.x_axis, q.y_axis, q.z_axis];
            let perms = [[0, 1, 2], [1, 2, 0], [2, 0, 1], [0, 2, 1], [2, 1, 0], [1, 0, 2]];
            let mut best = (f64::NEG_INFINITY, *q);
            for p in perms {
                for s in 0..8 {
                    let sign = |k: usize| if s >> k & 1 == 1 { -1.0 } else { 1.0 };
                    let m = DMat3::from_cols(qc[p[0]] * sign(0), qc[p[1]] * sign(1), qc[p[2]] * sign(2));
                    if m.determinant() > 0.0 {
                        let t = r.transpose() * m;
                        let tr = t.x_axis.x + t.y_axis.y + t.z_axis.z;
                        if tr > best.0 {
                            best = (tr, m);
                        }
                    }
                }
            }
            best.1
        };
        // Small turns and large ones, about assorted axes, and turns on
        // either side of the identity's 45-degree fast path.
        for k in 0..400 {
            let a = DVec3::new((k as f64 * 0.37).sin(), (k as f64 * 0.91).cos(), 0.3 + (k as f64 * 1.3).sin());
            let r = rot(DVec3::new(1.0, -0.4, 0.7 + k as f64 * 0.01), k as f64 * 1.7);
            let turn = if k < 300 { (k as f64 * 7.3) % 180.0 } else { 44.0 + (k - 300) as f64 * 0.02 };
            let q = rot(a, turn) * r;
            let got = DMat3::from_quat(align(DQuat::from_mat3(&r), DQuat::from_mat3(&q)));
            let want = best_of_24(&r, &q);
            let d = got - want;
            let off = d.x_axis.length() + d.y_axis.length() + d.z_axis.length();
            assert!(off < 1e-9, "turn {k}: {got:?} against {want:?}");
        }
    }

    #[test]
    fn the_mean_of_equal_frames_is_that_frame() {
        let r = DQuat::from_mat3(&rot(DVec3::new(-1.0, 0.5, 2.0), 33.0));
        let m = mean(DVec4::from(r) * 7.0, DQuat::IDENTITY);
        assert!((DVec4::from(m) - DVec4::from(r)).length() < 1e-12);
        // Two frames a small turn apart average half way.
        let s = DQuat::from_axis_angle(DVec3::Z, 0.02) * r;
        let m = mean(DVec4::from(r) + DVec4::from(align(r, s)), DQuat::IDENTITY);
        assert!((angle(r, m) - 0.01).abs() < 1e-9);
    }

    #[test]
    fn snapping_a_quaternion_puts_an_axis_on_the_normal() {
        let q = DQuat::from_mat3(&rot(DVec3::new(1.0, 1.0, 0.3), 20.0));
        let n = DVec3::new(0.1, 0.2, 1.0).normalize();
        let m = DMat3::from_quat(snap_quat(q, n));
        let best = [m.x_axis, m.y_axis, m.z_axis].iter().map(|c| c.dot(n).abs()).fold(0.0, f64::max);
        assert!((best - 1.0).abs() < 1e-12);
    }

    #[test]
    fn snapping_puts_an_axis_on_the_normal_and_tangent() {
        let m = rot(DVec3::new(1.0, 1.0, 0.3), 20.0);
        let n = DVec3::new(0.1, 0.2, 1.0).normalize();
        let s = snap_to_normal(&m, n, 1.0);
        let best = [s.x_axis, s.y_axis, s.z_axis].iter().map(|c| c.dot(n).abs()).fold(0.0, f64::max);
        assert!((best - 1.0).abs() < 1e-12);
        let t = n.cross(DVec3::X).normalize();
        let s2 = snap_about(&s, n, t, 1.0);
        let best_t = [s2.x_axis, s2.y_axis, s2.z_axis].iter().map(|c| c.dot(t).abs()).fold(0.0, f64::max);
        let best_n = [s2.x_axis, s2.y_axis, s2.z_axis].iter().map(|c| c.dot(n).abs()).fold(0.0, f64::max);
        assert!((best_t - 1.0).abs() < 1e-12 && (best_n - 1.0).abs() < 1e-12);
    }
}
