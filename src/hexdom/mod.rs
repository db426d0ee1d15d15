//! Hex-dominant conversion (paper Section 8): tets of the tet mesh are
//! merged into hexes, then prisms; optionally pyramids make the mesh
//! strictly conforming.
//!
//! 1. [`merge`]: node combinations for hexes by Pattern 1 (three tet edges
//!    become three hex edges at a corner) and Pattern 2 (six tets around an
//!    edge that becomes a hex diagonal), sorted by minimum scaled Jacobian
//!    ([`quality`], Section 8.1) and created in that order when condition 1
//!    (the tets on the eight nodes bound a 12-triangle polyhedron whose
//!    triangles pair up into the hex's quads) and condition 2 (no quad shares
//!    three of four nodes with an existing quad) hold; then prisms the same
//!    way (Sections 8.4-8.5).
//! 2. [`pyramids`]: each remaining non-conforming quad (a hex or prism quad
//!    facing two tets) gets a pyramid (`HexDomOptions::conforming`).
//! 3. [`check()`]: exact validity of any hex-dominant mesh (corners, face use,
//!    allowed non-conforming quads, closed boundary, volume).
//!
//! Input: a [`TetMesh`]; output: a [`HexDomMesh`]
//! of plain arrays, element nodes in VTK order.

pub mod check;
pub mod merge;
pub mod pyramids;
pub mod quality;

use crate::tetmesh::{NodePlace, TetMesh};
use glam::DVec3;
use serde::Serialize;

pub use check::{check, MeshCheck};
pub use quality::{element_volume, min_scaled_jacobian, ElementKind, JacobianHistogram, ScaledJacobian};

/// A boundary facet with its surface patch (for boundary conditions).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct BoundaryFacet {
    /// Node ids, counter-clockwise seen from outside; `nodes[3] == NONE`
    /// for a triangle.
    pub nodes: [u32; 4],
    pub patch: u32,
}

impl BoundaryFacet {
    /// The facet's nodes (3 or 4).
    pub fn corners(&self) -> &[u32] {
        if self.nodes[3] == NONE {
            &self.nodes[..3]
        } else {
            &self.nodes
        }
    }
}

/// No node.
pub const NONE: u32 = u32::MAX;

/// A hex-dominant mesh as plain data; element nodes in VTK order (see
/// [`quality`]), every element with a positive scaled Jacobian at every
/// corner.
#[derive(Clone, Debug, Default)]
pub struct HexDomMesh {
    pub nodes: Vec<DVec3>,
    /// Where each node lies (pyramid apices added by `--conforming` are
    /// `Interior`).
    pub place: Vec<NodePlace>,
    pub hexes: Vec<[u32; 8]>,
    pub prisms: Vec<[u32; 6]>,
    pub pyramids: Vec<[u32; 5]>,
    pub tets: Vec<[u32; 4]>,
    /// Boundary triangles and quads with their patch.
    pub boundary: Vec<BoundaryFacet>,
    pub stats: HexDomStats,
}

/// What the conversion did.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct HexDomStats {
    /// Hex node combinations found by Pattern 1 / Pattern 2 (distinct).
    pub hex_candidates_pattern1: usize,
    pub hex_candidates_pattern2: usize,
    /// Hex combinations discarded by condition 1 / condition 2.
    pub hex_rejected_condition1: usize,
    pub hex_rejected_condition2: usize,
    pub prism_candidates: usize,
    pub prism_rejected_condition1: usize,
    pub prism_rejected_condition2: usize,
    /// Non-conforming quads (hex or prism quad facing two tets) after the
    /// merge and at the end.
    pub nonconforming_quads: usize,
    pub nonconforming_left: usize,
    /// Pyramids made from two tets sharing an apex (no new node) and with a
    /// new apex node.
    pub pyramids_merged: usize,
    pub pyramids_new_apex: usize,
    /// Quads left non-conforming: the diagonal's shell reaches an element
    /// other than a tet, or no apex height makes every new element valid.
    pub pyramid_shell_blocked: usize,
    pub pyramid_no_apex: usize,
    /// Hexes and prisms split back into tets because a quad of theirs got
    /// no pyramid.
    pub reverted_elements: usize,
    /// Hexes in all, of which the candidate search and sort (parallel; the
    /// rest is the greedy pass of conditions 1 and 2).
    pub seconds_hexes: f64,
    pub seconds_hex_candidates: f64,
    pub seconds_prisms: f64,
    pub seconds_pyramids: f64,
}

/// Options of the conversion.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HexDomOptions {
    /// Make hexes at all (false: tets only).
    pub hexes: bool,
    /// Then prisms (Section 8.4).
    pub prisms: bool,
    /// Smallest raw minimum scaled Jacobian a new hex or prism may have;
    /// the paper takes any positive value (0).
    pub min_quality: f64,
    /// Remove every non-conforming quad with pyramids.
    pub conforming: bool,
}

impl Default for HexDomOptions {
    fn default() -> Self {
        Self { hexes: true, prisms: true, min_quality: 0.0, conforming: false }
    }
}

impl HexDomMesh {
    /// Element count of each kind, in the order hex, prism, pyramid, tet.
    pub fn counts(&self) -> [usize; 4] {
        [self.hexes.len(), self.prisms.len(), self.pyramids.len(), self.tets.len()]
    }

    /// Every element as (kind, nodes).
    pub fn elements(&self) -> impl Iterator<Item = (ElementKind, &[u32])> {
        self.hexes
            .iter()
            .map(|e| (ElementKind::Hex, &e[..]))
            .chain(self.prisms.iter().map(|e| (ElementKind::Prism, &e[..])))
            .chain(self.pyramids.iter().map(|e| (ElementKind::Pyramid, &e[..])))
            .chain(self.tets.iter().map(|e| (ElementKind::Tet, &e[..])))
    }

    /// Corner positions of an element.
    pub fn points(&self, nodes: &[u32]) -> Vec<DVec3> {
        nodes.iter().map(|&i| self.nodes[i as usize]).collect()
    }
}

/// Converts a tet mesh (Section 8), then adds pyramids if asked. A quad
/// that cannot get a pyramid has its hex or prism split back into its tets
/// and the pyramid step is redone (the neighbours' quads that this exposes
/// get pyramids in turn), at most [`PYRAMID_ROUNDS`] times.
pub fn convert(tets: &TetMesh, opts: &HexDomOptions) -> HexDomMesh {
    let (mut mesh, mut sources) = merge::merge(tets, opts);
    mesh.stats.nonconforming_quads = check::nonconforming_quads(&mesh);
    if opts.conforming {
        let t = std::time::Instant::now();
        for round in 0..PYRAMID_ROUNDS {
            let mut m = mesh.clone();
            let failed = pyramids::make_conforming(&mut m);
            if failed.is_empty() || round + 1 == PYRAMID_ROUNDS {
                mesh = m;
                break;
            }
            mesh.stats.reverted_elements += merge::revert(&mut mesh, &mut sources, &failed);
        }
        mesh.stats.seconds_pyramids = t.elapsed().as_secs_f64();
    }
    // Without pyramids nothing changed since the count above (a face map
    // of the whole mesh: seconds at a million nodes).
    mesh.stats.nonconforming_left = if opts.conforming { check::nonconforming_quads(&mesh) } else { mesh.stats.nonconforming_quads };
    mesh
}

/// Pyramid passes at most (each after splitting back the elements whose
/// quads got none).
pub const PYRAMID_ROUNDS: usize = 6;

/// A tet mesh's tets in VTK order (`TetMesh` keeps Shewchuk's orientation,
/// the opposite one).
pub fn vtk_tet(t: [u32; 4]) -> [u32; 4] {
    [t[0], t[2], t[1], t[3]]
}

/// Sorted copy of a small node set (a face key).
pub(crate) fn sorted<const N: usize>(mut a: [u32; N]) -> [u32; N] {
    a.sort_unstable();
    a
}
