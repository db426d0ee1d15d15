//! `hexpack info` on the paper's two test parts in ../shared/geometry: exact
//! volumes (to 0.5 %) and topology.

use hexpack::geometry::{Geometry, GeometryOptions};
use std::path::PathBuf;
use std::process::Command;

fn shared(name: &str) -> Option<PathBuf> {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/geometry").join(name);
    if p.exists() {
        Some(p)
    } else {
        eprintln!("skipping: {} not present", p.display());
        None
    }
}

fn info_json(path: &PathBuf) -> serde_json::Value {
    let out = Command::new(env!("CARGO_BIN_EXE_hexpack")).args(["info", "--json"]).arg(path).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    serde_json::from_slice(&out.stdout).unwrap()
}

#[test]
fn l_bracket_topology_and_volume() {
    let Some(path) = shared("l_bracket.stl") else { return };
    let j = info_json(&path);
    let exact = 746.1;
    let vol = j["volume"].as_f64().unwrap();
    assert!(((vol - exact) / exact).abs() < 0.005, "volume {vol}");
    assert_eq!(j["triangles"], 3246);
    assert_eq!(j["shells"], 1);
    assert_eq!(j["patches"], 8);
    assert_eq!(j["feature_curves"], 18);
    assert_eq!(j["corners"], 12);
    assert_eq!(j["closed_curves"], 0);
    assert_eq!(j["bbox"]["max"][2].as_f64().unwrap(), 12.869999885559082);
    assert_eq!(j["warnings"].as_array().unwrap().len(), 0);
}

#[test]
fn mechanical_part_topology_and_volume() {
    let Some(path) = shared("mechanical_part.stl") else { return };
    let j = info_json(&path);
    let exact = 3329.9811379695298;
    let vol = j["volume"].as_f64().unwrap();
    assert!(((vol - exact) / exact).abs() < 0.005, "volume {vol}");
    assert_eq!(j["triangles"], 8546);
    assert_eq!(j["patches"], 8);
    assert_eq!(j["corners"], 8);
    assert_eq!(j["feature_curves"], 14);
    assert_eq!(j["closed_curves"], 2);

    // The patches are the six plate faces, the cylinder wall and its top;
    // the two closed curves are the circles at the wall's bottom and top.
    let g = Geometry::load(&path, &GeometryOptions::default()).unwrap();
    let s = &g.surface;
    let mut kinds = Vec::new();
    for p in &g.features.patches {
        let n0 = s.face_normal(p.triangles[0]);
        let planar = p.triangles.iter().all(|&t| s.face_normal(t).dot(n0) > 1.0 - 1e-9);
        kinds.push(if planar { "plane" } else { "curved" });
    }
    assert_eq!(kinds.iter().filter(|k| **k == "plane").count(), 7);
    let wall_area = 2.0 * std::f64::consts::PI * 4.5 * 10.5;
    let curved: Vec<_> = g.features.patches.iter().zip(&kinds).filter(|(_, k)| **k == "curved").collect();
    assert_eq!(curved.len(), 1);
    assert!((curved[0].0.area - wall_area).abs() / wall_area < 0.01);
    for c in g.features.curves.iter().filter(|c| c.closed) {
        let zs: Vec<f64> = c.vertices.iter().map(|&v| s.vertices[v as usize].z).collect();
        let z = zs[0];
        assert!(zs.iter().all(|&q| q == z));
        assert!(z == 5.5 || z == 16.0, "circle at z {z}");
        assert!((c.length - 2.0 * std::f64::consts::PI * 4.5).abs() < 0.05);
        for &v in &c.vertices {
            let p = s.vertices[v as usize];
            assert!((p.x.hypot(p.y) - 4.5).abs() < 1e-5);
        }
    }
}
