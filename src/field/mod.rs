//! Field stage (paper Section 5): the desired directionality and edge length
//! as a matrix field M(x) = R(x) S(x), R = (u v w) orthonormal, S = d I.
//!
//! A [`Field`] is a plain value: it owns what it needs to be sampled (for the
//! boundary-aligned rule, copies of the surface query structures) and can be
//! sampled from any thread. [`FieldGrid`] is the same field sampled on a
//! regular background grid, the form the GPU kernels read.

mod boundary;
mod grid;
mod smooth;
mod spec;

pub use boundary::BoundaryDirection;
pub use grid::{FieldGrid, GridNode, LazyFieldGrid};
pub use smooth::FrameGrid;
pub use spec::{DirectionSpec, SizeSpec, SpecError};

use crate::geometry::Geometry;
use glam::{DMat3, DVec3};
use std::sync::Arc;

/// An orthonormal, right-handed frame: the principal vectors u, v, w.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Frame {
    pub u: DVec3,
    pub v: DVec3,
    pub w: DVec3,
}

impl Frame {
    /// The world axes.
    pub const IDENTITY: Frame = Frame { u: DVec3::X, v: DVec3::Y, w: DVec3::Z };

    /// The frame whose first vector is `u` and whose second is `v` made
    /// orthogonal to `u` (Gram-Schmidt); `w = u x v`. Falls back to a
    /// world-axis choice for `v` when `v` is (nearly) parallel to `u`.
    pub fn from_uv(u: DVec3, v: DVec3) -> Frame {
        let u = u.normalize();
        let mut v = v - u * u.dot(v);
        if v.length_squared() < 1e-20 {
            v = least_aligned_axis(u);
            v -= u * u.dot(v);
        }
        let v = v.normalize();
        Frame { u, v, w: u.cross(v) }
    }

    /// The rotation R = (u v w) (columns).
    pub fn rotation(&self) -> DMat3 {
        DMat3::from_cols(self.u, self.v, self.w)
    }

    /// Largest angle, in degrees, between a principal vector of `self` and
    /// the closest of +-u, +-v, +-w of `other`: 0 when the two frames give
    /// the same cube orientation (cube symmetry ignores order and sign).
    pub fn cube_angle_deg(&self, other: &Frame) -> f64 {
        let axes = [other.u, other.v, other.w];
        [self.u, self.v, self.w]
            .iter()
            .map(|a| {
                let best = axes.iter().map(|b| a.dot(*b).abs()).fold(0.0, f64::max);
                best.clamp(-1.0, 1.0).acos().to_degrees()
            })
            .fold(0.0, f64::max)
    }
}

/// The world axis least aligned with `u`, a deterministic fallback tangent.
pub(crate) fn least_aligned_axis(u: DVec3) -> DVec3 {
    let a = u.abs();
    if a.x <= a.y && a.x <= a.z {
        DVec3::X
    } else if a.y <= a.z {
        DVec3::Y
    } else {
        DVec3::Z
    }
}

/// The value of M at one point: a frame and an edge length.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Metric {
    pub frame: Frame,
    /// Desired edge length d.
    pub size: f64,
}

impl Metric {
    /// M = R S (Section 5).
    pub fn matrix(&self) -> DMat3 {
        self.frame.rotation() * self.size
    }

    /// p' = M^-1 (p - x): maps the ideal hexahedron centred at `x` onto the
    /// unit cube [-0.5, 0.5]^3 (Section 5, Figure 6). R is orthonormal, so
    /// M^-1 = R^T / d.
    pub fn to_unit_cube(&self, x: DVec3, p: DVec3) -> DVec3 {
        self.frame.rotation().transpose() * (p - x) / self.size
    }
}

/// The directionality R(x).
#[derive(Clone, Debug)]
pub enum Direction {
    /// One frame everywhere, given by the user.
    Global(Frame),
    /// Hexes aligned with a cylindrical feature (paper Figure 19): u radial
    /// from the axis, v circumferential, w along the axis.
    Cylindrical {
        /// A point on the axis.
        point: DVec3,
        /// Unit axis direction.
        axis: DVec3,
    },
    /// Boundary-aligned (Section 5): smooth interior or the paper's
    /// zeroth-order rule, as the [`BoundaryDirection`] was built.
    Boundary(Arc<BoundaryDirection>),
}

/// The desired edge length d(x).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Size {
    /// The same everywhere.
    Uniform(f64),
    /// Linear between two points along the line through them, constant
    /// beyond them (paper Figure 20: the bottom of the cylinder half the edge
    /// length of its top).
    Graded { from: DVec3, from_size: f64, to: DVec3, to_size: f64 },
}

impl Size {
    /// d at `x`.
    pub fn at(&self, x: DVec3) -> f64 {
        match *self {
            Size::Uniform(d) => d,
            Size::Graded { from, from_size, to, to_size } => {
                let axis = to - from;
                let t = ((x - from).dot(axis) / axis.length_squared()).clamp(0.0, 1.0);
                from_size + (to_size - from_size) * t
            }
        }
    }

    /// Smallest d anywhere.
    pub fn min(&self) -> f64 {
        match *self {
            Size::Uniform(d) => d,
            Size::Graded { from_size, to_size, .. } => from_size.min(to_size),
        }
    }

    /// Largest d anywhere.
    pub fn max(&self) -> f64 {
        match *self {
            Size::Uniform(d) => d,
            Size::Graded { from_size, to_size, .. } => from_size.max(to_size),
        }
    }
}

impl Direction {
    /// R at `x`.
    pub fn at(&self, x: DVec3) -> Frame {
        self.at_near(x, f64::INFINITY)
    }

    /// R at `x`, known to be within `bound` of the part's surface (what a
    /// boundary-aligned field's closest-point search may start from; the
    /// same R).
    pub fn at_near(&self, x: DVec3, bound: f64) -> Frame {
        match self {
            Direction::Global(f) => *f,
            Direction::Cylindrical { point, axis } => {
                let rel = x - *point;
                let radial = rel - *axis * axis.dot(rel);
                if radial.length_squared() < 1e-24 {
                    // On the axis the radial direction is undefined: any
                    // frame with w along the axis.
                    let u = least_aligned_axis(*axis);
                    let f = Frame::from_uv(*axis, u);
                    return Frame { u: f.v, v: f.w, w: f.u };
                }
                let u = radial.normalize();
                let v = axis.cross(u);
                Frame { u, v, w: u.cross(v) }
            }
            Direction::Boundary(b) => b.at_near(x, bound),
        }
    }
}

/// M(x): directionality and size together.
#[derive(Clone, Debug)]
pub struct Field {
    pub direction: Direction,
    pub size: Size,
}

impl Field {
    /// M at `x`.
    pub fn at(&self, x: DVec3) -> Metric {
        Metric { frame: self.direction.at(x), size: self.size.at(x) }
    }

    /// M at `x`, known to be within `bound` of the part's surface
    /// ([`Direction::at_near`]).
    pub fn at_near(&self, x: DVec3, bound: f64) -> Metric {
        Metric { frame: self.direction.at_near(x, bound), size: self.size.at(x) }
    }

    /// Builds a field from user specifications for a part.
    pub fn from_specs(geometry: &Geometry, direction: &DirectionSpec, size: &SizeSpec) -> Field {
        let direction = match *direction {
            DirectionSpec::Boundary => Direction::Boundary(Arc::new(BoundaryDirection::new(geometry))),
            DirectionSpec::BoundaryNearest => Direction::Boundary(Arc::new(BoundaryDirection::zeroth_order(geometry))),
            DirectionSpec::Global { u, v } => Direction::Global(Frame::from_uv(u, v)),
            DirectionSpec::Cylindrical { point, axis } => Direction::Cylindrical { point, axis: axis.normalize() },
        };
        let size = match *size {
            SizeSpec::Uniform(d) => Size::Uniform(d),
            SizeSpec::Auto { nodes } => Size::Uniform(auto_size(geometry, nodes)),
            SizeSpec::Graded { from, from_size, to, to_size } => Size::Graded { from, from_size, to, to_size },
        };
        Field { direction, size }
    }
}

/// Edge length giving about `nodes` nodes in a part: the lattice count of a
/// box, V/d^3 + A/(2 d^2) + L/(4 d), generalised with the part's volume V,
/// surface area A and total feature-curve length L (exact for a box whose
/// sides are multiples of d), solved for d by bisection.
pub fn auto_size(geometry: &Geometry, nodes: u32) -> f64 {
    let v = geometry.surface.volume();
    let target = nodes.max(1) as f64;
    let (mut lo, mut hi) = (1e-9 * v.cbrt().max(1e-300), 10.0 * v.cbrt().max(1e-300));
    for _ in 0..200 {
        let mid = (lo * hi).sqrt();
        if lattice_nodes(geometry, mid) > target {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    (lo * hi).sqrt()
}

/// About how many nodes a lattice of spacing `d` puts in a part (see
/// [`auto_size`]).
pub fn lattice_nodes(geometry: &Geometry, d: f64) -> f64 {
    let v = geometry.surface.volume();
    let a = geometry.surface.area();
    let l: f64 = geometry.features.curves.iter().map(|c| c.length).sum();
    let corners = geometry.features.corners.len() as f64;
    v / d.powi(3) + a / (2.0 * d * d) + l / (4.0 * d) + corners / 8.0
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unit_cube_transform_maps_corners() {
        let f = Frame::from_uv(DVec3::new(1.0, 1.0, 0.0), DVec3::new(-1.0, 1.0, 0.0));
        let m = Metric { frame: f, size: 2.0 };
        let x = DVec3::new(1.0, 2.0, 3.0);
        let corner = x + (f.u + f.v + f.w) * 1.0;
        let p = m.to_unit_cube(x, corner);
        assert!((p - DVec3::splat(0.5)).length() < 1e-12);
        assert!((m.matrix() * p + x - corner).length() < 1e-12);
    }

    #[test]
    fn graded_size_is_linear_and_clamped() {
        let s = Size::Graded { from: DVec3::new(0.0, 0.0, 5.5), from_size: 0.5, to: DVec3::new(0.0, 0.0, 16.0), to_size: 1.0 };
        assert_eq!(s.at(DVec3::new(3.0, 1.0, 5.5)), 0.5);
        assert_eq!(s.at(DVec3::new(0.0, 0.0, 16.0)), 1.0);
        assert_eq!(s.at(DVec3::new(0.0, 0.0, 0.0)), 0.5);
        assert_eq!(s.at(DVec3::new(0.0, 0.0, 20.0)), 1.0);
        assert!((s.at(DVec3::new(0.0, 0.0, 10.75)) - 0.75).abs() < 1e-12);
    }

    #[test]
    fn cylindrical_frame_is_radial() {
        let d = Direction::Cylindrical { point: DVec3::ZERO, axis: DVec3::Z };
        let f = d.at(DVec3::new(0.0, 3.0, 7.0));
        assert!((f.u - DVec3::Y).length() < 1e-12);
        assert!((f.w - DVec3::Z).length() < 1e-12);
        let on_axis = d.at(DVec3::new(0.0, 0.0, 1.0));
        assert!((on_axis.w - DVec3::Z).length() < 1e-12);
    }
}
