//! VTK XML unstructured grid (.vtu) output for ParaView. Packed cells:
//! one vertex cell per packed cell, with point data `kind` (0 corner, 1 edge,
//! 2 face, 3 interior), `size` (d) and the frame vectors `u`, `v`, `w`.

use crate::packing::Cell;
use std::io::{self, Write};

/// The document's head up to the opening of `<Cells>`: header, piece
/// sizes and the points.
fn begin(out: &mut impl Write, points: impl Iterator<Item = glam::DVec3>, n: usize, cells: usize) -> io::Result<()> {
    writeln!(out, r#"<?xml version="1.0"?>"#)?;
    writeln!(out, r#"<VTKFile type="UnstructuredGrid" version="1.0" byte_order="LittleEndian" header_type="UInt64">"#)?;
    writeln!(out, "<UnstructuredGrid>")?;
    writeln!(out, r#"<Piece NumberOfPoints="{n}" NumberOfCells="{cells}">"#)?;
    writeln!(out, "<Points>")?;
    writeln!(out, r#"<DataArray type="Float64" NumberOfComponents="3" format="ascii">"#)?;
    for p in points {
        writeln!(out, "{} {} {}", p.x, p.y, p.z)?;
    }
    writeln!(out, "</DataArray>\n</Points>\n<Cells>")
}

/// Writes cells as an ASCII .vtu document.
pub fn write_cells(cells: &[Cell], out: &mut impl Write) -> io::Result<()> {
    let n = cells.len();
    begin(out, cells.iter().map(|c| c.x), n, n)?;
    writeln!(out, r#"<DataArray type="Int64" Name="connectivity" format="ascii">"#)?;
    for i in 0..n {
        writeln!(out, "{i}")?;
    }
    writeln!(out, "</DataArray>")?;
    writeln!(out, r#"<DataArray type="Int64" Name="offsets" format="ascii">"#)?;
    for i in 0..n {
        writeln!(out, "{}", i + 1)?;
    }
    writeln!(out, "</DataArray>")?;
    writeln!(out, r#"<DataArray type="UInt8" Name="types" format="ascii">"#)?;
    for _ in 0..n {
        writeln!(out, "1")?;
    }
    writeln!(out, "</DataArray>\n</Cells>")?;
    writeln!(out, r#"<PointData Scalars="kind" Vectors="u">"#)?;
    writeln!(out, r#"<DataArray type="UInt8" Name="kind" format="ascii">"#)?;
    for c in cells {
        writeln!(out, "{}", c.kind as u8)?;
    }
    writeln!(out, "</DataArray>")?;
    writeln!(out, r#"<DataArray type="Float64" Name="size" format="ascii">"#)?;
    for c in cells {
        writeln!(out, "{}", c.size)?;
    }
    writeln!(out, "</DataArray>")?;
    writeln!(out, r#"<DataArray type="Float64" Name="speed" format="ascii">"#)?;
    for c in cells {
        writeln!(out, "{}", c.speed)?;
    }
    writeln!(out, "</DataArray>")?;
    for (name, pick) in [("u", 0usize), ("v", 1), ("w", 2)] {
        writeln!(out, r#"<DataArray type="Float64" Name="{name}" NumberOfComponents="3" format="ascii">"#)?;
        for c in cells {
            let a = [c.frame.u, c.frame.v, c.frame.w][pick];
            writeln!(out, "{} {} {}", a.x, a.y, a.z)?;
        }
        writeln!(out, "</DataArray>")?;
    }
    writeln!(out, "</PointData>\n</Piece>\n</UnstructuredGrid>\n</VTKFile>")?;
    Ok(())
}

/// Writes a tet mesh as an ASCII .vtu document: VTK_TETRA cells (type 10,
/// corners ordered so VTK's volume is positive), cell data `radius_ratio`,
/// point data `place` (0 corner, 1 curve, 2 face, 3 interior, 4 inserted),
/// and the boundary triangles as VTK_TRIANGLE cells (type 5) when
/// `with_boundary` (cell data `patch`: -1 on tets).
pub fn write_tets(mesh: &crate::tetmesh::TetMesh, with_boundary: bool, out: &mut impl Write) -> io::Result<()> {
    use crate::tetmesh::{radius_ratio, NodePlace};
    let n = mesh.nodes.len();
    let nb = if with_boundary { mesh.boundary.len() } else { 0 };
    let nc = mesh.tets.len() + nb;
    begin(out, mesh.nodes.iter().copied(), n, nc)?;
    writeln!(out, r#"<DataArray type="Int64" Name="connectivity" format="ascii">"#)?;
    for t in &mesh.tets {
        // Ours: orient3d(t0, t1, t2, t3) > 0, i.e. t3 below t0 t1 t2; VTK
        // wants t3 on the side the right-hand normal of t0 t1 t2 points to.
        writeln!(out, "{} {} {} {}", t[0], t[2], t[1], t[3])?;
    }
    for b in mesh.boundary.iter().take(nb) {
        writeln!(out, "{} {} {}", b.nodes[0], b.nodes[1], b.nodes[2])?;
    }
    writeln!(out, "</DataArray>")?;
    writeln!(out, r#"<DataArray type="Int64" Name="offsets" format="ascii">"#)?;
    let mut off = 0usize;
    for _ in &mesh.tets {
        off += 4;
        writeln!(out, "{off}")?;
    }
    for _ in 0..nb {
        off += 3;
        writeln!(out, "{off}")?;
    }
    writeln!(out, "</DataArray>")?;
    writeln!(out, r#"<DataArray type="UInt8" Name="types" format="ascii">"#)?;
    for _ in &mesh.tets {
        writeln!(out, "10")?;
    }
    for _ in 0..nb {
        writeln!(out, "5")?;
    }
    writeln!(out, "</DataArray>\n</Cells>")?;
    writeln!(out, r#"<CellData Scalars="radius_ratio">"#)?;
    writeln!(out, r#"<DataArray type="Float64" Name="radius_ratio" format="ascii">"#)?;
    for t in &mesh.tets {
        let r = radius_ratio(t.map(|i| mesh.nodes[i as usize]));
        writeln!(out, "{}", if r.is_finite() { r } else { 1e300 })?;
    }
    for _ in 0..nb {
        writeln!(out, "0")?;
    }
    writeln!(out, "</DataArray>")?;
    writeln!(out, r#"<DataArray type="Int32" Name="patch" format="ascii">"#)?;
    for _ in &mesh.tets {
        writeln!(out, "-1")?;
    }
    for b in mesh.boundary.iter().take(nb) {
        writeln!(out, "{}", b.patch)?;
    }
    writeln!(out, "</DataArray>\n</CellData>")?;
    writeln!(out, r#"<PointData Scalars="place">"#)?;
    writeln!(out, r#"<DataArray type="UInt8" Name="place" format="ascii">"#)?;
    let packed = mesh.nodes.len() - mesh.stats.inserted_nodes;
    for (i, p) in mesh.place.iter().enumerate() {
        let k = match p {
            NodePlace::Corner(_) => 0,
            NodePlace::Curve(_) => 1,
            NodePlace::Face(_) => 2,
            NodePlace::Interior if i >= packed => 4,
            NodePlace::Interior => 3,
        };
        writeln!(out, "{k}")?;
    }
    writeln!(out, "</DataArray>\n</PointData>\n</Piece>\n</UnstructuredGrid>\n</VTKFile>")?;
    Ok(())
}

/// Writes a hex-dominant mesh as an ASCII .vtu document: VTK_HEXAHEDRON
/// (12), VTK_WEDGE (13), VTK_PYRAMID (14), VTK_TETRA (10), then the
/// boundary facets as VTK_TRIANGLE (5) / VTK_QUAD (9) when `with_boundary`.
/// Cell data: `scaled_jacobian` (raw minimum, paper Section 8.1; 0 on
/// facets), `patch` (-1 on volume cells). Point data: `place` as for tets.
pub fn write_hexdom(m: &crate::hexdom::HexDomMesh, with_boundary: bool, out: &mut impl Write) -> io::Result<()> {
    use crate::hexdom::{min_scaled_jacobian, ElementKind};
    use crate::tetmesh::NodePlace;
    let volume: Vec<(ElementKind, &[u32])> = m.elements().collect();
    let facets: &[crate::hexdom::BoundaryFacet] = if with_boundary { &m.boundary } else { &[] };
    let n = m.nodes.len();
    let nc = volume.len() + facets.len();
    begin(out, m.nodes.iter().copied(), n, nc)?;
    writeln!(out, r#"<DataArray type="Int64" Name="connectivity" format="ascii">"#)?;
    let line = |v: &[u32]| v.iter().map(|i| i.to_string()).collect::<Vec<_>>().join(" ");
    for (_, e) in &volume {
        writeln!(out, "{}", line(e))?;
    }
    for b in facets {
        writeln!(out, "{}", line(b.corners()))?;
    }
    writeln!(out, "</DataArray>")?;
    writeln!(out, r#"<DataArray type="Int64" Name="offsets" format="ascii">"#)?;
    let mut off = 0usize;
    for (_, e) in &volume {
        off += e.len();
        writeln!(out, "{off}")?;
    }
    for b in facets {
        off += b.corners().len();
        writeln!(out, "{off}")?;
    }
    writeln!(out, "</DataArray>")?;
    writeln!(out, r#"<DataArray type="UInt8" Name="types" format="ascii">"#)?;
    for (k, _) in &volume {
        let t = match k {
            ElementKind::Hex => 12,
            ElementKind::Prism => 13,
            ElementKind::Pyramid => 14,
            ElementKind::Tet => 10,
        };
        writeln!(out, "{t}")?;
    }
    for b in facets {
        writeln!(out, "{}", if b.corners().len() == 3 { 5 } else { 9 })?;
    }
    writeln!(out, "</DataArray>\n</Cells>")?;
    writeln!(out, r#"<CellData Scalars="scaled_jacobian">"#)?;
    writeln!(out, r#"<DataArray type="Float64" Name="scaled_jacobian" format="ascii">"#)?;
    for (k, e) in &volume {
        writeln!(out, "{}", min_scaled_jacobian(*k, &m.points(e)))?;
    }
    for _ in facets {
        writeln!(out, "0")?;
    }
    writeln!(out, "</DataArray>")?;
    writeln!(out, r#"<DataArray type="Int32" Name="patch" format="ascii">"#)?;
    for _ in &volume {
        writeln!(out, "-1")?;
    }
    for b in facets {
        writeln!(out, "{}", b.patch)?;
    }
    writeln!(out, "</DataArray>\n</CellData>")?;
    writeln!(out, r#"<PointData Scalars="place">"#)?;
    writeln!(out, r#"<DataArray type="UInt8" Name="place" format="ascii">"#)?;
    for p in &m.place {
        let k = match p {
            NodePlace::Corner(_) => 0,
            NodePlace::Curve(_) => 1,
            NodePlace::Face(_) => 2,
            NodePlace::Interior => 3,
        };
        writeln!(out, "{k}")?;
    }
    writeln!(out, "</DataArray>\n</PointData>\n</Piece>\n</UnstructuredGrid>\n</VTKFile>")?;
    Ok(())
}
