//! Fast queries on a validated surface: closest point, smooth normal, signed
//! distance and inside/outside, through a BVH over the triangles.
//!
//! The inside test signs the distance with the angle-weighted pseudonormal of
//! the closest feature (face, edge or vertex) of the closest triangle, which is
//! exact for closed 2-manifolds (Baerentzen and Aanaes 2005), and costs one
//! closest-point query.

use super::bvh::Bvh;
use super::features::{FeatureSegment, Features};
use super::primitives::{closest_on_segment, closest_on_triangle, TriRegion};
use super::surface::Surface;
use super::Aabb;
use glam::DVec3;

/// A closest point on the surface.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SurfacePoint {
    /// The point on the surface.
    pub point: DVec3,
    /// Triangle it lies on.
    pub triangle: u32,
    /// Barycentric coordinates in that triangle.
    pub bary: DVec3,
    /// Face, edge or vertex of the triangle.
    pub region: TriRegion,
    /// Distance from the query point.
    pub distance: f64,
}

/// Closest-point, normal and inside/outside queries on a surface.
///
/// Owns copies of the data it needs, so later stages can hold it without
/// borrowing the surface.
#[derive(Clone, Debug)]
pub struct SurfaceQuery {
    vertices: Vec<DVec3>,
    triangles: Vec<[u32; 3]>,
    patch_of: Vec<u32>,
    face_normals: Vec<DVec3>,
    /// Per triangle, the pseudonormal of each local edge (sum of the two face normals).
    edge_pseudo: Vec<[DVec3; 3]>,
    /// Per vertex, the angle-weighted pseudonormal.
    vertex_pseudo: Vec<DVec3>,
    /// Smooth per-corner normals within patches.
    corner_normals: Vec<DVec3>,
    /// Per triangle, whether each local edge is a feature edge.
    feature_edge: Vec<[bool; 3]>,
    /// Per vertex, whether it lies on a feature edge.
    feature_vertex: Vec<bool>,
    bvh: Bvh,
    bbox: Aabb,
}

impl SurfaceQuery {
    /// Builds the query structure.
    pub fn new(surface: &Surface, features: &Features) -> Self {
        let nt = surface.triangles.len();
        let face_normals: Vec<DVec3> = (0..nt as u32).map(|t| surface.face_normal(t)).collect();
        let edge_pseudo = (0..nt)
            .map(|t| {
                let mut out = [DVec3::ZERO; 3];
                for (k, slot) in out.iter_mut().enumerate() {
                    let e = surface.edges[surface.tri_edges[t][k] as usize];
                    *slot = face_normals[e.tris[0] as usize] + face_normals[e.tris[1] as usize];
                }
                out
            })
            .collect();
        let mut vertex_pseudo = vec![DVec3::ZERO; surface.vertices.len()];
        for (t, (tri, n)) in surface.triangles.iter().zip(&face_normals).enumerate() {
            for (k, &v) in tri.iter().enumerate() {
                vertex_pseudo[v as usize] += *n * surface.corner_angle(t as u32, k);
            }
        }
        let feature_edge: Vec<[bool; 3]> = surface.tri_edges.iter().map(|te| te.map(|e| features.is_feature[e as usize])).collect();
        let mut feature_vertex = vec![false; surface.vertices.len()];
        for (e, edge) in surface.edges.iter().enumerate() {
            if features.is_feature[e] {
                feature_vertex[edge.v[0] as usize] = true;
                feature_vertex[edge.v[1] as usize] = true;
            }
        }
        let boxes: Vec<Aabb> = (0..nt as u32).map(|t| Aabb::from_points(surface.corners(t))).collect();
        Self {
            vertices: surface.vertices.clone(),
            triangles: surface.triangles.clone(),
            patch_of: features.patch_of.clone(),
            face_normals,
            edge_pseudo,
            vertex_pseudo,
            corner_normals: features.corner_normals.clone(),
            feature_edge,
            feature_vertex,
            bvh: Bvh::build(&boxes),
            bbox: surface.bbox(),
        }
    }

    /// Bounding box of the surface.
    pub fn bbox(&self) -> Aabb {
        self.bbox
    }

    fn corners(&self, t: u32) -> [DVec3; 3] {
        let [a, b, c] = self.triangles[t as usize];
        [self.vertices[a as usize], self.vertices[b as usize], self.vertices[c as usize]]
    }

    /// The closest point of the surface to `p`.
    pub fn closest(&self, p: DVec3) -> SurfacePoint {
        self.closest_where(p, None)
    }

    /// The closest point to `p` on one patch.
    pub fn closest_in_patch(&self, p: DVec3, patch: u32) -> SurfacePoint {
        self.closest_where(p, Some(patch))
    }

    /// [`Self::closest_in_patch`] for a point known to be within `bound` of
    /// the patch (e.g. a point moved by `bound` from its last projection):
    /// the search starts with that radius, so it skips the boxes beyond it
    /// from the first step. The same point as without the bound (the boxes
    /// skipped hold no triangle as close as the closest; the bound is
    /// widened past rounding), and an unbounded search where none is
    /// within it.
    pub fn closest_in_patch_near(&self, p: DVec3, patch: u32, bound: f64) -> SurfacePoint {
        self.closest_from(p, Some(patch), bound)
    }

    /// [`Self::closest`] for a point known to be within `bound` of the
    /// surface (see [`Self::closest_in_patch_near`]; an infinite bound is
    /// the unbounded search).
    pub fn closest_near(&self, p: DVec3, bound: f64) -> SurfacePoint {
        self.closest_from(p, None, bound)
    }

    fn closest_where(&self, p: DVec3, patch: Option<u32>) -> SurfacePoint {
        self.closest_from(p, patch, f64::INFINITY)
    }

    /// The closest point to `p` on the surface (or one patch), the search
    /// started with radius `bound` (widened past rounding), again without
    /// it where nothing lies within.
    fn closest_from(&self, p: DVec3, patch: Option<u32>, bound: f64) -> SurfacePoint {
        let r = bound * (1.0 + 1e-6) + 1e-9 * self.bbox.diagonal();
        self.closest_within(p, patch, r * r)
            .or_else(|| self.closest_within(p, patch, f64::INFINITY))
            .expect("a validated surface, and each of its patches, has triangles")
    }

    /// The closest point on the surface (or one patch) to `p` among those
    /// closer than sqrt(`max_dist2`).
    fn closest_within(&self, p: DVec3, patch: Option<u32>, max_dist2: f64) -> Option<SurfacePoint> {
        let hit = self.bvh.nearest(p, max_dist2, |t| {
            if patch.is_some_and(|id| self.patch_of[t as usize] != id) {
                return None;
            }
            let [a, b, c] = self.corners(t);
            let r = closest_on_triangle(p, a, b, c);
            Some((r.point.distance_squared(p), r))
        })?;
        Some(SurfacePoint {
            point: hit.data.point,
            triangle: hit.prim,
            bary: hit.data.bary,
            region: hit.data.region,
            distance: hit.dist2.sqrt(),
        })
    }

    /// True when a surface point lies on a feature edge or feature vertex,
    /// i.e. on the boundary of its patch.
    pub fn on_feature(&self, sp: &SurfacePoint) -> bool {
        let t = sp.triangle as usize;
        match sp.region {
            TriRegion::Face => false,
            TriRegion::Edge(k) => self.feature_edge[t][k as usize],
            TriRegion::Vertex(k) => self.feature_vertex[self.triangles[t][k as usize] as usize],
        }
    }

    /// Patch id of the triangle a surface point lies on.
    pub fn patch(&self, sp: &SurfacePoint) -> u32 {
        self.patch_of[sp.triangle as usize]
    }

    /// Flat unit normal of a triangle (outward).
    pub fn face_normal(&self, t: u32) -> DVec3 {
        self.face_normals[t as usize]
    }

    /// Smooth outward unit normal at a surface point: the barycentric blend of
    /// the patch-wise corner normals, so it is exact on planar patches and
    /// continuous on curved ones.
    pub fn normal(&self, sp: &SurfacePoint) -> DVec3 {
        let t = sp.triangle as usize;
        let n = self.corner_normals[3 * t] * sp.bary.x
            + self.corner_normals[3 * t + 1] * sp.bary.y
            + self.corner_normals[3 * t + 2] * sp.bary.z;
        let n = n.normalize_or_zero();
        if n == DVec3::ZERO {
            self.face_normals[t]
        } else {
            n
        }
    }

    fn pseudonormal(&self, sp: &SurfacePoint) -> DVec3 {
        let t = sp.triangle as usize;
        match sp.region {
            TriRegion::Face => self.face_normals[t],
            TriRegion::Edge(k) => self.edge_pseudo[t][k as usize],
            TriRegion::Vertex(k) => self.vertex_pseudo[self.triangles[t][k as usize] as usize],
        }
    }

    /// The closest surface point and whether `p` is strictly inside the domain.
    pub fn project(&self, p: DVec3) -> (SurfacePoint, bool) {
        let sp = self.closest(p);
        let inside = self.is_inside_from(p, &sp);
        (sp, inside)
    }

    /// Whether `p` is strictly inside the domain, given `sp`, its closest
    /// surface point (the angle-weighted pseudonormal test).
    pub fn is_inside_from(&self, p: DVec3, sp: &SurfacePoint) -> bool {
        sp.distance > 0.0 && (p - sp.point).dot(self.pseudonormal(sp)) < 0.0
    }

    /// Whether the ball of radius `r` about `p` lies outside the domain:
    /// `p` outside and farther than `r` from the surface (the ball then
    /// meets no surface, so it is all on `p`'s side). Gives that distance.
    pub fn ball_is_outside(&self, p: DVec3, r: f64) -> Option<f64> {
        let sp = self.closest(p);
        (sp.distance > r && !self.is_inside_from(p, &sp)).then_some(sp.distance)
    }

    /// Signed distance: negative inside the domain, positive outside.
    pub fn signed_distance(&self, p: DVec3) -> f64 {
        let (sp, inside) = self.project(p);
        if inside {
            -sp.distance
        } else {
            sp.distance
        }
    }

    /// True when `p` is strictly inside the domain.
    pub fn is_inside(&self, p: DVec3) -> bool {
        self.project(p).1
    }
}

/// Nearest-segment queries over the feature edges, with a per-query filter
/// (used by the boundary directionality rule to pick the closest edge whose
/// tangent makes 45-135 degrees with the normal).
#[derive(Clone, Debug, Default)]
pub struct SegmentIndex {
    segments: Vec<FeatureSegment>,
    bvh: Bvh,
}

/// Result of a nearest-segment query.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SegmentHit {
    /// Index of the segment.
    pub segment: u32,
    /// Closest point on it.
    pub point: DVec3,
    /// Its unit tangent.
    pub tangent: DVec3,
    /// Distance from the query point.
    pub distance: f64,
}

impl SegmentIndex {
    /// Indexes the segments.
    pub fn new(segments: Vec<FeatureSegment>) -> Self {
        let boxes: Vec<Aabb> = segments.iter().map(|s| Aabb::from_points([s.a, s.b])).collect();
        Self { bvh: Bvh::build(&boxes), segments }
    }

    /// The closest segment to `p` whose unit tangent passes `accept`.
    pub fn nearest_where(&self, p: DVec3, accept: impl Fn(DVec3) -> bool) -> Option<SegmentHit> {
        self.bvh
            .nearest(p, f64::INFINITY, |i| {
                let s = &self.segments[i as usize];
                let t = s.tangent();
                if !accept(t) {
                    return None;
                }
                let (q, _) = closest_on_segment(p, s.a, s.b);
                Some((q.distance_squared(p), (q, t)))
            })
            .map(|n| SegmentHit { segment: n.prim, point: n.data.0, tangent: n.data.1, distance: n.dist2.sqrt() })
    }
}
