//! Hex-dominant conversion benchmarks (paper Sections 8-9).
//!
//! `cargo bench --bench hexdom -- table1 [GEOMETRY_DIR]`: the paper's four
//! Table I cases (mechanical part boundary-aligned, cylindrical, graded;
//! L-bracket) on `../shared/geometry/` (the built-in stand-ins when the
//! folder is missing), one row per case in Table I's form.
//!
//! `cargo bench --bench hexdom -- one PART NODES [DIRECTION]`: one case.

use hexpack::field::{DirectionSpec, Field, SizeSpec};
use hexpack::geometry::{shapes, Geometry, GeometryOptions};
use hexpack::hexdom::{check, convert, element_volume, HexDomMesh, HexDomOptions};
use hexpack::packing::{pack, PackOptions};
use hexpack::tetmesh::{tetrahedralize, MeshNodes, TetOptions};
use std::path::Path;
use std::time::Instant;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).filter(|a| !a.starts_with("--")).collect();
    match args.first().map(String::as_str).unwrap_or("table1") {
        "table1" => table1(args.get(1).map(String::as_str).unwrap_or("../shared/geometry")),
        "one" => {
            let part = args.get(1).map(String::as_str).unwrap_or("mechanical");
            let nodes: u32 = args.get(2).map(|s| s.parse().expect("node count")).unwrap_or(1500);
            let dir: DirectionSpec = args.get(3).map(|s| s.parse().expect("direction")).unwrap_or(DirectionSpec::Boundary);
            let g = load(part, "../shared/geometry");
            run_case(part, &g, dir, SizeSpec::Auto { nodes });
        }
        other => panic!("unknown mode {other}: table1 | one"),
    }
}

fn load(part: &str, dir: &str) -> Geometry {
    let file = if part.starts_with("mech") { "mechanical_part.stl" } else { "l_bracket.stl" };
    let path = Path::new(dir).join(file);
    if path.exists() {
        Geometry::load(&path, &GeometryOptions::default()).expect("geometry")
    } else {
        let soup = if part.starts_with("mech") { shapes::MechanicalPart::default().soup() } else { shapes::l_bracket() };
        Geometry::from_soup(&soup, &GeometryOptions::default()).expect("built-in part")
    }
}

fn table1(dir: &str) {
    let mech = load("mechanical", dir);
    let lb = load("l-bracket", dir);
    let cases: Vec<(&str, &Geometry, DirectionSpec, SizeSpec)> = vec![
        ("mechanical part, boundary-aligned", &mech, DirectionSpec::Boundary, SizeSpec::Auto { nodes: 1500 }),
        (
            "mechanical part, cylindrical (unaligned)",
            &mech,
            "cylindrical".parse().expect("spec"),
            SizeSpec::Auto { nodes: 1500 },
        ),
        (
            "mechanical part, boundary-aligned, graded",
            &mech,
            DirectionSpec::Boundary,
            SizeSpec::parse_grade("0,0,5.5=0.9;0,0,16=1.8").expect("grade"),
        ),
        ("L-bracket, boundary-aligned", &lb, DirectionSpec::Boundary, SizeSpec::Auto { nodes: 1300 }),
    ];
    for (name, g, d, s) in cases {
        run_case(name, g, d, s);
    }
}

fn run_case(name: &str, g: &Geometry, dir: DirectionSpec, size: SizeSpec) -> HexDomMesh {
    let t0 = Instant::now();
    let field = Field::from_specs(g, &dir, &size);
    let p = pack(g, &field, &PackOptions::default(), &mut |_| {}).expect("packing");
    let t1 = Instant::now();
    let nodes = MeshNodes::from_packing(&p);
    let tm = tetrahedralize(g, &nodes, &TetOptions::default()).expect("tet mesh");
    let t2 = Instant::now();
    let opts = HexDomOptions {
        conforming: std::env::var("CONFORMING").is_ok_and(|v| v == "1"),
        ..HexDomOptions::default()
    };
    let m = convert(&tm, &opts);
    let t3 = Instant::now();
    let c = check(&m);
    let mut vol = [0.0; 4];
    let mut cnt = [0usize; 4];
    for (k, e) in m.elements() {
        vol[k as usize] += element_volume(k, &m.points(e));
        cnt[k as usize] += 1;
    }
    let total: f64 = vol.iter().sum();
    let n: usize = cnt.iter().sum();
    println!(
        "| {name} | {} | {:.1} ({:.1}%) | {:.1} ({:.1}%) | {:.1} ({:.1}%) | {:.1} | {} ({:.0}%) | {} ({:.0}%) | {} ({:.0}%) | {} | {} | {:.3} | {} |",
        m.nodes.len(),
        vol[0],
        100.0 * vol[0] / total,
        vol[1],
        100.0 * vol[1] / total,
        vol[3],
        100.0 * vol[3] / total,
        total,
        cnt[0],
        100.0 * cnt[0] as f64 / n as f64,
        cnt[1],
        100.0 * cnt[1] as f64 / n as f64,
        cnt[3],
        100.0 * cnt[3] as f64 / n as f64,
        n,
        if c.ok() { "yes".to_string() } else { format!("NO: {}", c.summary()) },
        c.worst_quality,
        c.nonconforming_quads,
    );
    let sj: Vec<f64> = m.hexes.iter().map(|h| hexpack::hexdom::min_scaled_jacobian(hexpack::hexdom::ElementKind::Hex, &m.points(h))).collect();
    let below = |t: f64| sj.iter().filter(|&&v| v < t).count();
    eprintln!("hex SJ < 0.1: {}, < 0.2: {}, < 0.3: {}, < 0.5: {}, mean {:.3}; check {:?}", below(0.1), below(0.2), below(0.3), below(0.5), sj.iter().sum::<f64>() / sj.len().max(1) as f64, (c.volume, c.enclosed_volume, c.gap_volume));
    eprintln!(
        "{name}: packing {:.1} s, tets {:.1} s, hexdom {:.2} s; {:?}",
        (t1 - t0).as_secs_f64(),
        (t2 - t1).as_secs_f64(),
        (t3 - t2).as_secs_f64(),
        m.stats
    );
    m
}
