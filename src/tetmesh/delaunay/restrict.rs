//! The tets of a Delaunay mesh inside the domain: every boundary triangle
//! must be a face of the mesh; a flood from the tets on the inner side of
//! the boundary triangles (`orient3d(triangle, apex) > 0`, the front's
//! convention) across every face that is not a boundary triangle reaches
//! exactly the domain's tets.

use super::Fallback;
use crate::tetmesh::spatial::{FastMap, FastSet};
use crate::tetmesh::{face_of, sorted3};

/// The tets of `tets` inside the surface `boundary` (oriented triangles,
/// the domain on their positive side), in `tets`' order.
pub fn inside_tets(tets: &[[u32; 4]], boundary: &[[u32; 3]]) -> Result<Vec<[u32; 4]>, Fallback> {
    // Each face's two tets (the one it is oriented for first: face_of
    // gives a tet's face with the tet on its positive side).
    let mut faces: FastMap<[u32; 3], (u32, u32)> = FastMap::default();
    faces.reserve(tets.len() * 2);
    for (t, tet) in tets.iter().enumerate() {
        for k in 0..4 {
            faces.entry(sorted3(face_of(*tet, k))).and_modify(|e| e.1 = t as u32).or_insert((t as u32, u32::MAX));
        }
    }
    let walls: FastSet<[u32; 3]> = boundary.iter().map(|b| sorted3(*b)).collect();
    let mut inside = vec![false; tets.len()];
    let mut stack = Vec::new();
    let mut missing = 0;
    for b in boundary {
        let Some(&(p, q)) = faces.get(&sorted3(*b)) else {
            missing += 1;
            continue;
        };
        // The tet whose own face orientation matches the triangle's is on
        // its positive side: the domain's.
        let on_side = |t: u32| t != u32::MAX && (0..4).any(|k| same_cycle(face_of(tets[t as usize], k), *b));
        let t = if on_side(p) {
            p
        } else if on_side(q) {
            q
        } else {
            u32::MAX
        };
        if t == u32::MAX {
            missing += 1;
            continue;
        }
        if !inside[t as usize] {
            inside[t as usize] = true;
            stack.push(t);
        }
    }
    if missing > 0 {
        return Err(Fallback::MissingBoundary { triangles: missing });
    }
    while let Some(t) = stack.pop() {
        for k in 0..4 {
            let f = sorted3(face_of(tets[t as usize], k));
            if walls.contains(&f) {
                continue;
            }
            let &(p, q) = faces.get(&f).expect("every face of a tet is listed");
            let o = if p == t { q } else { p };
            if o != u32::MAX && !inside[o as usize] {
                inside[o as usize] = true;
                stack.push(o);
            }
        }
    }
    Ok(tets.iter().zip(&inside).filter(|(_, &i)| i).map(|(t, _)| *t).collect())
}

/// Whether `a` and `b` are the same triangle with the same orientation.
fn same_cycle(a: [u32; 3], b: [u32; 3]) -> bool {
    (0..3).any(|r| a == [b[r], b[(r + 1) % 3], b[(r + 2) % 3]])
}
