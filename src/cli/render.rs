//! What the command line shows: results on stdout (a closed pipe ends the
//! output quietly, the run goes on), progress and warnings on stderr
//! (a live bar on a terminal through indicatif, plain stage lines when
//! stderr is piped, nothing with `--quiet`), and the stage figures.

use hexpack::mesher::{Event, Run};
use hexpack::packing::metrics::PackingMetrics;
use hexpack::packing::{Packing, Progress};
use hexpack::quality::json::TetFigures;
use hexpack::tetmesh::{TetMesh, TetProgress};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::fmt;
use std::io::{IsTerminal, Write};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

/// Set once stdout's reader has gone (a closed pipe).
static STDOUT_GONE: AtomicBool = AtomicBool::new(false);
/// Set by `--quiet`.
static QUIET: AtomicBool = AtomicBool::new(false);

/// Makes `info` lines and progress silent.
pub fn set_quiet(quiet: bool) {
    QUIET.store(quiet, Ordering::Relaxed);
}

pub fn quiet() -> bool {
    QUIET.load(Ordering::Relaxed)
}

/// Writes `text` and a newline to stdout; once the reader has closed the
/// pipe, nothing (and no panic).
pub fn out(text: fmt::Arguments) {
    if STDOUT_GONE.load(Ordering::Relaxed) {
        return;
    }
    let mut o = std::io::stdout().lock();
    if let Err(e) = o.write_fmt(text).and_then(|_| o.write_all(b"\n")) {
        if e.kind() == std::io::ErrorKind::BrokenPipe {
            STDOUT_GONE.store(true, Ordering::Relaxed);
        }
    }
}

/// A line to stderr, whatever happens to it.
pub fn err(text: fmt::Arguments) {
    let mut e = std::io::stderr().lock();
    let _ = e.write_fmt(text).and_then(|_| e.write_all(b"\n"));
}

/// A result line on stdout.
macro_rules! outln {
    ($($t:tt)*) => { $crate::cli::render::out(format_args!($($t)*)) };
}
/// A figure line on stdout, left out with `--quiet`.
macro_rules! infoln {
    ($($t:tt)*) => { if !$crate::cli::render::quiet() { $crate::cli::render::out(format_args!($($t)*)) } };
}
/// A warning on stderr.
macro_rules! warnln {
    ($($t:tt)*) => { $crate::cli::render::err(format_args!("warning: {}", format_args!($($t)*))) };
}
pub(crate) use {infoln, outln};

/// Multi-line text on stdout, left out with `--quiet`.
pub fn info_block(text: &str) {
    if !quiet() {
        out(format_args!("{}", text.trim_end_matches('\n')));
    }
}

/// The pipeline's progress on stderr: per stage a start and a done line,
/// and a bar on a terminal for the packing's iterations and the front.
pub struct Progression {
    bar: Option<ProgressBar>,
    live: bool,
    /// The surface as loaded, printed when the geometry stage is done.
    surface: Option<Box<hexpack::geometry::SurfaceSummary>>,
}

impl Progression {
    pub fn new() -> Self {
        Self { bar: None, live: std::io::stderr().is_terminal(), surface: None }
    }

    fn status(&self, text: fmt::Arguments) {
        if quiet() {
            return;
        }
        match &self.bar {
            Some(b) => b.println(text.to_string()),
            None => err(text),
        }
    }

    /// A bar of `len` steps (on a terminal only).
    fn start_bar(&mut self, len: u64, prefix: String) {
        self.end_bar();
        if !self.live || quiet() {
            return;
        }
        let bar = ProgressBar::with_draw_target(Some(len), ProgressDrawTarget::stderr_with_hz(5));
        bar.set_style(
            ProgressStyle::with_template("  {prefix:<9} [{bar:30}] {pos:>7}/{len}  {msg}  {elapsed}")
                .expect("a valid template")
                .progress_chars("#>."),
        );
        bar.set_prefix(prefix);
        bar.enable_steady_tick(Duration::from_millis(200));
        self.bar = Some(bar);
    }

    fn end_bar(&mut self) {
        if let Some(b) = self.bar.take() {
            b.finish_and_clear();
        }
    }

    /// Shows one pipeline event.
    pub fn event(&mut self, e: Event) {
        match e {
            Event::Start(stage) => self.status(format_args!("[{stage}] ...")),
            Event::Surface(s) => self.surface = Some(s),
            Event::Backend(description) => self.status(format_args!("backend: {description}")),
            Event::Packing(Progress::StageStart { stage, cells }) => {
                self.end_bar();
                self.status(format_args!("  packing {stage:?}: {cells} cells"));
            }
            Event::Packing(Progress::Iteration { stage, iteration, max, mean_speed, cells }) => {
                if self.bar.is_none() {
                    self.start_bar(max as u64, format!("{stage:?}"));
                }
                if let Some(b) = &self.bar {
                    b.set_length(max as u64);
                    b.set_position(iteration.min(max) as u64);
                    b.set_message(format!("cells {cells:>8}  mean speed {mean_speed:.2e}"));
                }
            }
            Event::TetMesh(TetProgress::Front { reached, nodes, tets, open_faces }) => {
                if self.bar.is_none() {
                    self.start_bar(nodes as u64, "front".into());
                }
                if let Some(b) = &self.bar {
                    b.set_position(reached.min(nodes) as u64);
                    b.set_message(format!("nodes reached  tets {tets:>9}  open faces {open_faces:>8}"));
                }
            }
            Event::TetMesh(TetProgress::Flips) => {
                self.end_bar();
                self.status(format_args!("  front done; flips ..."));
            }
            Event::TetMesh(TetProgress::Check) => self.status(format_args!("  flips done; checking ...")),
            Event::Done(stage, secs) => {
                self.end_bar();
                self.status(format_args!("[{stage}] done  [{secs:.2} s]"));
                if let Some(s) = self.surface.take() {
                    surface(&s, secs);
                }
            }
        }
    }
}

impl Drop for Progression {
    fn drop(&mut self) {
        self.end_bar();
    }
}

/// The surface line.
pub fn surface(s: &hexpack::geometry::SurfaceSummary, seconds: f64) {
    for w in &s.warnings {
        warnln!("{w}");
    }
    infoln!(
        "surface: {} triangles, volume {:.4}, {} shell(s), {} corners, {} feature curves ({} closed), {} patches  [{:.2} s]",
        s.triangles,
        s.volume,
        s.shells,
        s.corners,
        s.feature_curves,
        s.closed_curves,
        s.patches,
        seconds
    );
}

/// The field's line (the edge lengths and the frame at the bbox centre).
pub fn field(run: &Run) {
    let f = &run.field;
    let m = f.at(run.domain.centre());
    let v = |v: glam::DVec3| format!("({:.3}, {:.3}, {:.3})", v.x, v.y, v.z);
    infoln!(
        "field: edge length {:.4}..{:.4}; at the bbox centre u {} v {} w {} d {:.4}  [{:.2} s]",
        f.size.min(),
        f.size.max(),
        v(m.frame.u),
        v(m.frame.v),
        v(m.frame.w),
        m.size,
        run.seconds.field
    );
}

/// The packing stage's per-stage lines and figures.
pub fn packing(packing: &Packing, m: &PackingMetrics, seconds: f64) {
    for s in &packing.stages {
        infoln!(
            "packing {:<8?} {:>4} iterations ({}), seeded {} in {:.2} s, +{} -{}, {} cells  [{:.2} s]",
            s.stage,
            s.iterations,
            if s.converged { "converged" } else { "cap" },
            s.seeded,
            s.seed_seconds,
            s.added,
            s.removed,
            s.cells,
            s.seconds
        );
    }
    for w in &packing.warnings {
        warnln!("{w}");
    }
    if let Some(g) = &packing.gpu {
        infoln!("packing: interior stage on the GPU ({g})");
    }
    infoln!(
        "packing: {} cells ({} corner, {} edge, {} face, {} interior), {} iterations  [{:.2} s]",
        m.cells,
        m.corners,
        m.edges,
        m.faces,
        m.interior,
        m.iterations,
        seconds
    );
    infoln!(
        "packing: median 6-NN distance {:.3} d, closest pair {:.3} d, interior lattice regularity {:.1}%, surface offset {:.1e}, interior outside {}",
        m.median_nn,
        m.min_pair,
        100.0 * m.regular_fraction,
        m.max_surface_offset,
        m.interior_outside
    );
}

/// The tet mesh stage's lines and radius-ratio histogram.
pub fn tetmesh(mesh: &TetMesh, figures: &TetFigures, seconds: f64) {
    let s = &mesh.stats;
    let angles = &figures.boundary_min_angle;
    infoln!(
        "tet mesh: boundary {} triangles (smallest angle {:.1} deg, mean smallest {:.1} deg, {} waited for a wider search)  [{:.2} s]",
        mesh.boundary.len(),
        angles.min,
        angles.mean,
        s.surface_relaxed,
        s.seconds_surface
    );
    if let Some(k) = &s.kernel {
        let cavities = if s.boundary_not_delaunay == 0 {
            String::new()
        } else {
            format!(
                "; {} boundary triangles no Delaunay faces: {} tets cut out around them, the front made {} in their cavities ({} nodes)",
                s.boundary_not_delaunay, s.cavity_cut, s.cavity_tets, s.cavity_nodes
            )
        };
        infoln!(
            "tet mesh: Delaunay kernel {} tets ({} nodes in {} parallel passes, {} one by one){cavities}  [{:.2} s]",
            s.front_tets,
            k.parallel_nodes,
            k.passes,
            k.sequential_nodes,
            s.seconds_front
        );
    } else {
        if let Some(why) = &s.delaunay_fallback {
            infoln!("tet mesh: the Delaunay kernel handed the part to the front: {why}");
        }
        infoln!(
        "tet mesh: front {} tets in {} rounds ({} picks redone), {} postponed, {} by wider search, {} taken out by backtracking, {} inserted nodes  [{:.2} s]",
        s.front_tets,
        s.front_rounds,
        s.repicked,
        s.postponed,
        s.relaxed,
        s.backtracked_tets,
        s.inserted_nodes,
        s.seconds_front
    );
    }
    infoln!(
        "tet mesh: flips 2-3 {}, 3-2 {}, 4-4 {}, edge removal (5-7) {}  [{:.2} s]",
        s.flips_23,
        s.flips_32,
        s.flips_44,
        s.edge_removals,
        s.seconds_flips
    );
    let v = &s.validation;
    let h = &figures.radius_ratio;
    infoln!(
        "tet mesh: {} nodes, {} tets, valid ({} interior faces, volume {:.6}, enclosed {:.6}, error {:.1e}), radius ratio > 7: {:.2} %, max {:.1}  [{:.2} s]",
        mesh.nodes.len(),
        mesh.tets.len(),
        v.interior_faces,
        v.volume,
        v.enclosed,
        v.volume_error,
        100.0 * h.fraction_above_7(),
        h.max,
        seconds
    );
    infoln!("radius ratio (circumradius / inradius; 3 = regular):");
    info_block(&h.render());
}

/// The hex-dominant stage's lines and the report's summary.
pub fn hexdom(run: &Run, conforming: bool) {
    let Some(h) = &run.hexdom else { return };
    let s = &h.mesh.stats;
    infoln!(
        "hex-dominant: hex candidates {} (pattern 1) + {} (pattern 2), rejected by condition 1 / 2: {} / {}; prism candidates {}, rejected {} / {}  [{:.2} s: hex candidates {:.2}, hexes {:.2}, prisms {:.2}]",
        s.hex_candidates_pattern1,
        s.hex_candidates_pattern2,
        s.hex_rejected_condition1,
        s.hex_rejected_condition2,
        s.prism_candidates,
        s.prism_rejected_condition1,
        s.prism_rejected_condition2,
        run.seconds.hex_dominant,
        s.seconds_hex_candidates,
        s.seconds_hexes - s.seconds_hex_candidates,
        s.seconds_prisms
    );
    if conforming {
        infoln!(
            "hex-dominant: pyramids on {} non-conforming quads ({} from two tets, {} with a new apex node), {} elements split back, {} quads left",
            s.nonconforming_quads,
            s.pyramids_merged,
            s.pyramids_new_apex,
            s.reverted_elements,
            s.nonconforming_left
        );
    }
    info_block(&h.report.summary());
}

/// Every stage's figures of a run, in order.
pub fn run(run: &Run, conforming: bool) {
    field(run);
    packing(&run.packing, &run.packing_metrics, run.seconds.packing);
    if let Some(t) = &run.tets {
        tetmesh(&t.tets, &t.figures, run.seconds.tet_mesh);
    }
    hexdom(run, conforming);
}
