//! The tree keeps the shape ARCHITECTURE.md describes: small files, the
//! GPU plumbing (src/gpu) free of pipeline stages, the product's shaders
//! free of measurement switches.

use std::path::{Path, PathBuf};

fn files(dir: &Path, ext: &str, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            files(&p, ext, out);
        } else if p.extension().is_some_and(|x| x == ext) {
            out.push(p);
        }
    }
}

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

#[test]
fn no_source_file_passes_800_lines() {
    let mut rs = Vec::new();
    files(&root().join("src"), "rs", &mut rs);
    assert!(rs.len() > 40);
    for p in rs {
        let n = std::fs::read_to_string(&p).unwrap().lines().count();
        assert!(n <= 800, "{} has {n} lines", p.display());
    }
}

#[test]
fn gpu_plumbing_imports_no_stage() {
    let mut rs = Vec::new();
    files(&root().join("src/gpu"), "rs", &mut rs);
    for p in rs {
        let text = std::fs::read_to_string(&p).unwrap();
        for stage in ["geometry", "field", "packing", "tetmesh", "hexdom", "quality", "io", "mesher"] {
            assert!(!text.contains(&format!("crate::{stage}")), "{} uses crate::{stage}", p.display());
        }
    }
}

#[test]
fn product_shaders_have_no_measurement_switches() {
    let mut wgsl = Vec::new();
    files(&root().join("wgsl"), "wgsl", &mut wgsl);
    for p in wgsl {
        let text = std::fs::read_to_string(&p).unwrap();
        assert!(!text.contains("override "), "{} declares an override constant", p.display());
        for probe in ["PROBE", "PREFETCH", "SKIP_CORNERS", "SAME_FRAMES", "OWN_QUAT"] {
            assert!(!text.contains(probe), "{} mentions {probe}", p.display());
        }
    }
}

#[test]
fn architecture_names_every_source_file() {
    let doc = std::fs::read_to_string(root().join("ARCHITECTURE.md")).unwrap();
    let src = root().join("src");
    let mut rs = Vec::new();
    files(&src, "rs", &mut rs);
    let missing: Vec<String> = rs
        .iter()
        .map(|p| p.strip_prefix(&src).unwrap().to_string_lossy().replace('\\', "/"))
        .filter(|rel| !doc.contains(&format!("`{rel}`")))
        .collect();
    assert!(missing.is_empty(), "ARCHITECTURE.md does not name {missing:?}");
}
