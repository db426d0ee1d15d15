//! Exact validity checks of a tet mesh: every tet positively oriented
//! (exact orient3d), every interior face shared by exactly two tets, every
//! boundary triangle a face of exactly one tet and no other face open, and
//! the tet volumes summing to the volume the boundary triangulation encloses.

use super::predicates::orient3d;
use super::spatial::FastMap;
use super::{face_of, sorted3 as sorted, TetMesh, NONE};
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

/// Parity of the rotation taking `f` to its sorted order (true = even).
fn even(f: [u32; 3]) -> bool {
    let inversions = (f[0] > f[1]) as u32 + (f[0] > f[2]) as u32 + (f[1] > f[2]) as u32;
    inversions % 2 == 0
}

/// Tets a chunk of [`validate`]'s parallel passes: fixed, so the volume's
/// partial sums, and so its rounding, are the same on any thread count.
const CHUNK: usize = 4096;

/// Validates `mesh` exactly. In parallel: the orientation tests and the
/// volume by fixed chunks; the faces through the mesh's adjacency where it
/// has one ([`linked_faces`]: each face checked against its neighbour, no
/// global pass), else by a census, a sort of every tet face (sorted nodes,
/// orientation parity) rather than a hash map, so at a million nodes it is
/// not a serial pass over 22M faces. An adjacency that does not match the
/// tets (stale after an edit) is itself reported as bad faces: clear
/// `neighbours` to check the tets alone.
pub fn validate(mesh: &TetMesh) -> Validation {
    use rayon::prelude::*;
    let mut v = Validation { tets: mesh.tets.len(), ..Validation::default() };
    // Volumes relative to a nearby origin, for accuracy.
    let origin = mesh.nodes.first().copied().unwrap_or(DVec3::ZERO);
    let x = |i: u32| mesh.nodes[i as usize] - origin;
    let chunks: Vec<(f64, Vec<usize>)> = mesh
        .tets
        .par_chunks(CHUNK)
        .enumerate()
        .map(|(c, tets)| {
            let mut volume = 0.0;
            let mut bad = Vec::new();
            for (i, tet) in tets.iter().enumerate() {
                let p = tet.map(|i| mesh.nodes[i as usize]);
                if orient3d(p[0], p[1], p[2], p[3]) <= 0 {
                    bad.push(c * CHUNK + i);
                }
                let q = tet.map(x);
                volume += (q[0] - q[3]).dot((q[1] - q[3]).cross(q[2] - q[3])) / 6.0;
            }
            (volume, bad)
        })
        .collect();
    for (volume, bad) in chunks {
        v.volume += volume;
        for t in bad {
            v.non_positive += 1;
            note(&mut v, format!("tet {t} {:?} is not positively oriented", mesh.tets[t]));
        }
    }
    for b in &mesh.boundary {
        let q = b.nodes.map(x);
        v.enclosed += q[0].dot(q[1].cross(q[2])) / 6.0;
    }
    if mesh.neighbours.len() == mesh.tets.len() {
        linked_faces(mesh, &mut v);
    } else {
        census_faces(mesh, &mut v);
    }
    v.volume_error = if v.enclosed != 0.0 { (v.volume - v.enclosed).abs() / v.enclosed.abs() } else { (v.volume - v.enclosed).abs() };
    v
}

/// The first problem found, kept.
fn note(v: &mut Validation, s: String) {
    if v.first_problem.is_none() {
        v.first_problem = Some(s);
    }
}

/// The face checks without an adjacency: every face of every tet, by its
/// sorted nodes and whether the tet's (outward) orientation is the sorted
/// order's parity, counted.
fn census_faces(mesh: &TetMesh, v: &mut Validation) {
    let faces = face_census(&mesh.tets, mesh.nodes.len(), rayon::current_num_threads() >= 4);
    let mut boundary: FastMap<[u32; 3], bool> = FastMap::with_capacity_and_hasher(mesh.boundary.len(), Default::default());
    for b in &mesh.boundary {
        boundary.insert(sorted(b.nodes), even(b.nodes));
    }
    for uses in faces.chunk_by(|a, b| a.0 == b.0) {
        let k = uses[0].0;
        // A shared face is seen once each way.
        let pos = uses.iter().filter(|u| u.1).count();
        let neg = uses.len() - pos;
        match (pos, neg) {
            (1, 1) => v.interior_faces += 1,
            (1, 0) | (0, 1) => match boundary.get(&k) {
                // The tet's outward face must be the boundary triangle as
                // oriented (outward too).
                Some(&ev) if ev == (pos == 1) => {}
                Some(_) => {
                    v.missing_boundary += 1;
                    note(v, format!("boundary triangle {k:?} is covered from outside"));
                }
                None => {
                    v.open_faces += 1;
                    note(v, format!("face {k:?} belongs to one tet but is not on the boundary"));
                }
            },
            _ => {
                v.bad_faces += 1;
                note(v, format!("face {k:?} is used {pos} + {neg} times"));
            }
        }
    }
    let mut missing: Vec<[u32; 3]> = boundary.keys().filter(|k| faces.binary_search_by(|(f, _)| f.cmp(k)).is_err()).copied().collect();
    missing.sort_unstable();
    for k in missing {
        v.missing_boundary += 1;
        note(v, format!("boundary triangle {k:?} is not a tet face"));
    }
}

/// What a chunk of [`linked_faces`] found.
#[derive(Default)]
struct LinkedChunk {
    interior: usize,
    /// Words that point to a tet of a smaller index.
    back: usize,
    bad: usize,
    open: usize,
    outside: usize,
    /// The boundary triangles covered, by index.
    covered: Vec<u32>,
    first: Option<String>,
}

/// The face checks through the mesh's adjacency, each face looked at from
/// its own tet and its neighbour alone (no global census): a face with a
/// neighbour must be one of the neighbour's faces, the other way round,
/// whose word points back; a face without one must be a boundary triangle
/// as oriented, and every boundary triangle covered once. With every tet
/// positive this is as strict as the census: the faces without a neighbour
/// are then the boundary of the tets' sum as a chain, so the tets cover
/// each point of the domain once (winding number) and no face can have a
/// third tet. In parallel by fixed chunks, problems reported in tet order.
///
/// A shared face is checked from its tet of smaller index only, and the
/// words pointing to a smaller index are counted: when they are as many
/// as the faces that checked, every one of them is the word back of a
/// checked face (two faces of one tet checked against the same word would
/// be the same face, as no tet repeats a corner: orient3d > 0), so the
/// other side holds too. Only when the counts differ is that side checked
/// word by word, to name the problem.
fn linked_faces(mesh: &TetMesh, v: &mut Validation) {
    use rayon::prelude::*;
    let boundary: FastMap<[u32; 3], (u32, bool)> =
        mesh.boundary.iter().enumerate().map(|(i, b)| (sorted(b.nodes), (i as u32, even(b.nodes)))).collect();
    let (tets, nb) = (&mesh.tets, &mesh.neighbours);
    // Whether face k of tet t is a face of its neighbour u the other way
    // round, u's word for it pointing back to t.
    let linked = |t: usize, k: usize, u: u32| {
        let f = face_of(tets[t], k);
        let (key, ev) = (sorted(f), even(f));
        tets.get(u as usize).is_some_and(|ut| {
            nb[u as usize].iter().position(|&w| w == t as u32).is_some_and(|j| {
                let g = face_of(*ut, j);
                sorted(g) == key && even(g) != ev
            })
        })
    };
    let bad_link = |t: usize, k: usize, u: u32| {
        format!("face {:?} of tet {t} is not a face of its neighbour {u} linked back", sorted(face_of(tets[t], k)))
    };
    let chunks: Vec<LinkedChunk> = tets
        .par_chunks(CHUNK)
        .enumerate()
        .map(|(c, chunk)| {
            let mut r = LinkedChunk::default();
            let note = |r: &mut LinkedChunk, s: String| {
                r.first.get_or_insert(s);
            };
            for (i, tet) in chunk.iter().enumerate() {
                let t = c * CHUNK + i;
                for (k, &u) in nb[t].iter().enumerate() {
                    if u == NONE {
                        let f = face_of(*tet, k);
                        let (key, ev) = (sorted(f), even(f));
                        match boundary.get(&key) {
                            Some(&(b, bev)) if bev == ev => r.covered.push(b),
                            Some(_) => {
                                r.outside += 1;
                                note(&mut r, format!("boundary triangle {key:?} is covered from outside"));
                            }
                            None => {
                                r.open += 1;
                                note(&mut r, format!("face {key:?} belongs to one tet but is not on the boundary"));
                            }
                        }
                    } else if (u as usize) < t {
                        r.back += 1;
                    } else if linked(t, k, u) {
                        r.interior += 1;
                    } else {
                        r.bad += 1;
                        note(&mut r, bad_link(t, k, u));
                    }
                }
            }
            r
        })
        .collect();
    let mut covered = vec![0u32; mesh.boundary.len()];
    let mut back = 0;
    for r in chunks {
        v.interior_faces += r.interior;
        back += r.back;
        v.bad_faces += r.bad;
        v.open_faces += r.open;
        v.missing_boundary += r.outside;
        if let Some(s) = r.first {
            note(v, s);
        }
        for b in r.covered {
            covered[b as usize] += 1;
        }
    }
    if back != v.interior_faces {
        let (bad, first) = nb
            .par_chunks(CHUNK)
            .enumerate()
            .map(|(c, chunk)| {
                let mut bad = 0usize;
                let mut first = None;
                for (i, words) in chunk.iter().enumerate() {
                    let t = c * CHUNK + i;
                    for (k, &u) in words.iter().enumerate() {
                        if u != NONE && (u as usize) < t && !linked(t, k, u) {
                            bad += 1;
                            first.get_or_insert_with(|| bad_link(t, k, u));
                        }
                    }
                }
                (bad, first)
            })
            .reduce(|| (0, None), |a, b| (a.0 + b.0, a.1.or(b.1)));
        v.bad_faces += bad;
        if let Some(s) = first {
            note(v, s);
        }
    }
    for (b, &n) in covered.iter().enumerate() {
        let key = sorted(mesh.boundary[b].nodes);
        if n == 0 {
            v.missing_boundary += 1;
            note(v, format!("boundary triangle {key:?} is not a tet face"));
        } else if n > 1 {
            v.bad_faces += 1;
            note(v, format!("boundary triangle {key:?} is a face of {n} tets"));
        }
    }
}

/// Every face of every tet as (sorted nodes, orientation parity), sorted.
/// On a few threads a counting sort on the smallest node, then each node's
/// few faces sorted in parallel (the order of a full sort, at a fraction of
/// its cost on one core, but its counting passes run on one thread); on
/// many, rayon's parallel sort, which spreads all of it.
fn face_census(tets: &[[u32; 4]], nodes: usize, by_sort: bool) -> Vec<([u32; 3], bool)> {
    use rayon::prelude::*;
    if by_sort {
        let mut faces: Vec<([u32; 3], bool)> =
            tets.par_iter().flat_map_iter(|tet| (0..4).map(move |k| face_of(*tet, k))).map(|f| (sorted(f), even(f))).collect();
        faces.par_sort_unstable();
        return faces;
    }
    let mut start = vec![0u32; nodes + 1];
    for tet in tets {
        for k in 0..4 {
            let f = face_of(*tet, k);
            start[f[0].min(f[1]).min(f[2]) as usize + 1] += 1;
        }
    }
    for v in 0..nodes {
        start[v + 1] += start[v];
    }
    let mut faces = vec![([0u32; 3], false); 4 * tets.len()];
    for tet in tets {
        for k in 0..4 {
            let f = face_of(*tet, k);
            let s = &mut start[f[0].min(f[1]).min(f[2]) as usize];
            faces[*s as usize] = (sorted(f), even(f));
            *s += 1;
        }
    }
    faces.par_chunk_by_mut(|a, b| a.0[0] == b.0[0]).for_each(|run| run.sort_unstable());
    faces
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tetmesh::{lattice::lattice_cube, tetrahedralize, TetOptions};

    #[test]
    fn both_face_censuses_agree() {
        let (g, n) = lattice_cube(6, 0.2);
        let m = tetrahedralize(&g, &n, &TetOptions::default()).unwrap();
        let a = face_census(&m.tets, m.nodes.len(), true);
        assert_eq!(a.len(), 4 * m.tets.len());
        assert!(a == face_census(&m.tets, m.nodes.len(), false));
    }

    /// The counts by a plain hash-map census, one tet at a time (the
    /// straightforward form of [`validate`], as a reference).
    fn counts_by_map(mesh: &TetMesh) -> [usize; 5] {
        let mut faces: FastMap<[u32; 3], (u32, u32)> = FastMap::default();
        let mut non_positive = 0;
        for tet in &mesh.tets {
            let p = tet.map(|i| mesh.nodes[i as usize]);
            non_positive += (orient3d(p[0], p[1], p[2], p[3]) <= 0) as usize;
            for k in 0..4 {
                let f = face_of(*tet, k);
                let e = faces.entry(sorted(f)).or_insert((0, 0));
                if even(f) {
                    e.0 += 1;
                } else {
                    e.1 += 1;
                }
            }
        }
        let boundary: FastMap<[u32; 3], bool> = mesh.boundary.iter().map(|b| (sorted(b.nodes), even(b.nodes))).collect();
        let [mut interior, mut bad, mut missing, mut open] = [0; 4];
        for (k, &(pos, neg)) in &faces {
            match (pos, neg) {
                (1, 1) => interior += 1,
                (1, 0) | (0, 1) => match boundary.get(k) {
                    Some(&ev) if ev == (pos == 1) => {}
                    Some(_) => missing += 1,
                    None => open += 1,
                },
                _ => bad += 1,
            }
        }
        missing += boundary.keys().filter(|k| !faces.contains_key(*k)).count();
        [non_positive, interior, bad, missing, open]
    }

    fn counts(v: &Validation) -> [usize; 5] {
        [v.non_positive, v.interior_faces, v.bad_faces, v.missing_boundary, v.open_faces]
    }

    #[test]
    fn finds_each_kind_of_problem_as_the_plain_census_does() {
        let (g, nodes) = lattice_cube(6, 0.1);
        let mut good = tetrahedralize(&g, &nodes, &TetOptions::default()).unwrap();
        let linked = validate(&good);
        good.neighbours.clear();
        let v = validate(&good);
        assert!(v.ok(), "{}", v.summary());
        assert_eq!(counts(&v), counts_by_map(&good));
        assert_eq!(v, linked, "the census and the adjacency agree on a good mesh");
        assert!(v.volume_error < 1e-12 && v.first_problem.is_none());

        let mut turned = good.clone();
        turned.tets[7].swap(0, 1);
        let v = validate(&turned);
        assert_eq!(counts(&v), counts_by_map(&turned));
        assert_eq!(v.non_positive, 1);
        assert!(v.first_problem.as_deref().unwrap().starts_with("tet 7 "), "{:?}", v.first_problem);
        assert!(!v.ok());

        let mut holed = good.clone();
        holed.tets.remove(0);
        let v = validate(&holed);
        assert_eq!(counts(&v), counts_by_map(&holed));
        assert!(v.open_faces + v.missing_boundary > 0 && v.volume_error > 1e-6 && !v.ok(), "{}", v.summary());

        let mut doubled = good.clone();
        doubled.tets.push(doubled.tets[3]);
        let v = validate(&doubled);
        assert_eq!(counts(&v), counts_by_map(&doubled));
        assert!(v.bad_faces == 4 && !v.ok(), "{}", v.summary());

        let mut unbounded = good.clone();
        unbounded.boundary.truncate(unbounded.boundary.len() - 2);
        let v = validate(&unbounded);
        assert_eq!(counts(&v), counts_by_map(&unbounded));
        assert!(v.open_faces == 2 && !v.ok(), "{}", v.summary());
    }

    /// Through the adjacency: the same edits (adjacency rebuilt from the
    /// edited tets) fail as the census fails them, and so do edits of the
    /// adjacency itself.
    #[test]
    fn the_adjacency_check_finds_each_kind_of_problem() {
        let (g, nodes) = lattice_cube(6, 0.1);
        let good = tetrahedralize(&g, &nodes, &TetOptions::default()).unwrap();
        let linked = |mut m: TetMesh| {
            m.build_adjacency();
            validate(&m)
        };
        let mut turned = good.clone();
        turned.tets[7].swap(0, 1);
        let v = linked(turned);
        assert!(v.non_positive == 1 && v.bad_faces > 0 && !v.ok(), "{}", v.summary());

        let mut holed = good.clone();
        holed.tets.remove(0);
        let mut census = holed.clone();
        census.neighbours.clear();
        let v = linked(holed);
        assert_eq!(counts(&v), counts(&validate(&census)));
        assert!(v.open_faces + v.missing_boundary > 0 && !v.ok(), "{}", v.summary());

        let mut doubled = good.clone();
        doubled.tets.push(doubled.tets[3]);
        let v = linked(doubled);
        assert!(v.open_faces > 0 && !v.ok(), "{}", v.summary());

        let mut unbounded = good.clone();
        unbounded.boundary.truncate(unbounded.boundary.len() - 2);
        let v = validate(&unbounded);
        assert!(v.open_faces == 2 && !v.ok(), "{}", v.summary());

        // A word that does not point back, and one to no tet.
        let t = good.neighbours.iter().position(|n| n.iter().all(|&u| u != NONE)).unwrap();
        let mut stale = good.clone();
        stale.neighbours[t].swap(0, 1);
        let v = validate(&stale);
        assert!(v.bad_faces >= 2 && !v.ok(), "{}", v.summary());
        let mut wild = good.clone();
        wild.neighbours[t][2] = good.tets.len() as u32 + 5;
        let v = validate(&wild);
        assert!(v.bad_faces >= 1 && v.first_problem.as_deref().unwrap().contains("neighbour"), "{}", v.summary());
        // A boundary triangle covered twice (a face's link dropped on both
        // sides is two open faces; here one side dropped is a bad face).
        let mut dropped = good.clone();
        let u = dropped.neighbours[t][0];
        dropped.neighbours[t][0] = NONE;
        let v = validate(&dropped);
        assert!(!v.ok() && v.bad_faces >= 1 && v.open_faces >= 1, "{} (dropped link to {u})", v.summary());
    }
}
