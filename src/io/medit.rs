//! Medit `.mesh` output (INRIA/libMeshb ASCII, `MeshVersionFormatted 2`):
//! vertices (reference: 0), boundary triangles and quadrilaterals
//! (reference: patch id + 1), then tetrahedra, pyramids, prisms, hexahedra
//! (reference 1). Element nodes are written in the same order as VTK's
//! (the order meshio reads and writes for this format), 1-based.

use crate::hexdom::HexDomMesh;
use std::io::{self, Write};

/// Writes `m` as a Medit mesh.
pub fn write_mesh(m: &HexDomMesh, out: &mut impl Write) -> io::Result<()> {
    writeln!(out, "MeshVersionFormatted 2\n\nDimension 3\n")?;
    writeln!(out, "Vertices\n{}", m.nodes.len())?;
    for p in &m.nodes {
        writeln!(out, "{} {} {} 0", p.x, p.y, p.z)?;
    }
    let tris: Vec<_> = m.boundary.iter().filter(|b| b.corners().len() == 3).collect();
    let quads: Vec<_> = m.boundary.iter().filter(|b| b.corners().len() == 4).collect();
    for (name, list) in [("Triangles", &tris), ("Quadrilaterals", &quads)] {
        if list.is_empty() {
            continue;
        }
        writeln!(out, "\n{name}\n{}", list.len())?;
        for b in list.iter() {
            for v in b.corners() {
                write!(out, "{} ", v + 1)?;
            }
            writeln!(out, "{}", b.patch + 1)?;
        }
    }
    fn block<const N: usize>(out: &mut impl Write, name: &str, list: &[[u32; N]]) -> io::Result<()> {
        if list.is_empty() {
            return Ok(());
        }
        writeln!(out, "\n{name}\n{}", list.len())?;
        for e in list {
            for v in e {
                write!(out, "{} ", v + 1)?;
            }
            writeln!(out, "1")?;
        }
        Ok(())
    }
    block(out, "Tetrahedra", &m.tets)?;
    block(out, "Pyramids", &m.pyramids)?;
    block(out, "Prisms", &m.prisms)?;
    block(out, "Hexahedra", &m.hexes)?;
    writeln!(out, "\nEnd")?;
    Ok(())
}
