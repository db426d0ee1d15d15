//! VTK XML unstructured grid (.vtu) output of packed cells, for ParaView:
//! one vertex cell per packed cell, with point data `kind` (0 corner, 1 edge,
//! 2 face, 3 interior), `size` (d) and the frame vectors `u`, `v`, `w`.

use crate::packing::Cell;
use std::io::{self, Write};

/// Writes cells as an ASCII .vtu document.
pub fn write_cells(cells: &[Cell], out: &mut impl Write) -> io::Result<()> {
    let n = cells.len();
    writeln!(out, r#"<?xml version="1.0"?>"#)?;
    writeln!(out, r#"<VTKFile type="UnstructuredGrid" version="1.0" byte_order="LittleEndian" header_type="UInt64">"#)?;
    writeln!(out, "<UnstructuredGrid>")?;
    writeln!(out, r#"<Piece NumberOfPoints="{n}" NumberOfCells="{n}">"#)?;
    writeln!(out, "<Points>")?;
    writeln!(out, r#"<DataArray type="Float64" NumberOfComponents="3" format="ascii">"#)?;
    for c in cells {
        writeln!(out, "{} {} {}", c.x.x, c.x.y, c.x.z)?;
    }
    writeln!(out, "</DataArray>\n</Points>\n<Cells>")?;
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
