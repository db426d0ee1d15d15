//! Quality report of a hex-dominant mesh in the paper's form (Section 9):
//! Table I (counts and volumes per element type), histograms of the minimum
//! scaled Jacobian of hexes and prisms (raw, Section 8.1, as the paper's
//! Figures 18-21 (g, h)) and of the radius ratio of tets (Figures (f)), the
//! validity check, and the per-stage times (Table III's columns). Written
//! as JSON, as an SVG with the three histograms, and as a one-screen text
//! summary.

pub mod json;
pub mod svg;

use crate::hexdom::{check, element_volume, min_scaled_jacobian, ElementKind, HexDomMesh, HexDomStats, JacobianHistogram, MeshCheck};
use crate::tetmesh::{radius_ratio, RadiusRatioHistogram, TetStats};
use serde::Serialize;

/// One row of Table I: an element type's count and volume.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct TypeRow {
    pub count: usize,
    pub volume: f64,
    /// Percent of all elements / of the total volume.
    pub count_percent: f64,
    pub volume_percent: f64,
}

/// Table I of the paper for one mesh.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct TableRow {
    pub hex: TypeRow,
    pub prism: TypeRow,
    pub pyramid: TypeRow,
    pub tet: TypeRow,
    pub elements: usize,
    pub volume: f64,
}

/// Seconds per pipeline stage; the paper's Table III columns are
/// `packing`, `tet_mesh` (advancing front) and `hex_dominant` (conversion).
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct StageTimes {
    pub geometry: f64,
    pub field: f64,
    pub packing: f64,
    pub tet_mesh: f64,
    pub hex_dominant: f64,
    pub total: f64,
}

/// Everything the report says about a mesh.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct QualityReport {
    pub nodes: usize,
    pub table: TableRow,
    /// Raw minimum scaled Jacobian per element type (maxima 1 / 0.866 /
    /// 0.707 / 0.707).
    pub hex_scaled_jacobian: JacobianHistogram,
    pub prism_scaled_jacobian: JacobianHistogram,
    pub pyramid_scaled_jacobian: JacobianHistogram,
    pub tet_scaled_jacobian: JacobianHistogram,
    /// Smallest Verdict-normalised scaled Jacobian per type (each type's
    /// ideal is 1).
    pub normalised_min: NormalisedMin,
    pub tet_radius_ratio: RadiusRatioHistogram,
    pub check: MeshCheck,
    /// Volume of the input surface, and the mesh's relative difference to
    /// it (chords of curved patches and bilinear boundary quads).
    pub domain_volume: f64,
    pub volume_vs_domain: f64,
    pub hexdom: HexDomStats,
    pub tetmesh: TetStats,
    pub seconds: StageTimes,
}

/// Smallest normalised minimum scaled Jacobian per element type.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct NormalisedMin {
    pub hex: f64,
    pub prism: f64,
    pub pyramid: f64,
    pub tet: f64,
}

impl QualityReport {
    /// Measures `mesh`; `domain_volume` is the input surface's volume.
    pub fn new(mesh: &HexDomMesh, domain_volume: f64, tetmesh: &TetStats, seconds: StageTimes) -> Self {
        let mut rows = [TypeRow::default(), TypeRow::default(), TypeRow::default(), TypeRow::default()];
        let mut sj: [Vec<f64>; 4] = Default::default();
        let mut rr = Vec::with_capacity(mesh.tets.len());
        for (kind, e) in mesh.elements() {
            let p = mesh.points(e);
            let r = &mut rows[kind as usize];
            r.count += 1;
            r.volume += element_volume(kind, &p);
            sj[kind as usize].push(min_scaled_jacobian(kind, &p));
            if kind == ElementKind::Tet {
                rr.push(radius_ratio([p[0], p[1], p[2], p[3]]));
            }
        }
        let elements: usize = rows.iter().map(|r| r.count).sum();
        let volume: f64 = rows.iter().map(|r| r.volume).sum();
        for r in &mut rows {
            r.count_percent = 100.0 * r.count as f64 / elements.max(1) as f64;
            r.volume_percent = 100.0 * r.volume / if volume != 0.0 { volume } else { 1.0 };
        }
        let min_norm = |k: ElementKind| sj[k as usize].iter().map(|v| v / k.ideal()).fold(f64::INFINITY, f64::min);
        let normalised_min = NormalisedMin {
            hex: min_norm(ElementKind::Hex),
            prism: min_norm(ElementKind::Prism),
            pyramid: min_norm(ElementKind::Pyramid),
            tet: min_norm(ElementKind::Tet),
        };
        let [hex, prism, pyramid, tet] = rows;
        let hist = |k: ElementKind| JacobianHistogram::new(sj[k as usize].iter().copied());
        Self {
            nodes: mesh.nodes.len(),
            table: TableRow { hex, prism, pyramid, tet, elements, volume },
            hex_scaled_jacobian: hist(ElementKind::Hex),
            prism_scaled_jacobian: hist(ElementKind::Prism),
            pyramid_scaled_jacobian: hist(ElementKind::Pyramid),
            tet_scaled_jacobian: hist(ElementKind::Tet),
            normalised_min,
            tet_radius_ratio: RadiusRatioHistogram::new(rr),
            check: check(mesh),
            domain_volume,
            volume_vs_domain: (volume - domain_volume) / if domain_volume != 0.0 { domain_volume } else { 1.0 },
            hexdom: mesh.stats.clone(),
            tetmesh: tetmesh.clone(),
            seconds,
        }
    }

    /// A one-screen text summary (Table I's row, quality, validity, times).
    pub fn summary(&self) -> String {
        let t = &self.table;
        let mut s = String::new();
        let row = |name: &str, r: &TypeRow| {
            format!("  {name:<8} {:>8} ({:5.1} %)   {:>12.4} ({:5.1} %)\n", r.count, r.count_percent, r.volume, r.volume_percent)
        };
        s += &format!(
            "mesh: {} nodes, {} elements, volume {:.4} (input {:.4}, {:+.3} %)\n",
            self.nodes,
            t.elements,
            t.volume,
            self.domain_volume,
            100.0 * self.volume_vs_domain
        );
        s += "  type       elements               volume\n";
        s += &row("hex", &t.hex);
        s += &row("prism", &t.prism);
        if t.pyramid.count > 0 {
            s += &row("pyramid", &t.pyramid);
        }
        s += &row("tet", &t.tet);
        let h = |name: &str, j: &JacobianHistogram, ideal: f64| {
            if j.count == 0 {
                return String::new();
            }
            format!("  {name:<8} min {:.3}  mean {:.3}  (ideal {:.3}; normalised min {:.3})\n", j.min, j.mean, ideal, j.min / ideal)
        };
        s += "scaled Jacobian (raw, Section 8.1):\n";
        s += &h("hex", &self.hex_scaled_jacobian, 1.0);
        s += &h("prism", &self.prism_scaled_jacobian, ElementKind::Prism.ideal());
        s += &h("pyramid", &self.pyramid_scaled_jacobian, ElementKind::Pyramid.ideal());
        s += &h("tet", &self.tet_scaled_jacobian, ElementKind::Tet.ideal());
        s += &format!(
            "tet radius ratio: mean {:.2}, > 7: {:.2} %, max {:.1}\n",
            self.tet_radius_ratio.mean,
            100.0 * self.tet_radius_ratio.fraction_above_7(),
            self.tet_radius_ratio.max
        );
        let c = &self.check;
        s += &format!(
            "check: {} (non-conforming quads {}, worst scaled Jacobian {:.3e}, volume error {:.1e})\n",
            if c.ok() { "valid" } else { "INVALID" },
            c.nonconforming_quads,
            c.worst_quality,
            c.volume_error
        );
        if !c.ok() {
            s += &format!("  {}\n", c.summary());
        }
        let z = &self.seconds;
        s += &format!(
            "seconds: geometry {:.2}, field {:.2}, packing {:.2}, tet mesh {:.2}, hex-dominant {:.2}, total {:.2}\n",
            z.geometry, z.field, z.packing, z.tet_mesh, z.hex_dominant, z.total
        );
        s
    }
}
