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
