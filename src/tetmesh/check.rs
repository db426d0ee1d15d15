//! Exact validity checks of a tet mesh: every tet positively oriented
//! (exact orient3d), every interior face shared by exactly two tets, every
//! boundary triangle a face of exactly one tet and no other face open, and
//! the tet volumes summing to the volume the boundary triangulation encloses.

use super::predicates::orient3d;
use super::spatial::FastMap;
use super::{face_of, TetMesh};
use glam::DVec3;
use serde::Serialize;

/// What [`validate`] found.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Validation {
    pub tets: usize,
    /// Tets with orient3d <= 0.
    pub non_positive: usize,
    /// Faces shared by two tets.
    pub interior_faces: usize,
    /// Faces used by more than two tets, or twice with the same orientation.
    pub bad_faces: usize,
    /// Boundary triangles that are not a face of exactly one tet.
    pub missing_boundary: usize,
    /// Faces of one tet that are not boundary triangles (holes).
    pub open_faces: usize,
    /// Sum of the tet volumes.
    pub volume: f64,
    /// Volume enclosed by the boundary triangulation.
    pub enclosed: f64,
    /// |volume - enclosed| / enclosed.
    pub volume_error: f64,
    /// The first problem found, in words.
    pub first_problem: Option<String>,
}

impl Validation {
    /// True when the mesh passes every check (volume to 1e-9 relative).
    pub fn ok(&self) -> bool {
        self.non_positive == 0 && self.bad_faces == 0 && self.missing_boundary == 0 && self.open_faces == 0 && self.volume_error < 1e-9
    }

    /// One line.
    pub fn summary(&self) -> String {
        format!(
            "{} tets, {} non-positive, {} bad faces, {} boundary triangles missing, {} open faces, volume error {:.2e}{}",
            self.tets,
            self.non_positive,
            self.bad_faces,
            self.missing_boundary,
            self.open_faces,
            self.volume_error,
            self.first_problem.as_ref().map(|p| format!("; first: {p}")).unwrap_or_default()
        )
    }
}

fn sorted(mut f: [u32; 3]) -> [u32; 3] {
    f.sort_unstable();
    f
}

/// Parity of the rotation taking `f` to its sorted order (true = even).
fn even(f: [u32; 3]) -> bool {
    let inversions = (f[0] > f[1]) as u32 + (f[0] > f[2]) as u32 + (f[1] > f[2]) as u32;
    inversions % 2 == 0
}

/// Validates `mesh` exactly.
pub fn validate(mesh: &TetMesh) -> Validation {
    let mut v = Validation { tets: mesh.tets.len(), ..Validation::default() };
    let note = |v: &mut Validation, s: String| {
        if v.first_problem.is_none() {
            v.first_problem = Some(s);
        }
    };
    // Volumes relative to a nearby origin, for accuracy.
    let origin = mesh.nodes.first().copied().unwrap_or(DVec3::ZERO);
    let x = |i: u32| mesh.nodes[i as usize] - origin;
    let mut faces: FastMap<[u32; 3], (u32, u32)> = FastMap::with_capacity_and_hasher(mesh.tets.len() * 2, Default::default());
    for (t, tet) in mesh.tets.iter().enumerate() {
        let p = tet.map(|i| mesh.nodes[i as usize]);
        if orient3d(p[0], p[1], p[2], p[3]) <= 0 {
            v.non_positive += 1;
            note(&mut v, format!("tet {t} {tet:?} is not positively oriented"));
        }
        let q = tet.map(x);
        v.volume += (q[0] - q[3]).dot((q[1] - q[3]).cross(q[2] - q[3])) / 6.0;
        for k in 0..4 {
            let f = face_of(*tet, k);
            let e = faces.entry(sorted(f)).or_insert((0, 0));
            // Count outward uses by parity: a shared face is seen once each way.
            if even(f) {
                e.0 += 1;
            } else {
                e.1 += 1;
            }
        }
    }
    let mut boundary: FastMap<[u32; 3], bool> = FastMap::with_capacity_and_hasher(mesh.boundary.len(), Default::default());
    for b in &mesh.boundary {
        boundary.insert(sorted(b.nodes), even(b.nodes));
        let q = b.nodes.map(x);
        v.enclosed += q[0].dot(q[1].cross(q[2])) / 6.0;
    }
    for (k, &(pos, neg)) in &faces {
        match (pos, neg) {
            (1, 1) => v.interior_faces += 1,
            (1, 0) | (0, 1) => match boundary.get(k) {
                // The tet's outward face must be the boundary triangle as
                // oriented (outward too).
                Some(&ev) if ev == (pos == 1) => {}
                Some(_) => {
                    v.missing_boundary += 1;
                    note(&mut v, format!("boundary triangle {k:?} is covered from outside"));
                }
                None => {
                    v.open_faces += 1;
                    note(&mut v, format!("face {k:?} belongs to one tet but is not on the boundary"));
                }
            },
            _ => {
                v.bad_faces += 1;
                note(&mut v, format!("face {k:?} is used {pos} + {neg} times"));
            }
        }
    }
    for k in boundary.keys() {
        if !faces.contains_key(k) {
            v.missing_boundary += 1;
            note(&mut v, format!("boundary triangle {k:?} is not a tet face"));
        }
    }
    v.volume_error = if v.enclosed != 0.0 { (v.volume - v.enclosed).abs() / v.enclosed.abs() } else { (v.volume - v.enclosed).abs() };
    v
}

/// Whether triangles form a closed, consistently oriented 2-manifold: every
/// directed edge used once and its reverse used once.
pub fn boundary_is_closed(triangles: &[[u32; 3]]) -> Result<(), String> {
    let mut edges: FastMap<(u32, u32), u32> = FastMap::with_capacity_and_hasher(triangles.len() * 3, Default::default());
    for t in triangles {
        for k in 0..3 {
            *edges.entry((t[k], t[(k + 1) % 3])).or_insert(0) += 1;
        }
    }
    let mut problems: Vec<String> = Vec::new();
    let mut keys: Vec<_> = edges.iter().collect();
    keys.sort_unstable();
    for (&(a, b), &n) in keys {
        let back = edges.get(&(b, a)).copied().unwrap_or(0);
        if n != 1 || back != 1 {
            problems.push(format!("edge {a}->{b} used {n} times, {b}->{a} {back} times"));
            if problems.len() >= 3 {
                break;
            }
        }
    }
    if problems.is_empty() {
        Ok(())
    } else {
        Err(problems.join("; "))
    }
}
