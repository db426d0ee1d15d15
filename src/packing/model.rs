//! The cell model of paper Section 6, as one specified set of functions that
//! the CPU path, the GPU kernels and the Warp reference all compute.
//!
//! A cell centred at x with frame R = (u v w) and edge length d carries
//! - a main bubble of diameter d at x;
//! - eight sub-bubbles of diameter (sqrt(3) - 1) d at the cell corners
//!   x + R (+-d/2, +-d/2, +-d/2), each touching the main bubble (BCC).
//!
//! Between bubbles A (a main bubble) and B (main or sub) with radii rA, rB:
//! w = |xB - xA| / (rA + rB),
//! f(w) = k (1.25 w^3 - 2.375 w^2 + 1.125) for 0 <= w <= 1.5, else 0,
//! acting on A along (xA - xB) / |xA - xB| (repulsive for w < 1, attractive
//! for 1 < w < 1.5). Sub-bubbles push main bubbles but never each other, and
//! never receive force; a cell's own sub-bubbles are not counted (their
//! pushes cancel by symmetry).
//!
//! Equation of motion: m x'' = F - c x' (Section 6), integrated with
//! semi-implicit Euler: v += dt (F - c v) / m; x += dt v.
//!
//! Scaling choice (the paper leaves k, m, c free): the spring constant of a
//! cell is k d (d its own edge length). Then a displacement of a fixed
//! fraction of d produces an acceleration proportional to d, so every cell
//! has the same natural frequency whatever its size, and one time step suits
//! a graded packing. See [`Dynamics`] for the numbers and their reasons.

use super::lanes::{self, LaneCells};
use crate::field::Frame;
use glam::DVec3;

/// Sub-bubble diameter in units of the cell edge length: sqrt(3) - 1.
pub const SUB_DIAMETER: f64 = 0.732_050_807_568_877_2;

/// Interaction cut-off: no force where w > 1.5.
pub const W_MAX: f64 = 1.5;

/// Centre-to-centre distance, in units of max(dA, dB), beyond which two
/// cells cannot interact: a sub-bubble of B lies sqrt(3)/2 dB from B's
/// centre and reaches 1.5 (dA/2 + SUB_DIAMETER dB/2) beyond it; both are at
/// most (1.5 (1 + SUB_DIAMETER) + sqrt(3)) / 2 = 2.165 max(dA, dB).
pub const REACH: f64 = 2.165_063_509_461_097;

/// The inter-bubble force magnitude f(w)/k (Section 6).
#[inline]
pub fn bubble_force(w: f64) -> f64 {
    if (0.0..=W_MAX).contains(&w) {
        (1.25 * w - 2.375) * w * w + 1.125
    } else {
        0.0
    }
}

/// How the sub-bubble interaction between two cells is applied.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
pub enum ForceModel {
    /// Literally Section 6: A's main bubble is pushed by B's sub-bubbles,
    /// and nothing pushes back on B. Where neighbouring cells have different
    /// orientations (the boundary-aligned field rotates around a cylinder and
    /// switches faces at medial surfaces) the pair force is not reciprocal:
    /// a pair of cells rotated by theta feels a net force ~theta and drifts,
    /// so cells stream through the packing, clump and leave holes.
    Paper,
    /// The same interaction with Newton's third law: the push of B's
    /// sub-bubbles on A, minus the push of A's sub-bubbles on B, halved.
    /// This is identical to [`ForceModel::Paper`] whenever A and B share an
    /// orientation (the corner set is point-symmetric, so the two pushes are
    /// opposite), keeping the paper's lattice equilibrium and stiffness; where
    /// orientations differ it conserves momentum and derives from a pair
    /// potential, so the damped system settles. The default. Between cells
    /// of one frame and size it is computed as the paper's (one push a
    /// pair instead of two: exact, and half the sub-bubble arithmetic of a
    /// global directionality with a uniform size).
    Reciprocal,
    /// Main bubbles only. Used for cells on feature curves, between the
    /// cells of one curve and its end corners, where only the spacing along
    /// the curve matters (main-main equilibrium is exactly d):
    /// with a field not aligned to the curve, the corner cells' sub-bubbles
    /// project onto the curve as a spurious pull that drags curve cells into
    /// the corners (seen with the cylindrical field on the mechanical part;
    /// benches/RESULTS.md, "Design figures").
    MainOnly,
}

impl ForceModel {
    /// True when the pair force on A from B is minus that on B from A, so
    /// one evaluation serves both cells: the reciprocal and main-only forms.
    pub fn antisymmetric(self) -> bool {
        !matches!(self, ForceModel::Paper)
    }
}

/// Force (divided by k) on the main bubble of cell A (centre `xa`, size
/// `da`, frame `fa`) from cell B: B's main bubble plus the sub-bubble term
/// of `model`, computed by the packing's f32 pair kernel
/// ([`lanes`](super::lanes)) for this one pair: the bits the packing gets
/// for it.
pub fn pair_force(model: ForceModel, xa: DVec3, da: f64, fa: &Frame, xb: DVec3, db: f64, fb: &Frame) -> DVec3 {
    let (x, size, frame) = ([xa, xb], [da, db], [*fa, *fb]);
    let cells = LaneCells::new(&x, &size, &frame);
    let mut out = [DVec3::ZERO];
    lanes::row(&cells, model, 0, &[1], &|_, _| true, &mut out);
    out[0]
}

/// Mass, damping and time step of the simulation (units: cell edge length
/// d for distance, the natural period for time).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Dynamics {
    /// Spring constant per unit cell size (force = k d f(w)).
    pub k: f64,
    /// Mass of a cell.
    pub mass: f64,
    /// Damping coefficient c.
    pub damping: f64,
    /// Time step.
    pub dt: f64,
    /// Sub-bubble interaction form.
    pub model: ForceModel,
    /// Largest displacement per step, as a fraction of d. The system is not
    /// conservative (sub-bubbles push without being pushed, and frames jump
    /// where the boundary-aligned field switches faces at medial surfaces),
    /// so energy can be injected locally; the cap keeps such cells from
    /// running away without touching the normal, slower motion.
    pub max_step: f64,
}

impl Default for Dynamics {
    /// k = m = 1. A cell displaced in a fixed cubic lattice is held with a
    /// stiffness of 20.9 k (isotropic; measured in the `stiffness` test: 6
    /// face neighbours contribute |f'(1)| = 1 each, the corner sub-bubbles
    /// of the 26 neighbours the rest); a collective mode is at most twice
    /// that, omega^2 <= 42 k / m. Semi-implicit Euler with damping is the
    /// heavy-ball iteration dx' = (1 - c dt / m) dx + (dt^2 / m) F, stable
    /// for omega^2 dt^2 < 2 (2 - c dt / m). dt = 0.2 and c = 1.25 give
    /// omega^2 dt^2 <= 1.7 against a bound of 3.5, and a momentum of 0.75,
    /// which speeds up the slow long-wavelength modes that a purely
    /// overdamped (gradient) relaxation would take thousands of steps for.
    fn default() -> Self {
        Self { k: 1.0, mass: 1.0, damping: 1.25, dt: 0.2, max_step: 0.1, model: ForceModel::Reciprocal }
    }
}

impl Dynamics {
    /// One semi-implicit Euler step of m x'' = F - c x'. `force` is the sum
    /// of [`pair_force`] terms (already divided by k), `size` the cell's d.
    /// Returns the new (position, velocity).
    #[inline]
    pub fn step(&self, x: DVec3, v: DVec3, force: DVec3, size: f64) -> (DVec3, DVec3) {
        let accel = (force * (self.k * size) - v * self.damping) / self.mass;
        let mut v = v + accel * self.dt;
        let limit = self.max_step * size / self.dt;
        if v.length_squared() > limit * limit {
            v *= limit / v.length();
        }
        (x + v * self.dt, v)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn force_curve_has_the_paper_values() {
        assert_eq!(bubble_force(0.0), 1.125);
        assert!(bubble_force(1.0).abs() < 1e-15);
        assert!(bubble_force(1.5).abs() < 1e-15);
        assert_eq!(bubble_force(1.6), 0.0);
        assert!(bubble_force(1.25) < 0.0);
        assert!(bubble_force(0.5) > 0.0);
    }

    #[test]
    fn a_cubic_lattice_is_in_equilibrium() {
        let f = Frame::IDENTITY;
        let d = 0.7;
        let mut total = DVec3::ZERO;
        let mut n = 0;
        for i in -3..=3 {
            for j in -3..=3 {
                for k in -3..=3 {
                    if (i, j, k) == (0, 0, 0) {
                        continue;
                    }
                    let xb = DVec3::new(i as f64, j as f64, k as f64) * d;
                    let pf = pair_force(ForceModel::Paper, DVec3::ZERO, d, &f, xb, d, &f);
                    let pr = pair_force(ForceModel::Reciprocal, DVec3::ZERO, d, &f, xb, d, &f);
                    assert_eq!(pf, pr);
                    if pf != DVec3::ZERO {
                        n += 1;
                    }
                    total += pf;
                }
            }
        }
        assert!(total.length() < 1e-12, "net force {total}");
        assert!(n >= 12, "the 12 edge neighbours at sqrt(2) d attract");
        // Face neighbours at exactly d exert no main-bubble force.
        let _ = n;
        assert!(bubble_force(d / d).abs() < 1e-15);
    }

    #[test]
    fn a_displaced_cell_is_pulled_back() {
        let f = Frame::IDENTITY;
        let d = 1.0;
        let shift = DVec3::new(0.1, 0.0, 0.0);
        let mut total = DVec3::ZERO;
        for i in -3..=3 {
            for j in -3..=3 {
                for k in -3..=3 {
                    if (i, j, k) != (0, 0, 0) {
                        total += pair_force(ForceModel::Paper, shift, d, &f, DVec3::new(i as f64, j as f64, k as f64), d, &f);
                    }
                }
            }
        }
        assert!(total.x < 0.0 && total.y.abs() < 1e-12 && total.z.abs() < 1e-12, "{total}");
    }

    #[test]
    fn reach_bounds_every_interaction() {
        // Just beyond the reach nothing interacts, for any orientation.
        let f = Frame::from_uv(DVec3::new(1.0, 1.0, 1.0), DVec3::new(-1.0, 1.0, 0.0));
        for dir in [DVec3::X, DVec3::new(1.0, 1.0, 1.0).normalize(), DVec3::new(0.3, -0.2, 0.9).normalize()] {
            let out = pair_force(ForceModel::Reciprocal, DVec3::ZERO, 1.0, &f, dir * (REACH * 1.001), 1.0, &f);
            assert_eq!(out, DVec3::ZERO);
        }
        let corner = DVec3::new(1.0, 1.0, 1.0).normalize();
        let frame = Frame::IDENTITY;
        // Along a body diagonal the sub-bubble reaches almost exactly REACH.
        assert!(pair_force(ForceModel::Paper, DVec3::ZERO, 1.0, &frame, corner * (REACH * 0.99), 1.0, &frame) != DVec3::ZERO);
    }
}

#[cfg(test)]
mod reciprocity {
    use super::*;

    #[test]
    fn reciprocal_model_conserves_momentum_and_paper_does_not() {
        let fa = Frame::IDENTITY;
        let fb = Frame::from_uv(DVec3::new(1.0, 0.4, 0.0), DVec3::new(-0.4, 1.0, 0.1));
        let (xa, xb) = (DVec3::ZERO, DVec3::new(0.9, 0.2, 0.1));
        let fab = pair_force(ForceModel::Reciprocal, xa, 1.0, &fa, xb, 1.0, &fb);
        let fba = pair_force(ForceModel::Reciprocal, xb, 1.0, &fb, xa, 1.0, &fa);
        assert!((fab + fba).length() < 1e-14);
        let pab = pair_force(ForceModel::Paper, xa, 1.0, &fa, xb, 1.0, &fb);
        let pba = pair_force(ForceModel::Paper, xb, 1.0, &fb, xa, 1.0, &fa);
        assert!((pab + pba).length() > 1e-3, "rotated frames make the paper's pair self-propel");
    }

    /// Between cells of one frame and size the reciprocal pair force takes
    /// the paper's (B's push found once); the halved difference of both
    /// pushes gives the same to rounding, at offsets across the reach.
    #[test]
    fn one_frame_and_size_take_the_single_push() {
        let f = Frame::from_uv(DVec3::new(1.0, 0.4, 0.0), DVec3::new(-0.4, 1.0, 0.1));
        let d = 1.3;
        let mut pushed = 0;
        for k in 0..200 {
            let t = k as f64 * 0.37;
            let rel = DVec3::new(t.cos() * (0.5 + 0.01 * k as f64), t.sin() * 0.9, (t * 1.7).sin() * 1.1) * d;
            let (xa, xb) = (DVec3::new(0.3, -0.2, 0.1), DVec3::new(0.3, -0.2, 0.1) - rel);
            let once = pair_force(ForceModel::Reciprocal, xa, d, &f, xb, d, &f);
            let main_only = pair_force(ForceModel::MainOnly, xa, d, &f, xb, d, &f);
            // Both pushes, halved: the paper's force on A minus that on B.
            let both = (pair_force(ForceModel::Paper, xa, d, &f, xb, d, &f) - pair_force(ForceModel::Paper, xb, d, &f, xa, d, &f)) * 0.5;
            assert!((once - both).length() <= 1e-12 * (1.0 + both.length()), "offset {rel}: {once} against {both}");
            assert_eq!(once, pair_force(ForceModel::Paper, xa, d, &f, xb, d, &f));
            if (once - main_only).length() > 1e-6 {
                pushed += 1;
            }
        }
        assert!(pushed > 50, "{pushed} offsets with a sub-bubble push");
    }
}

#[cfg(test)]
mod stiffness {
    use super::*;

    /// Restoring stiffness of one cell displaced in a fixed lattice, in
    /// units of k (force per unit displacement, both in units of d), and the
    /// bound it puts on the time step.
    #[test]
    fn single_cell_stiffness_bounds_the_time_step() {
        let f = Frame::IDENTITY;
        let mut stiff = [0.0; 3];
        for (axis, dir) in [DVec3::X, DVec3::new(1.0, 1.0, 0.0).normalize(), DVec3::new(1.0, 1.0, 1.0).normalize()].into_iter().enumerate()
        {
            let h = 1e-4;
            let mut total = DVec3::ZERO;
            for i in -3..=3 {
                for j in -3..=3 {
                    for k in -3..=3 {
                        if (i, j, k) != (0, 0, 0) {
                            let xb = DVec3::new(i as f64, j as f64, k as f64);
                            total += pair_force(ForceModel::Reciprocal, dir * h, 1.0, &f, xb, 1.0, &f);
                        }
                    }
                }
            }
            stiff[axis] = -total.dot(dir) / h;
        }
        eprintln!("single-cell stiffness (axis, face diagonal, body diagonal): {stiff:?}");
        let d = Dynamics::default();
        for s in stiff {
            assert!(s > 0.0, "stable lattice");
            // Heavy-ball stability: omega^2 dt^2 < 2 (2 - c dt / m), with the
            // collective stiffest mode at most twice the single-cell one.
            let omega2 = 2.0 * s * d.k / d.mass;
            assert!(omega2 * d.dt * d.dt < 2.0 * (2.0 - d.damping * d.dt / d.mass), "dt too large for stiffness {s}");
        }
    }
}
