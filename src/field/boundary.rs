//! The boundary-aligned directionality of paper Section 5.
//!
//! The paper's two boundary conditions: on a surface one principal vector is
//! the surface normal, on a feature edge one is the edge tangent. Its
//! zeroth-order rule fills the rest of the domain:
//! (1) u(x) is the unit normal at the surface point closest to x (the
//! patch-wise smooth normal, so curved patches give a continuous u);
//! (2) among the feature-edge points whose tangent t makes more than 45 and
//! less than 135 degrees with u, take the closest to x; v is t projected
//! orthogonally to u, t_v = (u x t) x u, normalised; (3) w = u x v.
//!
//! Where no feature edge qualifies (a sphere, a torus, or a part whose only
//! edges are parallel to u) the same 45-135 degree rule is applied to the
//! world axes in the fixed order z, x, y: v is the first of them making more
//! than 45 degrees with u, projected orthogonally to u (one always qualifies,
//! since some component of a unit vector is at most 1/sqrt(3)). A fixed
//! order keeps v continuous wherever the same axis qualifies: on a sphere v
//! follows the meridians away from the poles, on a torus about z it runs
//! around the tube, so the frames line up with the surface's own directions.
//!
//! [`BoundaryDirection::new`] keeps both boundary conditions but interpolates
//! the interior with a smooth cube-frame field ([`super::smooth`]; the paper
//! leaves the interpolation open and reports zeroth order as sufficient);
//! [`BoundaryDirection::zeroth_order`] is the paper's rule as written.

use super::smooth::{self, FrameGrid};
use super::Frame;
use crate::geometry::{Geometry, SegmentIndex, SurfaceQuery};
use glam::DVec3;
use std::sync::Arc;

/// Samples the boundary-aligned frame; owns its query structures.
#[derive(Clone, Debug)]
pub struct BoundaryDirection {
    surface: Arc<SurfaceQuery>,
    edges: SegmentIndex,
    smooth: Option<FrameGrid>,
}

impl BoundaryDirection {
    /// The boundary-aligned field with a smooth interior (the default).
    pub fn new(geometry: &Geometry) -> Self {
        let surface = geometry.shared_query().clone();
        let edges = geometry.segment_index();
        // Triangle centroids weighted by area, at most about 20 000 of them.
        let tris = &geometry.surface.triangles;
        let stride = tris.len().div_ceil(20_000).max(1);
        let samples: Vec<(DVec3, f64)> = (0..tris.len())
            .step_by(stride)
            .map(|t| {
                let [a, b, c] = geometry.surface.corners(t as u32);
                ((a + b + c) / 3.0, 0.5 * (b - a).cross(c - a).length())
            })
            .collect();
        let smooth = Some(FrameGrid::build(&surface, &edges, &samples));
        Self { surface, edges, smooth }
    }

    /// The paper's zeroth-order rule everywhere.
    pub fn zeroth_order(geometry: &Geometry) -> Self {
        Self { surface: geometry.shared_query().clone(), edges: geometry.segment_index(), smooth: None }
    }

    /// The smoothing grid, if this field has one.
    pub fn frame_grid(&self) -> Option<&FrameGrid> {
        self.smooth.as_ref()
    }

    /// The frame at `x` (inside the domain or on its surface).
    ///
    /// One closest-surface-point query always; the feature-edge query
    /// (rule 2) only where its result is used: for the literal rule, or
    /// within one grid spacing of the surface for the smoothed field (deep
    /// inside, the smoothed frame needs only the closest normal).
    pub fn at(&self, x: DVec3) -> Frame {
        self.at_near(x, f64::INFINITY)
    }

    /// [`Self::at`] for a point known to be within `bound` of the surface
    /// (a cell on it, a step off it): the closest-point search starts with
    /// that radius ([`SurfaceQuery::closest_near`]); the same frame.
    pub fn at_near(&self, x: DVec3, bound: f64) -> Frame {
        let sp = self.surface.closest_near(x, bound);
        let n = self.surface.normal(&sp);
        let literal = || smooth::frame_from_edge(n, smooth::qualifying_edge(&self.edges, x, n));
        let Some(grid) = &self.smooth else {
            return literal();
        };
        let Some(mut m) = grid.at(x) else {
            return literal();
        };
        let h = grid.spacing();
        if sp.distance < h {
            m = smooth::snap_to_normal(&m, n, 1.0 - sp.distance / h);
            if let Some(hit) = smooth::qualifying_edge(&self.edges, x, n) {
                if hit.distance < h {
                    m = smooth::snap_about(&m, n, hit.tangent, 1.0 - hit.distance / h);
                }
            }
        }
        smooth::frame_with_u_along(&m, n)
    }
}
