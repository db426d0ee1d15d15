//! The boundary-aligned directionality of paper Section 5.
//!
//! (1) u(x) is the unit normal at the surface point closest to x (the
//! patch-wise smooth normal, so curved patches give a continuous u);
//! (2) among the feature-edge points whose tangent t makes more than 45 and
//! less than 135 degrees with u, take the closest to x; v is t projected
//! orthogonally to u, t_v = (u x t) x u, normalised; (3) w = u x v.
//! This is the zeroth-order interpolation the paper found sufficient.
//!
//! Where no feature edge qualifies (a sphere, a torus, or a part whose only
//! edges are parallel to u) the same 45-135 degree rule is applied to the
//! world axes in the fixed order z, x, y: v is the first of them making more
//! than 45 degrees with u, projected orthogonally to u (one always qualifies,
//! since some component of a unit vector is at most 1/sqrt(3)). A fixed
//! order keeps v continuous wherever the same axis qualifies: on a sphere v
//! follows the meridians away from the poles, on a torus about z it runs
//! around the tube, so the frames line up with the surface's own directions.

use super::{least_aligned_axis, Frame};
use crate::geometry::{Geometry, SegmentIndex, SurfaceQuery};
use glam::DVec3;

/// Samples the boundary-aligned frame; owns its query structures.
#[derive(Clone, Debug)]
pub struct BoundaryDirection {
    surface: SurfaceQuery,
    edges: SegmentIndex,
}

/// cos(45 degrees): the tangent must satisfy |t . u| < this.
const COS_45: f64 = std::f64::consts::FRAC_1_SQRT_2;

impl BoundaryDirection {
    /// Builds the rule for a part.
    pub fn new(geometry: &Geometry) -> Self {
        Self {
            surface: geometry.query(),
            edges: geometry.segment_index(),
        }
    }

    /// The frame at `x` (inside the domain or on its surface).
    pub fn at(&self, x: DVec3) -> Frame {
        let sp = self.surface.closest(x);
        let u = self.surface.normal(&sp);
        let hit = self.edges.nearest_where(x, |t| t.dot(u).abs() < COS_45);
        let v = match hit {
            Some(h) => u.cross(h.tangent).cross(u),
            None => [DVec3::Z, DVec3::X, DVec3::Y]
                .into_iter()
                .find(|a| a.dot(u).abs() < COS_45)
                .unwrap_or_else(|| least_aligned_axis(u)),
        };
        Frame::from_uv(u, v)
    }
}
