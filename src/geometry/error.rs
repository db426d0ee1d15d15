//! Errors of the geometry stage: reading and validating an input surface.
//!
//! Every variant names the file and the offending item (triangle with its
//! position in the file, edge or vertex with coordinates) so a user can find
//! the problem in their CAD export.

use std::fmt;

/// Where a triangle came from in its input file.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TriSource {
    /// What the file calls the item the triangle came from.
    pub kind: SourceKind,
    /// 1-based number of that item in the file (facet or face number).
    pub number: u32,
    /// 1-based line of the item, for text formats.
    pub line: Option<u32>,
}

/// The file item a triangle came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SourceKind {
    /// A facet of an STL file.
    StlFacet,
    /// A face of an OBJ file (faces with more than three corners are fanned).
    ObjFace,
    /// A triangle of a surface built in memory.
    Generated,
}

impl fmt::Display for TriSource {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let what = match self.kind {
            SourceKind::StlFacet => "facet",
            SourceKind::ObjFace => "face",
            SourceKind::Generated => "triangle",
        };
        write!(f, "{what} {}", self.number)?;
        if let Some(line) = self.line {
            write!(f, " (line {line})")?;
        }
        Ok(())
    }
}

/// A point printed compactly in messages.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pt(pub [f64; 3]);

impl fmt::Display for Pt {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "({}, {}, {})", self.0[0], self.0[1], self.0[2])
    }
}

/// One edge named in an error: its end points and the triangles using it.
#[derive(Clone, Debug, PartialEq)]
pub struct EdgeReport {
    /// The two end points.
    pub ends: [Pt; 2],
    /// The triangles that use the edge.
    pub triangles: Vec<TriSource>,
}

impl fmt::Display for EdgeReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "edge {}-{} used by ", self.ends[0], self.ends[1])?;
        for (i, t) in self.triangles.iter().enumerate() {
            if i > 0 {
                f.write_str(", ")?;
            }
            write!(f, "{t}")?;
        }
        Ok(())
    }
}

fn list<T: fmt::Display>(items: &[T]) -> String {
    items.iter().map(|e| e.to_string()).collect::<Vec<_>>().join("; ")
}

/// Why an input surface could not be read or is not a valid closed domain.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SurfaceError {
    /// The file could not be opened or read.
    #[error("{path}: cannot read the file: {source}")]
    Io {
        path: String,
        #[source]
        source: std::io::Error,
    },
    /// The file has no bytes.
    #[error("{path}: the file is empty")]
    Empty { path: String },
    /// The extension is not one we read.
    #[error("{path}: unknown surface format '{ext}' (hexpack reads .stl and .obj)")]
    UnknownFormat { path: String, ext: String },
    /// A file too short to hold a binary STL header.
    #[error("{path}: not an STL file: a binary STL needs an 84-byte header, the file has only {actual} bytes, and it is not ASCII STL (which starts with 'solid')")]
    StlNoHeader { path: String, actual: u64 },
    /// A binary STL shorter than its header says.
    #[error(
        "{path}: binary STL is truncated: the header declares {declared} triangles, which need {expected} bytes, but the file has {actual} bytes"
    )]
    StlTruncated { path: String, declared: u64, expected: u64, actual: u64 },
    /// A binary STL longer than its header says.
    #[error(
        "{path}: binary STL size disagrees with its header: {declared} triangles need {expected} bytes, but the file has {actual} bytes ({extra} bytes too many)"
    )]
    StlSizeMismatch { path: String, declared: u64, expected: u64, actual: u64, extra: u64 },
    /// A text file that does not follow its format's grammar.
    #[error("{path}: line {line}: {message}")]
    Syntax { path: String, line: u32, message: String },
    /// A coordinate is NaN or infinite.
    #[error("{path}: {tri}: corner {corner} has a non-finite coordinate ({value})")]
    NonFinite { path: String, tri: TriSource, corner: u8, value: f64 },
    /// No triangle at all.
    #[error("{path}: the file contains no triangles")]
    NoTriangles { path: String },
    /// Triangles with coinciding or collinear corners.
    #[error("{path}: {count} degenerate triangle(s): {}", list(.examples))]
    Degenerate { path: String, count: usize, examples: Vec<DegenerateReport> },
    /// Edges used by a single triangle: the surface has holes.
    #[error(
        "{path}: the surface is not closed: {count} boundary edge(s) are used by only one triangle, e.g. {}",
        list(.examples)
    )]
    NotClosed { path: String, count: usize, examples: Vec<EdgeReport> },
    /// Edges used by more than two triangles.
    #[error(
        "{path}: the surface is non-manifold: {count} edge(s) are shared by more than two triangles, e.g. {}",
        list(.examples)
    )]
    NonManifoldEdge { path: String, count: usize, examples: Vec<EdgeReport> },
    /// A vertex whose triangles form more than one fan (two solids touching in a point).
    #[error(
        "{path}: non-manifold vertex at {at}: its triangles form {fans} separate fans (solids touching at a point), e.g. {first} and {second}"
    )]
    NonManifoldVertex { path: String, at: Pt, fans: usize, first: TriSource, second: TriSource },
    /// Triangles that pass through each other (or touch away from shared
    /// vertices and edges): the surface does not bound a domain.
    #[error(
        "{path}: the surface intersects itself: {count} pair(s) of triangles meet away from their shared vertices and edges, e.g. {first} and {second}"
    )]
    SelfIntersection { path: String, count: usize, first: TriSource, second: TriSource },
    /// Two neighbours that disagree about which side is outside.
    #[error(
        "{path}: inconsistent orientation: {first} and {second} share the edge {}-{} but traverse it in the same direction, so their normals point to opposite sides",
        .ends[0], .ends[1]
    )]
    InconsistentOrientation { path: String, first: TriSource, second: TriSource, ends: [Pt; 2] },
}

/// One degenerate triangle named in an error.
#[derive(Clone, Debug, PartialEq)]
pub struct DegenerateReport {
    pub tri: TriSource,
    pub reason: &'static str,
}

impl fmt::Display for DegenerateReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} {}", self.tri, self.reason)
    }
}
