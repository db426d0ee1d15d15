//! Feature extraction (paper Sections 5-6): feature edges by dihedral angle,
//! corners, feature curves between corners (closed curves without corners kept
//! as loops), and surface patches bounded by the curves.
//!
//! Packing places cells on corners first, then along curves, then on patches,
//! so these are the skeleton of the whole mesh.

use super::surface::{Surface, UnionFind};
use glam::DVec3;
use std::collections::HashMap;

/// Options of feature detection.
#[derive(Clone, Copy, Debug)]
pub struct FeatureOptions {
    /// An edge is a feature edge when the normals of its two triangles differ
    /// by more than this angle, in degrees.
    pub feature_angle_deg: f64,
    /// A vertex on exactly two feature edges is still a corner when the curve
    /// turns there by more than this angle, in degrees (a kink in a crease).
    pub corner_turn_deg: f64,
}

impl Default for FeatureOptions {
    fn default() -> Self {
        Self { feature_angle_deg: 30.0, corner_turn_deg: 60.0 }
    }
}

/// A chain of feature edges between two corners, or a closed loop.
#[derive(Clone, Debug, PartialEq)]
pub struct FeatureCurve {
    /// Vertex ids along the curve. For an open curve the first and last are
    /// corners; for a closed curve the first vertex is not repeated at the end.
    pub vertices: Vec<u32>,
    /// Surface edge ids along the curve, `edges[i]` joins `vertices[i]` and
    /// `vertices[i + 1]` (cyclically for a closed curve).
    pub edges: Vec<u32>,
    /// True for a loop without corners (a circle).
    pub closed: bool,
    /// Arc length.
    pub length: f64,
    /// Patch ids on the two sides (equal when the crease ends inside a patch).
    pub patches: [u32; 2],
}

/// A connected region of triangles bounded by feature curves.
#[derive(Clone, Debug, PartialEq)]
pub struct Patch {
    /// Triangle ids, ascending.
    pub triangles: Vec<u32>,
    /// Area.
    pub area: f64,
}

/// Features of a surface.
#[derive(Clone, Debug)]
pub struct Features {
    /// Options used.
    pub options: FeatureOptions,
    /// Per surface edge: is it a feature edge.
    pub is_feature: Vec<bool>,
    /// Corner vertex ids, ascending.
    pub corners: Vec<u32>,
    /// Feature curves: open ones first (from corners in ascending order), then
    /// closed loops.
    pub curves: Vec<FeatureCurve>,
    /// Per feature edge (by surface edge id): the curve it belongs to.
    pub curve_of_edge: HashMap<u32, u32>,
    /// Surface patches, ordered by their first triangle.
    pub patches: Vec<Patch>,
    /// Patch id of each triangle.
    pub patch_of: Vec<u32>,
    /// Smooth unit normal at each triangle corner (`3 * t + k`): the
    /// angle-weighted average of the face normals around the vertex within the
    /// same patch-side fan, so normals never blend across a feature edge.
    pub corner_normals: Vec<DVec3>,
}

impl Features {
    /// Detects features on a validated surface.
    pub fn detect(surface: &Surface, options: FeatureOptions) -> Self {
        let cos_limit = options.feature_angle_deg.to_radians().cos();
        let normals: Vec<DVec3> = (0..surface.triangles.len() as u32).map(|t| surface.face_normal(t)).collect();
        let is_feature: Vec<bool> =
            surface.edges.iter().map(|e| normals[e.tris[0] as usize].dot(normals[e.tris[1] as usize]) < cos_limit).collect();

        // Feature edges at each vertex.
        let mut at_vertex: Vec<Vec<u32>> = vec![Vec::new(); surface.vertices.len()];
        for (e, edge) in surface.edges.iter().enumerate() {
            if is_feature[e] {
                at_vertex[edge.v[0] as usize].push(e as u32);
                at_vertex[edge.v[1] as usize].push(e as u32);
            }
        }
        let other = |e: u32, v: u32| {
            let ends = surface.edges[e as usize].v;
            if ends[0] == v {
                ends[1]
            } else {
                ends[0]
            }
        };
        let cos_turn = options.corner_turn_deg.to_radians().cos();
        let is_corner: Vec<bool> = (0..surface.vertices.len())
            .map(|v| match at_vertex[v].len() {
                0 => false,
                2 => {
                    let p = surface.vertices[v];
                    let a = surface.vertices[other(at_vertex[v][0], v as u32) as usize];
                    let b = surface.vertices[other(at_vertex[v][1], v as u32) as usize];
                    let d_in = (p - a).normalize_or_zero();
                    let d_out = (b - p).normalize_or_zero();
                    d_in.dot(d_out) < cos_turn
                }
                _ => true,
            })
            .collect();
        let corners: Vec<u32> = (0..surface.vertices.len() as u32).filter(|&v| is_corner[v as usize]).collect();

        // Patches: triangles joined across non-feature edges.
        let mut uf = UnionFind::new(surface.triangles.len());
        for (e, edge) in surface.edges.iter().enumerate() {
            if !is_feature[e] {
                uf.union(edge.tris[0], edge.tris[1]);
            }
        }
        let mut patch_id: HashMap<u32, u32> = HashMap::new();
        let mut patches: Vec<Patch> = Vec::new();
        let mut patch_of = vec![0u32; surface.triangles.len()];
        for t in 0..surface.triangles.len() as u32 {
            let root = uf.find(t);
            let id = *patch_id.entry(root).or_insert_with(|| {
                patches.push(Patch { triangles: Vec::new(), area: 0.0 });
                patches.len() as u32 - 1
            });
            patch_of[t as usize] = id;
            let [a, b, c] = surface.corners(t);
            let p = &mut patches[id as usize];
            p.triangles.push(t);
            p.area += 0.5 * (b - a).cross(c - a).length();
        }

        // Curves: walk from corners, then the remaining loops.
        let mut visited = vec![false; surface.edges.len()];
        let mut curves = Vec::new();
        let walk = |start_v: u32, start_e: u32, visited: &mut Vec<bool>| -> FeatureCurve {
            let mut vertices = vec![start_v];
            let mut edges = Vec::new();
            let (mut v, mut e) = (start_v, start_e);
            loop {
                visited[e as usize] = true;
                edges.push(e);
                let next_v = other(e, v);
                if next_v == start_v && !is_corner[start_v as usize] {
                    break; // a loop without corners is back at its start
                }
                vertices.push(next_v);
                if is_corner[next_v as usize] {
                    break;
                }
                let next_e = at_vertex[next_v as usize].iter().copied().find(|&x| x != e);
                match next_e {
                    Some(ne) if !visited[ne as usize] => {
                        v = next_v;
                        e = ne;
                    }
                    _ => break,
                }
            }
            let closed = !is_corner[start_v as usize];
            let mut length = 0.0;
            for &e in &edges {
                let ends = surface.edges[e as usize].v;
                length += surface.vertices[ends[0] as usize].distance(surface.vertices[ends[1] as usize]);
            }
            let tris = surface.edges[edges[0] as usize].tris;
            FeatureCurve { vertices, edges, closed, length, patches: [patch_of[tris[0] as usize], patch_of[tris[1] as usize]] }
        };
        for &c in &corners {
            let mut incident = at_vertex[c as usize].clone();
            incident.sort_unstable();
            for e in incident {
                if !visited[e as usize] {
                    curves.push(walk(c, e, &mut visited));
                }
            }
        }
        for e in 0..surface.edges.len() as u32 {
            if is_feature[e as usize] && !visited[e as usize] {
                let start = surface.edges[e as usize].v[0];
                curves.push(walk(start, e, &mut visited));
            }
        }
        let mut curve_of_edge = HashMap::new();
        for (i, c) in curves.iter().enumerate() {
            for &e in &c.edges {
                curve_of_edge.insert(e, i as u32);
            }
        }

        // Smooth normals per corner fan bounded by feature edges.
        let fans = surface.corner_fans(|e| !is_feature[e as usize]);
        let mut sums: HashMap<u32, DVec3> = HashMap::new();
        for (c, &root) in fans.iter().enumerate() {
            let t = c / 3;
            let angle = surface.corner_angle(t as u32, c % 3);
            *sums.entry(root).or_insert(DVec3::ZERO) += normals[t] * angle;
        }
        let corner_normals = fans
            .iter()
            .enumerate()
            .map(|(c, root)| {
                let n = sums[root].normalize_or_zero();
                if n == DVec3::ZERO {
                    normals[c / 3]
                } else {
                    n
                }
            })
            .collect();

        Features { options, is_feature, corners, curves, curve_of_edge, patches, patch_of, corner_normals }
    }

    /// Number of closed curves (loops without corners).
    pub fn closed_curves(&self) -> usize {
        self.curves.iter().filter(|c| c.closed).count()
    }

    /// Feature edges as segments with their curve id, for nearest-edge queries.
    pub fn segments(&self, surface: &Surface) -> Vec<FeatureSegment> {
        let mut out = Vec::new();
        for (ci, c) in self.curves.iter().enumerate() {
            for &e in &c.edges {
                let ends = surface.edges[e as usize].v;
                out.push(FeatureSegment { a: surface.vertices[ends[0] as usize], b: surface.vertices[ends[1] as usize], curve: ci as u32 });
            }
        }
        out
    }
}

/// One feature edge as a segment.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FeatureSegment {
    pub a: DVec3,
    pub b: DVec3,
    /// The feature curve it belongs to.
    pub curve: u32,
}

impl FeatureSegment {
    /// Unit tangent from `a` to `b`.
    pub fn tangent(&self) -> DVec3 {
        (self.b - self.a).normalize_or_zero()
    }
}
