//! Independent readers open what hexpack writes: meshio reads the packed
//! cells' .vtu with the right counts and fields.
//!
//! Needs HEXPACK_PYTHON (a Python with meshio; ci/test.sh makes one in
//! .venv); skipped without it unless HEXPACK_REQUIRE_PYTHON=1.

use std::path::PathBuf;
use std::process::Command;

fn python() -> Option<String> {
    match std::env::var("HEXPACK_PYTHON") {
        Ok(p) if !p.is_empty() => Some(p),
        _ => {
            if std::env::var("HEXPACK_REQUIRE_PYTHON").as_deref() == Ok("1") {
                panic!("HEXPACK_REQUIRE_PYTHON=1 but HEXPACK_PYTHON is not set");
            }
            eprintln!("skipping: HEXPACK_PYTHON not set");
            None
        }
    }
}

#[test]
fn meshio_reads_the_packed_cells() {
    let Some(py) = python() else { return };
    let dir = std::env::temp_dir().join(format!("hexpack-readers-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let vtu = dir.join("cells.vtu");
    let cube = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/cube_quads.obj");
    let out = Command::new(env!("CARGO_BIN_EXE_hexpack"))
        .args(["pack"])
        .arg(&cube)
        .arg("-o")
        .arg(&vtu)
        .args(["--size", "0.25", "--direction", "global"])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let script = r#"
import sys, meshio
m = meshio.read(sys.argv[1])
kinds = sorted(set(int(k) for k in m.point_data["kind"]))
print(len(m.points), [c.type for c in m.cells], len(m.cells[0].data), kinds,
      sorted(m.point_data.keys()), m.point_data["u"].shape[1])
"#;
    let res = Command::new(&py).arg("-c").arg(script).arg(&vtu).output().unwrap();
    let text = String::from_utf8_lossy(&res.stdout).to_string();
    assert!(res.status.success(), "{}", String::from_utf8_lossy(&res.stderr));
    // A unit cube at d = 0.25 is a 5 x 5 x 5 lattice.
    assert_eq!(
        text.trim(),
        "125 ['vertex'] 125 [0, 1, 2, 3] ['kind', 'size', 'speed', 'u', 'v', 'w'] 3"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn meshio_reads_the_tet_mesh_with_positive_volumes() {
    let Some(py) = python() else { return };
    let dir = std::env::temp_dir().join(format!("hexpack-readers-tets-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let vtu = dir.join("tets.vtu");
    let report = dir.join("tets.json");
    let cube = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/cube_quads.obj");
    let out = Command::new(env!("CARGO_BIN_EXE_hexpack"))
        .args(["mesh", "--tets-only"])
        .arg(&cube)
        .arg("-o")
        .arg(&vtu)
        .arg("--report")
        .arg(&report)
        .args(["--size", "0.25", "--direction", "global"])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("radius ratio"), "{stdout}");
    let json: serde_json::Value = serde_json::from_slice(&std::fs::read(&report).unwrap()).unwrap();
    let tets = json["tets"].as_u64().unwrap();
    assert_eq!(json["validation"]["non_positive"], 0);
    // VTK's signed volume (right-hand normal of corners 0 1 2 towards 3)
    // must be positive for every tet, and sum to the cube's volume.
    let script = r#"
import sys, meshio, numpy as np
m = meshio.read(sys.argv[1])
t = m.cells_dict["tetra"]; p = m.points
a, b, c, d = (p[t[:, i]] for i in range(4))
v = np.einsum("ij,ij->i", np.cross(b - a, c - a), d - a) / 6.0
print(len(p), len(t), len(m.cells_dict["triangle"]), int((v <= 0).sum()), round(float(v.sum()), 9))
"#;
    let res = Command::new(&py).arg("-c").arg(script).arg(&vtu).output().unwrap();
    assert!(res.status.success(), "{}", String::from_utf8_lossy(&res.stderr));
    let text = String::from_utf8_lossy(&res.stdout).to_string();
    let f: Vec<&str> = text.split_whitespace().collect();
    assert_eq!(f[0], "125");
    assert_eq!(f[1], tets.to_string());
    assert_eq!(f[2], json["boundary_triangles"].to_string());
    assert_eq!(f[3], "0", "{text}");
    assert_eq!(f[4], "1.0", "{text}");
    std::fs::remove_dir_all(&dir).unwrap();
}
