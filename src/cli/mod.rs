//! Command-line front end. Errors are reported as one `error:` line (with
//! causes) on stderr and a non-zero exit code; nothing is written on failure.

use anyhow::{bail, Context, Result};
use clap::{Args, Parser, Subcommand};
use glam::DVec3;
use hexpack::field::{DirectionSpec, Field, SizeSpec};
use hexpack::geometry::{shapes, write_stl_binary, FeatureOptions, Geometry, GeometryOptions, SurfaceOptions};
use hexpack::hexdom::HexDomOptions;
use hexpack::io::{MeshFormat, MshVersion};
use hexpack::mesher::{self, Event, MeshOptions, Meshed};
use hexpack::packing::metrics::PackingMetrics;
use hexpack::packing::{pack, Backend, ForceModel, PackOptions, Packing, Progress};
use hexpack::pipeline::Stage;
use hexpack::tetmesh::{tetrahedralize_with_progress, AngleHistogram, MeshNodes, RadiusRatioHistogram, TetMesh, TetOptions, TetProgress};
use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

#[derive(Parser)]
#[command(name = "hexpack", version, about = "Fully automatic hex-dominant meshing by packing rectangular solid cells")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Print a summary of a surface: triangles, volume, shells, features.
    Info {
        /// Input surface (.stl binary or ASCII, .obj).
        input: PathBuf,
        /// Print JSON instead of text.
        #[arg(long)]
        json: bool,
        #[command(flatten)]
        geometry: GeometryArgs,
    },
    /// Mesh a closed surface into a hex-dominant volume mesh.
    Mesh {
        /// Input surface (.stl binary or ASCII, .obj).
        input: PathBuf,
        /// Output mesh file (format from the extension).
        #[arg(short, long)]
        output: PathBuf,
        /// Stop after the tetrahedral mesh (paper Section 7) and write it
        /// (.vtu).
        #[arg(long)]
        tets_only: bool,
        /// Skip the local transformations (flips) of the tet mesh.
        #[arg(long)]
        no_flips: bool,
        /// Write the quality report as JSON (Table I, histograms, check,
        /// stage times) and its histograms as SVG beside it.
        #[arg(long)]
        report: Option<PathBuf>,
        #[command(flatten)]
        hexdom: HexDomArgs,
        #[command(flatten)]
        backend: BackendArgs,
        #[command(flatten)]
        field: FieldArgs,
        #[command(flatten)]
        geometry: GeometryArgs,
    },
    /// Check a mesh file (.msh 4.1/2.2, .vtu, .mesh): element validity,
    /// face conformity (allowing the paper's non-conforming quads), closed
    /// boundary, volume. Exits non-zero when it is invalid.
    Check {
        /// Mesh file to check.
        mesh: PathBuf,
        /// Print the check as JSON.
        #[arg(long)]
        json: bool,
    },
    /// Pack cells (paper Section 6) and write them as .vtu for ParaView.
    Pack {
        /// Input surface (.stl binary or ASCII, .obj).
        input: PathBuf,
        /// Output .vtu file with the cell centres, kinds and frames.
        #[arg(short, long)]
        output: PathBuf,
        /// Write the packing figures and the convergence history as JSON.
        #[arg(long)]
        report: Option<PathBuf>,
        /// Iteration cap per stage (its clean-up included).
        #[arg(long, default_value_t = 500, value_parser = clap::value_parser!(u32).range(1..))]
        max_iterations: u32,
        /// Sub-bubble force form: reciprocal (default; momentum-conserving)
        /// or paper (Section 6 literally: sub-bubbles push, nothing pushes back).
        #[arg(long, default_value = "reciprocal", value_parser = ["reciprocal", "paper"])]
        force_model: String,
        #[command(flatten)]
        backend: BackendArgs,
        #[command(flatten)]
        field: FieldArgs,
        #[command(flatten)]
        geometry: GeometryArgs,
    },
    /// Run the pipeline on the built-in demo part (the paper's mechanical part).
    Demo {
        /// Output mesh (format from the extension: .msh, .vtu, .mesh, .inp).
        #[arg(short, long, default_value = "hexpack-demo.vtu")]
        output: PathBuf,
        /// Write the quality report as JSON and SVG histograms.
        #[arg(long)]
        report: Option<PathBuf>,
        #[command(flatten)]
        hexdom: HexDomArgs,
        #[command(flatten)]
        backend: BackendArgs,
        /// Write the demo part's surface as binary STL to this path.
        #[arg(long)]
        export_stl: Option<PathBuf>,
        /// Write the packed cells as .vtu to this path.
        #[arg(long)]
        cells: Option<PathBuf>,
        /// Write the tet mesh as .vtu to this path.
        #[arg(long)]
        tets: Option<PathBuf>,
        #[command(flatten)]
        field: FieldArgs,
    },
    /// Show the GPU adapter hexpack would use and run a smoke kernel on it.
    GpuInfo,
    /// Interior packing throughput, GPU against CPU, on the same cells (a
    /// jittered cubic lattice, outer layer fixed): cell-iterations per
    /// second for each and their ratio.
    BenchPack {
        /// Cell counts to run (about; the lattice side is rounded).
        #[arg(long, value_delimiter = ',', default_value = "100000,1000000")]
        cells: Vec<u64>,
        /// Largest count the CPU backend runs (it is slow at 10M).
        #[arg(long, default_value_t = 1_000_000)]
        cpu_max: u64,
        /// Timed iterations per run (after warm-up).
        #[arg(long, default_value_t = 20)]
        iterations: u32,
        /// GPU re-sort intervals in iterations (each is run).
        #[arg(long, value_delimiter = ',', default_value = "4")]
        resort_every: Vec<u32>,
        /// 0: re-sort on the interval; N: re-sort only when the drift read
        /// back every N iterations needs it (the interval then sets the
        /// drift the buckets allow); each is run.
        #[arg(long, value_delimiter = ',', default_value = "0")]
        resort_check: Vec<u32>,
        /// Buckets searched either side of a cell's own (1: 27 buckets of
        /// the full reach, 2: 125 of half); each is run.
        #[arg(long, value_delimiter = ',', default_value = "1")]
        span: Vec<u32>,
        /// Neighbour-list skins, times the largest d, or `off` (walk the
        /// buckets every step); each is run.
        #[arg(long, value_delimiter = ',', default_value = "0.2")]
        skin: Vec<String>,
        /// Sub-buckets per axis in the sort key (1: bucket order alone;
        /// 2 or 3: a bucket's cells in sub-bucket order); each is run.
        #[arg(long, value_delimiter = ',', default_value = "1")]
        sub: Vec<u32>,
        /// 0: every cell sums all its pair forces; 1: each pair's force
        /// once, added to both cells by float atomics (needs lists and the
        /// reciprocal or main-only model; other settings skip it); each is
        /// run.
        #[arg(long, value_delimiter = ',', default_value = "0")]
        pairs: Vec<u32>,
        /// 0: the listed kernels' threads take the cells in slot order (a
        /// line of cells a workgroup); 1: tile by tile (compact boxes of
        /// cells, fewer distinct neighbours to read; with lists); each is
        /// run.
        #[arg(long, value_delimiter = ',', default_value = "0")]
        tiles: Vec<u32>,
        /// 1: stable re-sorts (a bucket's cells keep their order: the same
        /// run every time, the default); 0: the one-pass scatter (cells in
        /// the order the threads arrive); each is run.
        #[arg(long, value_delimiter = ',', default_value = "1")]
        stable_sort: Vec<u32>,
        /// Iterations after which a timing window of `--iterations` starts
        /// (one run, windows in ascending order; the cells relax from the
        /// jittered lattice, so late windows see less motion).
        #[arg(long, value_delimiter = ',', default_value = "4")]
        timed_from: Vec<u32>,
        /// wgpu's run-time checks in the kernels: full, bounds (the
        /// default: bounds checks kept, loop and division guards off),
        /// none; each is run.
        #[arg(long, value_delimiter = ',', default_value = "bounds")]
        checks: Vec<String>,
        /// Measurement probes: 0 the model, 1 the neighbourhood walk and
        /// the listing of the cells within reach (no pair force), 2 the
        /// walk and the distance tests alone, 4 the listed steps' reads
        /// alone (lists and the listed cells, no pair force), 5 the listed
        /// steps without their neighbours (own reads, writes and
        /// integration alone); each is run.
        #[arg(long, value_delimiter = ',', default_value = "0")]
        probe: Vec<u32>,
        /// Whether the listed steps load the next entry's record before the
        /// current pair force: 0 (the default) or 1; each is run.
        #[arg(long, value_delimiter = ',', default_value = "0")]
        prefetch: Vec<u32>,
        /// Whether the sub-bubble push skips the corners out of range: 1
        /// (the default) or 0; each is run.
        #[arg(long, value_delimiter = ',', default_value = "1")]
        skip_corners: Vec<u32>,
        /// Whether the reciprocal model takes the paper's single push
        /// between cells of one frame and size (exact, as the CPU does): 1
        /// (the default) or 0; each is run.
        #[arg(long, value_delimiter = ',', default_value = "1")]
        same_frames: Vec<u32>,
        /// Whether the kernels rotate into a cell's own frame by its
        /// quaternion (1, the default) or its axes (0); each is run.
        #[arg(long, value_delimiter = ',', default_value = "1")]
        own_quat: Vec<u32>,
        /// Force models: reciprocal (the default), paper, main-only; each
        /// is run; the CPU runs the first.
        #[arg(long, value_delimiter = ',', default_value = "reciprocal")]
        force_model: Vec<String>,
        /// Frames turned smoothly across the block, up to this many radians
        /// about z (varying with y) and about x (with z) at its faces;
        /// 0 (the default) keeps every frame on the lattice's axes.
        #[arg(long, default_value_t = 0.0)]
        turn: f64,
        /// Accept a software adapter (lavapipe) for the GPU runs.
        #[arg(long)]
        allow_software: bool,
    },
}

#[derive(Args, Clone)]
struct BackendArgs {
    /// Where the interior packing runs: auto (a hardware GPU if there is
    /// one, else the CPU), gpu (any Vulkan adapter, software ones too), cpu.
    #[arg(long, default_value = "auto", value_parser = ["auto", "gpu", "cpu"])]
    backend: String,
}

impl BackendArgs {
    /// Resolves the choice and says which backend runs.
    fn resolve(&self) -> Backend {
        use hexpack::gpu::{AdapterChoice, GpuContext};
        match self.backend.as_str() {
            "cpu" => {
                println!("backend: CPU ({} threads)", rayon::current_num_threads());
                Backend::Cpu
            }
            "gpu" => {
                match GpuContext::new(AdapterChoice::Any) {
                    Ok(c) => println!("backend: GPU, {}", c.describe()),
                    Err(e) => println!("backend: GPU asked for, but {e}; the packing will fall back to the CPU"),
                }
                Backend::Gpu
            }
            _ => match GpuContext::new(AdapterChoice::HardwareOnly) {
                Ok(c) => {
                    println!("backend: GPU (auto), {}", c.describe());
                    Backend::Gpu
                }
                Err(e) => {
                    println!("backend: CPU (auto: {e}; {} threads)", rayon::current_num_threads());
                    Backend::Cpu
                }
            },
        }
    }
}

#[derive(Args, Clone)]
struct HexDomArgs {
    /// Remove every non-conforming quad with pyramids (adds apex nodes
    /// where two tets do not already form the pyramid).
    #[arg(long)]
    conforming: bool,
    /// Gmsh .msh version: 4 (4.1) or 2 (2.2).
    #[arg(long, default_value_t = 4, value_parser = clap::value_parser!(u8).range(2..=4))]
    msh_version: u8,
    /// Smallest minimum scaled Jacobian of a new hex or prism (the paper
    /// takes any positive value).
    #[arg(long, default_value_t = 0.0)]
    min_quality: f64,
    /// Do not make prisms (hexes and tets only).
    #[arg(long)]
    no_prisms: bool,
}

impl HexDomArgs {
    fn options(&self) -> Result<HexDomOptions> {
        if !(0.0..1.0).contains(&self.min_quality) {
            bail!("--min-quality must be in [0, 1), got {}", self.min_quality);
        }
        Ok(HexDomOptions {
            prisms: !self.no_prisms,
            min_quality: self.min_quality,
            conforming: self.conforming,
            ..HexDomOptions::default()
        })
    }

    fn msh(&self) -> Result<MshVersion> {
        match self.msh_version {
            4 => Ok(MshVersion::V41),
            2 => Ok(MshVersion::V22),
            v => bail!("--msh-version must be 2 or 4, got {v}"),
        }
    }
}

#[derive(Args, Clone)]
struct GeometryArgs {
    /// Dihedral angle (degrees) above which an edge is a feature edge.
    #[arg(long, default_value_t = 30.0)]
    feature_angle: f64,
    /// Vertices closer than this fraction of the bbox diagonal are welded.
    #[arg(long, default_value_t = 1e-7)]
    weld_tolerance: f64,
}

impl GeometryArgs {
    fn options(&self) -> Result<GeometryOptions> {
        if !(self.feature_angle > 0.0 && self.feature_angle < 180.0) {
            bail!("--feature-angle must be between 0 and 180 degrees, got {}", self.feature_angle);
        }
        if !(self.weld_tolerance >= 0.0 && self.weld_tolerance < 1e-2) {
            bail!("--weld-tolerance must be in [0, 0.01), got {}", self.weld_tolerance);
        }
        Ok(GeometryOptions {
            surface: SurfaceOptions { weld_tolerance: self.weld_tolerance },
            features: FeatureOptions { feature_angle_deg: self.feature_angle, ..FeatureOptions::default() },
        })
    }
}

#[derive(Args, Clone)]
struct FieldArgs {
    /// Desired edge length d (default: about --nodes nodes).
    #[arg(long)]
    size: Option<f64>,
    /// Target node count when --size is not given.
    #[arg(long, default_value_t = 2000)]
    nodes: u32,
    /// Graded edge length: 'X0,Y0,Z0=D0;X1,Y1,Z1=D1', linear between the two points.
    #[arg(long)]
    size_grade: Option<String>,
    /// Directionality: boundary (smooth interior) | boundary-nearest (paper zeroth order) | global[:UX,UY,UZ,VX,VY,VZ] | cylindrical[:PX,PY,PZ,AX,AY,AZ].
    #[arg(long, default_value = "boundary")]
    direction: String,
}

impl FieldArgs {
    fn specs(&self) -> Result<(DirectionSpec, SizeSpec)> {
        let direction: DirectionSpec = self.direction.parse().with_context(|| format!("invalid --direction '{}'", self.direction))?;
        let size = match (&self.size_grade, self.size) {
            (Some(g), None) => SizeSpec::parse_grade(g).with_context(|| format!("invalid --size-grade '{g}'"))?,
            (Some(_), Some(_)) => bail!("give either --size or --size-grade, not both"),
            (None, Some(d)) if d > 0.0 && d.is_finite() => SizeSpec::Uniform(d),
            (None, Some(d)) => bail!("--size must be a positive number, got {d}"),
            (None, None) => {
                if self.nodes == 0 {
                    bail!("--nodes must be at least 1");
                }
                SizeSpec::Auto { nodes: self.nodes }
            }
        };
        Ok((direction, size))
    }
}

/// Parses the command line, runs it, and maps errors to an exit code.
pub fn run() -> ExitCode {
    let cli = Cli::parse();
    match dispatch(cli.command) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn dispatch(cmd: Command) -> Result<ExitCode> {
    match cmd {
        Command::Info { input, json, geometry } => {
            let g = Geometry::load(&input, &geometry.options()?)?;
            let summary = g.summary();
            if json {
                println!("{}", serde_json::to_string_pretty(&summary)?);
            } else {
                print!("{summary}");
            }
            Ok(ExitCode::SUCCESS)
        }
        Command::Mesh { input, output, tets_only, no_flips, report, hexdom, backend, field, geometry } => {
            let ext = output.extension().and_then(|e| e.to_str()).unwrap_or("").to_ascii_lowercase();
            if tets_only && ext != "vtu" {
                bail!("--tets-only writes VTK .vtu; {} has another extension", output.display());
            }
            let msh = hexdom.msh()?;
            // Refuse an unknown format before any work.
            MeshFormat::of(&output, msh)?;
            let tet = TetOptions { flips: !no_flips, ..TetOptions::default() };
            let pack_opts = PackOptions { backend: backend.resolve(), ..PackOptions::default() };
            if tets_only {
                let (g, field) = load_with_field(&input, &geometry, &field)?;
                let (packing, _) = run_packing(&g, &field, &pack_opts)?;
                let (mesh, figures) = run_tetmesh(&g, &packing, &tet)?;
                hexpack::io::write_atomic(&output, |w| hexpack::io::vtu::write_tets(&mesh, true, w))?;
                println!("wrote {} tets to {}", mesh.tets.len(), output.display());
                if let Some(path) = report {
                    let json = serde_json::json!({
                        "nodes": mesh.nodes.len(),
                        "tets": mesh.tets.len(),
                        "boundary_triangles": mesh.boundary.len(),
                        "validation": mesh.stats.validation,
                        "radius_ratio": figures.radius_ratio,
                        "boundary_min_angle": figures.boundary_min_angle,
                        "stats": mesh.stats,
                    });
                    hexpack::io::write_atomic(&path, |w| serde_json::to_writer_pretty(w, &json).map_err(Into::into))?;
                }
                return Ok(ExitCode::SUCCESS);
            }
            let (direction, size) = field.specs()?;
            let opts = MeshOptions { direction, size, tet, pack: pack_opts, hexdom: hexdom.options()? };
            let t0 = Instant::now();
            let g = Geometry::load(&input, &geometry.options()?)?;
            report_geometry(&g, t0);
            let (out, printed) = run_pipeline(&g, &opts, t0.elapsed().as_secs_f64())?;
            finish(&out, &printed, &output, msh, report.as_deref())?;
            Ok(ExitCode::SUCCESS)
        }
        Command::Check { mesh, json } => {
            let m = hexpack::io::read::read_mesh(&mesh)?;
            let c = hexpack::hexdom::check(&m);
            if json {
                println!("{}", serde_json::to_string_pretty(&c)?);
            } else {
                let [h, p, y, t] = m.counts();
                println!(
                    "{}: {} nodes, {h} hexes, {p} prisms, {y} pyramids, {t} tets, {} boundary facets",
                    mesh.display(),
                    m.nodes.len(),
                    m.boundary.len()
                );
                println!(
                    "{}: worst min scaled Jacobian {:.4}, non-conforming quads {} (allowed form), volume {:.6} (enclosed {:.6}, quad gaps {:+.3e}, error {:.1e})",
                    if c.ok() { "valid" } else { "INVALID" },
                    c.worst_quality,
                    c.nonconforming_quads,
                    c.volume,
                    c.enclosed_volume,
                    c.gap_volume,
                    c.volume_error
                );
                if !c.ok() {
                    println!("{}", c.summary());
                }
            }
            Ok(if c.ok() { ExitCode::SUCCESS } else { ExitCode::FAILURE })
        }
        Command::Pack { input, output, report, max_iterations, force_model, backend, field, geometry } => {
            let (g, field) = load_with_field(&input, &geometry, &field)?;
            let mut opts = PackOptions { backend: backend.resolve(), max_iterations, ..PackOptions::default() };
            opts.dynamics.model = if force_model == "paper" { ForceModel::Paper } else { ForceModel::Reciprocal };
            let (packing, metrics) = run_packing(&g, &field, &opts)?;
            hexpack::io::write_atomic(&output, |w| hexpack::io::vtu::write_cells(&packing.cells, w))?;
            println!("wrote {} cells to {}", packing.cells.len(), output.display());
            if let Some(path) = report {
                let json = serde_json::json!({
                    "metrics": metrics,
                    "stages": packing.stages,
                    "history": packing.history,
                });
                hexpack::io::write_atomic(&path, |w| serde_json::to_writer_pretty(w, &json).map_err(Into::into))?;
            }
            Ok(ExitCode::SUCCESS)
        }
        Command::Demo { output, report, hexdom, backend, export_stl, cells, tets, field } => {
            let (direction, size) = field.specs()?;
            let msh = hexdom.msh()?;
            MeshFormat::of(&output, msh)?;
            let opts = MeshOptions {
                direction,
                size,
                pack: PackOptions { backend: backend.resolve(), ..PackOptions::default() },
                hexdom: hexdom.options()?,
                ..MeshOptions::default()
            };
            let part = shapes::MechanicalPart::default();
            let t0 = Instant::now();
            let soup = part.soup();
            if let Some(path) = &export_stl {
                hexpack::io::write_atomic(path, |w| write_stl_binary(&soup.corners, w))?;
                println!("wrote the demo part to {}", path.display());
            }
            let g = Geometry::from_soup(&soup, &GeometryOptions::default())?;
            println!(
                "demo: the paper's mechanical part (plate {w} x {w} x {h}, cylinder r {r} to z {t}; exact volume {v:.4})",
                w = 2.0 * part.half_width,
                h = part.plate_height,
                r = part.radius,
                t = part.top,
                v = part.exact_volume()
            );
            report_geometry(&g, t0);
            let (out, printed) = run_pipeline(&g, &opts, t0.elapsed().as_secs_f64())?;
            if let Some(path) = &cells {
                hexpack::io::write_atomic(path, |w| hexpack::io::vtu::write_cells(&out.packing.cells, w))?;
                println!("wrote {} packed cells to {}", out.packing.cells.len(), path.display());
            }
            if let Some(path) = &tets {
                hexpack::io::write_atomic(path, |w| hexpack::io::vtu::write_tets(&out.tets, true, w))?;
                println!("wrote {} tets to {}", out.tets.tets.len(), path.display());
            }
            finish(&out, &printed, &output, msh, report.as_deref())?;
            Ok(ExitCode::SUCCESS)
        }
        Command::BenchPack {
            cells,
            cpu_max,
            iterations,
            resort_every,
            resort_check,
            span,
            skin,
            sub,
            pairs,
            tiles,
            stable_sort,
            mut timed_from,
            checks,
            probe,
            prefetch,
            skip_corners,
            same_frames,
            own_quat,
            force_model,
            turn,
            allow_software,
        } => {
            anyhow::ensure!(turn.is_finite(), "--turn: '{turn}' is not a finite angle");
            let skins = skin
                .iter()
                .map(|s| match s.as_str() {
                    "off" => Ok(None),
                    v => v
                        .parse::<f64>()
                        .ok()
                        .filter(|x| x.is_finite() && *x >= 0.0)
                        .map(Some)
                        .ok_or_else(|| anyhow::anyhow!("--skin: '{v}' is neither 'off' nor a length >= 0")),
                })
                .collect::<Result<Vec<_>>>()?;
            use hexpack::gpu::packing::{KernelOptions, ShaderChecks};
            let mut kernels = Vec::new();
            for c in &checks {
                let checks = match c.as_str() {
                    "full" => ShaderChecks::Full,
                    "bounds" => ShaderChecks::Bounds,
                    "none" => ShaderChecks::None,
                    other => anyhow::bail!("--checks: unknown '{other}' (full, bounds or none)"),
                };
                for &probe in &probe {
                    for &p in &prefetch {
                        for &s in &skip_corners {
                            for &f in &same_frames {
                                kernels.extend(own_quat.iter().map(|&q| KernelOptions {
                                    checks,
                                    probe,
                                    prefetch: p == 1,
                                    skip_corners: s == 1,
                                    same_frames: f == 1,
                                    own_quat: q == 1,
                                }));
                            }
                        }
                    }
                }
            }
            let models = force_model
                .iter()
                .map(|m| match m.as_str() {
                    "reciprocal" => Ok(ForceModel::Reciprocal),
                    "paper" => Ok(ForceModel::Paper),
                    "main-only" => Ok(ForceModel::MainOnly),
                    other => Err(anyhow::anyhow!("--force-model: unknown '{other}' (reciprocal, paper or main-only)")),
                })
                .collect::<Result<Vec<_>>>()?;
            timed_from.sort_unstable();
            timed_from.dedup();
            anyhow::ensure!(sub.iter().all(|s| (1..=4).contains(s)), "--sub: sub-buckets per axis are 1 to 4");
            anyhow::ensure!(pairs.iter().all(|p| *p <= 1), "--pairs: 0 (all pairs a cell) or 1 (each pair once)");
            let pairs = pairs.iter().map(|&p| p == 1).collect();
            anyhow::ensure!(tiles.iter().all(|t| *t <= 1), "--tiles: 0 (slot order) or 1 (tile order)");
            anyhow::ensure!(prefetch.iter().all(|p| *p <= 1), "--prefetch: 0 (off) or 1 (on)");
            anyhow::ensure!(skip_corners.iter().all(|p| *p <= 1), "--skip-corners: 0 (off) or 1 (on)");
            anyhow::ensure!(same_frames.iter().all(|p| *p <= 1), "--same-frames: 0 (off) or 1 (on)");
            anyhow::ensure!(own_quat.iter().all(|p| *p <= 1), "--own-quat: 0 (axes) or 1 (quaternion)");
            anyhow::ensure!(probe.iter().all(|p| matches!(p, 0 | 1 | 2 | 4 | 5)), "--probe: 0 (the model), 1 (walk and listing), 2 (walk and distance tests), 4 (the listed step's reads) or 5 (the listed step without its neighbours)");
            anyhow::ensure!(stable_sort.iter().all(|t| *t <= 1), "--stable-sort: 0 (one-pass scatter) or 1 (stable)");
            let tiles = tiles.iter().map(|&t| t == 1).collect();
            let stable = stable_sort.iter().map(|&t| t == 1).collect();
            let layouts =
                Layouts { resort_every, resort_check, span, skins, subs: sub, pairs, tiles, stable, timed_from, kernels, models, turn };
            bench_pack(&cells, cpu_max, iterations.max(1), &layouts, allow_software)?;
            Ok(ExitCode::SUCCESS)
        }
        Command::GpuInfo => {
            let ctx = hexpack::gpu::GpuContext::new(hexpack::gpu::AdapterChoice::Any)?;
            println!("adapter: {}", ctx.describe());
            println!("max storage binding: {} MiB", ctx.limits.max_storage_buffer_binding_size / (1 << 20));
            let f = ctx.adapter_features;
            let has = |x: wgpu::Features| if f.contains(x) { "yes" } else { "no" };
            println!(
                "timestamp queries: {}, f32 atomics: {}, i64 atomics: {}, subgroups: {}",
                has(wgpu::Features::TIMESTAMP_QUERY),
                has(wgpu::Features::SHADER_FLOAT32_ATOMIC),
                has(wgpu::Features::SHADER_INT64_ATOMIC_ALL_OPS),
                has(wgpu::Features::SUBGROUP)
            );
            let out = ctx.smoke(&[1.0, 2.0, 3.0])?;
            if out != [3.0, 5.0, 7.0] {
                bail!("the smoke kernel returned {out:?}, expected [3, 5, 7]");
            }
            println!("smoke kernel: ok");
            Ok(ExitCode::SUCCESS)
        }
    }
}

/// Runs the packing stage with a one-line progress display on stderr and
/// prints the per-stage summary and the packing figures.
fn run_packing(g: &Geometry, field: &Field, opts: &PackOptions) -> Result<(Packing, PackingMetrics)> {
    let t0 = Instant::now();
    let mut last = Instant::now();
    let packing = pack(g, field, opts, &mut |p| match p {
        Progress::StageStart { stage, cells } => {
            eprintln!("packing {stage:?}: {cells} cells");
        }
        Progress::Iteration { stage, iteration, max, mean_speed, cells } => {
            if last.elapsed().as_millis() > 200 {
                last = Instant::now();
                progress_bar(stage, iteration, max, cells, mean_speed, t0.elapsed().as_secs_f64());
            }
        }
    })?;
    eprintln!();
    let metrics = print_packing(g, &packing, t0.elapsed().as_secs_f64());
    Ok((packing, metrics))
}

/// One progress line of the tet stage (rewritten in place on stderr): the
/// share of the nodes the front has reached, at most every 200 ms (`last`:
/// when the line was last drawn); the flips and the check always.
fn tet_progress(p: TetProgress, seconds: f64, last: &mut Instant) {
    if matches!(p, TetProgress::Front { .. }) && last.elapsed().as_millis() <= 200 {
        return;
    }
    *last = Instant::now();
    let width = 30usize;
    match p {
        TetProgress::Front { reached, nodes, tets, open_faces } => {
            let filled = (width * reached.min(nodes)) / nodes.max(1);
            eprint!(
                "\r  front    [{}{}] {reached:>8}/{nodes} nodes reached  tets {tets:>9}  open faces {open_faces:>8}  {seconds:.0} s ",
                "#".repeat(filled),
                ".".repeat(width - filled)
            );
        }
        TetProgress::Flips => eprint!("\r  front done; flips ...{:>60}", ""),
        TetProgress::Check => eprint!("\r  flips done; checking ...{:>57}", ""),
    }
}

/// One progress line (overwritten in place) for a packing iteration.
fn progress_bar(stage: hexpack::packing::PackStage, iteration: u32, max: u32, cells: usize, mean_speed: f64, seconds: f64) {
    let width = 30usize;
    let filled = (width * iteration.min(max) as usize) / max.max(1) as usize;
    eprint!(
        "\r  {:<8} [{}{}] {iteration:>4}/{max}  cells {cells:>8}  mean speed {mean_speed:.2e}  {seconds:.0} s ",
        format!("{stage:?}"),
        "#".repeat(filled),
        ".".repeat(width - filled)
    );
}

/// The packing stage's per-stage lines and figures.
fn print_packing(g: &Geometry, packing: &Packing, seconds: f64) -> PackingMetrics {
    for s in &packing.stages {
        println!(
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
        println!("warning: {w}");
    }
    if let Some(g) = &packing.gpu {
        println!("packing: interior stage on the GPU ({g})");
    }
    let m = PackingMetrics::measure(packing, &g.query());
    println!(
        "packing: {} cells ({} corner, {} edge, {} face, {} interior), {} iterations  [{:.2} s]",
        m.cells, m.corners, m.edges, m.faces, m.interior, m.iterations, seconds
    );
    println!(
        "packing: median 6-NN distance {:.3} d, closest pair {:.3} d, interior lattice regularity {:.1}%, surface offset {:.1e}, interior outside {}",
        m.median_nn,
        m.min_pair,
        100.0 * m.regular_fraction,
        m.max_surface_offset,
        m.interior_outside
    );
    m
}

/// Runs the tetrahedral mesh stage and prints what it did.
fn run_tetmesh(g: &Geometry, packing: &Packing, opts: &TetOptions) -> Result<(TetMesh, TetFigures)> {
    let t0 = Instant::now();
    let nodes = MeshNodes::from_packing(packing);
    eprintln!("tet mesh: {} nodes ...", nodes.x.len());
    let mut last = Instant::now();
    let mesh = tetrahedralize_with_progress(g, &nodes, opts, &mut |p| tet_progress(p, t0.elapsed().as_secs_f64(), &mut last))?;
    eprintln!();
    let figures = print_tetmesh(&mesh, t0.elapsed().as_secs_f64());
    Ok((mesh, figures))
}

/// The tet mesh's quality figures, printed and (with `--report`) reported:
/// each computed once.
struct TetFigures {
    radius_ratio: RadiusRatioHistogram,
    boundary_min_angle: AngleHistogram,
}

/// What the pipeline's printout measured, for the report.
struct Printed {
    packing: PackingMetrics,
    tets: TetFigures,
}

/// The tet mesh stage's lines and radius-ratio histogram; returns the
/// figures printed.
fn print_tetmesh(mesh: &TetMesh, seconds: f64) -> TetFigures {
    let s = &mesh.stats;
    let angles = mesh.boundary_angles();
    println!(
        "tet mesh: boundary {} triangles (smallest angle {:.1} deg, mean smallest {:.1} deg, {} waited for a wider search)  [{:.2} s]",
        mesh.boundary.len(),
        angles.min,
        angles.mean,
        s.surface_relaxed,
        s.seconds_surface
    );
    println!(
        "tet mesh: front {} tets in {} rounds ({} picks redone), {} postponed, {} by wider search, {} taken out by backtracking, {} inserted nodes  [{:.2} s]",
        s.front_tets, s.front_rounds, s.repicked, s.postponed, s.relaxed, s.backtracked_tets, s.inserted_nodes, s.seconds_front
    );
    println!(
        "tet mesh: flips 2-3 {}, 3-2 {}, 4-4 {}, edge removal (5-7) {}  [{:.2} s]",
        s.flips_23, s.flips_32, s.flips_44, s.edge_removals, s.seconds_flips
    );
    let v = &mesh.stats.validation;
    let h = mesh.radius_ratios();
    println!(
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
    println!("radius ratio (circumradius / inradius; 3 = regular):");
    print!("{}", h.render());
    TetFigures { radius_ratio: h, boundary_min_angle: angles }
}

/// Runs the whole pipeline (`hexpack::mesher::mesh`) with a progress line
/// per stage on stderr, then prints each stage's figures and the report.
fn run_pipeline(g: &Geometry, opts: &MeshOptions, geometry_seconds: f64) -> Result<(Meshed, Printed)> {
    let mut last = Instant::now();
    let mut stage_start = Instant::now();
    let out = mesher::mesh(g, opts, &mut |e| match e {
        Event::Start(stage) => {
            stage_start = Instant::now();
            eprintln!("[{stage}] ...");
        }
        Event::Packing(Progress::StageStart { stage, cells }) => eprintln!("  packing {stage:?}: {cells} cells"),
        Event::Packing(Progress::Iteration { stage, iteration, max, mean_speed, cells }) => {
            if last.elapsed().as_millis() > 200 {
                last = Instant::now();
                progress_bar(stage, iteration, max, cells, mean_speed, stage_start.elapsed().as_secs_f64());
            }
        }
        Event::TetMesh(p) => tet_progress(p, stage_start.elapsed().as_secs_f64(), &mut last),
        Event::Done(stage, secs) => {
            if stage == Stage::Packing || stage == Stage::TetMesh {
                eprintln!();
            }
            eprintln!("[{stage}] done  [{secs:.2} s]");
        }
    })?;
    let mut out = out;
    out.report.seconds.geometry = geometry_seconds;
    out.report.seconds.total += geometry_seconds;
    let packing = print_packing(g, &out.packing, out.report.seconds.packing);
    let tets = print_tetmesh(&out.tets, out.report.seconds.tet_mesh);
    let s = &out.mesh.stats;
    println!(
        "hex-dominant: hex candidates {} (pattern 1) + {} (pattern 2), rejected by condition 1 / 2: {} / {}; prism candidates {}, rejected {} / {}  [{:.2} s: hex candidates {:.2}, hexes {:.2}, prisms {:.2}]",
        s.hex_candidates_pattern1,
        s.hex_candidates_pattern2,
        s.hex_rejected_condition1,
        s.hex_rejected_condition2,
        s.prism_candidates,
        s.prism_rejected_condition1,
        s.prism_rejected_condition2,
        out.report.seconds.hex_dominant,
        s.seconds_hex_candidates,
        s.seconds_hexes - s.seconds_hex_candidates,
        s.seconds_prisms
    );
    if opts.hexdom.conforming {
        println!(
            "hex-dominant: pyramids on {} non-conforming quads ({} from two tets, {} with a new apex node), {} elements split back, {} quads left",
            s.nonconforming_quads, s.pyramids_merged, s.pyramids_new_apex, s.reverted_elements, s.nonconforming_left
        );
    }
    print!("{}", out.report.summary());
    Ok((out, Printed { packing, tets }))
}

/// Writes the mesh and, if asked, the report.
fn finish(out: &Meshed, printed: &Printed, output: &std::path::Path, msh: MshVersion, report: Option<&std::path::Path>) -> Result<()> {
    let format = hexpack::io::write_mesh(output, &out.mesh, msh)?;
    let [h, p, y, t] = out.mesh.counts();
    println!(
        "wrote {} ({format:?}): {h} hexes, {p} prisms, {y} pyramids, {t} tets, {} boundary facets",
        output.display(),
        out.mesh.boundary.len()
    );
    if let Some(path) = report {
        write_report(path, out, printed)?;
    }
    Ok(())
}

/// Writes the report JSON and, beside it (same name, `.svg`), the
/// histograms.
fn write_report(path: &std::path::Path, out: &Meshed, printed: &Printed) -> Result<()> {
    let json = serde_json::json!({
        "report": out.report,
        "packing": printed.packing,
        "tet_mesh": {
            "nodes": out.tets.nodes.len(),
            "tets": out.tets.tets.len(),
            "validation": out.tets.stats.validation,
            "radius_ratio": printed.tets.radius_ratio,
            "boundary_min_angle": printed.tets.boundary_min_angle,
        },
    });
    hexpack::io::write_atomic(path, |w| serde_json::to_writer_pretty(w, &json).map_err(Into::into))?;
    let svg = path.with_extension("svg");
    let text = hexpack::quality::svg::histograms(&out.report);
    hexpack::io::write_atomic(&svg, |w| w.write_all(text.as_bytes()))?;
    println!("wrote the report to {} and its histograms to {}", path.display(), svg.display());
    Ok(())
}

/// Parses the field options, loads and validates the part, and builds its
/// field, reporting each.
fn load_with_field(input: &std::path::Path, geometry: &GeometryArgs, field: &FieldArgs) -> Result<(Geometry, Field)> {
    let specs = field.specs()?;
    let t0 = Instant::now();
    let g = Geometry::load(input, &geometry.options()?)?;
    report_geometry(&g, t0);
    let field = build_field(&g, specs);
    Ok((g, field))
}

fn report_geometry(g: &Geometry, t0: Instant) {
    let s = g.summary();
    println!(
        "surface: {} triangles, volume {:.4}, {} shell(s), {} corners, {} feature curves ({} closed), {} patches  [{:.2} s]",
        s.triangles,
        s.volume,
        s.shells,
        s.corners,
        s.feature_curves,
        s.closed_curves,
        s.patches,
        t0.elapsed().as_secs_f64()
    );
    for w in &s.warnings {
        println!("warning: {w}");
    }
}

fn build_field(g: &Geometry, (direction, size): (DirectionSpec, SizeSpec)) -> Field {
    let t0 = Instant::now();
    let field = Field::from_specs(g, &direction, &size);
    let c = g.surface.bbox().centre();
    let m = field.at(c);
    println!("field: {:?}, edge length {:.4}..{:.4}  [{:.2} s]", direction, field.size.min(), field.size.max(), t0.elapsed().as_secs_f64());
    let f = |v: DVec3| format!("({:.3}, {:.3}, {:.3})", v.x, v.y, v.z);
    println!("field at bbox centre: u {} v {} w {} d {:.4}", f(m.frame.u), f(m.frame.v), f(m.frame.w), m.size);
    field
}

/// The GPU settings `bench-pack` sweeps (every combination is run).
struct Layouts {
    resort_every: Vec<u32>,
    /// Drift read-back intervals (0: re-sort on the interval).
    resort_check: Vec<u32>,
    span: Vec<u32>,
    /// Neighbour-list skins (`None`: walk every step).
    skins: Vec<Option<f64>>,
    /// Sub-buckets per axis in the sort key.
    subs: Vec<u32>,
    /// Whether each pair's force is found once (`StepperSetup::pair_once`).
    pairs: Vec<bool>,
    /// Whether the listed kernels' threads go in tile order
    /// (`StepperSetup::tiles`).
    tiles: Vec<bool>,
    /// Whether re-sorts are stable (`StepperSetup::stable_sort`).
    stable: Vec<bool>,
    /// Iterations (from the jittered lattice) at which timing windows
    /// start, ascending; the first gives the GPU / CPU ratio.
    timed_from: Vec<u32>,
    /// Kernel compilations: run-time checks and measurement probes.
    kernels: Vec<hexpack::gpu::packing::KernelOptions>,
    /// Force models (the CPU runs the first).
    models: Vec<hexpack::packing::ForceModel>,
    /// Largest frame turn at the block's faces, radians (0: axis-aligned).
    turn: f64,
}

/// One GPU setting of the sweep.
#[derive(Clone, Copy)]
struct Layout {
    model: hexpack::packing::ForceModel,
    every: u32,
    check: u32,
    span: u32,
    skin: Option<f64>,
    sub_order: u32,
    pair_once: bool,
    tiles: bool,
    stable: bool,
}

impl Layouts {
    /// Every combination, models outermost, the sort's stability innermost.
    fn each(&self) -> Vec<Layout> {
        let mut out = Vec::new();
        for &model in &self.models {
            for &every in &self.resort_every {
                for &check in &self.resort_check {
                    for &span in &self.span {
                        for &skin in &self.skins {
                            for &sub_order in &self.subs {
                                for &pair_once in &self.pairs {
                                    for &tiles in &self.tiles {
                                        for &stable in &self.stable {
                                            out.push(Layout { model, every, check, span, skin, sub_order, pair_once, tiles, stable });
                                        }
                                    }
                                }
                            }
                        }
                    }
                }
            }
        }
        out
    }
}

/// `hexpack bench-pack`: GPU and CPU interior packing on the same cells.
fn bench_pack(sizes: &[u64], cpu_max: u64, iterations: u32, layouts: &Layouts, allow_software: bool) -> Result<()> {
    use hexpack::gpu::packing::{GpuStepper, Kernels, StepperSetup};
    use hexpack::gpu::{AdapterChoice, GpuContext};
    use hexpack::packing::kernel::{CellSet, CpuStepper};
    use hexpack::packing::{Dynamics, NeighbourSearch};
    let cpu_model = layouts.models.first().copied().unwrap_or(Dynamics::default().model);
    let choice = if allow_software { AdapterChoice::Any } else { AdapterChoice::HardwareOnly };
    println!(
        "CPU: {} threads, model {cpu_model:?}; timed iterations {iterations}; frames turned up to {} rad; GPU re-sort every {:?} (drift checked every {:?}), span {:?}, skin {:?}, sub-buckets {:?}, pairs once {:?}, tile order {:?}, stable sort {:?}, kernels {:?}, models {:?}",
        rayon::current_num_threads(),
        layouts.turn,
        layouts.resort_every,
        layouts.resort_check,
        layouts.span,
        layouts.skins,
        layouts.subs,
        layouts.pairs,
        layouts.tiles,
        layouts.stable,
        layouts.kernels,
        layouts.models
    );
    let mut ctx = match GpuContext::new(choice) {
        Ok(ctx) => Some(ctx),
        Err(e) => {
            println!("GPU: {e}");
            None
        }
    };
    for &target in sizes {
        let side = ((target as f64).cbrt().round() as usize).max(3) + 2;
        let mut cells = CellSet::jittered_lattice(side, 1.0, 0.1, 7);
        if layouts.turn != 0.0 {
            let centre = DVec3::splat((side - 1) as f64 / 2.0);
            for (x, frame) in cells.x.iter().zip(cells.frame.iter_mut()) {
                let t = (*x - centre) / centre;
                let q = glam::DQuat::from_rotation_z(layouts.turn * t.y) * glam::DQuat::from_rotation_x(layouts.turn * t.z);
                *frame = hexpack::field::Frame::from_uv(q * DVec3::X, q * DVec3::Y);
            }
        }
        let n = cells.len();
        let mobile = cells.mobile.iter().filter(|&&m| m).count();
        // The best GPU rate over the settings that compute the CPU's model.
        let mut gpu_rate: Option<f64> = None;
        for kopts in &layouts.kernels {
            let Some(c) = ctx.take() else { break };
            let mut kernels = Some(Kernels::compile_with(c, kopts));
            for Layout { model, every, check, span, skin, sub_order, pair_once, tiles, stable } in layouts.each() {
                let Some(k) = kernels.take() else { break };
                let setup = StepperSetup {
                    resort_every: every,
                    span,
                    skin,
                    sub_order,
                    resort_check: check,
                    pair_once,
                    tiles,
                    stable_sort: stable,
                    ..Default::default()
                };
                if let Some(lacks) = k.pair_once_lacks(&setup, model).filter(|_| pair_once) {
                    println!("GPU: each pair once skipped for {model:?} with skin {skin:?}: it needs {lacks}");
                    kernels = Some(k);
                    continue;
                }
                let name = k.describe();
                let dynamics = Dynamics { model, ..Dynamics::default() };
                let t = Instant::now();
                let mut g = GpuStepper::create(k, &cells, &dynamics, &setup)?;
                g.finish()?;
                let upload = t.elapsed().as_secs_f64();
                // The timed windows, in order, on one run.
                let mut done = 0;
                for (w, &from) in layouts.timed_from.iter().enumerate() {
                    if from > done {
                        g.step(from - done);
                        g.finish()?;
                    }
                    let lists0 = g.list_stats()?;
                    let sorts0 = g.sorts;
                    let checks0 = g.drift_checks;
                    let t = Instant::now();
                    g.step(iterations);
                    g.finish()?;
                    let per = t.elapsed().as_secs_f64() / iterations as f64;
                    done = from.max(done) + iterations;
                    let lists = match (lists0, g.list_stats()?) {
                        (Some(a), Some(b)) => {
                            format!("lists of {} halves ({} builds timed, {} overflowed)", b.width, b.builds - a.builds, b.overflows)
                        }
                        _ => "no lists".to_string(),
                    };
                    let sorts = g.sorts - sorts0;
                    let c = g.drift_checks;
                    let answered = format!(
                        "{} answered early, {} waited, {} blind",
                        c.early - checks0.early,
                        c.waited - checks0.waited,
                        c.blind - checks0.blind
                    );
                    let rate = n as f64 / per;
                    if w == 0 && model == cpu_model && kopts.probe == 0 {
                        gpu_rate = Some(gpu_rate.map_or(rate, |r: f64| r.max(rate)));
                    }
                    // The sort alone, for the split of the iteration's time
                    // (it forces a list build at the next step: timed last).
                    let sort = if w + 1 == layouts.timed_from.len() {
                        let t = Instant::now();
                        g.resort(iterations);
                        g.finish()?;
                        format!("; one sort {:.3} ms", t.elapsed().as_secs_f64() / iterations as f64 * 1e3)
                    } else {
                        String::new()
                    };
                    println!(
                        "GPU {name}: {n:>9} cells ({mobile} moving), {model:?}, checks {:?}, probe {}, prefetch {}, corner skips {}, one-frame pairs {}, own frame by {}, re-sort every {every} ({}; {sorts} sorts timed), span {span}, skin {skin:?}, sub-buckets {sub_order}, pairs {}, threads {}, {} sort, iterations {from}..{}, {lists}: {:>9.3} ms/iteration (sort amortised{sort}), {rate:.3e} cell-iterations/s; upload + first sort {upload:.2} s; GPU memory {:.1} MiB (cells {:.1}, grid {:.1}; {} buckets)",
                        kopts.checks,
                        kopts.probe,
                        if kopts.prefetch { "on" } else { "off" },
                        if kopts.skip_corners { "on" } else { "off" },
                        if kopts.same_frames { "single push" } else { "both pushes" },
                        if kopts.own_quat { "quaternion" } else { "axes" },
                        if check == 0 { "on the interval".to_string() } else { format!("when the drift checked every {check} needs it: {answered}") },
                        if pair_once { "once" } else { "both ways" },
                        match g.params().tile {
                            0 => "in slot order".to_string(),
                            t => format!("by tiles of {t}^3 buckets"),
                        },
                        if stable { "stable" } else { "one-pass" },
                        from + iterations,
                        per * 1e3,
                        g.memory.total as f64 / (1u64 << 20) as f64,
                        g.memory.cells as f64 / (1u64 << 20) as f64,
                        g.memory.grid as f64 / (1u64 << 20) as f64,
                        g.params().buckets
                    );
                }
                if let Some(p) = g.profile(8)? {
                    let m = p.more.max(1) as f64;
                    println!(
                        "  device split: one sort {:.3} ms, the list build it forces {:.3} ms, the step after {:.3} ms; then per step: list check and builds {:.3} ms, step {:.3} ms ({} steps)",
                        p.sort,
                        p.forced_build,
                        p.first_step,
                        p.checks / m,
                        p.steps / m,
                        p.more
                    );
                }
                kernels = Some(g.into_kernels());
            }
            ctx = kernels.map(Kernels::into_context);
        }
        if target <= cpu_max {
            let dynamics = Dynamics { model: cpu_model, ..Dynamics::default() };
            let mut c = cells.clone();
            let mut s = CpuStepper::new(NeighbourSearch::Grid, 0.6);
            s.step(&mut c, &dynamics);
            let reps = iterations.min(if n > 500_000 { 5 } else { 20 });
            let t = Instant::now();
            for _ in 0..reps {
                s.step(&mut c, &dynamics);
            }
            let per = t.elapsed().as_secs_f64() / reps as f64;
            let cpu_rate = n as f64 / per;
            println!("CPU: {n:>9} cells: {:>9.3} ms/iteration, {cpu_rate:.3e} cell-iterations/s", per * 1e3);
            if let Some(g) = gpu_rate {
                println!("GPU / CPU at {n} cells: {:.1}x", g / cpu_rate);
            }
        }
    }
    Ok(())
}
