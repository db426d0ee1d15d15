//! Command-line front end: parses ([`args`]), calls the library
//! ([`commands`]), renders ([`render`]). Errors are reported as one
//! `error:` line (with causes) on stderr and a non-zero exit code; nothing
//! is written on failure.

mod args;
mod commands;
mod render;

use args::{Cli, Command};
use clap::Parser;
use std::process::ExitCode;

/// How a command ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Exit {
    Ok,
    /// `check`: the mesh is invalid.
    Invalid,
    /// `check`: the mesh file could not be read.
    Unreadable,
}

impl From<Exit> for ExitCode {
    fn from(e: Exit) -> Self {
        match e {
            Exit::Ok => ExitCode::SUCCESS,
            Exit::Invalid => ExitCode::from(1),
            Exit::Unreadable => ExitCode::from(2),
        }
    }
}

/// Parses the command line, runs it, and maps errors to an exit code
/// (1; 2 for a `check` that could not read its file).
pub fn run() -> ExitCode {
    let cli = Cli::parse();
    render::set_quiet(cli.quiet);
    if let Some(n) = cli.threads {
        if let Err(e) = rayon::ThreadPoolBuilder::new().num_threads(n as usize).build_global() {
            render::err(format_args!("error: --threads {n}: {e}"));
            return ExitCode::FAILURE;
        }
    }
    match dispatch(cli.command) {
        Ok(code) => code.into(),
        Err(e) => {
            render::err(format_args!("error: {e:#}"));
            ExitCode::FAILURE
        }
    }
}

fn dispatch(cmd: Command) -> anyhow::Result<Exit> {
    match cmd {
        Command::Info { input, json, geometry } => commands::info(&input, json, &geometry),
        Command::Mesh { input, output, tets_only, no_flips, tet_algorithm, report, hexdom, backend, field, geometry } => {
            commands::mesh(&input, &output, tets_only, no_flips, tet_algorithm, report.as_deref(), &hexdom, &backend, &field, &geometry)
        }
        Command::Check { mesh, json } => commands::check(&mesh, json),
        Command::Pack { input, output, report, max_iterations, force_model, backend, field, geometry } => {
            commands::pack(&input, &output, report.as_deref(), max_iterations, &force_model, &backend, &field, &geometry)
        }
        Command::Demo { output, report, hexdom, backend, export_stl, cells, tets, field } => {
            commands::demo(&output, report.as_deref(), &hexdom, &backend, &commands::DemoOutputs { export_stl, cells, tets }, &field)
        }
        Command::GpuInfo => commands::gpu_info(),
        Command::Bench(a) => commands::bench_packing(&a),
    }
}
