//! The command line as a user meets it: results on stdout, progress on
//! stderr with no carriage returns when piped, a closed pipe ends the
//! output quietly while the run goes on, output paths checked before any
//! work, `--quiet` and `--threads`, `check`'s exit codes, `hexpack bench`.

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

fn hexpack() -> Command {
    Command::new(env!("CARGO_BIN_EXE_hexpack"))
}

fn cube() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/cube_quads.obj")
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("hexpack-cli-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// `hexpack mesh ... | head -1`: the reader goes after one line; hexpack
/// neither panics nor complains, finishes the run and writes its mesh.
#[test]
fn a_closed_pipe_ends_the_output_quietly() {
    let dir = scratch("pipe");
    let out = dir.join("cube.msh");
    let mut child = hexpack()
        .args(["mesh"])
        .arg(cube())
        .arg("-o")
        .arg(&out)
        .args(["--size", "0.25", "--backend", "cpu"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut first = String::new();
    BufReader::new(child.stdout.take().unwrap()).read_line(&mut first).unwrap();
    // The reader is dropped here: the pipe is closed.
    let done = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&done.stderr);
    assert!(!first.is_empty());
    assert!(done.status.success(), "{stderr}");
    assert!(!stderr.contains("panicked") && !stderr.contains("Broken pipe"), "{stderr}");
    assert!(out.exists(), "the run went on and wrote its mesh");
    // `info | head -1` too.
    let mut child = hexpack().arg("info").arg(cube()).stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().unwrap();
    drop(child.stdout.take());
    let done = child.wait_with_output().unwrap();
    assert!(done.status.success());
    assert!(done.stderr.is_empty(), "{}", String::from_utf8_lossy(&done.stderr));
    std::fs::remove_dir_all(&dir).unwrap();
}

/// An output in a directory that does not exist fails before the run
/// starts (no stage began), naming the directory; so do an unwritable
/// report path and an unknown extension.
#[test]
fn bad_output_paths_fail_before_the_run() {
    let dir = scratch("paths");
    let cases = [
        (vec!["-o", "/nonexistent/x.msh"], "/nonexistent"),
        (vec!["-o", "x.unknown"], "unknown mesh format"),
        (vec!["-o", "ok.msh", "--report", "/nonexistent/r.json"], "/nonexistent"),
        (vec!["-o", "ok.msh", "--report", "r.txt"], ".json"),
    ];
    for (args, phrase) in cases {
        let out = hexpack().current_dir(&dir).arg("mesh").arg(cube()).args(&args).args(["--backend", "cpu"]).output().unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{args:?}: {stderr}");
        assert!(stderr.contains(phrase), "{args:?}: {stderr}");
        assert!(!stderr.contains("[geometry") && !stderr.contains("[field"), "{args:?}: no stage may start: {stderr}");
    }
    assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 0, "nothing written");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Piped, neither stream holds a carriage return (no live bar), stdout
/// holds the results and stderr the stage lines; `--quiet` leaves only the
/// results; one thread and the default give the same file.
#[test]
fn piped_output_is_plain_and_quiet_is_quiet() {
    let dir = scratch("plain");
    let run = |name: &str, extra: &[&str]| {
        let out = hexpack()
            .arg("mesh")
            .arg(cube())
            .arg("-o")
            .arg(dir.join(name))
            .args(["--size", "0.25", "--backend", "cpu"])
            .args(extra)
            .output()
            .unwrap();
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        (String::from_utf8(out.stdout).unwrap(), String::from_utf8(out.stderr).unwrap())
    };
    let (stdout, stderr) = run("a.msh", &[]);
    assert!(!stdout.contains('\r') && !stderr.contains('\r'));
    assert!(stdout.contains("wrote ") && stdout.contains("hexes"), "{stdout}");
    assert!(stderr.contains("[packing") && stderr.contains("done"), "{stderr}");
    let (quiet_out, quiet_err) = run("b.msh", &["--quiet"]);
    assert!(quiet_err.is_empty(), "{quiet_err}");
    assert_eq!(quiet_out.lines().count(), 1, "{quiet_out}");
    assert!(quiet_out.starts_with("wrote "));
    run("c.msh", &["--threads", "1", "--quiet"]);
    let read = |n: &str| std::fs::read(dir.join(n)).unwrap();
    assert!(read("a.msh") == read("b.msh") && read("a.msh") == read("c.msh"), "the same mesh on any thread count");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// `hexpack bench` has the few flags a user needs, and its JSON parses.
#[test]
fn bench_has_few_flags_and_reports_json() {
    let help = hexpack().args(["bench", "--help"]).output().unwrap();
    let text = String::from_utf8(help.stdout).unwrap();
    let own: Vec<&str> = text
        .lines()
        .filter_map(|l| l.split_whitespace().find(|w| w.starts_with("--")))
        .map(|w| w.trim_end_matches(','))
        .filter(|w| !matches!(*w, "--quiet" | "--threads" | "--help"))
        .collect();
    assert!(own.len() <= 8, "{own:?}");
    let out = hexpack().args(["bench", "--cells", "2000", "--backends", "cpu", "--iterations", "2", "--json"]).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let case = &v["cases"][0];
    assert!(case["cells"].as_u64().unwrap() >= 2000);
    assert!(case["cpu"]["ms_per_iteration"].as_f64().unwrap() > 0.0);
    assert!(case["gpu"].is_null());
}
