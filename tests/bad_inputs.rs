//! The malformed-input corpus (tests/data/bad/, made by tests/data/make_corpus.py):
//! every file is rejected with a message naming the problem, by the library
//! and by the CLI (non-zero exit, no panic, nothing on stdout).

use hexpack::geometry::{Geometry, GeometryOptions};
use std::path::Path;
use std::process::Command;

/// File name and the phrases its error must contain.
const CASES: &[(&str, &[&str])] = &[
    ("empty.stl", &["the file is empty"]),
    ("short_header.stl", &["84-byte header", "39 bytes"]),
    ("truncated_binary.stl", &["binary STL is truncated", "declares 12 triangles", "351 bytes"]),
    ("count_mismatch.stl", &["size disagrees with its header", "2 triangles need 184 bytes", "684 bytes"]),
    ("solid_header_truncated.stl", &["binary STL is truncated", "declares 12 triangles"]),
    ("ascii_truncated.stl", &["unexpected end of file", "truncated"]),
    ("ascii_bad_keyword.stl", &["line 4", "found 'vertx'"]),
    ("ascii_bad_number.stl", &["line 4", "'0.0.0' is not a number"]),
    ("ascii_quad_facet.stl", &["line 2", "4 vertices", "must be triangles"]),
    ("nan_coordinate.stl", &["facet 5 (line 30)", "corner 2", "non-finite", "NaN"]),
    ("inf_coordinate.stl", &["facet 8", "corner 3", "non-finite", "inf"]),
    ("no_triangles.stl", &["contains no triangles"]),
    ("open_box.stl", &["not closed", "4 boundary edge(s)", "used by only one triangle", "facet 2 (line 9)"]),
    (
        "nonmanifold_edge.stl",
        &["non-manifold", "shared by more than two triangles", "(1, 1, 0)-(1, 1, 1)", "facet 8, facet 9, facet 18, facet 23"],
    ),
    ("nonmanifold_vertex.stl", &["non-manifold vertex at (1, 1, 1)", "2 separate fans"]),
    ("degenerate_repeated.stl", &["degenerate", "facet 13 (line 86)", "coinciding corners"]),
    ("degenerate_collinear.stl", &["degenerate", "facet 13 (line 86)", "collinear"]),
    ("inconsistent_orientation.stl", &["inconsistent orientation", "facet 3 (line 16)", "facet 6 (line 37)", "same direction"]),
    ("obj_bad_index.obj", &["line 9", "vertex 9", "only 8 vertices"]),
    ("obj_short_face.obj", &["line 9", "2 corners"]),
    ("obj_bad_number.obj", &["line 2", "'abc' is not a number"]),
    ("obj_no_faces.obj", &["contains no triangles"]),
    ("unknown_format.ply", &["unknown surface format 'ply'"]),
    ("intersecting_cubes.stl", &["intersects itself", "18 pair(s) of triangles", "facet 3 and facet 17"]),
    ("folded_cube.stl", &["intersects itself", "facet 1 (line 2) and facet 3 (line 16)"]),
];

fn bad(name: &str) -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/bad").join(name)
}

#[test]
fn corpus_is_complete() {
    let on_disk = std::fs::read_dir(Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/bad")).unwrap().count();
    assert_eq!(on_disk, CASES.len(), "every file in tests/data/bad has a case");
    assert!(CASES.len() >= 15);
}

#[test]
fn library_names_the_problem() {
    for (file, phrases) in CASES {
        let err = Geometry::load(&bad(file), &GeometryOptions::default()).err().unwrap_or_else(|| panic!("{file} was accepted"));
        let msg = err.to_string();
        assert!(msg.contains(file), "{file}: message does not name the file: {msg}");
        for p in *phrases {
            assert!(msg.contains(p), "{file}: message lacks '{p}': {msg}");
        }
    }
}

#[test]
fn cli_fails_cleanly() {
    for (file, phrases) in CASES {
        let out = Command::new(env!("CARGO_BIN_EXE_hexpack")).arg("info").arg(bad(file)).output().unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{file}: exit status {:?}, stderr {stderr}", out.status);
        assert!(!stderr.contains("panicked"), "{file}: panicked: {stderr}");
        assert!(stderr.starts_with("error: "), "{file}: {stderr}");
        assert!(stderr.contains(phrases[0]), "{file}: {stderr}");
        assert!(out.stdout.is_empty(), "{file}: printed to stdout");
    }
}

#[test]
fn mesh_on_bad_input_writes_nothing() {
    let dir = std::env::temp_dir().join(format!("hexpack-bad-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let out_path = dir.join("out.msh");
    let out =
        Command::new(env!("CARGO_BIN_EXE_hexpack")).args(["mesh"]).arg(bad("open_box.stl")).arg("-o").arg(&out_path).output().unwrap();
    assert_eq!(out.status.code(), Some(1));
    assert!(!out_path.exists());
    assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 0, "no temporary file left behind");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn odd_but_valid_inputs_are_repaired_and_reported() {
    let data = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data");
    let g = Geometry::load(&data.join("inside_out_cube.stl"), &GeometryOptions::default()).unwrap();
    assert!((g.surface.volume() - 1.0).abs() < 1e-12);
    assert!(g.surface.warnings.iter().any(|w| w.contains("inside-out") && w.contains("flipped")));

    let g = Geometry::load(&data.join("cube_with_void.stl"), &GeometryOptions::default()).unwrap();
    assert_eq!(g.surface.shells.len(), 2);
    assert!(g.surface.shells[1].is_void());
    assert!((g.surface.volume() - 26.0).abs() < 1e-12);
    assert!(g.surface.warnings.is_empty(), "{:?}", g.surface.warnings);

    let g = Geometry::load(&data.join("cube_with_misoriented_void.stl"), &GeometryOptions::default()).unwrap();
    assert!((g.surface.volume() - 26.0).abs() < 1e-12);
    assert!(g.surface.warnings.iter().any(|w| w.contains("void") && w.contains("flipped")));

    let g = Geometry::load(&data.join("cube_quads.obj"), &GeometryOptions::default()).unwrap();
    assert_eq!(g.surface.triangles.len(), 12);
    assert_eq!(g.features.patches.len(), 6);
    assert_eq!(g.features.corners.len(), 8);
    assert_eq!(g.features.curves.len(), 12);
}

#[test]
fn pack_with_an_absurd_size_fails_cleanly() {
    let dir = std::env::temp_dir().join(format!("hexpack-size-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let out_path = dir.join("cells.vtu");
    let cube = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/cube_quads.obj");
    for (args, phrase) in [
        (vec!["--size", "1e-5"], "would need about"),
        (vec!["--size=-1"], "--size must be a positive number"),
        (vec!["--size-grade", "0,0,0=1"], "expected two"),
        (vec!["--direction", "diagonal"], "unknown directionality 'diagonal'"),
    ] {
        let out = Command::new(env!("CARGO_BIN_EXE_hexpack")).arg("pack").arg(&cube).arg("-o").arg(&out_path).args(&args).output().unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{args:?}: {stderr}");
        assert!(stderr.contains(phrase), "{args:?}: {stderr}");
        assert!(!stderr.contains("panicked"));
        assert!(!out_path.exists());
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn mesh_without_a_writable_result_fails_cleanly() {
    let dir = std::env::temp_dir().join(format!("hexpack-mesh-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let cube = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/cube_quads.obj");
    for (file, extra, phrase) in [
        // The tet mesh is written as .vtu only.
        ("out.msh", vec!["--tets-only"], "writes VTK .vtu"),
        // An unknown mesh format is refused before any work.
        ("out.xyz", vec![], "unknown mesh format '.xyz'"),
        ("out.msh", vec!["--msh-version", "3"], "--msh-version"),
        ("out.msh", vec!["--min-quality", "1.5"], "--min-quality must be in [0, 1)"),
    ] {
        let out_path = dir.join(file);
        let out = Command::new(env!("CARGO_BIN_EXE_hexpack"))
            .arg("mesh")
            .arg(&cube)
            .arg("-o")
            .arg(&out_path)
            .args(["--size", "0.5"])
            .args(&extra)
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{extra:?}: {stderr}");
        assert!(stderr.contains(phrase), "{extra:?}: {stderr}");
        assert!(!stderr.contains("panicked"));
        assert!(!out_path.exists());
    }
    assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 0, "no temporary file left behind");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn check_names_what_is_wrong_with_a_mesh_file() {
    let dir = std::env::temp_dir().join(format!("hexpack-check-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    // A cube hex with one boundary quad missing, a truncated file, a node
    // that does not exist, an inverted hex, an unknown extension.
    let nodes = "$Nodes\n8\n1 0 0 0\n2 1 0 0\n3 1 1 0\n4 0 1 0\n5 0 0 1\n6 1 0 1\n7 1 1 1\n8 0 1 1\n$EndNodes\n";
    let quads = ["1 4 3 2", "5 6 7 8", "1 2 6 5", "2 3 7 6", "3 4 8 7"];
    let elements = |hex: &str, facets: &[&str]| {
        let mut s = format!("$Elements\n{}\n", facets.len() + 1);
        for (i, f) in facets.iter().enumerate() {
            s += &format!("{} 3 2 1 1 {f}\n", i + 1);
        }
        s + &format!("{} 5 2 1 1 {hex}\n$EndElements\n", facets.len() + 1)
    };
    let head = "$MeshFormat\n2.2 0 8\n$EndMeshFormat\n";
    let cases = [
        ("open.msh", format!("{head}{nodes}{}", elements("1 2 3 4 5 6 7 8", &quads)), "open"),
        ("truncated.msh", format!("{head}{}", &nodes[..40]), "truncated.msh:"),
        ("ghost.msh", format!("{head}{nodes}{}", elements("1 2 3 4 5 6 7 9", &quads)), "node 9"),
        ("inverted.msh", format!("{head}{nodes}{}", elements("5 6 7 8 1 2 3 4", &[&quads[..], &["4 1 5 8"]].concat())), "inverted"),
        ("mesh.xyz", String::from("x"), "unknown mesh format"),
    ];
    for (name, text, phrase) in cases {
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        let out = Command::new(env!("CARGO_BIN_EXE_hexpack")).arg("check").arg(&p).output().unwrap();
        let all = format!("{}{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
        // 1: read, and invalid; 2: could not be read.
        let unreadable = matches!(name, "truncated.msh" | "ghost.msh" | "mesh.xyz");
        assert_eq!(out.status.code(), Some(if unreadable { 2 } else { 1 }), "{name}: {all}");
        assert!(all.contains(phrase), "{name}: {all}");
        assert!(!all.contains("panicked"), "{name}: {all}");
    }
    // The whole cube is valid.
    let p = dir.join("cube.msh");
    std::fs::write(&p, format!("{head}{nodes}{}", elements("1 2 3 4 5 6 7 8", &[&quads[..], &["4 1 5 8"]].concat()))).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_hexpack")).arg("check").arg(&p).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stdout));
    std::fs::remove_dir_all(&dir).unwrap();
}
