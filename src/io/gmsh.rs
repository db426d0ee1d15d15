//! Gmsh `.msh` output, ASCII 4.1 (default) or 2.2.
//!
//! One volume entity (tag 1, physical group 1 "volume") holds every node
//! and the 3D elements; each surface patch p is a surface entity and a
//! physical surface (tag p + 1, named "patch_p") holding its boundary
//! triangles and quads, so boundary conditions can be set per patch. Node
//! orders are Gmsh's: the same as VTK for tets, hexes and pyramids; prisms
//! have their two triangles the other way round (Gmsh's first triangle is
//! counter-clockwise seen from the second), so VTK wedge `0 1 2 3 4 5` is
//! written `0 2 1 3 5 4`.

use crate::hexdom::{ElementKind, HexDomMesh};
use std::collections::BTreeMap;
use std::io::{self, Write};

/// Which `.msh` format to write.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum MshVersion {
    #[default]
    V41,
    V22,
}

/// Gmsh element type numbers.
fn gmsh_type(kind: ElementKind) -> u32 {
    match kind {
        ElementKind::Tet => 4,
        ElementKind::Hex => 5,
        ElementKind::Prism => 6,
        ElementKind::Pyramid => 7,
    }
}

/// An element's nodes in Gmsh order.
pub fn gmsh_order(kind: ElementKind, e: &[u32]) -> Vec<u32> {
    match kind {
        ElementKind::Prism => vec![e[0], e[2], e[1], e[3], e[5], e[4]],
        _ => e.to_vec(),
    }
}

/// Boundary facets grouped by patch, then by type (2 triangle, 3 quad).
fn facets_by_patch(m: &HexDomMesh) -> BTreeMap<u32, BTreeMap<u32, Vec<&[u32]>>> {
    let mut by: BTreeMap<u32, BTreeMap<u32, Vec<&[u32]>>> = BTreeMap::new();
    for b in &m.boundary {
        let c = b.corners();
        by.entry(b.patch).or_default().entry(if c.len() == 3 { 2 } else { 3 }).or_default().push(c);
    }
    by
}

fn bbox(m: &HexDomMesh, nodes: impl Iterator<Item = u32>) -> [f64; 6] {
    let mut b = [f64::INFINITY, f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY];
    for i in nodes {
        let p = m.nodes[i as usize];
        for (k, v) in [p.x, p.y, p.z].into_iter().enumerate() {
            b[k] = b[k].min(v);
            b[k + 3] = b[k + 3].max(v);
        }
    }
    if !b[0].is_finite() {
        b = [0.0; 6];
    }
    b
}

/// Writes `m` as a Gmsh mesh.
pub fn write_msh(m: &HexDomMesh, version: MshVersion, out: &mut impl Write) -> io::Result<()> {
    let patches = facets_by_patch(m);
    writeln!(out, "$MeshFormat")?;
    writeln!(out, "{} 0 8", if version == MshVersion::V41 { "4.1" } else { "2.2" })?;
    writeln!(out, "$EndMeshFormat")?;
    writeln!(out, "$PhysicalNames")?;
    writeln!(out, "{}", patches.len() + 1)?;
    for p in patches.keys() {
        writeln!(out, "2 {} \"patch_{p}\"", p + 1)?;
    }
    writeln!(out, "3 1 \"volume\"")?;
    writeln!(out, "$EndPhysicalNames")?;
    let volume: Vec<(ElementKind, &[u32])> = m.elements().collect();
    let mut by_kind: BTreeMap<u32, Vec<Vec<u32>>> = BTreeMap::new();
    for (k, e) in &volume {
        by_kind.entry(gmsh_type(*k)).or_default().push(gmsh_order(*k, e));
    }
    let n = m.nodes.len();
    let facets: usize = m.boundary.len();
    let total = facets + volume.len();
    match version {
        MshVersion::V41 => {
            writeln!(out, "$Entities")?;
            writeln!(out, "0 0 {} 1", patches.len())?;
            for (p, types) in &patches {
                let b = bbox(m, types.values().flatten().flat_map(|f| f.iter().copied()));
                writeln!(out, "{} {} {} {} {} {} {} 1 {} 0", p + 1, b[0], b[1], b[2], b[3], b[4], b[5], p + 1)?;
            }
            let b = bbox(m, 0..n as u32);
            write!(out, "1 {} {} {} {} {} {} 1 1 {}", b[0], b[1], b[2], b[3], b[4], b[5], patches.len())?;
            for p in patches.keys() {
                write!(out, " {}", p + 1)?;
            }
            writeln!(out)?;
            writeln!(out, "$EndEntities")?;
            writeln!(out, "$Nodes")?;
            writeln!(out, "1 {n} 1 {n}")?;
            writeln!(out, "3 1 0 {n}")?;
            for i in 1..=n {
                writeln!(out, "{i}")?;
            }
            for p in &m.nodes {
                writeln!(out, "{} {} {}", p.x, p.y, p.z)?;
            }
            writeln!(out, "$EndNodes")?;
            writeln!(out, "$Elements")?;
            let blocks: usize = patches.values().map(|t| t.len()).sum::<usize>() + by_kind.len();
            writeln!(out, "{blocks} {total} 1 {total}")?;
            let mut id = 1usize;
            for (p, types) in &patches {
                for (ty, list) in types {
                    writeln!(out, "2 {} {ty} {}", p + 1, list.len())?;
                    for f in list {
                        write!(out, "{id}")?;
                        for v in f.iter() {
                            write!(out, " {}", v + 1)?;
                        }
                        writeln!(out)?;
                        id += 1;
                    }
                }
            }
            for (ty, list) in &by_kind {
                writeln!(out, "3 1 {ty} {}", list.len())?;
                for e in list {
                    write!(out, "{id}")?;
                    for v in e {
                        write!(out, " {}", v + 1)?;
                    }
                    writeln!(out)?;
                    id += 1;
                }
            }
            writeln!(out, "$EndElements")?;
        }
        MshVersion::V22 => {
            writeln!(out, "$Nodes")?;
            writeln!(out, "{n}")?;
            for (i, p) in m.nodes.iter().enumerate() {
                writeln!(out, "{} {} {} {}", i + 1, p.x, p.y, p.z)?;
            }
            writeln!(out, "$EndNodes")?;
            writeln!(out, "$Elements")?;
            writeln!(out, "{total}")?;
            let mut id = 1usize;
            for (p, types) in &patches {
                for (ty, list) in types {
                    for f in list {
                        write!(out, "{id} {ty} 2 {} {}", p + 1, p + 1)?;
                        for v in f.iter() {
                            write!(out, " {}", v + 1)?;
                        }
                        writeln!(out)?;
                        id += 1;
                    }
                }
            }
            for (ty, list) in &by_kind {
                for e in list {
                    write!(out, "{id} {ty} 2 1 1")?;
                    for v in e {
                        write!(out, " {}", v + 1)?;
                    }
                    writeln!(out)?;
                    id += 1;
                }
            }
            writeln!(out, "$EndElements")?;
        }
    }
    Ok(())
}
