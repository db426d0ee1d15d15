//! The `--report` JSON documents, one per place the pipeline can stop:
//! the packing's figures, the tet mesh's, and the whole run's (Table I,
//! histograms, check, stage times).

use super::QualityReport;
use crate::packing::metrics::PackingMetrics;
use crate::packing::Packing;
use crate::tetmesh::{AngleHistogram, RadiusRatioHistogram, TetMesh};
use serde::Serialize;
use serde_json::{json, Value};

/// The tet mesh's quality figures (paper Section 7), measured once for
/// the printout and the report.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TetFigures {
    pub radius_ratio: RadiusRatioHistogram,
    pub boundary_min_angle: AngleHistogram,
}

impl TetFigures {
    pub fn measure(mesh: &TetMesh) -> Self {
        Self { radius_ratio: mesh.radius_ratios(), boundary_min_angle: mesh.boundary_angles() }
    }
}

/// A packing run's report: the figures, each stage and the convergence
/// history.
pub fn packing_report(metrics: &PackingMetrics, packing: &Packing) -> Value {
    json!({
        "metrics": metrics,
        "stages": packing.stages,
        "history": packing.history,
    })
}

/// A run stopped after the tet mesh.
pub fn tet_report(mesh: &TetMesh, figures: &TetFigures) -> Value {
    json!({
        "nodes": mesh.nodes.len(),
        "tets": mesh.tets.len(),
        "boundary_triangles": mesh.boundary.len(),
        "validation": mesh.stats.validation,
        "radius_ratio": figures.radius_ratio,
        "boundary_min_angle": figures.boundary_min_angle,
        "stats": mesh.stats,
    })
}

/// The whole run's report.
pub fn mesh_report(report: &QualityReport, packing: &PackingMetrics, tets: &TetMesh, figures: &TetFigures) -> Value {
    json!({
        "report": report,
        "packing": packing,
        "tet_mesh": {
            "nodes": tets.nodes.len(),
            "tets": tets.tets.len(),
            "validation": tets.stats.validation,
            "radius_ratio": figures.radius_ratio,
            "boundary_min_angle": figures.boundary_min_angle,
        },
    })
}
