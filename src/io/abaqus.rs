//! Abaqus / CalculiX `.inp` output: `*NODE`, then one `*ELEMENT` block per
//! type (C3D8 hexes, C3D6 prisms, C3D4 tets; pyramids as collapsed C3D8,
//! apex repeated four times, since neither code has a linear pyramid), and
//! per surface patch p an element set per face number (`PATCH_p_S1`, ...)
//! of the elements whose face lies on the patch, gathered into a
//! `*SURFACE, NAME=PATCH_p, TYPE=ELEMENT` for boundary conditions, plus
//! `*ELSET, ELSET=PATCH_p` with those elements. Hex and tet node orders
//! equal VTK's; the C3D6 wedge has its first triangle counter-clockwise
//! seen from the second (written `0 2 1 3 5 4` from VTK's order).

use crate::hexdom::{ElementKind, HexDomMesh};
use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::io::{self, Write};

/// Abaqus face numbering (1-based nodes in Abaqus order).
fn abaqus_faces(kind: ElementKind) -> &'static [&'static [usize]] {
    match kind {
        ElementKind::Hex | ElementKind::Pyramid => {
            &[&[1, 2, 3, 4], &[5, 8, 7, 6], &[1, 5, 6, 2], &[2, 6, 7, 3], &[3, 7, 8, 4], &[4, 8, 5, 1]]
        }
        ElementKind::Prism => &[&[1, 2, 3], &[4, 6, 5], &[1, 4, 5, 2], &[2, 5, 6, 3], &[3, 6, 4, 1]],
        ElementKind::Tet => &[&[1, 2, 3], &[1, 4, 2], &[2, 4, 3], &[3, 4, 1]],
    }
}

/// An element's nodes in Abaqus order (8 for a collapsed pyramid).
fn abaqus_order(kind: ElementKind, e: &[u32]) -> Vec<u32> {
    match kind {
        ElementKind::Prism => vec![e[0], e[2], e[1], e[3], e[5], e[4]],
        ElementKind::Pyramid => vec![e[0], e[1], e[2], e[3], e[4], e[4], e[4], e[4]],
        _ => e.to_vec(),
    }
}

fn write_ids(out: &mut impl Write, ids: &[usize]) -> io::Result<()> {
    for chunk in ids.chunks(16) {
        let line: Vec<String> = chunk.iter().map(|i| i.to_string()).collect();
        writeln!(out, "{}", line.join(", "))?;
    }
    Ok(())
}

/// Writes `m` as an Abaqus input deck (mesh part only).
pub fn write_inp(m: &HexDomMesh, out: &mut impl Write) -> io::Result<()> {
    writeln!(
        out,
        "*HEADING\nhexpack hex-dominant mesh: {} hexes, {} prisms, {} pyramids, {} tets",
        m.hexes.len(),
        m.prisms.len(),
        m.pyramids.len(),
        m.tets.len()
    )?;
    writeln!(out, "*NODE")?;
    for (i, p) in m.nodes.iter().enumerate() {
        writeln!(out, "{}, {}, {}, {}", i + 1, p.x, p.y, p.z)?;
    }
    // Face (sorted node set) -> (element id, face number), boundary only.
    let mut boundary: HashMap<Vec<u32>, u32> = HashMap::new();
    for b in &m.boundary {
        let mut k = b.corners().to_vec();
        k.sort_unstable();
        boundary.insert(k, b.patch);
    }
    let mut sets: BTreeMap<(u32, usize), Vec<usize>> = BTreeMap::new();
    let mut id = 0usize;
    for (kind, ty, set) in [
        (ElementKind::Hex, "C3D8", "HEXES"),
        (ElementKind::Prism, "C3D6", "PRISMS"),
        (ElementKind::Pyramid, "C3D8", "PYRAMIDS"),
        (ElementKind::Tet, "C3D4", "TETS"),
    ] {
        let list: Vec<&[u32]> = m.elements().filter(|(k, _)| *k == kind).map(|(_, e)| e).collect();
        if list.is_empty() {
            continue;
        }
        writeln!(out, "*ELEMENT, TYPE={ty}, ELSET={set}")?;
        for e in list {
            id += 1;
            let a = abaqus_order(kind, e);
            let line: Vec<String> = a.iter().map(|v| (v + 1).to_string()).collect();
            writeln!(out, "{id}, {}", line.join(", "))?;
            for (s, f) in abaqus_faces(kind).iter().enumerate() {
                let mut k: Vec<u32> = f.iter().map(|&i| a[i - 1]).collect();
                k.sort_unstable();
                k.dedup();
                if let Some(&p) = boundary.get(&k) {
                    sets.entry((p, s + 1)).or_default().push(id);
                }
            }
        }
    }
    writeln!(out, "*ELSET, ELSET=ALL_ELEMENTS, GENERATE\n1, {id}, 1")?;
    let patches: BTreeSet<u32> = sets.keys().map(|(p, _)| *p).collect();
    for p in &patches {
        let mut all = Vec::new();
        for ((q, s), ids) in sets.range((*p, 0)..=(*p, usize::MAX)) {
            debug_assert_eq!(q, p);
            writeln!(out, "*ELSET, ELSET=PATCH_{p}_S{s}")?;
            write_ids(out, ids)?;
            all.extend(ids);
        }
        all.sort_unstable();
        all.dedup();
        writeln!(out, "*ELSET, ELSET=PATCH_{p}")?;
        write_ids(out, &all)?;
        writeln!(out, "*SURFACE, NAME=PATCH_{p}, TYPE=ELEMENT")?;
        for ((_, s), _) in sets.range((*p, 0)..=(*p, usize::MAX)) {
            writeln!(out, "PATCH_{p}_S{s}, S{s}")?;
        }
    }
    Ok(())
}
