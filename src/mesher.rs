//! The whole pipeline behind one call: a validated surface in, a
//! hex-dominant mesh and its quality report out.
//!
//! ```no_run
//! use hexpack::geometry::{Geometry, GeometryOptions};
//! use hexpack::mesher::{mesh, MeshOptions};
//! use hexpack::field::SizeSpec;
//!
//! let g = Geometry::load("part.stl".as_ref(), &GeometryOptions::default())?;
//! let opts = MeshOptions { size: SizeSpec::Uniform(1.2), ..MeshOptions::default() };
//! let out = mesh(&g, &opts, &mut |_| {})?;
//! println!("{}", out.report.summary());
//! hexpack::io::write_mesh("part.msh".as_ref(), &out.mesh, hexpack::io::MshVersion::V41)?;
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

use crate::field::{DirectionSpec, Field, SizeSpec};
use crate::geometry::Geometry;
use crate::hexdom::{convert, HexDomMesh, HexDomOptions};
use crate::packing::{pack, PackError, PackOptions, Packing, Progress};
use crate::pipeline::Stage;
use crate::quality::{QualityReport, StageTimes};
use crate::tetmesh::{tetrahedralize_with_progress, MeshNodes, TetError, TetMesh, TetOptions, TetProgress};
use std::time::Instant;

/// Options of every stage, with the paper's defaults.
#[derive(Clone, Debug)]
pub struct MeshOptions {
    /// Directionality M's rotation (Section 5); default boundary-aligned.
    pub direction: DirectionSpec,
    /// Edge length; default about 2 000 nodes.
    pub size: SizeSpec,
    pub pack: PackOptions,
    pub tet: TetOptions,
    pub hexdom: HexDomOptions,
}

impl Default for MeshOptions {
    fn default() -> Self {
        Self {
            direction: DirectionSpec::Boundary,
            size: SizeSpec::Auto { nodes: 2000 },
            pack: PackOptions::default(),
            tet: TetOptions::default(),
            hexdom: HexDomOptions::default(),
        }
    }
}

/// What the pipeline reports while it runs.
#[derive(Clone, Copy, Debug)]
pub enum Event {
    /// A stage starts.
    Start(Stage),
    /// Packing progress (per iteration).
    Packing(Progress),
    /// Tet mesh progress (the front every few thousand rounds, then the
    /// flips and the check).
    TetMesh(TetProgress),
    /// A stage finished after this many seconds.
    Done(Stage, f64),
}

/// Why the pipeline stopped.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum MeshError {
    #[error("packing: {0}")]
    Packing(#[from] PackError),
    #[error("tetrahedral mesh: {0}")]
    TetMesh(#[from] TetError),
    #[error("the hex-dominant mesh failed its check (a bug; please report it): {0}")]
    Invalid(String),
}

/// The pipeline's products.
#[derive(Clone, Debug)]
pub struct Meshed {
    pub field: Field,
    pub packing: Packing,
    pub tets: TetMesh,
    pub mesh: HexDomMesh,
    pub report: QualityReport,
}

/// Runs field, packing, tet mesh and hex-dominant conversion on `g`, then
/// measures the result; an invalid mesh is an error, never returned.
pub fn mesh(g: &Geometry, opts: &MeshOptions, progress: &mut dyn FnMut(Event)) -> Result<Meshed, MeshError> {
    let t0 = Instant::now();
    let mut times = StageTimes::default();
    progress(Event::Start(Stage::Field));
    let t = Instant::now();
    let field = Field::from_specs(g, &opts.direction, &opts.size);
    times.field = t.elapsed().as_secs_f64();
    progress(Event::Done(Stage::Field, times.field));
    progress(Event::Start(Stage::Packing));
    let t = Instant::now();
    let packing = pack(g, &field, &opts.pack, &mut |p| progress(Event::Packing(p)))?;
    times.packing = t.elapsed().as_secs_f64();
    progress(Event::Done(Stage::Packing, times.packing));
    progress(Event::Start(Stage::TetMesh));
    let t = Instant::now();
    let tets = tetrahedralize_with_progress(g, &MeshNodes::from_packing(&packing), &opts.tet, &mut |p| progress(Event::TetMesh(p)))?;
    times.tet_mesh = t.elapsed().as_secs_f64();
    progress(Event::Done(Stage::TetMesh, times.tet_mesh));
    progress(Event::Start(Stage::HexDominant));
    let t = Instant::now();
    let mesh = convert(&tets, &opts.hexdom);
    times.hex_dominant = t.elapsed().as_secs_f64();
    progress(Event::Done(Stage::HexDominant, times.hex_dominant));
    times.total = t0.elapsed().as_secs_f64();
    let report = QualityReport::new(&mesh, g.surface.volume(), &tets.stats, times);
    if !report.check.ok() {
        return Err(MeshError::Invalid(report.check.summary()));
    }
    Ok(Meshed { field, packing, tets, mesh, report })
}
