//! One function per subcommand: parse the options into the library's,
//! call `hexpack::mesher` (or the other library entry points), render.

use super::args::{check_output, BackendArgs, BenchArgs, FieldArgs, GeometryArgs, HexDomArgs, TetsArg};
use super::render::{self, infoln, outln, Progression};
use super::Exit;
use anyhow::{bail, Result};
use hexpack::geometry::{shapes, write_stl_binary, Geometry, GeometryOptions};
use hexpack::io::{write_atomic, MshVersion};
use hexpack::mesher::{self, MeshOptions, Run, StopAfter};
use hexpack::packing::bench::{bench, BackendTiming, BenchOptions};
use hexpack::packing::{ForceModel, PackOptions};
use hexpack::quality::json;
use hexpack::tetmesh::TetOptions;
use std::io::Write;
use std::path::{Path, PathBuf};

/// `hexpack info`.
pub fn info(input: &Path, as_json: bool, geometry: &GeometryArgs) -> Result<Exit> {
    let g = Geometry::load(input, &geometry.options()?)?;
    let summary = g.summary();
    if as_json {
        outln!("{}", serde_json::to_string_pretty(&summary)?);
    } else {
        outln!("{}", summary.to_string().trim_end());
    }
    Ok(Exit::Ok)
}

/// The options `mesh`, `pack` and `demo` share.
struct Common<'a> {
    backend: &'a BackendArgs,
    field: &'a FieldArgs,
    hexdom: Option<&'a HexDomArgs>,
}

impl Common<'_> {
    fn options(&self, stop_after: StopAfter, tet: TetOptions, pack: PackOptions) -> Result<MeshOptions> {
        let (direction, size) = self.field.specs()?;
        Ok(MeshOptions {
            direction,
            size,
            pack: PackOptions { backend: self.backend.backend(), ..pack },
            tet,
            hexdom: self.hexdom.map(HexDomArgs::options).transpose()?.unwrap_or_default(),
            stop_after,
        })
    }
}

/// Runs the pipeline on the file `input` with progress on stderr.
fn run_file(input: &Path, geometry: &GeometryOptions, opts: &MeshOptions) -> Result<Run> {
    let mut progress = Progression::new();
    Ok(mesher::mesh_file(input, geometry, opts, &mut |e| progress.event(e))?)
}

/// `hexpack mesh`.
#[allow(clippy::too_many_arguments)]
pub fn mesh(
    input: &Path,
    output: &Path,
    tets_only: bool,
    no_flips: bool,
    tet_algorithm: TetsArg,
    report: Option<&Path>,
    hexdom: &HexDomArgs,
    backend: &BackendArgs,
    field: &FieldArgs,
    geometry: &GeometryArgs,
) -> Result<Exit> {
    let msh = hexdom.msh()?;
    let vtu = output.extension().is_some_and(|e| e.eq_ignore_ascii_case("vtu"));
    if tets_only && !vtu {
        bail!("--tets-only writes VTK .vtu; {} has another extension", output.display());
    }
    check_output(output, "output", None, msh)?;
    check_report(report)?;
    let stop = if tets_only { StopAfter::TetMesh } else { StopAfter::HexDominant };
    let tet = TetOptions { flips: !no_flips, algorithm: tet_algorithm.algorithm(), ..TetOptions::default() };
    let opts = Common { backend, field, hexdom: Some(hexdom) }.options(stop, tet, PackOptions::default())?;
    let run = run_file(input, &geometry.options()?, &opts)?;
    render::run(&run, hexdom.conforming);
    if tets_only {
        let t = run.tets.as_ref().expect("a run to the tet mesh has one");
        write_atomic(output, |w| hexpack::io::vtu::write_tets(&t.tets, true, w))?;
        outln!("wrote {} tets to {}", t.tets.tets.len(), output.display());
        if let Some(path) = report {
            write_json(path, &json::tet_report(&t.tets, &t.figures))?;
        }
        return Ok(Exit::Ok);
    }
    write_meshed(&run, output, msh, report)?;
    Ok(Exit::Ok)
}

/// Writes the hex-dominant mesh and, if asked, the report.
fn write_meshed(run: &Run, output: &Path, msh: MshVersion, report: Option<&Path>) -> Result<()> {
    let (Some(t), Some(h)) = (&run.tets, &run.hexdom) else { bail!("the run stopped before the hex-dominant mesh") };
    let format = hexpack::io::write_mesh(output, &h.mesh, msh)?;
    let [hexes, prisms, pyramids, tets] = h.mesh.counts();
    outln!(
        "wrote {} ({format:?}): {hexes} hexes, {prisms} prisms, {pyramids} pyramids, {tets} tets, {} boundary facets",
        output.display(),
        h.mesh.boundary.len()
    );
    if let Some(path) = report {
        write_json(path, &json::mesh_report(&h.report, &run.packing_metrics, &t.tets, &t.figures))?;
        let svg = path.with_extension("svg");
        let text = hexpack::quality::svg::histograms(&h.report);
        write_atomic(&svg, |w| w.write_all(text.as_bytes()))?;
        outln!("wrote the report to {} and its histograms to {}", path.display(), svg.display());
    }
    Ok(())
}

/// An error unless the `--report` path, if any, is a writable `.json`.
fn check_report(report: Option<&Path>) -> Result<()> {
    report.map_or(Ok(()), |r| check_output(r, "report", Some(&["json"]), MshVersion::V41))
}

fn write_json(path: &Path, value: &serde_json::Value) -> Result<()> {
    write_atomic(path, |w| serde_json::to_writer_pretty(w, value).map_err(Into::into))?;
    Ok(())
}

/// `hexpack check`: 0 valid, 1 invalid, 2 unreadable.
pub fn check(mesh: &Path, as_json: bool) -> Result<Exit> {
    let m = match hexpack::io::read::read_mesh(mesh) {
        Ok(m) => m,
        Err(e) => {
            render::err(format_args!("error: {e:#}"));
            return Ok(Exit::Unreadable);
        }
    };
    let c = hexpack::hexdom::check(&m);
    if as_json {
        outln!("{}", serde_json::to_string_pretty(&c)?);
    } else {
        let [h, p, y, t] = m.counts();
        outln!(
            "{}: {} nodes, {h} hexes, {p} prisms, {y} pyramids, {t} tets, {} boundary facets",
            mesh.display(),
            m.nodes.len(),
            m.boundary.len()
        );
        outln!(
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
            outln!("{}", c.summary());
        }
    }
    Ok(if c.ok() { Exit::Ok } else { Exit::Invalid })
}

/// `hexpack pack`.
#[allow(clippy::too_many_arguments)]
pub fn pack(
    input: &Path,
    output: &Path,
    report: Option<&Path>,
    max_iterations: u32,
    force_model: &str,
    backend: &BackendArgs,
    field: &FieldArgs,
    geometry: &GeometryArgs,
) -> Result<Exit> {
    check_output(output, "output", Some(&["vtu"]), MshVersion::V41)?;
    check_report(report)?;
    let mut pack = PackOptions { max_iterations, ..PackOptions::default() };
    pack.dynamics.model = if force_model == "paper" { ForceModel::Paper } else { ForceModel::Reciprocal };
    let opts = Common { backend, field, hexdom: None }.options(StopAfter::Packing, TetOptions::default(), pack)?;
    let run = run_file(input, &geometry.options()?, &opts)?;
    render::run(&run, false);
    write_atomic(output, |w| hexpack::io::vtu::write_cells(&run.packing.cells, w))?;
    outln!("wrote {} cells to {}", run.packing.cells.len(), output.display());
    if let Some(path) = report {
        write_json(path, &json::packing_report(&run.packing_metrics, &run.packing))?;
    }
    Ok(Exit::Ok)
}

/// The outputs `demo` writes besides the mesh.
pub struct DemoOutputs {
    pub export_stl: Option<PathBuf>,
    pub cells: Option<PathBuf>,
    pub tets: Option<PathBuf>,
}

/// `hexpack demo`.
pub fn demo(
    output: &Path,
    report: Option<&Path>,
    hexdom: &HexDomArgs,
    backend: &BackendArgs,
    extra: &DemoOutputs,
    field: &FieldArgs,
) -> Result<Exit> {
    let msh = hexdom.msh()?;
    check_output(output, "output", None, msh)?;
    for (path, what, ext) in [(&extra.export_stl, "--export-stl", "stl"), (&extra.cells, "--cells", "vtu"), (&extra.tets, "--tets", "vtu")]
    {
        if let Some(p) = path {
            check_output(p, what, Some(&[ext]), msh)?;
        }
    }
    check_report(report)?;
    let opts =
        Common { backend, field, hexdom: Some(hexdom) }.options(StopAfter::HexDominant, TetOptions::default(), PackOptions::default())?;
    let part = shapes::MechanicalPart::default();
    let soup = part.soup();
    if let Some(path) = &extra.export_stl {
        write_atomic(path, |w| write_stl_binary(&soup.corners, w))?;
        outln!("wrote the demo part to {}", path.display());
    }
    infoln!(
        "demo: the paper's mechanical part (plate {w} x {w} x {h}, cylinder r {r} to z {t}; exact volume {v:.4})",
        w = 2.0 * part.half_width,
        h = part.plate_height,
        r = part.radius,
        t = part.top,
        v = part.exact_volume()
    );
    let mut progress = Progression::new();
    let run = mesher::mesh_soup(&soup, &GeometryOptions::default(), &opts, &mut |e| progress.event(e))?;
    drop(progress);
    render::run(&run, hexdom.conforming);
    if let Some(path) = &extra.cells {
        write_atomic(path, |w| hexpack::io::vtu::write_cells(&run.packing.cells, w))?;
        outln!("wrote {} packed cells to {}", run.packing.cells.len(), path.display());
    }
    if let (Some(path), Some(t)) = (&extra.tets, &run.tets) {
        write_atomic(path, |w| hexpack::io::vtu::write_tets(&t.tets, true, w))?;
        outln!("wrote {} tets to {}", t.tets.tets.len(), path.display());
    }
    write_meshed(&run, output, msh, report)?;
    Ok(Exit::Ok)
}

/// `hexpack gpu-info`.
pub fn gpu_info() -> Result<Exit> {
    let ctx = hexpack::gpu::GpuContext::new(hexpack::gpu::AdapterChoice::Any)?;
    outln!("adapter: {}", ctx.describe());
    outln!("max storage binding: {} MiB", ctx.limits.max_storage_buffer_binding_size / (1 << 20));
    let f = ctx.adapter_features;
    let has = |x: wgpu::Features| if f.contains(x) { "yes" } else { "no" };
    outln!(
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
    outln!("smoke kernel: ok");
    Ok(Exit::Ok)
}

/// `hexpack bench`.
pub fn bench_packing(a: &BenchArgs) -> Result<Exit> {
    let report = bench(&BenchOptions {
        cells: a.cells.clone(),
        gpu: a.backends.iter().any(|b| b == "gpu"),
        cpu: a.backends.iter().any(|b| b == "cpu"),
        cpu_max: a.cpu_max,
        iterations: a.iterations,
        warmup: a.warmup,
        allow_software: a.allow_software,
    })?;
    if a.json {
        outln!("{}", serde_json::to_string_pretty(&report)?);
        return Ok(Exit::Ok);
    }
    if let Some(why) = &report.gpu_unavailable {
        outln!("GPU: {why}");
    }
    outln!("{} timed iterations after {} untimed, the interior stage's layout", report.iterations, report.warmup);
    let line = |name: &str, n: usize, t: &BackendTiming| {
        let mut extra = String::new();
        if let Some(s) = t.sort_ms {
            extra.push_str(&format!("; one sort {s:.3} ms"));
        }
        if let (Some(b), Some(o)) = (t.list_builds, t.list_overflows) {
            extra.push_str(&format!("; {b} list builds, {o} overflowed"));
        }
        if let Some(m) = t.memory_mib {
            extra.push_str(&format!("; {m:.1} MiB"));
        }
        outln!(
            "{name}{}: {n:>9} cells: {:>9.3} ms/iteration, {:.3e} cell-iterations/s (setup {:.2} s{extra})",
            t.device,
            t.ms_per_iteration,
            t.cell_iterations_per_second,
            t.setup_seconds
        );
    };
    for c in &report.cases {
        if let Some(g) = &c.gpu {
            line("GPU ", c.cells, g);
        }
        if let Some(t) = &c.cpu {
            line("", c.cells, t);
        }
        if let Some(r) = c.ratio {
            outln!("GPU / CPU at {} cells: {r:.1}x", c.cells);
        }
    }
    Ok(Exit::Ok)
}
