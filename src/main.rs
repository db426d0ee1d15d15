//! The `hexpack` command line: `info`, `mesh`, `demo`, `gpu-info`.

mod cli;

fn main() -> std::process::ExitCode {
    cli::run()
}
