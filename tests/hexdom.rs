//! Hex-dominant meshes (paper Section 8) of real parts, checked by code:
//! every corner of every element with a positive scaled Jacobian, faces
//! shared by at most two elements in opposite orientations, non-conforming
//! quads only as two tets on a hex/prism quad, a closed boundary, element
//! volumes summing to the enclosed volume (plus the quads' gaps), and with
//! `conforming` no non-conforming quad at all.

use glam::DVec3;
use hexpack::field::{DirectionSpec, SizeSpec};
use hexpack::geometry::{shapes, Geometry, GeometryOptions, TriangleSoup};
use hexpack::hexdom::{check, HexDomOptions};
use hexpack::io::read::read_mesh;
use hexpack::io::{write_mesh, MshVersion};
use hexpack::mesher::{mesh, MeshOptions, Meshed};
use proptest::prelude::*;

fn run(soup: &TriangleSoup, direction: DirectionSpec, size: SizeSpec, conforming: bool) -> Meshed {
    let g = Geometry::from_soup(soup, &GeometryOptions::default()).unwrap();
    let opts = MeshOptions { direction, size, hexdom: HexDomOptions { conforming, ..HexDomOptions::default() }, ..MeshOptions::default() };
    mesh(&g, &opts, &mut |_| {}).unwrap()
}

fn assert_valid(name: &str, out: &Meshed) {
    assert_valid_within(name, out, 1e-3);
}

/// `bulge`: how far the volume enclosed by the hex-dominant boundary
/// (quads as bilinear patches) may differ from the tet boundary's,
/// relatively: the two splits of a quad differ by its fold, which on a
/// doubly curved patch at a coarse size (d ~ 0.6 of the torus' minor
/// radius below) is a few per mille of the volume.
fn assert_valid_within(name: &str, out: &Meshed, bulge: f64) {
    let c = check(&out.mesh);
    let t = &out.report.table;
    eprintln!(
        "{name}: {} hexes ({:.1} % vol), {} prisms, {} pyramids, {} tets; {}; nc quads {}, gaps {:.4} of {:.4}",
        t.hex.count,
        t.hex.volume_percent,
        t.prism.count,
        t.pyramid.count,
        t.tet.count,
        c.summary(),
        c.nonconforming_quads,
        c.gap_volume,
        hexpack::tetmesh::validate(&out.tets).volume
    );
    assert!(c.ok(), "{name}: {}", c.summary());
    assert!(c.worst_quality > 0.0);
    // Merging keeps the tet mesh's volume up to the bilinear bulge of the
    // boundary quads (curved patches) and the non-conforming quads' gaps.
    let tet_volume = hexpack::tetmesh::validate(&out.tets).volume;
    assert!((c.enclosed_volume - tet_volume).abs() <= bulge * tet_volume, "{name}: {} vs {tet_volume}", c.enclosed_volume);
    assert!(c.gap_volume.abs() <= 5e-3 * tet_volume, "{name}: gaps {}", c.gap_volume);
}

#[test]
fn parts_convert_validly_with_and_without_pyramids() {
    let parts: [(&str, TriangleSoup, f64); 4] = [
        ("mechanical part", shapes::MechanicalPart::default().soup(), 0.80),
        ("L-bracket", shapes::l_bracket(), 0.80),
        ("box", shapes::cuboid(DVec3::ZERO, DVec3::new(5.0, 3.0, 2.0)), 0.85),
        ("plate with hole", shapes::plate_with_hole(5.0, 2.0, 2.0, 48), 0.70),
    ];
    for (name, soup, min_hex) in &parts {
        let out = run(soup, DirectionSpec::Boundary, SizeSpec::Auto { nodes: 900 }, false);
        assert_valid(name, &out);
        let hex = out.report.table.hex.volume_percent / 100.0;
        assert!(hex >= *min_hex, "{name}: hex volume {:.1} %", 100.0 * hex);
        let conf = run(soup, DirectionSpec::Boundary, SizeSpec::Auto { nodes: 900 }, true);
        assert_valid(&format!("{name} conforming"), &conf);
        let c = check(&conf.mesh);
        assert_eq!(c.nonconforming_quads, 0, "{name}: strictly conforming");
        assert!(c.gap_volume.abs() < 1e-9 * c.volume, "{name}: no gaps left");
        assert_eq!(conf.mesh.stats.nonconforming_left, 0);
    }
}

/// Curved parts (no flat face for the lattice to lock onto): valid with and
/// without pyramids, under both fields.
#[test]
fn curved_parts_convert_validly() {
    let parts: [(&str, TriangleSoup); 2] = [("sphere", shapes::sphere(DVec3::ZERO, 3.0, 3)), ("torus", shapes::torus(4.0, 1.5, 64, 32))];
    for (name, soup) in &parts {
        for dir in [DirectionSpec::Boundary, DirectionSpec::Global { u: DVec3::X, v: DVec3::Y }] {
            for conforming in [false, true] {
                let out = run(soup, dir, SizeSpec::Auto { nodes: 700 }, conforming);
                assert_valid_within(&format!("{name} {dir:?} conforming {conforming}"), &out, 1e-2);
                if conforming {
                    assert_eq!(check(&out.mesh).nonconforming_quads, 0, "{name}");
                }
            }
        }
    }
}

#[test]
fn conversion_is_deterministic() {
    let soup = shapes::l_bracket();
    let a = run(&soup, DirectionSpec::Boundary, SizeSpec::Auto { nodes: 700 }, true);
    let b = run(&soup, DirectionSpec::Boundary, SizeSpec::Auto { nodes: 700 }, true);
    assert_eq!(a.mesh.hexes, b.mesh.hexes);
    assert_eq!(a.mesh.prisms, b.mesh.prisms);
    assert_eq!(a.mesh.pyramids, b.mesh.pyramids);
    assert_eq!(a.mesh.tets, b.mesh.tets);
    assert_eq!(a.mesh.nodes, b.mesh.nodes);
}

#[test]
fn a_box_lattice_becomes_hexes() {
    // A 4 x 3 x 2 box at d = 0.5 packs into an exact lattice: the tets of
    // every lattice cube merge back into its hex.
    let soup = shapes::cuboid(DVec3::ZERO, DVec3::new(4.0, 3.0, 2.0));
    let out = run(&soup, DirectionSpec::Global { u: DVec3::X, v: DVec3::Y }, SizeSpec::Uniform(0.5), false);
    assert_valid("box lattice", &out);
    let t = &out.report.table;
    assert!(t.hex.volume_percent > 99.0, "{:?}", t);
    assert!(out.report.hex_scaled_jacobian.min > 0.9);
}

#[test]
fn writers_round_trip_through_our_reader() {
    let out = run(&shapes::l_bracket(), DirectionSpec::Boundary, SizeSpec::Auto { nodes: 600 }, false);
    let dir = std::env::temp_dir().join(format!("hexpack-hexdom-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let want = out.mesh.counts();
    for (name, v) in [("m.msh", MshVersion::V41), ("m22.msh", MshVersion::V22), ("m.vtu", MshVersion::V41), ("m.mesh", MshVersion::V41)] {
        let p = dir.join(name);
        write_mesh(&p, &out.mesh, v).unwrap();
        let back = read_mesh(&p).unwrap();
        assert_eq!(back.counts(), want, "{name}");
        assert_eq!(back.boundary.len(), out.mesh.boundary.len(), "{name}");
        let c = check(&back);
        assert!(c.ok(), "{name}: {}", c.summary());
        // Patches survive.
        let mut a: Vec<u32> = out.mesh.boundary.iter().map(|b| b.patch).collect();
        let mut b: Vec<u32> = back.boundary.iter().map(|b| b.patch).collect();
        a.sort_unstable();
        b.sort_unstable();
        assert_eq!(a, b, "{name}: patch ids");
    }
    // Abaqus: one C3D8 line per hex, a surface per patch.
    let p = dir.join("m.inp");
    write_mesh(&p, &out.mesh, MshVersion::V41).unwrap();
    let text = std::fs::read_to_string(&p).unwrap();
    let block = |ty: &str| {
        let start = text.find(&format!("*ELEMENT, TYPE={ty}")).map(|i| i + 1).unwrap_or(text.len());
        text[start..].lines().skip(1).take_while(|l| !l.starts_with('*')).count()
    };
    assert_eq!(block("C3D8"), want[0]);
    assert_eq!(block("C3D6"), want[1]);
    assert_eq!(block("C3D4"), want[3]);
    let patches: std::collections::BTreeSet<u32> = out.mesh.boundary.iter().map(|b| b.patch).collect();
    for p in patches {
        assert!(text.contains(&format!("*SURFACE, NAME=PATCH_{p}, TYPE=ELEMENT")), "patch {p}");
    }
    // An unknown extension is refused before anything is written.
    let bad = dir.join("m.xyz");
    assert!(write_mesh(&bad, &out.mesh, MshVersion::V41).is_err());
    assert!(!bad.exists());
    std::fs::remove_dir_all(&dir).unwrap();
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 6, rng_seed: proptest::test_runner::RngSeed::Fixed(20261214), .. ProptestConfig::default() })]
    /// Random boxes, sizes and frames: every hex-dominant mesh is valid and
    /// keeps the tet mesh's volume; with pyramids it is strictly conforming.
    #[test]
    fn random_boxes_convert_validly(
        ex in 1.5f64..4.0, ey in 1.5f64..4.0, ez in 1.0f64..2.5,
        d in 0.4f64..0.8,
        angle in 0.0f64..1.5,
        conforming in proptest::bool::ANY,
    ) {
        let soup = shapes::cuboid(DVec3::ZERO, DVec3::new(ex, ey, ez));
        let dir = DirectionSpec::Global { u: DVec3::new(angle.cos(), angle.sin(), 0.0), v: DVec3::new(-angle.sin(), angle.cos(), 0.3) };
        let out = run(&soup, dir, SizeSpec::Uniform(d), conforming);
        let c = check(&out.mesh);
        prop_assert!(c.ok(), "{}", c.summary());
        if conforming {
            prop_assert_eq!(c.nonconforming_quads, 0);
        }
        // The boundary keeps the tet mesh's volume (a box's boundary quads
        // are planar); the elements add the quads' signed gaps to it
        // exactly (`check`), and with pyramids there are none.
        let v = hexpack::tetmesh::validate(&out.tets).volume;
        prop_assert!((c.enclosed_volume - v).abs() <= 1e-9 * v, "tets {v} enclosed {}", c.enclosed_volume);
        if conforming {
            prop_assert!((c.volume - v).abs() <= 1e-9 * v, "elements {} tets {v}", c.volume);
        }
    }
}

/// Regression (found with `interior_spacing` 0.87 on the coarse torus): a
/// hex merged from tets that include a flat tet of its boundary quad's four
/// nodes, split back during the conforming conversion, must return its
/// boundary quad as the triangles the tets actually expose (the flat tet
/// has the faces of both splits); it left two open faces before.
#[test]
fn reverted_hex_with_a_flat_boundary_tet_keeps_a_closed_boundary() {
    let g = Geometry::from_soup(&shapes::torus(4.0, 1.5, 64, 32), &GeometryOptions::default()).unwrap();
    let opts = MeshOptions {
        direction: DirectionSpec::Boundary,
        size: SizeSpec::Auto { nodes: 700 },
        pack: hexpack::packing::PackOptions { interior_spacing: 0.87, ..Default::default() },
        hexdom: HexDomOptions { conforming: true, ..HexDomOptions::default() },
        ..MeshOptions::default()
    };
    let out = mesh(&g, &opts, &mut |_| {}).unwrap();
    assert!(out.mesh.stats.reverted_elements > 0);
    assert_valid_within("torus, interior spacing 0.87, conforming", &out, 1e-2);
    assert_eq!(check(&out.mesh).nonconforming_quads, 0);
}
