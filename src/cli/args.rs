//! The command line's grammar (clap) and its translation into the
//! library's options; every check that can fail before a run does so
//! here, output paths included.

use anyhow::{bail, Context, Result};
use clap::{Args, Parser, Subcommand};
use hexpack::field::{DirectionSpec, SizeSpec};
use hexpack::geometry::{FeatureOptions, GeometryOptions, SurfaceOptions};
use hexpack::hexdom::HexDomOptions;
use hexpack::io::{MeshFormat, MshVersion};
use hexpack::packing::Backend;
use std::path::{Path, PathBuf};

#[derive(Parser)]
#[command(name = "hexpack", version, about = "Fully automatic hex-dominant meshing by packing rectangular solid cells")]
pub struct Cli {
    /// Print results and errors only: no progress, no stage figures.
    #[arg(long, short, global = true)]
    pub quiet: bool,
    /// Worker threads (default: one per core).
    #[arg(long, global = true, value_parser = clap::value_parser!(u16).range(1..))]
    pub threads: Option<u16>,
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Subcommand)]
pub enum Command {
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
        /// Output mesh file (format from the extension: .msh, .vtu, .mesh, .inp).
        #[arg(short, long)]
        output: PathBuf,
        /// Stop after the tetrahedral mesh (paper Section 7) and write it
        /// (.vtu).
        #[arg(long)]
        tets_only: bool,
        /// Skip the local transformations (flips) of the tet mesh.
        #[arg(long)]
        no_flips: bool,
        /// How the tets are made: the parallel Delaunay kernel, or the
        /// paper's advancing front (the same mesh, slower; the kernel's
        /// fallback).
        #[arg(long, value_enum, default_value_t = TetsArg::Delaunay)]
        tet_algorithm: TetsArg,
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
    /// boundary, volume. Exit code 0 valid, 1 invalid, 2 unreadable.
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
    /// jittered cubic lattice, outer layer fixed) in the pipeline's GPU
    /// layout: ms per iteration, cell-iterations per second, their ratio.
    Bench(BenchArgs),
}

#[derive(Args, Clone)]
pub struct BenchArgs {
    /// About how many cells each case has.
    #[arg(long, value_delimiter = ',', default_value = "100000,1000000")]
    pub cells: Vec<u64>,
    /// Backends to time.
    #[arg(long, value_delimiter = ',', default_value = "gpu,cpu", value_parser = ["gpu", "cpu"])]
    pub backends: Vec<String>,
    /// The CPU runs only the cases up to this many cells.
    #[arg(long, default_value_t = 1_000_000)]
    pub cpu_max: u64,
    /// Timed iterations a case and backend.
    #[arg(long, default_value_t = 20, value_parser = clap::value_parser!(u32).range(1..))]
    pub iterations: u32,
    /// Untimed iterations before the timed ones.
    #[arg(long, default_value_t = 4)]
    pub warmup: u32,
    /// Accept a software adapter (lavapipe) for the GPU runs.
    #[arg(long)]
    pub allow_software: bool,
    /// Print the figures as JSON.
    #[arg(long)]
    pub json: bool,
}

#[derive(Args, Clone)]
pub struct BackendArgs {
    /// Where the interior packing runs: auto (a hardware GPU if there is
    /// one, else the CPU), gpu (any Vulkan adapter, software ones too), cpu.
    #[arg(long, default_value = "auto", value_parser = ["auto", "gpu", "cpu"])]
    backend: String,
}

impl BackendArgs {
    pub fn backend(&self) -> Backend {
        match self.backend.as_str() {
            "cpu" => Backend::Cpu,
            "gpu" => Backend::Gpu,
            _ => Backend::Auto,
        }
    }
}

#[derive(Args, Clone)]
pub struct HexDomArgs {
    /// Remove every non-conforming quad with pyramids (adds apex nodes
    /// where two tets do not already form the pyramid).
    #[arg(long)]
    pub conforming: bool,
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
    pub fn options(&self) -> Result<HexDomOptions> {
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

    pub fn msh(&self) -> Result<MshVersion> {
        match self.msh_version {
            4 => Ok(MshVersion::V41),
            2 => Ok(MshVersion::V22),
            v => bail!("--msh-version must be 2 or 4, got {v}"),
        }
    }
}

#[derive(Args, Clone)]
pub struct GeometryArgs {
    /// Dihedral angle (degrees) above which an edge is a feature edge.
    #[arg(long, default_value_t = 30.0)]
    feature_angle: f64,
    /// Vertices closer than this fraction of the bbox diagonal are welded.
    #[arg(long, default_value_t = 1e-7)]
    weld_tolerance: f64,
}

impl GeometryArgs {
    pub fn options(&self) -> Result<GeometryOptions> {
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
pub struct FieldArgs {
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
    pub fn specs(&self) -> Result<(DirectionSpec, SizeSpec)> {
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

/// An error unless `path` can be written: a known extension (one of
/// `extensions`, or any mesh format where `None`), an existing directory,
/// and a file there that this process may create. Checked before a run,
/// so a bad path fails at once instead of after the meshing.
pub fn check_output(path: &Path, what: &str, extensions: Option<&[&str]>, msh: MshVersion) -> Result<()> {
    let ext = path.extension().and_then(|e| e.to_str()).unwrap_or("").to_ascii_lowercase();
    match extensions {
        Some(allowed) if !allowed.contains(&ext.as_str()) => {
            bail!(
                "{what} {}: the extension must be {}",
                path.display(),
                allowed.iter().map(|e| format!(".{e}")).collect::<Vec<_>>().join(" or ")
            )
        }
        Some(_) => {}
        None => {
            MeshFormat::of(path, msh).with_context(|| format!("{what} {}", path.display()))?;
        }
    }
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    if !dir.is_dir() {
        bail!("{what} {}: the directory {} does not exist", path.display(), dir.display());
    }
    if path.is_dir() {
        bail!("{what} {}: is a directory", path.display());
    }
    let probe = dir.join(format!(".hexpack-write-test-{}", std::process::id()));
    std::fs::File::create(&probe).with_context(|| format!("{what} {}: cannot write in {}", path.display(), dir.display()))?;
    let _ = std::fs::remove_file(&probe);
    Ok(())
}

/// `--tet-algorithm`: how the tets are made.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum TetsArg {
    Delaunay,
    Front,
}

impl TetsArg {
    pub fn algorithm(self) -> hexpack::tetmesh::TetAlgorithm {
        match self {
            TetsArg::Delaunay => hexpack::tetmesh::TetAlgorithm::Delaunay,
            TetsArg::Front => hexpack::tetmesh::TetAlgorithm::Front,
        }
    }
}
