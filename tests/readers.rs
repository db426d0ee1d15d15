//! Independent readers open what hexpack writes: meshio reads the packed
//! cells' .vtu with the right counts and fields.
//!
//! Needs HEXPACK_PYTHON (a Python with meshio; ci/test.sh makes one in
//! .venv); skipped without it unless HEXPACK_REQUIRE_PYTHON=1.

use std::path::PathBuf;
use std::process::Command;

mod common;
use common::python;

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
    assert_eq!(text.trim(), "125 ['vertex'] 125 [0, 1, 2, 3] ['kind', 'size', 'speed', 'u', 'v', 'w'] 3");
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

/// The hex-dominant mesh of the demo part (small), written by the CLI in
/// every format; Gmsh opens both .msh versions (element counts per type,
/// one physical surface per patch plus the volume, and Gmsh's own minimum
/// scaled Jacobian positive for every element, which fails if a node order
/// is wrong), meshio opens the .vtu and the .mesh with the same counts.
#[test]
fn gmsh_and_meshio_open_the_hex_dominant_mesh() {
    let Some(py) = python() else { return };
    let dir = std::env::temp_dir().join(format!("hexpack-readers-hexdom-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut counts: Option<String> = None;
    for (name, extra) in [
        ("m.msh", &[][..]),
        ("m22.msh", &["--msh-version", "2"][..]),
        ("m.vtu", &[][..]),
        ("m.mesh", &[][..]),
        ("c.msh", &["--conforming"][..]),
    ] {
        let out = Command::new(env!("CARGO_BIN_EXE_hexpack"))
            .arg("demo")
            .arg("-o")
            .arg(dir.join(name))
            .args(["--nodes", "500"])
            .args(extra)
            .output()
            .unwrap();
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        let stdout = String::from_utf8_lossy(&out.stdout).to_string();
        // "wrote PATH (FORMAT): H hexes, P prisms, Y pyramids, T tets, B boundary facets"
        let line = stdout.lines().find(|l| l.starts_with("wrote ") && l.contains("hexes")).unwrap().to_string();
        let nums: Vec<String> = line.split(": ").nth(1).unwrap().split(", ").map(|s| s.split(' ').next().unwrap().to_string()).collect();
        if name != "c.msh" {
            let c = nums.join(" ");
            if let Some(prev) = &counts {
                assert_eq!(&c, prev, "{name}: same mesh in every format");
            }
            counts = Some(c);
        } else {
            assert_ne!(nums[2], "0", "--conforming makes pyramids");
        }
        let check = Command::new(env!("CARGO_BIN_EXE_hexpack")).arg("check").arg(dir.join(name)).output().unwrap();
        assert!(check.status.success(), "{name}: {}", String::from_utf8_lossy(&check.stdout));
    }
    let counts = counts.unwrap();
    let f: Vec<&str> = counts.split(' ').collect();
    let script = r#"
import sys, gmsh, meshio
out = []
gmsh.initialize(); gmsh.option.setNumber("General.Verbosity", 0)
for path in sys.argv[1:4:2] + [sys.argv[5]]:
    gmsh.clear(); gmsh.open(path)
    n = {}
    worst = 1.0
    for t, tags, _ in zip(*gmsh.model.mesh.getElements(3)):
        name = gmsh.model.mesh.getElementProperties(t)[0].split()[0]
        n[name] = len(tags)
        worst = min(worst, float(min(gmsh.model.mesh.getElementQualities(tags, "minSJ"))))
    surf = sum(len(tags) for _, tags, _ in zip(*gmsh.model.mesh.getElements(2)))
    phys = len(gmsh.model.getPhysicalGroups())
    out.append(f"{n.get('Hexahedron', 0)} {n.get('Prism', 0)} {n.get('Pyramid', 0)} {n.get('Tetrahedron', 0)} {surf} {phys} {worst > 0}")
gmsh.finalize()
for path in sys.argv[2:5:2]:
    m = meshio.read(path)
    c = {k: len(v) for k, v in m.cells_dict.items()}
    out.append(f"{c.get('hexahedron', 0)} {c.get('wedge', 0)} {c.get('pyramid', 0)} {c.get('tetra', 0)} {c.get('triangle', 0) + c.get('quad', 0)}")
print("\n".join(out))
"#;
    let args: Vec<PathBuf> = ["m.msh", "m.vtu", "m22.msh", "m.mesh", "c.msh"].iter().map(|n| dir.join(n)).collect();
    let res = Command::new(&py).arg("-c").arg(script).args(&args).output().unwrap();
    assert!(res.status.success(), "{}", String::from_utf8_lossy(&res.stderr));
    let text = String::from_utf8_lossy(&res.stdout).to_string();
    let lines: Vec<&str> = text.lines().collect();
    eprintln!("{text}");
    let want = format!("{} {} {} {} {}", f[0], f[1], f[2], f[3], f[4]);
    // Gmsh 4.1 and 2.2: counts, facets, physical groups >= 2, all minSJ > 0.
    for l in &lines[0..2] {
        assert!(l.starts_with(&want), "gmsh read '{l}', wrote '{want}'");
        let v: Vec<&str> = l.split(' ').collect();
        assert!(v[5].parse::<usize>().unwrap() >= 2, "{l}");
        assert_eq!(v[6], "True", "Gmsh's scaled Jacobian of every element is positive: {l}");
    }
    // The conforming mesh: pyramids included, all positive in Gmsh.
    assert!(lines[2].ends_with("True"), "{}", lines[2]);
    assert_ne!(lines[2].split(' ').nth(2).unwrap(), "0");
    // meshio: .vtu and .mesh.
    for l in &lines[3..5] {
        assert_eq!(*l, want, "meshio");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}
