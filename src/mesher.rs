//! The whole pipeline behind one call: a surface in, a hex-dominant mesh
//! and its quality report out, or the pipeline stopped early after the
//! packing or the tet mesh ([`StopAfter`]).
//!
//! ```no_run
//! use hexpack::geometry::GeometryOptions;
//! use hexpack::mesher::{mesh_file, MeshOptions};
//! use hexpack::field::SizeSpec;
//!
//! let opts = MeshOptions { size: SizeSpec::Uniform(1.2), ..MeshOptions::default() };
//! let run = mesh_file("part.stl".as_ref(), &GeometryOptions::default(), &opts, &mut |_| {})?;
//! let out = run.into_meshed().expect("the default runs every stage");
//! println!("{}", out.report.summary());
//! hexpack::io::write_mesh("part.msh".as_ref(), &out.mesh, hexpack::io::MshVersion::V41)?;
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

use crate::field::{DirectionSpec, Field, SizeSpec};
use crate::geometry::{Aabb, Geometry, GeometryOptions, SurfaceError, SurfaceSummary, TriangleSoup};
use crate::hexdom::{convert, HexDomMesh, HexDomOptions};
use crate::packing::metrics::PackingMetrics;
use crate::packing::{pack, PackError, PackOptions, Packing, Progress};
use crate::quality::json::TetFigures;
use crate::quality::{QualityReport, StageTimes};
use crate::tetmesh::{tetrahedralize_with_progress, MeshNodes, TetError, TetMesh, TetOptions, TetProgress};
use std::fmt;
use std::path::Path;
use std::time::Instant;

/// A pipeline stage, in order.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stage {
    /// Read, validate, find features (paper Sections 4-5).
    Geometry,
    /// Directionality and size field (Section 5).
    Field,
    /// Cell packing (Section 6).
    Packing,
    /// Tetrahedral mesh of the packed nodes (Section 7).
    TetMesh,
    /// Tet-to-hex/prism merge (Section 8).
    HexDominant,
}

impl fmt::Display for Stage {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Stage::Geometry => "geometry (surface input and features, Sec. 4-5)",
            Stage::Field => "field (directionality and size, Sec. 5)",
            Stage::Packing => "packing (rectangular solid cells, Sec. 6)",
            Stage::TetMesh => "tetrahedral mesh (advancing front, Sec. 7)",
            Stage::HexDominant => "hex-dominant conversion (Sec. 8)",
        })
    }
}

/// Where the pipeline stops.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum StopAfter {
    /// After the packing: the cells.
    Packing,
    /// After the tetrahedral mesh of the cells' centres.
    TetMesh,
    /// After the hex-dominant conversion and its report (the whole run).
    #[default]
    HexDominant,
}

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
    pub stop_after: StopAfter,
}

impl Default for MeshOptions {
    fn default() -> Self {
        Self {
            direction: DirectionSpec::Boundary,
            size: SizeSpec::Auto { nodes: 2000 },
            pack: PackOptions::default(),
            tet: TetOptions::default(),
            hexdom: HexDomOptions::default(),
            stop_after: StopAfter::default(),
        }
    }
}

/// What the pipeline reports while it runs.
#[derive(Clone, Debug)]
pub enum Event {
    /// A stage starts.
    Start(Stage),
    /// The surface as loaded and validated (its features found).
    Surface(Box<SurfaceSummary>),
    /// The packing's backend, as chosen (`Backend::Auto` resolved), in
    /// words.
    Backend(String),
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
    #[error(transparent)]
    Geometry(#[from] SurfaceError),
    #[error("packing: {0}")]
    Packing(#[from] PackError),
    #[error("tetrahedral mesh: {0}")]
    TetMesh(#[from] TetError),
    #[error("the hex-dominant mesh failed its check (a bug; please report it): {0}")]
    Invalid(String),
}

/// The tet stage's products.
#[derive(Clone, Debug)]
pub struct Tetrahedralized {
    pub tets: TetMesh,
    pub figures: TetFigures,
}

/// The hex-dominant stage's products.
#[derive(Clone, Debug)]
pub struct HexDominant {
    pub mesh: HexDomMesh,
    pub report: QualityReport,
}

/// What a run made, up to where it stopped.
#[derive(Clone, Debug)]
pub struct Run {
    /// The surface's bounding box.
    pub domain: Aabb,
    pub field: Field,
    pub packing: Packing,
    pub packing_metrics: PackingMetrics,
    /// The tet mesh, unless the run stopped after the packing.
    pub tets: Option<Tetrahedralized>,
    /// The hex-dominant mesh, when the run went through.
    pub hexdom: Option<HexDominant>,
    /// Seconds per stage (the geometry's where the run loaded the file).
    pub seconds: StageTimes,
}

/// The whole pipeline's products.
#[derive(Clone, Debug)]
pub struct Meshed {
    pub field: Field,
    pub packing: Packing,
    pub packing_metrics: PackingMetrics,
    pub tets: TetMesh,
    pub tet_figures: TetFigures,
    pub mesh: HexDomMesh,
    pub report: QualityReport,
}

impl Run {
    /// The whole pipeline's products, where the run went through.
    pub fn into_meshed(self) -> Option<Meshed> {
        let (t, h) = (self.tets?, self.hexdom?);
        Some(Meshed {
            field: self.field,
            packing: self.packing,
            packing_metrics: self.packing_metrics,
            tets: t.tets,
            tet_figures: t.figures,
            mesh: h.mesh,
            report: h.report,
        })
    }
}

/// Loads and validates the surface at `path` (timed as the geometry
/// stage), then runs the pipeline on it.
pub fn mesh_file(path: &Path, geometry: &GeometryOptions, opts: &MeshOptions, progress: &mut dyn FnMut(Event)) -> Result<Run, MeshError> {
    load_then_run(|| Geometry::load(path, geometry), opts, progress)
}

/// Validates the surface `soup` (timed as the geometry stage), then runs
/// the pipeline on it.
pub fn mesh_soup(
    soup: &TriangleSoup,
    geometry: &GeometryOptions,
    opts: &MeshOptions,
    progress: &mut dyn FnMut(Event),
) -> Result<Run, MeshError> {
    load_then_run(|| Geometry::from_soup(soup, geometry), opts, progress)
}

fn load_then_run(
    load: impl FnOnce() -> Result<Geometry, SurfaceError>,
    opts: &MeshOptions,
    progress: &mut dyn FnMut(Event),
) -> Result<Run, MeshError> {
    progress(Event::Start(Stage::Geometry));
    let t = Instant::now();
    let g = load()?;
    let seconds = t.elapsed().as_secs_f64();
    progress(Event::Surface(Box::new(g.summary())));
    progress(Event::Done(Stage::Geometry, seconds));
    run_timed(&g, opts, seconds, progress)
}

/// Runs the pipeline on `g` up to `opts.stop_after`; an invalid mesh is
/// an error, never returned.
pub fn run(g: &Geometry, opts: &MeshOptions, progress: &mut dyn FnMut(Event)) -> Result<Run, MeshError> {
    run_timed(g, opts, 0.0, progress)
}

/// Runs field, packing, tet mesh and hex-dominant conversion on `g`, then
/// measures the result; an invalid mesh is an error, never returned.
pub fn mesh(g: &Geometry, opts: &MeshOptions, progress: &mut dyn FnMut(Event)) -> Result<Meshed, MeshError> {
    let opts = MeshOptions { stop_after: StopAfter::HexDominant, ..opts.clone() };
    Ok(run(g, &opts, progress)?.into_meshed().expect("a run to the end has every stage"))
}

/// [`run`], the geometry having taken `geometry_seconds`.
fn run_timed(g: &Geometry, opts: &MeshOptions, geometry_seconds: f64, progress: &mut dyn FnMut(Event)) -> Result<Run, MeshError> {
    let t0 = Instant::now();
    let mut times = StageTimes { geometry: geometry_seconds, ..StageTimes::default() };
    let field = timed(Stage::Field, &mut times.field, progress, |_| Field::from_specs(g, &opts.direction, &opts.size));
    let mut pack_opts = opts.pack;
    let choice = pack_opts.backend.resolve();
    pack_opts.backend = choice.backend;
    progress(Event::Backend(choice.description));
    let packing =
        timed(Stage::Packing, &mut times.packing, progress, |progress| pack(g, &field, &pack_opts, &mut |p| progress(Event::Packing(p))))?;
    let packing_metrics = PackingMetrics::measure(&packing, g.query());
    let mut run = Run { domain: g.surface.bbox(), field, packing, packing_metrics, tets: None, hexdom: None, seconds: times };
    let finish = |mut run: Run| {
        run.seconds.total = geometry_seconds + t0.elapsed().as_secs_f64();
        run
    };
    if opts.stop_after == StopAfter::Packing {
        return Ok(finish(run));
    }
    let nodes = MeshNodes::from_packing(&run.packing);
    let tets = timed(Stage::TetMesh, &mut run.seconds.tet_mesh, progress, |progress| {
        tetrahedralize_with_progress(g, &nodes, &opts.tet, &mut |p| progress(Event::TetMesh(p)))
    })?;
    let figures = TetFigures::measure(&tets);
    if opts.stop_after == StopAfter::TetMesh {
        run.tets = Some(Tetrahedralized { tets, figures });
        return Ok(finish(run));
    }
    let mesh = timed(Stage::HexDominant, &mut run.seconds.hex_dominant, progress, |_| convert(&tets, &opts.hexdom));
    run.seconds.total = geometry_seconds + t0.elapsed().as_secs_f64();
    let report = QualityReport::new(&mesh, g.surface.volume(), &tets.stats, run.seconds.clone());
    if !report.check.ok() {
        return Err(MeshError::Invalid(report.check.summary()));
    }
    run.tets = Some(Tetrahedralized { tets, figures });
    run.hexdom = Some(HexDominant { mesh, report });
    Ok(run)
}

/// Runs `f` as `stage`: its start and end reported, its seconds in `slot`.
fn timed<T>(stage: Stage, slot: &mut f64, progress: &mut dyn FnMut(Event), f: impl FnOnce(&mut dyn FnMut(Event)) -> T) -> T {
    progress(Event::Start(stage));
    let t = Instant::now();
    let out = f(progress);
    *slot = t.elapsed().as_secs_f64();
    progress(Event::Done(stage, *slot));
    out
}
