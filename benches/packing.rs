//! CPU packing throughput (cell-iterations per second) at 10k, 100k and 1M
//! interior cells, the growth exponent of the time per iteration, and the
//! neighbour-search choice (uniform grid vs k-d tree) on uniform and graded
//! packings of real parts. `cargo bench --bench packing [-- --quick]`;
//! results go in benches/RESULTS.md.

use hexpack::field::{DirectionSpec, Field, SizeSpec};
use hexpack::geometry::{shapes, Geometry, GeometryOptions};
use hexpack::packing::kernel::{CellSet, CpuStepper};
use hexpack::packing::{pack, Dynamics, NeighbourLists, NeighbourSearch, PackOptions};
use std::time::Instant;

/// Times the neighbour-list build with both searches; returns k-d / grid.
fn compare_searches(label: &str, x: &[glam::DVec3], d: &[f64], reps: usize) -> f64 {
    let mut times = Vec::new();
    let active = vec![true; x.len()];
    for search in [NeighbourSearch::Grid, NeighbourSearch::KdTree] {
        let t = Instant::now();
        let mut pairs = 0;
        for _ in 0..reps {
            pairs = NeighbourLists::build(x, d, &active, search, 0.6).pairs();
        }
        let ms = t.elapsed().as_secs_f64() * 1e3 / reps as f64;
        times.push(ms);
        println!("{label} ({} cells): {search:?} list build {ms:.2} ms ({pairs} pairs)", x.len());
    }
    let ratio = times[1] / times[0];
    println!("{label}: k-d tree / grid build time = {ratio:.2}");
    ratio
}

fn main() {
    let quick = std::env::args().any(|a| a == "--quick");
    let threads = rayon::current_num_threads();
    println!("CPU packing kernel, {threads} threads");
    let dynamics = Dynamics::default();
    let mut rows = Vec::new();
    let sizes: &[usize] = if quick { &[10_000, 100_000] } else { &[10_000, 100_000, 1_000_000] };
    for &target in sizes {
        let side = ((target as f64).cbrt().round() as usize) + 2;
        let mut cells = CellSet::jittered_lattice(side, 1.0, 0.1, 7);
        let mobile = cells.mobile.iter().filter(|&&m| m).count();
        let mut stepper = CpuStepper::new(NeighbourSearch::Grid, 0.6);
        let t = Instant::now();
        stepper.step(&mut cells, &dynamics);
        let first = t.elapsed().as_secs_f64();
        let iters = if target >= 1_000_000 {
            4
        } else if target >= 100_000 {
            10
        } else {
            40
        };
        let builds0 = stepper.builds;
        let t = Instant::now();
        for _ in 0..iters {
            stepper.step(&mut cells, &dynamics);
        }
        let per_iter = t.elapsed().as_secs_f64() / iters as f64;
        println!(
            "{mobile:>9} interior cells: {:>8.2} ms/iteration, {:>10.3e} cell-iterations/s (first iteration with list build {:.2} ms; {} rebuilds in {iters})",
            per_iter * 1e3,
            mobile as f64 / per_iter,
            first * 1e3,
            stepper.builds - builds0
        );
        rows.push((mobile as f64, per_iter));
    }
    for w in rows.windows(2) {
        let (n0, t0) = w[0];
        let (n1, t1) = w[1];
        let exponent = (t1 / t0).ln() / (n1 / n0).ln();
        let nlogn = ((n1 * n1.ln()) / (n0 * n0.ln())).ln() / (n1 / n0).ln();
        println!("growth {n0:.0} -> {n1:.0}: time ~ n^{exponent:.3} (n log n would be n^{nlogn:.3})");
    }

    // A synthetic, strongly graded packing (1:8): square layers of spacing
    // d(x) = 0.25 + 0.25 x stacked along x, in a 12 x 12 cross-section.
    {
        let (mut x, mut d) = (Vec::new(), Vec::new());
        let mut px = 0.0f64;
        while px <= 7.0 {
            let h = 0.25 + 0.25 * px;
            let m = (12.0 / h).floor() as usize;
            for j in 0..=m {
                for k in 0..=m {
                    x.push(glam::DVec3::new(px, j as f64 * h, k as f64 * h));
                    d.push(h);
                }
            }
            px += h;
        }
        compare_searches("graded 1:8 layers", &x, &d, 10);
    }

    // Neighbour search: list build time on real packings.
    let cases = [
        ("L-bracket, uniform", shapes::l_bracket(), SizeSpec::Auto { nodes: 10_000 }),
        ("mechanical part, graded 1:2", shapes::MechanicalPart::default().soup(), SizeSpec::parse_grade("0,0,5.5=0.7;0,0,16=1.4").unwrap()),
    ];
    for (label, soup, size) in cases {
        let g = Geometry::from_soup(&soup, &GeometryOptions::default()).unwrap();
        let field = Field::from_specs(&g, &DirectionSpec::Boundary, &size);
        let p = pack(&g, &field, &PackOptions::default(), &mut |_| {}).unwrap();
        let x: Vec<_> = p.cells.iter().map(|c| c.x).collect();
        let d: Vec<_> = p.cells.iter().map(|c| c.size).collect();
        compare_searches(label, &x, &d, 20);
    }
}
