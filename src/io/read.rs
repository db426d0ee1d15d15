//! Mesh readers for `hexpack check`: ASCII VTK `.vtu` (tet, hex, wedge and
//! pyramid cells; triangle and quad cells are boundary facets, with the
//! `patch` cell data when present), Gmsh `.msh` 4.1 and 2.2 ASCII (3D
//! elements; triangles and quads are boundary facets, patch = entity or
//! physical tag - 1) and Medit `.mesh`. Element orders are converted to
//! VTK's (the inverse of the writers). Errors name the file, the line and
//! what is wrong.

use crate::hexdom::{BoundaryFacet, HexDomMesh, NONE};
use crate::tetmesh::NodePlace;
use glam::DVec3;
use std::path::Path;

/// Why a mesh could not be read.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ReadError {
    #[error("{path}: {source}")]
    Io {
        path: String,
        #[source]
        source: std::io::Error,
    },
    #[error("{path}:{line}: {what}")]
    Syntax { path: String, line: usize, what: String },
    #[error("{path}: unknown mesh format '.{ext}' (expected .msh, .vtu or .mesh)")]
    UnknownFormat { path: String, ext: String },
}

/// Reads a mesh file, the format from its extension.
pub fn read_mesh(path: &Path) -> Result<HexDomMesh, ReadError> {
    let shown = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|source| ReadError::Io { path: shown.clone(), source })?;
    let ext = path.extension().and_then(|e| e.to_str()).unwrap_or("").to_ascii_lowercase();
    let mut r = Tokens::new(&text, &shown);
    let mut m = match ext.as_str() {
        "vtu" => read_vtu(&text, &shown)?,
        "msh" => read_msh(&mut r)?,
        "mesh" => read_medit(&mut r)?,
        _ => return Err(ReadError::UnknownFormat { path: shown, ext }),
    };
    m.place = vec![NodePlace::Interior; m.nodes.len()];
    let n = m.nodes.len() as u32;
    for (_, e) in m.elements() {
        if let Some(&bad) = e.iter().find(|&&v| v >= n) {
            return Err(ReadError::Syntax {
                path: shown,
                line: 0,
                what: format!("an element names node {} but the file has {n} nodes", bad + 1),
            });
        }
    }
    Ok(m)
}

/// Whitespace-separated tokens with their line numbers.
struct Tokens<'a> {
    toks: Vec<(usize, &'a str)>,
    at: usize,
    path: String,
}

impl<'a> Tokens<'a> {
    fn new(text: &'a str, path: &str) -> Self {
        let mut toks = Vec::new();
        for (i, l) in text.lines().enumerate() {
            for t in l.split_whitespace() {
                toks.push((i + 1, t));
            }
        }
        Self { toks, at: 0, path: path.into() }
    }

    fn line(&self) -> usize {
        self.toks.get(self.at).or(self.toks.last()).map(|t| t.0).unwrap_or(0)
    }

    fn err(&self, what: impl Into<String>) -> ReadError {
        ReadError::Syntax { path: self.path.clone(), line: self.line(), what: what.into() }
    }

    fn next(&mut self) -> Option<&'a str> {
        let t = self.toks.get(self.at).map(|t| t.1);
        self.at += 1;
        t
    }

    fn word(&mut self) -> Result<&'a str, ReadError> {
        self.next().ok_or_else(|| self.err("unexpected end of file"))
    }

    fn int(&mut self) -> Result<usize, ReadError> {
        let w = self.word()?;
        w.parse().map_err(|_| {
            self.at -= 1;
            self.err(format!("expected a non-negative integer, found '{w}'"))
        })
    }

    fn num(&mut self) -> Result<f64, ReadError> {
        let w = self.word()?;
        match w.parse::<f64>() {
            Ok(v) if v.is_finite() => Ok(v),
            _ => {
                self.at -= 1;
                Err(self.err(format!("expected a finite number, found '{w}'")))
            }
        }
    }

    fn skip_to(&mut self, word: &str) -> Result<(), ReadError> {
        while let Some(w) = self.next() {
            if w == word {
                return Ok(());
            }
        }
        Err(self.err(format!("missing {word}")))
    }
}

/// Adds an element given in VTK order by its node count / kind code.
fn push(m: &mut HexDomMesh, kind: u8, v: &[u32], patch: u32) -> bool {
    match (kind, v.len()) {
        (b't', 4) => m.tets.push([v[0], v[1], v[2], v[3]]),
        (b'p', 5) => m.pyramids.push([v[0], v[1], v[2], v[3], v[4]]),
        (b'w', 6) => m.prisms.push([v[0], v[1], v[2], v[3], v[4], v[5]]),
        (b'h', 8) => m.hexes.push([v[0], v[1], v[2], v[3], v[4], v[5], v[6], v[7]]),
        (b'f', 3) => m.boundary.push(BoundaryFacet { nodes: [v[0], v[1], v[2], NONE], patch }),
        (b'f', 4) => m.boundary.push(BoundaryFacet { nodes: [v[0], v[1], v[2], v[3]], patch }),
        _ => return false,
    }
    true
}

fn read_msh(r: &mut Tokens) -> Result<HexDomMesh, ReadError> {
    r.skip_to("$MeshFormat")?;
    let version = r.word()?;
    let v4 = version.starts_with('4');
    if !(v4 || version.starts_with('2')) {
        return Err(r.err(format!("unsupported .msh version {version} (4.1 or 2.2)")));
    }
    if r.int()? != 0 {
        return Err(r.err("binary .msh is not supported (ASCII only)"));
    }
    r.skip_to("$Nodes")?;
    let mut m = HexDomMesh::default();
    let mut index: std::collections::HashMap<usize, u32> = Default::default();
    if v4 {
        let (blocks, total) = (r.int()?, r.int()?);
        r.int()?;
        r.int()?;
        m.nodes.reserve(total);
        for _ in 0..blocks {
            r.int()?;
            r.int()?;
            let parametric = r.int()?;
            let count = r.int()?;
            if parametric != 0 {
                return Err(r.err("parametric nodes are not supported"));
            }
            let tags: Vec<usize> = (0..count).map(|_| r.int()).collect::<Result<_, _>>()?;
            for t in tags {
                index.insert(t, m.nodes.len() as u32);
                m.nodes.push(DVec3::new(r.num()?, r.num()?, r.num()?));
            }
        }
    } else {
        let count = r.int()?;
        for _ in 0..count {
            let t = r.int()?;
            index.insert(t, m.nodes.len() as u32);
            m.nodes.push(DVec3::new(r.num()?, r.num()?, r.num()?));
        }
    }
    r.skip_to("$Elements")?;
    let kind_of = |ty: usize| -> Option<(u8, usize)> {
        match ty {
            2 => Some((b'f', 3)),
            3 => Some((b'f', 4)),
            4 => Some((b't', 4)),
            5 => Some((b'h', 8)),
            6 => Some((b'w', 6)),
            7 => Some((b'p', 5)),
            15 => Some((b'x', 1)),
            1 => Some((b'x', 2)),
            _ => None,
        }
    };
    let node = |r: &mut Tokens, index: &std::collections::HashMap<usize, u32>| -> Result<u32, ReadError> {
        let t = r.int()?;
        index.get(&t).copied().ok_or_else(|| r.err(format!("element names node {t}, which $Nodes does not define")))
    };
    let add = |m: &mut HexDomMesh, r: &Tokens, k: u8, mut v: Vec<u32>, patch: u32| -> Result<(), ReadError> {
        if k == b'x' {
            return Ok(());
        }
        if k == b'w' {
            v = vec![v[0], v[2], v[1], v[3], v[5], v[4]];
        }
        if push(m, k, &v, patch) {
            Ok(())
        } else {
            Err(r.err("element with the wrong node count"))
        }
    };
    if v4 {
        let blocks = r.int()?;
        r.int()?;
        r.int()?;
        r.int()?;
        for _ in 0..blocks {
            let _dim = r.int()?;
            let tag = r.int()?;
            let ty = r.int()?;
            let count = r.int()?;
            let (k, nn) = kind_of(ty).ok_or_else(|| r.err(format!("unsupported Gmsh element type {ty}")))?;
            for _ in 0..count {
                r.int()?;
                let v: Vec<u32> = (0..nn).map(|_| node(r, &index)).collect::<Result<_, _>>()?;
                add(&mut m, r, k, v, tag.saturating_sub(1) as u32)?;
            }
        }
    } else {
        let count = r.int()?;
        for _ in 0..count {
            r.int()?;
            let ty = r.int()?;
            let ntags = r.int()?;
            let tags: Vec<usize> = (0..ntags).map(|_| r.int()).collect::<Result<_, _>>()?;
            let (k, nn) = kind_of(ty).ok_or_else(|| r.err(format!("unsupported Gmsh element type {ty}")))?;
            let v: Vec<u32> = (0..nn).map(|_| node(r, &index)).collect::<Result<_, _>>()?;
            add(&mut m, r, k, v, tags.first().copied().unwrap_or(1).saturating_sub(1) as u32)?;
        }
    }
    Ok(m)
}

fn read_medit(r: &mut Tokens) -> Result<HexDomMesh, ReadError> {
    let mut m = HexDomMesh::default();
    while let Some(w) = r.next() {
        let (k, nn) = match w {
            "Vertices" => {
                let n = r.int()?;
                for _ in 0..n {
                    m.nodes.push(DVec3::new(r.num()?, r.num()?, r.num()?));
                    r.int()?;
                }
                continue;
            }
            "Triangles" => (b'f', 3),
            "Quadrilaterals" => (b'f', 4),
            "Tetrahedra" => (b't', 4),
            "Pyramids" => (b'p', 5),
            "Prisms" => (b'w', 6),
            "Hexahedra" => (b'h', 8),
            "MeshVersionFormatted" | "Dimension" => {
                r.int()?;
                continue;
            }
            "End" => break,
            other if other.chars().next().is_some_and(|c| c.is_ascii_alphabetic()) => {
                return Err(r.err(format!("unsupported Medit keyword '{other}'")));
            }
            other => return Err(r.err(format!("unexpected '{other}'"))),
        };
        let n = r.int()?;
        for _ in 0..n {
            let mut v = Vec::with_capacity(nn);
            for _ in 0..nn {
                let i = r.int()?;
                if i == 0 {
                    return Err(r.err("Medit node numbers start at 1"));
                }
                v.push(i as u32 - 1);
            }
            let reference = r.int()?;
            push(&mut m, k, &v, reference.saturating_sub(1) as u32);
        }
    }
    Ok(m)
}

/// The text of the `<DataArray ... Name="name">` (or the first one after
/// `after`), with the line it starts on.
fn data_array<'a>(text: &'a str, name: Option<&str>, after: &str, path: &str) -> Result<Option<(usize, &'a str)>, ReadError> {
    let start = match text.find(after) {
        Some(s) => s,
        None => return Ok(None),
    };
    let mut at = start;
    loop {
        let Some(i) = text[at..].find("<DataArray") else { return Ok(None) };
        let open = at + i;
        let close = open + text[open..].find('>').ok_or_else(|| syntax(text, open, path, "unterminated <DataArray"))?;
        let head = &text[open..close];
        at = close;
        if name.is_some_and(|n| !head.contains(&format!("Name=\"{n}\""))) {
            continue;
        }
        if !head.contains("format=\"ascii\"") {
            return Err(syntax(text, open, path, "only ASCII .vtu data arrays are supported"));
        }
        let end = close + text[close..].find("</DataArray>").ok_or_else(|| syntax(text, open, path, "unterminated <DataArray>"))?;
        return Ok(Some((text[..close].lines().count(), &text[close + 1..end])));
    }
}

fn syntax(text: &str, at: usize, path: &str, what: &str) -> ReadError {
    ReadError::Syntax { path: path.into(), line: text[..at].lines().count().max(1), what: what.into() }
}

fn numbers<T: std::str::FromStr>(body: (usize, &str), path: &str) -> Result<Vec<T>, ReadError> {
    let mut out = Vec::new();
    for (i, l) in body.1.lines().enumerate() {
        for t in l.split_whitespace() {
            out.push(t.parse().map_err(|_| ReadError::Syntax {
                path: path.into(),
                line: body.0 + i,
                what: format!("'{t}' is not a number"),
            })?);
        }
    }
    Ok(out)
}

fn read_vtu(text: &str, path: &str) -> Result<HexDomMesh, ReadError> {
    let missing = |what: &str| ReadError::Syntax { path: path.into(), line: 0, what: format!("no {what} array") };
    let pts: Vec<f64> = numbers(data_array(text, None, "<Points>", path)?.ok_or_else(|| missing("Points"))?, path)?;
    let conn: Vec<u32> = numbers(data_array(text, Some("connectivity"), "<Cells>", path)?.ok_or_else(|| missing("connectivity"))?, path)?;
    let offs: Vec<usize> = numbers(data_array(text, Some("offsets"), "<Cells>", path)?.ok_or_else(|| missing("offsets"))?, path)?;
    let types: Vec<u8> = numbers(data_array(text, Some("types"), "<Cells>", path)?.ok_or_else(|| missing("types"))?, path)?;
    let patch: Vec<i64> = match data_array(text, Some("patch"), "<CellData", path)? {
        Some(b) => numbers(b, path)?,
        None => Vec::new(),
    };
    if pts.len() % 3 != 0 || offs.len() != types.len() {
        return Err(ReadError::Syntax { path: path.into(), line: 0, what: "inconsistent Points / offsets / types arrays".into() });
    }
    let mut m = HexDomMesh { nodes: pts.chunks(3).map(|c| DVec3::new(c[0], c[1], c[2])).collect(), ..HexDomMesh::default() };
    let mut start = 0usize;
    for (i, (&end, &ty)) in offs.iter().zip(&types).enumerate() {
        if end < start || end > conn.len() {
            return Err(ReadError::Syntax { path: path.into(), line: 0, what: format!("cell {i}: offset {end} out of range") });
        }
        let v = &conn[start..end];
        start = end;
        let k = match ty {
            10 => b't',
            12 => b'h',
            13 => b'w',
            14 => b'p',
            5 | 9 => b'f',
            1 | 3 => continue,
            other => {
                return Err(ReadError::Syntax { path: path.into(), line: 0, what: format!("cell {i}: unsupported VTK cell type {other}") })
            }
        };
        let p = patch.get(i).copied().unwrap_or(0).max(0) as u32;
        if !push(&mut m, k, v, p) {
            return Err(ReadError::Syntax { path: path.into(), line: 0, what: format!("cell {i}: type {ty} with {} nodes", v.len()) });
        }
    }
    Ok(m)
}
