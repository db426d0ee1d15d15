//! Readers for triangulated surfaces: binary STL, ASCII STL and Wavefront OBJ.
//!
//! They produce a [`TriangleSoup`]: corner coordinates per triangle plus where
//! each triangle came from. Welding and topology checks happen in
//! [`Surface::from_soup`](super::Surface::from_soup).

use super::error::{SourceKind, SurfaceError, TriSource};
use glam::DVec3;
use std::path::Path;

/// Triangles as read from a file: three corners each, not yet welded.
#[derive(Clone, Debug, Default)]
pub struct TriangleSoup {
    /// Name used in messages (the file path, or a label for generated parts).
    pub name: String,
    /// Corner coordinates, three per triangle.
    pub corners: Vec<[DVec3; 3]>,
    /// Origin of each triangle in the file.
    pub sources: Vec<TriSource>,
}

impl TriangleSoup {
    /// An empty soup with the given name.
    pub fn named(name: impl Into<String>) -> Self {
        Self { name: name.into(), ..Self::default() }
    }

    /// Appends a generated triangle.
    pub fn push(&mut self, a: DVec3, b: DVec3, c: DVec3) {
        let number = self.corners.len() as u32 + 1;
        self.corners.push([a, b, c]);
        self.sources.push(TriSource { kind: SourceKind::Generated, number, line: None });
    }

    /// Appends a triangle read from a file, rejecting non-finite corners.
    fn accept(&mut self, src: TriSource, corners: [DVec3; 3]) -> Result<(), SurfaceError> {
        check_finite(&self.name, src, &corners)?;
        self.corners.push(corners);
        self.sources.push(src);
        Ok(())
    }

    /// The soup, or an error when the file held no triangle.
    fn non_empty(self) -> Result<Self, SurfaceError> {
        if self.is_empty() {
            return Err(SurfaceError::NoTriangles { path: self.name });
        }
        Ok(self)
    }

    /// Number of triangles.
    pub fn len(&self) -> usize {
        self.corners.len()
    }

    /// True when there is no triangle.
    pub fn is_empty(&self) -> bool {
        self.corners.is_empty()
    }
}

/// Reads a surface file, choosing the format from the extension.
pub fn read_surface(path: &Path) -> Result<TriangleSoup, SurfaceError> {
    let name = path.display().to_string();
    let ext = path.extension().map(|e| e.to_string_lossy().to_ascii_lowercase()).unwrap_or_default();
    if ext != "stl" && ext != "obj" {
        return Err(SurfaceError::UnknownFormat { path: name, ext });
    }
    let bytes = std::fs::read(path).map_err(|source| SurfaceError::Io { path: name.clone(), source })?;
    if ext == "stl" {
        parse_stl(&name, &bytes)
    } else {
        parse_obj(&name, &bytes)
    }
}

const STL_HEADER: usize = 84;
const STL_RECORD: usize = 50;

/// Parses STL bytes, deciding between the binary and ASCII forms.
///
/// A file is binary when its size matches its header count exactly (some
/// exporters start binary headers with "solid"); otherwise it is ASCII when it
/// starts with `solid` and its first kilobyte is printable text.
pub fn parse_stl(name: &str, bytes: &[u8]) -> Result<TriangleSoup, SurfaceError> {
    if bytes.is_empty() {
        return Err(SurfaceError::Empty { path: name.into() });
    }
    if bytes.len() >= STL_HEADER {
        let declared = u32::from_le_bytes([bytes[80], bytes[81], bytes[82], bytes[83]]) as usize;
        if STL_HEADER + STL_RECORD * declared == bytes.len() {
            return parse_stl_binary(name, bytes, declared);
        }
    }
    if looks_like_ascii_stl(bytes) {
        let text = std::str::from_utf8(bytes).map_err(|e| SurfaceError::Syntax {
            path: name.into(),
            line: line_of_offset(bytes, e.valid_up_to()),
            message: "the file is not valid UTF-8 text".into(),
        })?;
        return parse_stl_ascii(name, text);
    }
    if bytes.len() < STL_HEADER {
        return Err(SurfaceError::StlNoHeader { path: name.into(), actual: bytes.len() as u64 });
    }
    let declared = u32::from_le_bytes([bytes[80], bytes[81], bytes[82], bytes[83]]) as u64;
    let expected = STL_HEADER as u64 + STL_RECORD as u64 * declared;
    let actual = bytes.len() as u64;
    if actual < expected {
        Err(SurfaceError::StlTruncated { path: name.into(), declared, expected, actual })
    } else {
        Err(SurfaceError::StlSizeMismatch { path: name.into(), declared, expected, actual, extra: actual - expected })
    }
}

fn looks_like_ascii_stl(bytes: &[u8]) -> bool {
    let start = bytes.iter().position(|b| !b.is_ascii_whitespace()).unwrap_or(bytes.len());
    let rest = &bytes[start..];
    if rest.len() < 5 || !rest[..5].eq_ignore_ascii_case(b"solid") {
        return false;
    }
    let probe = &rest[..rest.len().min(1024)];
    probe.iter().all(|&b| b == b'\n' || b == b'\r' || b == b'\t' || (0x20..0x7f).contains(&b))
}

fn line_of_offset(bytes: &[u8], offset: usize) -> u32 {
    1 + bytes[..offset.min(bytes.len())].iter().filter(|&&b| b == b'\n').count() as u32
}

fn read_f32(b: &[u8], at: usize) -> f64 {
    f32::from_le_bytes([b[at], b[at + 1], b[at + 2], b[at + 3]]) as f64
}

fn parse_stl_binary(name: &str, bytes: &[u8], count: usize) -> Result<TriangleSoup, SurfaceError> {
    let mut soup = TriangleSoup::named(name);
    soup.corners.reserve(count);
    soup.sources.reserve(count);
    for i in 0..count {
        let rec = STL_HEADER + STL_RECORD * i;
        let mut corners = [DVec3::ZERO; 3];
        for (k, c) in corners.iter_mut().enumerate() {
            let at = rec + 12 + 12 * k;
            *c = DVec3::new(read_f32(bytes, at), read_f32(bytes, at + 4), read_f32(bytes, at + 8));
        }
        let src = TriSource { kind: SourceKind::StlFacet, number: i as u32 + 1, line: None };
        soup.accept(src, corners)?;
    }
    soup.non_empty()
}

fn check_finite(name: &str, tri: TriSource, corners: &[DVec3; 3]) -> Result<(), SurfaceError> {
    for (k, c) in corners.iter().enumerate() {
        for value in c.to_array() {
            if !value.is_finite() {
                return Err(SurfaceError::NonFinite { path: name.into(), tri, corner: k as u8 + 1, value });
            }
        }
    }
    Ok(())
}

/// Tokens of a text file with their line numbers.
struct Tokens<'a> {
    name: &'a str,
    items: Vec<(u32, &'a str)>,
    at: usize,
    last_line: u32,
}

impl<'a> Tokens<'a> {
    fn new(name: &'a str, text: &'a str) -> Self {
        let mut items = Vec::new();
        let mut last_line = 1;
        for (i, line) in text.lines().enumerate() {
            last_line = i as u32 + 1;
            for tok in line.split_whitespace() {
                items.push((last_line, tok));
            }
        }
        Self { name, items, at: 0, last_line }
    }

    fn syntax(&self, line: u32, message: String) -> SurfaceError {
        SurfaceError::Syntax { path: self.name.into(), line, message }
    }

    fn next(&mut self, context: &str) -> Result<(u32, &'a str), SurfaceError> {
        match self.items.get(self.at) {
            Some(&t) => {
                self.at += 1;
                Ok(t)
            }
            None => Err(self.syntax(self.last_line, format!("unexpected end of file {context} (is the file truncated?)"))),
        }
    }

    fn peek(&self) -> Option<(u32, &'a str)> {
        self.items.get(self.at).copied()
    }

    fn expect(&mut self, word: &str, context: &str) -> Result<u32, SurfaceError> {
        let (line, tok) = self.next(context)?;
        if tok.eq_ignore_ascii_case(word) {
            Ok(line)
        } else {
            Err(self.syntax(line, format!("expected '{word}' {context}, found '{tok}'")))
        }
    }

    fn number(&mut self, context: &str) -> Result<f64, SurfaceError> {
        let (line, tok) = self.next(context)?;
        tok.parse::<f64>().map_err(|_| self.syntax(line, format!("'{tok}' is not a number ({context})")))
    }

    /// Skips the rest of the current line (solid names may contain spaces).
    fn skip_line(&mut self, line: u32) {
        while matches!(self.peek(), Some((l, _)) if l == line) {
            self.at += 1;
        }
    }
}

/// Parses an ASCII STL (one or more `solid ... endsolid` blocks).
pub fn parse_stl_ascii(name: &str, text: &str) -> Result<TriangleSoup, SurfaceError> {
    let mut toks = Tokens::new(name, text);
    let mut soup = TriangleSoup::named(name);
    if toks.peek().is_none() {
        return Err(SurfaceError::Empty { path: name.into() });
    }
    while toks.peek().is_some() {
        let line = toks.expect("solid", "at the start of a solid")?;
        toks.skip_line(line);
        loop {
            let (line, tok) = toks.next("inside a solid: missing 'endsolid'")?;
            if tok.eq_ignore_ascii_case("endsolid") {
                toks.skip_line(line);
                break;
            }
            if !tok.eq_ignore_ascii_case("facet") {
                return Err(toks.syntax(line, format!("expected 'facet' or 'endsolid', found '{tok}'")));
            }
            let facet_line = line;
            toks.expect("normal", "after 'facet'")?;
            for _ in 0..3 {
                toks.number("in a facet normal")?;
            }
            toks.expect("outer", "after the facet normal")?;
            toks.expect("loop", "after 'outer'")?;
            let mut corners = Vec::with_capacity(3);
            loop {
                let (line, tok) = toks.next("inside a facet")?;
                if tok.eq_ignore_ascii_case("endloop") {
                    break;
                }
                if !tok.eq_ignore_ascii_case("vertex") {
                    return Err(toks.syntax(line, format!("expected 'vertex' or 'endloop', found '{tok}'")));
                }
                let x = toks.number("in a vertex")?;
                let y = toks.number("in a vertex")?;
                let z = toks.number("in a vertex")?;
                corners.push(DVec3::new(x, y, z));
            }
            toks.expect("endfacet", "after 'endloop'")?;
            if corners.len() != 3 {
                return Err(toks.syntax(facet_line, format!("the facet has {} vertices; STL facets must be triangles", corners.len())));
            }
            let src = TriSource { kind: SourceKind::StlFacet, number: soup.len() as u32 + 1, line: Some(facet_line) };
            soup.accept(src, [corners[0], corners[1], corners[2]])?;
        }
    }
    soup.non_empty()
}

/// Parses a Wavefront OBJ: `v` and `f` records; polygons are fanned from
/// their first corner; other records (normals, texture coordinates, groups,
/// materials) are ignored.
pub fn parse_obj(name: &str, bytes: &[u8]) -> Result<TriangleSoup, SurfaceError> {
    if bytes.is_empty() {
        return Err(SurfaceError::Empty { path: name.into() });
    }
    let text = std::str::from_utf8(bytes).map_err(|e| SurfaceError::Syntax {
        path: name.into(),
        line: line_of_offset(bytes, e.valid_up_to()),
        message: "the file is not valid UTF-8 text".into(),
    })?;
    let syntax = |line: usize, message: String| SurfaceError::Syntax { path: name.into(), line: line as u32 + 1, message };
    let mut verts: Vec<DVec3> = Vec::new();
    let mut soup = TriangleSoup::named(name);
    let mut faces = 0u32;
    for (i, raw) in text.lines().enumerate() {
        let line = raw.split('#').next().unwrap_or("");
        let mut it = line.split_whitespace();
        match it.next() {
            Some("v") => {
                let mut c = [0.0; 3];
                for (k, slot) in c.iter_mut().enumerate() {
                    let tok = it.next().ok_or_else(|| syntax(i, format!("vertex has {k} coordinates, expected 3")))?;
                    *slot = tok.parse().map_err(|_| syntax(i, format!("'{tok}' is not a number")))?;
                }
                verts.push(DVec3::from_array(c));
            }
            Some("f") => {
                faces += 1;
                let mut ids = Vec::new();
                for tok in it {
                    let first = tok.split('/').next().unwrap_or("");
                    let idx: i64 = first.parse().map_err(|_| syntax(i, format!("'{tok}' is not a vertex index")))?;
                    let n = verts.len() as i64;
                    let resolved = if idx > 0 { idx - 1 } else { n + idx };
                    if idx == 0 || resolved < 0 || resolved >= n {
                        return Err(syntax(i, format!("face refers to vertex {idx}, but only {n} vertices are defined before it")));
                    }
                    ids.push(resolved as usize);
                }
                if ids.len() < 3 {
                    return Err(syntax(i, format!("face has {} corners, at least 3 are needed", ids.len())));
                }
                let src = TriSource { kind: SourceKind::ObjFace, number: faces, line: Some(i as u32 + 1) };
                for k in 1..ids.len() - 1 {
                    soup.accept(src, [verts[ids[0]], verts[ids[k]], verts[ids[k + 1]]])?;
                }
            }
            _ => {}
        }
    }
    soup.non_empty()
}

/// Writes a soup as binary STL (used to export the built-in demo part).
pub fn write_stl_binary(corners: &[[DVec3; 3]], out: &mut impl std::io::Write) -> std::io::Result<()> {
    let mut header = [0u8; 80];
    let tag = b"hexpack binary STL";
    header[..tag.len()].copy_from_slice(tag);
    out.write_all(&header)?;
    out.write_all(&(corners.len() as u32).to_le_bytes())?;
    for t in corners {
        let n = (t[1] - t[0]).cross(t[2] - t[0]).normalize_or_zero();
        for v in [n, t[0], t[1], t[2]] {
            for c in v.to_array() {
                out.write_all(&(c as f32).to_le_bytes())?;
            }
        }
        out.write_all(&[0, 0])?;
    }
    Ok(())
}
