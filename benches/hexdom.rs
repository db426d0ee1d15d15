//! Hex-dominant conversion benchmarks (paper Sections 8-9).
//!
//! `cargo bench --bench hexdom -- table1 [GEOMETRY_DIR]`: the paper's four
//! Table I cases (mechanical part boundary-aligned, cylindrical, graded;
//! L-bracket) on `../shared/geometry/` (the built-in stand-ins when the
//! folder is missing), one row per case in Table I's form.
//!
//! `cargo bench --bench hexdom -- timing [NODES,...] [GEOMETRY_DIR]`: the
//! end-to-end per-stage times on the mechanical part (Table III's
//! columns), default 2k, 8k, 30k, 100k nodes, with growth exponents.
//!
//! `cargo bench --bench hexdom -- one PART NODES [DIRECTION]`: one case.
//!
//! `cargo bench --bench hexdom -- sweep [GEOMETRY_DIR]`: both parts at
//! many node counts (boundary-aligned; the mechanical part cylindrical
//! too), one line a case with its hex volume, worst hex and times, then
//! the means. The packing is chaotic (a change of rounding moves a case's
//! hex volume by tenths of a point either way), so a change to the field
//! or the packing is judged on this spread of cases, not on Table I's
//! four alone.

use hexpack::field::{DirectionSpec, Field, SizeSpec};
use hexpack::geometry::{shapes, Geometry, GeometryOptions};
use hexpack::hexdom::{check, convert, element_volume, min_scaled_jacobian, ElementKind, HexDomMesh, HexDomOptions};
use hexpack::packing::{pack, PackOptions};
use hexpack::tetmesh::{tetrahedralize, MeshNodes, TetOptions};
use std::path::Path;
use std::time::Instant;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).filter(|a| !a.starts_with("--")).collect();
    match args.first().map(String::as_str).unwrap_or("table1") {
        "table1" => table1(args.get(1).map(String::as_str).unwrap_or("../shared/geometry")),
        "timing" => {
            let sizes: Vec<u32> = args
                .get(1)
                .map(|s| s.split(',').map(|v| v.parse().expect("node count")).collect())
                .unwrap_or_else(|| vec![2000, 8000, 30000, 100000]);
            timing(args.get(2).map(String::as_str).unwrap_or("../shared/geometry"), &sizes)
        }
        "one" => {
            let part = args.get(1).map(String::as_str).unwrap_or("mechanical");
            let nodes: u32 = args.get(2).map(|s| s.parse().expect("node count")).unwrap_or(1500);
            let dir: DirectionSpec = args.get(3).map(|s| s.parse().expect("direction")).unwrap_or(DirectionSpec::Boundary);
            let g = load(part, "../shared/geometry");
            let _ = run_case(part, &g, dir, SizeSpec::Auto { nodes });
        }
        "sweep" => sweep(args.get(1).map(String::as_str).unwrap_or("../shared/geometry")),
        other => panic!("unknown mode {other}: table1 | timing | one | sweep"),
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

/// The paper's Table I rows: volume (percent) and counts (percent) of hex,
/// prism, tet, totals.
const PAPER: [(&str, [f64; 4], [usize; 4]); 4] = [
    ("mechanical part, boundary-aligned", [2486.7, 482.7, 362.4, 3331.8], [794, 238, 996, 2028]),
    ("mechanical part, cylindrical (unaligned)", [2163.9, 459.9, 710.9, 3334.7], [630, 265, 1258, 2153]),
    ("mechanical part, boundary-aligned, graded", [2145.6, 424.8, 760.8, 3331.3], [2428, 762, 4976, 8166]),
    ("L-bracket, boundary-aligned", [569.1, 60.8, 115.8, 745.79], [712, 165, 902, 1779]),
];

/// Runs one Table I case at about the paper's element count: a first run
/// at a guessed size, then one at the size rescaled by the element ratio.
fn at_paper_count(name: &str, g: &Geometry, dir: DirectionSpec, size: impl Fn(f64) -> SizeSpec, target: usize) -> (HexDomMesh, String) {
    let mut scale = 1.0;
    let mut last = None;
    for _ in 0..2 {
        let (m, row) = run_case(name, g, dir, size(scale));
        let n = m.elements().count();
        // Element count ~ d^-3.
        scale *= (n as f64 / target as f64).cbrt();
        last = Some((m, row));
    }
    last.expect("ran")
}

fn table1(dir: &str) {
    let mech = load("mechanical", dir);
    let lb = load("l-bracket", dir);
    let mut rows = Vec::new();
    let uniform = |d0: f64| move |s: f64| SizeSpec::Uniform(d0 * s);
    rows.push(at_paper_count(PAPER[0].0, &mech, DirectionSpec::Boundary, uniform(1.2), PAPER[0].2[3]).1);
    rows.push(at_paper_count(PAPER[1].0, &mech, "cylindrical".parse().expect("spec"), uniform(1.2), PAPER[1].2[3]).1);
    rows.push(
        at_paper_count(
            PAPER[2].0,
            &mech,
            DirectionSpec::Boundary,
            |s| SizeSpec::Graded {
                from: glam::DVec3::new(0.0, 0.0, 5.5),
                from_size: 0.6 * s,
                to: glam::DVec3::new(0.0, 0.0, 16.0),
                to_size: 1.2 * s,
            },
            PAPER[2].2[3],
        )
        .1,
    );
    rows.push(at_paper_count(PAPER[3].0, &lb, DirectionSpec::Boundary, uniform(0.8), PAPER[3].2[3]).1);
    println!("\n| case | source | nodes | hex volume | prism volume | tet volume | total volume | hexes | prisms | tets | elements | valid | worst SJ | non-conforming quads |");
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    for (i, row) in rows.iter().enumerate() {
        let (name, v, c) = PAPER[i];
        let pct = |x: f64| 100.0 * x / v[3];
        let cp = |x: usize| 100.0 * x as f64 / c[3] as f64;
        println!(
            "| {name} | paper | - | {:.1} ({:.1}%) | {:.1} ({:.1}%) | {:.1} ({:.1}%) | {:.1} | {} ({:.0}%) | {} ({:.0}%) | {} ({:.0}%) | {} | - | - | - |",
            v[0], pct(v[0]), v[1], pct(v[1]), v[2], pct(v[2]), v[3], c[0], cp(c[0]), c[1], cp(c[1]), c[2], cp(c[2]), c[3]
        );
        println!("{row}");
    }
}

/// End-to-end per-stage times on the mechanical part at about 2k, 8k, 30k
/// and 100k nodes (Table III's columns), with growth exponents.
fn timing(dir: &str, sizes: &[u32]) {
    let g = load("mechanical", dir);
    println!("| nodes | packing s | advancing front (tet mesh) s | conversion s | total s | hex volume |");
    println!("|---|---|---|---|---|---|");
    let mut prev: Option<(f64, f64)> = None;
    let mut out = Vec::new();
    for &n in sizes {
        let run = pipeline(&g, DirectionSpec::Boundary, n);
        let [pack_s, tets_s, convert_s] = run.seconds;
        let total = pack_s + tets_s + convert_s;
        let nn = run.mesh.nodes.len() as f64;
        println!("| {} | {pack_s:.2} | {tets_s:.2} | {convert_s:.2} | {total:.2} | {:.1}% |", run.mesh.nodes.len(), run.hex_percent);
        if let Some((pn, pt)) = prev {
            out.push(format!(
                "{pn:.0} -> {nn:.0}: total time ~ n^{:.2} (n log n: n^{:.2})",
                (total / pt).ln() / (nn / pn).ln(),
                ((nn * nn.ln()) / (pn * pn.ln())).ln() / (nn / pn).ln()
            ));
        }
        prev = Some((nn, total));
    }
    for l in out {
        println!("{l}");
    }
}

/// One uniform-size case, checked: the mesh, its hex volume (percent of
/// the mesh's), and the seconds of field + packing, tet mesh, conversion.
struct Pipeline {
    mesh: HexDomMesh,
    hex_percent: f64,
    seconds: [f64; 3],
}

fn pipeline(g: &Geometry, dir: DirectionSpec, nodes: u32) -> Pipeline {
    let t0 = Instant::now();
    let field = Field::from_specs(g, &dir, &SizeSpec::Auto { nodes });
    let p = pack(g, &field, &PackOptions::default(), &mut |_| {}).expect("packing");
    let t1 = Instant::now();
    let tm = tetrahedralize(g, &MeshNodes::from_packing(&p), &TetOptions::default()).expect("tet mesh");
    let t2 = Instant::now();
    let mesh = convert(&tm, &HexDomOptions::default());
    let t3 = Instant::now();
    let c = check(&mesh);
    assert!(c.ok(), "{dir:?} {nodes}: {}", c.summary());
    let hv: f64 = mesh.hexes.iter().map(|h| element_volume(ElementKind::Hex, &mesh.points(h))).sum();
    let seconds = [(t1 - t0).as_secs_f64(), (t2 - t1).as_secs_f64(), (t3 - t2).as_secs_f64()];
    Pipeline { hex_percent: 100.0 * hv / c.volume, mesh, seconds }
}

/// The sweep's cases: (part, direction, node counts).
const SWEEP: [(&str, &str, &[u32]); 3] = [
    ("mechanical", "boundary", &[1500, 2200, 3500, 5000, 8000, 12000, 20000]),
    ("mechanical", "cylindrical", &[2000, 6000]),
    ("l-bracket", "boundary", &[1500, 2300, 3500, 5000, 8000, 12000]),
];

fn sweep(dir: &str) {
    println!("| part | direction | nodes asked | nodes | hex volume % | worst hex SJ | field + packing s | total s |");
    println!("|---|---|---|---|---|---|---|---|");
    let (mut sum_hex, mut sum_pack, mut sum_total, mut cases) = (0.0, 0.0, 0.0, 0usize);
    for (part, direction, counts) in SWEEP {
        let g = load(part, dir);
        let spec: DirectionSpec = direction.parse().expect("direction");
        for &n in counts {
            let run = pipeline(&g, spec, n);
            let m = &run.mesh;
            let worst = m.hexes.iter().map(|h| min_scaled_jacobian(ElementKind::Hex, &m.points(h))).fold(f64::INFINITY, f64::min);
            let (pack_s, total_s) = (run.seconds[0], run.seconds.iter().sum::<f64>());
            let hex = run.hex_percent;
            println!("| {part} | {direction} | {n} | {} | {hex:.2} | {worst:.3} | {pack_s:.2} | {total_s:.2} |", m.nodes.len());
            (sum_hex, sum_pack, sum_total, cases) = (sum_hex + hex, sum_pack + pack_s, sum_total + total_s, cases + 1);
        }
    }
    let k = cases.max(1) as f64;
    println!("{cases} cases: mean hex volume {:.2} %, field + packing {sum_pack:.2} s, total {sum_total:.2} s", sum_hex / k);
}

fn run_case(name: &str, g: &Geometry, dir: DirectionSpec, size: SizeSpec) -> (HexDomMesh, String) {
    let t0 = Instant::now();
    let field = Field::from_specs(g, &dir, &size);
    let p = pack(g, &field, &PackOptions::default(), &mut |_| {}).expect("packing");
    let t1 = Instant::now();
    let nodes = MeshNodes::from_packing(&p);
    let tm = tetrahedralize(g, &nodes, &TetOptions::default()).expect("tet mesh");
    let t2 = Instant::now();
    let opts = HexDomOptions { conforming: std::env::var("CONFORMING").is_ok_and(|v| v == "1"), ..HexDomOptions::default() };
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
    // Where the non-hex volume is (mechanical part regions: the boss above
    // the plate, the plate within 2 d of the boss's foot circle, the rest of
    // the plate; and within one d of the surface or deeper).
    let d = tm.size.iter().sum::<f64>() / tm.size.len() as f64;
    let q = g.query();
    let mut regions = [0.0f64; 6];
    for (k, e) in m.elements() {
        if k == ElementKind::Hex {
            continue;
        }
        let p = m.points(e);
        let c = p.iter().sum::<glam::DVec3>() / p.len() as f64;
        let r = (c.x * c.x + c.y * c.y).sqrt();
        let region = if c.z > 5.5 {
            0
        } else if (r - 4.5).abs() < 2.0 * d {
            1
        } else {
            2
        };
        let near = q.closest(c).distance < d;
        regions[region * 2 + near as usize] += element_volume(k, &p);
    }
    eprintln!(
        "non-hex volume: boss {:.1} (near surface {:.1}), plate at the boss foot {:.1} (near {:.1}), plate elsewhere {:.1} (near {:.1}); d {:.3}",
        regions[0] + regions[1], regions[1], regions[2] + regions[3], regions[3], regions[4] + regions[5], regions[5], d
    );
    let n: usize = cnt.iter().sum();
    let row = format!(
        "| {name} | hexpack | {} | {:.1} ({:.1}%) | {:.1} ({:.1}%) | {:.1} ({:.1}%) | {:.1} | {} ({:.0}%) | {} ({:.0}%) | {} ({:.0}%) | {} | {} | {:.3} | {} |{}",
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
        if cnt[2] > 0 { format!(" pyramids {} ({:.1} vol, {:.1}%); {} with a new apex, {} elements split back |", cnt[2], vol[2], 100.0 * vol[2] / total, m.stats.pyramids_new_apex, m.stats.reverted_elements) } else { String::new() },
    );
    println!("{row}");
    let sj: Vec<f64> = m.hexes.iter().map(|h| min_scaled_jacobian(ElementKind::Hex, &m.points(h))).collect();
    let below = |t: f64| sj.iter().filter(|&&v| v < t).count();
    eprintln!(
        "hex SJ < 0.1: {}, < 0.2: {}, < 0.3: {}, < 0.5: {}, mean {:.3}; check {:?}",
        below(0.1),
        below(0.2),
        below(0.3),
        below(0.5),
        sj.iter().sum::<f64>() / sj.len().max(1) as f64,
        (c.volume, c.enclosed_volume, c.gap_volume)
    );
    eprintln!(
        "{name}: packing {:.1} s, tets {:.1} s, hexdom {:.2} s; {:?}",
        (t1 - t0).as_secs_f64(),
        (t2 - t1).as_secs_f64(),
        (t3 - t2).as_secs_f64(),
        m.stats
    );
    (m, row)
}
