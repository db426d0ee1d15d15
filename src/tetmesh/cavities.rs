//! The front fills the cavities the Delaunay kernel leaves where boundary
//! triangles are missing from its mesh ([`delaunay::Holes`]): the
//! cavities' surface is the front's start, their nodes its only nodes
//! (renumbered in the same order, so the tie-break ranks them as before),
//! and its tets join the kept ones. Every kept tet is a tet of the
//! constrained Delaunay tetrahedralization, so where the front builds
//! that tetrahedralization the whole mesh is the one the front makes for
//! the whole part, at the cost of the cavities alone.

use super::delaunay::KernelMesh;
use super::front::{self, Blocks, FrontOrder};
use super::spatial::FastMap;
use super::{adjacency, check, face_of, sorted3, BoundaryMesh, MeshNodes, TetMesh, TetProgress, NONE};

/// The kernel's mesh with its cavities filled by the front, or why that
/// failed (the caller then meshes the whole part with the front).
pub fn fill(
    kernel: KernelMesh,
    nodes: &MeshNodes,
    order: FrontOrder,
    blocks: Blocks,
    progress: &mut dyn FnMut(TetProgress),
) -> Result<TetMesh, String> {
    let KernelMesh { mut mesh, holes } = kernel;
    let Some(holes) = holes else { return Ok(mesh) };
    let n = nodes.x.len() as u32;
    let k = holes.nodes.len() as u32;
    let mut local = vec![NONE; n as usize];
    for (l, &g) in holes.nodes.iter().enumerate() {
        local[g as usize] = l as u32;
    }
    let sub = MeshNodes {
        x: holes.nodes.iter().map(|&g| nodes.x[g as usize]).collect(),
        size: holes.nodes.iter().map(|&g| nodes.size[g as usize]).collect(),
        place: holes.nodes.iter().map(|&g| nodes.place[g as usize]).collect(),
    };
    let surface = BoundaryMesh {
        triangles: holes.faces.iter().map(|f| f.map(|g| local[g as usize])).collect(),
        patch: vec![0; holes.faces.len()],
        relaxed: 0,
    };
    let filled = front::advance(&sub, &surface, order, blocks, progress).map_err(|e| format!("the cavities' front: {e}"))?;
    let v = check::validate(&filled);
    if !v.ok() {
        return Err(format!("the cavities' mesh: {}", v.summary()));
    }
    // Back to the caller's numbering; nodes the front inserted go last.
    let global = |l: u32| if l < k { holes.nodes[l as usize] } else { n + (l - k) };
    for l in k as usize..filled.nodes.len() {
        mesh.nodes.push(filled.nodes[l]);
        mesh.place.push(filled.place[l]);
        mesh.size.push(filled.size[l]);
    }
    let first = mesh.tets.len() as u32;
    let made: Vec<[u32; 4]> = filled.tets.iter().map(|t| t.map(global)).collect();
    // Neighbours: among the new tets, then across the cavities' surface
    // onto the kept tets that own its faces.
    let onto: FastMap<[u32; 3], u32> = holes.faces.iter().zip(&holes.owner).map(|(f, &o)| (sorted3(*f), o)).collect();
    let inner = adjacency(&filled.tets);
    debug_assert_eq!(mesh.neighbours.len(), mesh.tets.len(), "the kernel's mesh comes with its neighbours");
    for (j, (t, nb)) in made.iter().zip(&inner).enumerate() {
        let id = first + j as u32;
        let mut row = [NONE; 4];
        for s in 0..4 {
            if nb[s] != NONE {
                row[s] = first + nb[s];
                continue;
            }
            match onto.get(&sorted3(face_of(*t, s))) {
                Some(&o) if o != NONE => {
                    row[s] = o >> 2;
                    mesh.neighbours[(o >> 2) as usize][(o & 3) as usize] = id;
                }
                Some(_) => {}
                None => return Err(format!("a face of the cavities' mesh is on no cavity face: {:?}", face_of(*t, s))),
            }
        }
        mesh.neighbours.push(row);
    }
    mesh.tets.extend(made);
    let s = &mut mesh.stats;
    s.boundary_not_delaunay = holes.missing;
    s.cavity_cut = holes.cut;
    s.cavity_tets = filled.tets.len();
    s.cavity_nodes = holes.nodes.len();
    s.postponed = filled.stats.postponed;
    s.front_rounds = filled.stats.front_rounds;
    s.repicked = filled.stats.repicked;
    s.relaxed = filled.stats.relaxed;
    s.inserted_nodes = filled.stats.inserted_nodes;
    s.backtracked_tets = filled.stats.backtracked_tets;
    Ok(mesh)
}
