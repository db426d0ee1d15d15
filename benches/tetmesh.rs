//! Tetrahedral mesh stage benchmarks (paper Section 7).
//!
//! `cargo bench --bench tetmesh -- suite [NODES,...] [PART]`: the validity suite on
//! the built-in parts (mechanical part, L-bracket, box, sphere, torus,
//! plate with a through-hole) at three sizes and two directionalities, one
//! table row per case; each case meshed by the front and by the Delaunay
//! kernel, whose meshes must be equal.
//!
//! `cargo bench --bench tetmesh -- scale [NODES,...]`: tets per second of
//! the mesher alone on a jittered lattice in a box (nodes generated, not
//! packed, so the 1M case does not wait on the packing), with the growth
//! exponent between sizes. `ALGO=front,delaunay` times the advancing front
//! and the Delaunay kernel (`TetAlgorithm`) on the same nodes (default:
//! the kernel alone). It also times CGAL's Delaunay_triangulation_3 (PyPI
//! `cgal`, installed into `.venv` when missing; `CGAL=0` skips it) on the same points,
//! against the kernel's Delaunay mesh of all of them (one thread each),
//! and the kernel on every thread.
//!
//! `cargo bench --bench tetmesh -- kernel [NODES,...]`: the Delaunay kernel
//! alone on the lattice, one thread against every thread, best of three.
//!
//! `cargo bench --bench tetmesh -- flips [NODES,...]`: the flips alone on
//! the kernel's mesh of the lattice, five runs.

use glam::DVec3;
use hexpack::field::{DirectionSpec, Field, SizeSpec};
use hexpack::geometry::{shapes, Geometry, GeometryOptions};
use hexpack::packing::{pack, PackOptions};
use hexpack::tetmesh::lattice::lattice_cube;
use hexpack::tetmesh::{tetrahedralize, validate, MeshNodes, TetAlgorithm, TetOptions};
use std::time::Instant;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).filter(|a| !a.starts_with("--")).collect();
    let mode = args.first().map(String::as_str).unwrap_or("suite");
    let sizes: Option<Vec<u32>> = args.get(1).map(|s| s.split(',').map(|v| v.parse().expect("node count")).collect());
    match mode {
        "suite" => suite(&sizes.unwrap_or_else(|| vec![1000, 4000, 16000]), args.get(2).map(String::as_str)),
        "conform" => conform(&sizes.unwrap_or_else(|| vec![4000, 16000]), args.get(2).map(String::as_str)),
        "worst" => worst(&sizes.unwrap_or_else(|| vec![1000]), args.get(2).map(String::as_str)),
        "scale" => scale(&sizes.unwrap_or_else(|| vec![10_000, 100_000, 1_000_000])),
        "kernel" => kernel(&sizes.unwrap_or_else(|| vec![100_000, 1_000_000])),
        "flips" => flips(&sizes.unwrap_or_else(|| vec![1_000_000])),
        other => panic!("unknown mode {other}: suite | conform | worst | scale | kernel"),
    }
}

fn parts() -> Vec<(&'static str, hexpack::geometry::TriangleSoup)> {
    vec![
        ("mechanical part", shapes::MechanicalPart::default().soup()),
        ("L-bracket", shapes::l_bracket()),
        ("box", shapes::cuboid(DVec3::ZERO, DVec3::new(5.0, 3.0, 2.0))),
        ("sphere", shapes::sphere(DVec3::ZERO, 3.0, 4)),
        ("torus", shapes::torus(4.0, 1.5, 96, 48)),
        ("plate with hole", shapes::plate_with_hole(5.0, 2.0, 2.0, 64)),
    ]
}

fn directions() -> Vec<(&'static str, DirectionSpec)> {
    match std::env::var("DIRS").as_deref() {
        Ok("global") => vec![("global", DirectionSpec::Global { u: DVec3::X, v: DVec3::Y })],
        Ok("boundary") => vec![("boundary", DirectionSpec::Boundary)],
        _ => vec![("boundary", DirectionSpec::Boundary), ("global", DirectionSpec::Global { u: DVec3::X, v: DVec3::Y })],
    }
}

/// How far each boundary triangulation is from being Delaunay-conforming
/// (`tetmesh::conform`), per case.
fn conform(sizes: &[u32], only: Option<&str>) {
    println!("| part | direction | nodes | boundary triangles | conforming | by removing interior nodes | spoilt by boundary nodes | interior nodes to remove |");
    println!("|---|---|---|---|---|---|---|---|");
    packed_cases(sizes, only, |name, dname, g, nodes| {
        let b = hexpack::tetmesh::surface::triangulate_boundary(g, &nodes).expect("boundary");
        let c = hexpack::tetmesh::conform::encroaching_nodes(&nodes.x, &nodes.place, &nodes.size, &b.triangles);
        println!(
            "| {name} | {dname} | {} | {} | {} | {} | {} | {} |",
            nodes.x.len(),
            b.triangles.len(),
            c.conforming,
            c.by_removal,
            c.by_boundary,
            c.remove.len()
        );
    });
}

/// Packs every built-in part (or those whose name contains `only`) under
/// each directionality at each size and hands over the nodes.
fn packed_cases(sizes: &[u32], only: Option<&str>, mut each: impl FnMut(&str, &str, &Geometry, MeshNodes)) {
    for (name, soup) in &parts() {
        if only.is_some_and(|o| !name.contains(o)) {
            continue;
        }
        let g = Geometry::from_soup(soup, &GeometryOptions::default()).expect("built-in part");
        for &(dname, dir) in &directions() {
            for &n in sizes {
                let field = Field::from_specs(&g, &dir, &SizeSpec::Auto { nodes: n });
                let p = pack(&g, &field, &PackOptions::default(), &mut |_| {}).expect("packing");
                each(name, dname, &g, MeshNodes::from_packing(&p));
            }
        }
    }
}

/// The five worst tets of each case: ratio, boundary faces (patches),
/// node places.
fn worst(sizes: &[u32], only: Option<&str>) {
    packed_cases(sizes, only, |name, dname, g, nodes| {
        let n = nodes.x.len();
        let m = tetrahedralize(g, &nodes, &TetOptions::default()).expect("tets");
        let bmap: std::collections::HashMap<[u32; 3], u32> = m
            .boundary
            .iter()
            .map(|b| {
                let mut k = b.nodes;
                k.sort_unstable();
                (k, b.patch)
            })
            .collect();
        let mut r: Vec<(f64, usize)> =
            m.tets.iter().enumerate().map(|(i, t)| (hexpack::tetmesh::radius_ratio(t.map(|v| m.nodes[v as usize])), i)).collect();
        r.sort_by(|a, b| b.0.total_cmp(&a.0));
        println!("{name} {dname} {n}:");
        for &(ratio, i) in r.iter().take(5) {
            let t = m.tets[i];
            let faces: Vec<String> = (0..4)
                .filter_map(|k| {
                    let mut f = hexpack::tetmesh::face_of(t, k);
                    f.sort_unstable();
                    bmap.get(&f).map(|p| format!("patch {p}"))
                })
                .collect();
            let places: Vec<String> = t.iter().map(|&v| format!("{:?}", m.place[v as usize])).collect();
            println!("  ratio {ratio:.3e}: boundary faces {faces:?}, nodes {places:?}");
        }
    });
}

fn suite(sizes: &[u32], only: Option<&str>) {
    let parts = parts();
    println!("| part | direction | nodes asked | nodes | tets | valid | volume error | ratio > 7 | max ratio | postponed | wider search | backtracked tets | inserted | flips 3-2 / 4-4 / 5-7 | kernel | same as the front | front: stage s | kernel: stage s |");
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    let (mut cases, mut valid, mut same) = (0, 0, 0);
    for (name, soup) in &parts {
        if only.is_some_and(|o| !name.contains(o)) {
            continue;
        }
        let g = Geometry::from_soup(soup, &GeometryOptions::default()).expect("built-in part");
        let dirs = directions();
        for &(dname, dir) in &dirs {
            for &n in sizes {
                cases += 1;
                let t0 = Instant::now();
                let field = Field::from_specs(&g, &dir, &SizeSpec::Auto { nodes: n });
                let p = pack(&g, &field, &PackOptions::default(), &mut |_| {}).expect("packing");
                eprintln!("{name} {dname} {n}: field + packing {:.1} s", t0.elapsed().as_secs_f64());
                let nodes = MeshNodes::from_packing(&p);
                let t = Instant::now();
                let front = tetrahedralize(&g, &nodes, &TetOptions { algorithm: TetAlgorithm::Front, ..TetOptions::default() });
                let front_secs = t.elapsed().as_secs_f64();
                let t = Instant::now();
                match tetrahedralize(&g, &nodes, &TetOptions { algorithm: TetAlgorithm::Delaunay, ..TetOptions::default() }) {
                    Ok(m) => {
                        let secs = t.elapsed().as_secs_f64();
                        let v = validate(&m);
                        valid += v.ok() as usize;
                        let equal = front.as_ref().is_ok_and(|f| f.tets == m.tets && f.nodes == m.nodes);
                        same += equal as usize;
                        let h = m.radius_ratios();
                        let s = &m.stats;
                        println!(
                            "| {name} | {dname} | {n} | {} | {} | {} | {:.1e} | {:.2} % | {:.0} | {} | {} | {} | {} | {} / {} / {} | {} | {} | {front_secs:.2} | {secs:.2} |",
                            m.nodes.len(),
                            m.tets.len(),
                            if v.ok() { "yes" } else { "NO" },
                            v.volume_error,
                            100.0 * h.fraction_above_7(),
                            h.max,
                            s.postponed,
                            s.relaxed,
                            s.backtracked_tets,
                            s.inserted_nodes,
                            s.flips_32,
                            s.flips_44,
                            s.edge_removals,
                            match (&s.delaunay_fallback, s.boundary_not_delaunay) {
                                (Some(f), _) => format!("front ({f})"),
                                (None, 0) => "made it".to_string(),
                                (None, k) => format!("made it; {k} triangles missing: {} tets cut, the front made {}", s.cavity_cut, s.cavity_tets),
                            },
                            if equal { "yes" } else { "NO" },
                        );
                    }
                    Err(e) => println!("| {name} | {dname} | {n} | {} | - | ERROR: {e} |", nodes.x.len()),
                }
            }
        }
    }
    println!("\n{valid} of {cases} cases valid; the kernel's mesh is the front's on {same}");
}

/// A jittered lattice (+-0.1 d) of about `target` nodes in a box.
/// The lattice's nodes in lattice order, or with `SHUFFLE=1` in a fixed
/// random order (node ids that say nothing about where a node is, as a
/// packing's may be).
fn lattice_box(target: u32) -> (Geometry, MeshNodes) {
    let (g, nodes) = lattice_cube((target as f64).cbrt().round().max(3.0) as usize, 0.1);
    if std::env::var("SHUFFLE").as_deref() != Ok("1") {
        return (g, nodes);
    }
    // A fixed permutation: sort by a hash of the id.
    let mut order: Vec<usize> = (0..nodes.x.len()).collect();
    order.sort_by_key(|&i| (i as u64 + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15).rotate_left(29).wrapping_mul(0xBF58_476D_1CE4_E5B9));
    let nodes = MeshNodes {
        x: order.iter().map(|&i| nodes.x[i]).collect(),
        place: order.iter().map(|&i| nodes.place[i]).collect(),
        size: order.iter().map(|&i| nodes.size[i]).collect(),
    };
    (g, nodes)
}

fn scale(sizes: &[u32]) {
    println!("tet mesher on a jittered lattice in a box (jitter +-0.1 d), {} threads", rayon::current_num_threads());
    let blocks: Vec<(usize, usize, TetAlgorithm)> =
        algorithms().into_iter().flat_map(|a| block_sizes().into_iter().map(move |(b, m)| (b, m, a))).collect();
    // The previous size's (nodes, seconds), for each block setting.
    let mut prev: Vec<Option<(f64, f64)>> = vec![None; blocks.len()];
    for &n in sizes {
        let (g, nodes) = lattice_box(n);
        for (&(block, max, algorithm), prev) in blocks.iter().zip(&mut prev) {
            let t = Instant::now();
            let opts = TetOptions { algorithm, front_block_nodes: block, front_max_blocks: max, ..TetOptions::default() };
            let m = tetrahedralize(&g, &nodes, &opts).expect("tet mesh");
            let secs = t.elapsed().as_secs_f64();
            let v = validate(&m);
            let nn = nodes.x.len() as f64;
            println!(
            "{:>9} nodes, {:?}{}, blocks of {} (at most {}): {:>9} tets in {:>8.2} s = {:.3e} tets/s (surface {:.2} s, tets {:.2} s in {} rounds, {} picks redone, flips {:.2} s: 2-3 {} / 3-2 {} / 4-4 {} / 5-7 {}), valid {}, ratio > 7 {:.2} %, inserted {}",
            nodes.x.len(),
            opts.algorithm,
            m.stats.delaunay_fallback.as_ref().map(|f| format!(" (front: {f})")).unwrap_or_default(),
            opts.front_block_nodes,
            opts.front_max_blocks,
            m.tets.len(),
            secs,
            m.tets.len() as f64 / secs,
            m.stats.seconds_surface,
            m.stats.seconds_front,
            m.stats.front_rounds,
            m.stats.repicked,
            m.stats.seconds_flips,
            m.stats.flips_23,
            m.stats.flips_32,
            m.stats.flips_44,
            m.stats.edge_removals,
            v.ok(),
            100.0 * m.radius_ratios().fraction_above_7(),
            m.stats.inserted_nodes
        );
            if let Some((pn, pt)) = *prev {
                let e = (secs / pt).ln() / (nn / pn).ln();
                let nlogn = ((nn * nn.ln()) / (pn * pn.ln())).ln() / (nn / pn).ln();
                println!("growth {pn:.0} -> {nn:.0}: time ~ n^{e:.3} (n log n would be n^{nlogn:.3})");
            }
            *prev = Some((nn, secs));
        }
        if std::env::var("CGAL").as_deref() != Ok("0") {
            against_cgal(&nodes.x);
        }
    }
}

/// The kernel's Delaunay mesh of `x` (all of it, the hull filled, one
/// thread) and CGAL's on the same points, timed in one run.
fn against_cgal(x: &[DVec3]) {
    let python = std::env::var("HEXPACK_PYTHON").unwrap_or_else(|_| ".venv/bin/python".into());
    let has = |py: &str| std::process::Command::new(py).args(["-c", "import CGAL"]).status().is_ok_and(|s| s.success());
    if !has(&python) {
        let _ = std::process::Command::new(&python).args(["-m", "pip", "install", "-q", "cgal"]).status();
        if !has(&python) {
            println!("cgal: not available for {python} (pip install cgal)");
            return;
        }
    }
    let path = std::env::temp_dir().join(format!("hexpack-points-{}.f64", std::process::id()));
    let bytes: Vec<u8> = x.iter().flat_map(|p| [p.x, p.y, p.z]).flat_map(f64::to_le_bytes).collect();
    std::fs::write(&path, bytes).expect("points file");
    let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build().expect("one thread");
    let t = Instant::now();
    let tets = pool.install(|| hexpack::tetmesh::delaunay::tetrahedralize(x));
    let ours = t.elapsed().as_secs_f64();
    let threads = rayon::current_num_threads();
    if threads > 1 {
        let t = Instant::now();
        let all = hexpack::tetmesh::delaunay::tetrahedralize(x);
        let secs = t.elapsed().as_secs_f64();
        if let Ok(a) = all {
            println!(
                "hexpack kernel: {} finite tets in {secs:.3} s on {threads} threads ({:.2}x one thread; {:?})",
                a.tets.len(),
                ours / secs,
                a.stats
            );
        }
    }
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/benches/cgal_delaunay.py");
    let out = std::process::Command::new(&python).arg(script).arg(&path).output().expect("run cgal_delaunay.py");
    let _ = std::fs::remove_file(&path);
    let text = String::from_utf8_lossy(&out.stdout);
    let cgal = text.split(" in ").nth(1).and_then(|r| r.trim().trim_end_matches(" s").parse::<f64>().ok());
    match &tets {
        Ok(t) => println!(
            "hexpack kernel: {} points, {} finite tets in {ours:.3} s (one thread): {:.3e} tets/s",
            x.len(),
            t.tets.len(),
            t.tets.len() as f64 / ours
        ),
        Err(f) => println!("hexpack kernel: fell back ({f:?}) after {ours:.3} s"),
    }
    print!("{text}");
    if let (Some(c), Ok(t)) = (cgal, &tets) {
        println!("cgal: {:.3e} tets/s; kernel / CGAL time: {:.2}x", t.tets.len() as f64 / c, ours / c);
    }
}

/// `kernel [NODES,...]`: the Delaunay kernel alone on the jittered lattice,
/// on one thread and on every thread, best of three runs each (the machine
/// is shared: the best run is the one least disturbed), and the ratio.
fn kernel(sizes: &[u32]) {
    let threads = rayon::current_num_threads();
    let one = rayon::ThreadPoolBuilder::new().num_threads(1).build().expect("one thread");
    for &n in sizes {
        let (_, nodes) = lattice_box(n);
        let best = |run: &dyn Fn() -> hexpack::tetmesh::delaunay::Tetrahedralization| {
            let mut best = f64::INFINITY;
            let mut out = None;
            for _ in 0..3 {
                let t = Instant::now();
                let r = run();
                best = best.min(t.elapsed().as_secs_f64());
                out = Some(r);
            }
            (best, out.expect("three runs"))
        };
        let (s1, a) = best(&|| one.install(|| hexpack::tetmesh::delaunay::tetrahedralize(&nodes.x)).expect("kernel"));
        let (sn, b) = best(&|| hexpack::tetmesh::delaunay::tetrahedralize(&nodes.x).expect("kernel"));
        println!(
            "{:>9} nodes: {} tets; one thread {s1:.3} s ({:.3e} tets/s), {threads} threads {sn:.3} s: {:.2}x; {:?}",
            nodes.x.len(),
            a.tets.len(),
            a.tets.len() as f64 / s1,
            s1 / sn,
            b.stats
        );
    }
}

/// `flips [NODES,...]`: the flips alone on the kernel's mesh of the
/// jittered lattice (made once, without flips), five runs on copies of it;
/// every run's seconds (the machine is shared), the best, and the flips.
fn flips(sizes: &[u32]) {
    for &n in sizes {
        let (g, nodes) = lattice_box(n);
        let opts = TetOptions { flips: false, ..TetOptions::default() };
        let mesh = tetrahedralize(&g, &nodes, &opts).expect("tet mesh");
        let mut secs = Vec::new();
        let mut out = None;
        for _ in 0..5 {
            let mut m = mesh.clone();
            let t = Instant::now();
            hexpack::tetmesh::flips::improve(&mut m, TetOptions::default().max_flip_passes);
            secs.push(t.elapsed().as_secs_f64());
            out = Some(m);
        }
        let m = out.expect("five runs");
        let s = &m.stats;
        println!(
            "{:>9} nodes, {} tets -> {}, {} threads: flips {:.2?} s, best {:.3} s (2-3 {} / 3-2 {} / 4-4 {} / 5-7 {}), valid {}",
            nodes.x.len(),
            mesh.tets.len(),
            m.tets.len(),
            rayon::current_num_threads(),
            secs,
            secs.iter().copied().fold(f64::INFINITY, f64::min),
            s.flips_23,
            s.flips_32,
            s.flips_44,
            s.edge_removals,
            validate(&m).ok()
        );
    }
}

/// `ALGO=front,delaunay`: the algorithms to compare.
fn algorithms() -> Vec<TetAlgorithm> {
    match std::env::var("ALGO") {
        Ok(v) => v
            .split(',')
            .map(|a| match a {
                "front" => TetAlgorithm::Front,
                "delaunay" => TetAlgorithm::Delaunay,
                other => panic!("ALGO: unknown {other} (front, delaunay)"),
            })
            .collect(),
        Err(_) => vec![TetAlgorithm::default()],
    }
}

/// `BLOCKS=a,b/m,...`: the front's nodes per block to compare (0 is the
/// sequential front), each optionally with its most blocks after a slash;
/// the defaults when unset.
fn block_sizes() -> Vec<(usize, usize)> {
    let d = TetOptions::default();
    match std::env::var("BLOCKS") {
        Ok(v) => v
            .split(',')
            .map(|b| match b.split_once('/') {
                Some((n, m)) => (n.parse().expect("nodes per block"), m.parse().expect("most blocks")),
                None => (b.parse().expect("nodes per block"), d.front_max_blocks),
            })
            .collect(),
        Err(_) => vec![(d.front_block_nodes, d.front_max_blocks)],
    }
}
