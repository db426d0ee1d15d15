//! The surface summary printed by `hexpack info` (text and JSON).

use super::Geometry;
use serde::Serialize;
use std::fmt;

/// One shell in the summary.
#[derive(Clone, Debug, Serialize)]
pub struct ShellSummary {
    pub triangles: usize,
    pub volume: f64,
    pub area: f64,
    pub void: bool,
}

/// One patch in the summary.
#[derive(Clone, Debug, Serialize)]
pub struct PatchSummary {
    pub triangles: usize,
    pub area: f64,
}

/// One feature curve in the summary.
#[derive(Clone, Debug, Serialize)]
pub struct CurveSummary {
    pub edges: usize,
    pub length: f64,
    pub closed: bool,
    pub patches: [u32; 2],
}

/// What `hexpack info` reports. The counts are top-level keys of the JSON
/// form (`triangles`, `volume`, `bbox`, `shells`, `patches`,
/// `feature_curves`, `corners`); per-item details are under `*_detail`.
#[derive(Clone, Debug, Serialize)]
pub struct SurfaceSummary {
    pub name: String,
    pub triangles: usize,
    pub vertices: usize,
    pub volume: f64,
    pub area: f64,
    pub bbox: BboxSummary,
    pub shells: usize,
    pub patches: usize,
    pub feature_curves: usize,
    pub closed_curves: usize,
    pub corners: usize,
    pub feature_angle_deg: f64,
    pub warnings: Vec<String>,
    pub shell_detail: Vec<ShellSummary>,
    pub patch_detail: Vec<PatchSummary>,
    pub curve_detail: Vec<CurveSummary>,
}

/// A bounding box in the summary.
#[derive(Clone, Debug, Serialize)]
pub struct BboxSummary {
    pub min: [f64; 3],
    pub max: [f64; 3],
}

impl SurfaceSummary {
    /// Summarises a geometry.
    pub fn of(g: &Geometry) -> Self {
        let s = &g.surface;
        let f = &g.features;
        let bbox = s.bbox();
        SurfaceSummary {
            name: s.name.clone(),
            triangles: s.triangles.len(),
            vertices: s.vertices.len(),
            volume: s.volume(),
            area: s.area(),
            bbox: BboxSummary { min: bbox.min.to_array(), max: bbox.max.to_array() },
            shells: s.shells.len(),
            patches: f.patches.len(),
            feature_curves: f.curves.len(),
            closed_curves: f.closed_curves(),
            corners: f.corners.len(),
            feature_angle_deg: f.options.feature_angle_deg,
            warnings: s.warnings.clone(),
            shell_detail: s
                .shells
                .iter()
                .map(|sh| ShellSummary { triangles: sh.triangles.len(), volume: sh.volume, area: sh.area, void: sh.is_void() })
                .collect(),
            patch_detail: f.patches.iter().map(|p| PatchSummary { triangles: p.triangles.len(), area: p.area }).collect(),
            curve_detail: f
                .curves
                .iter()
                .map(|c| CurveSummary { edges: c.edges.len(), length: c.length, closed: c.closed, patches: c.patches })
                .collect(),
        }
    }
}

impl fmt::Display for SurfaceSummary {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(f, "surface        {}", self.name)?;
        writeln!(f, "triangles      {} ({} vertices)", self.triangles, self.vertices)?;
        writeln!(f, "volume         {:.6}", self.volume)?;
        writeln!(f, "area           {:.6}", self.area)?;
        writeln!(
            f,
            "bbox           ({:.4}, {:.4}, {:.4}) .. ({:.4}, {:.4}, {:.4})",
            self.bbox.min[0], self.bbox.min[1], self.bbox.min[2], self.bbox.max[0], self.bbox.max[1], self.bbox.max[2]
        )?;
        let voids = self.shell_detail.iter().filter(|s| s.void).count();
        writeln!(f, "shells         {} ({} void)", self.shells, voids)?;
        writeln!(f, "feature angle  {} deg", self.feature_angle_deg)?;
        writeln!(f, "corners        {}", self.corners)?;
        writeln!(
            f,
            "feature curves {} ({} open, {} closed)",
            self.feature_curves,
            self.feature_curves - self.closed_curves,
            self.closed_curves
        )?;
        writeln!(f, "patches        {}", self.patches)?;
        for (i, p) in self.patch_detail.iter().enumerate() {
            writeln!(f, "  patch {:<3} {:>7} triangles  area {:.4}", i, p.triangles, p.area)?;
        }
        for (i, c) in self.curve_detail.iter().enumerate() {
            writeln!(
                f,
                "  curve {:<3} {:>7} edges  length {:.4}  {}  patches {} | {}",
                i,
                c.edges,
                c.length,
                if c.closed { "closed" } else { "open  " },
                c.patches[0],
                c.patches[1]
            )?;
        }
        if self.warnings.is_empty() {
            writeln!(f, "warnings       none")?;
        } else {
            for w in &self.warnings {
                writeln!(f, "warning        {w}")?;
            }
        }
        Ok(())
    }
}
