//! The GPU-resident pieces of the interior stage against brute-force CPU
//! evaluations of the same rules, headless on lavapipe in CI: containment
//! by the distance grid, speed statistics, crowding records, sparse-spot
//! candidates, deletion and addition of cells.

mod common;
use common::{device, test_cells};

use glam::DVec3;
use hexpack::field::{DirectionSpec, Field, FieldGrid, SizeSpec};
use hexpack::geometry::{shapes, DistanceGrid, Geometry, GeometryOptions};
use hexpack::packing::gpu::{GpuCell, GpuStepper, Kernels, StepperSetup};
use hexpack::packing::kernel::{CellSet, CpuStepper};
use hexpack::packing::{Dynamics, NeighbourSearch};
use std::collections::{BTreeMap, BTreeSet};

fn cube(half: f64) -> Geometry {
    Geometry::from_soup(&shapes::cuboid(DVec3::splat(-half), DVec3::splat(half)), &GeometryOptions::default()).unwrap()
}

/// Cells moving hard towards a flat wall stop `wall_margin` d inside it,
/// as the CPU's exact projection puts them (the distance grid is exact at a
/// flat wall): 30 steps agree to 1e-3 d.
#[test]
fn distance_grid_keeps_cells_inside_like_the_exact_projection() {
    let Some(ctx) = device() else { return };
    let g = cube(6.0);
    let q = g.query();
    let distance = DistanceGrid::sample(q, g.surface.bbox().expanded(1.0), 0.25, 1 << 20);
    let mut cells = CellSet::jittered_lattice(5, 1.0, 0.1, 4);
    let dynamics = Dynamics::default();
    let limit = dynamics.max_step / dynamics.dt;
    for i in 0..cells.len() {
        // A block from z = -5.7 up, the bottom 0.3 d above the wall at -6.
        cells.x[i] += DVec3::new(-2.0, -2.0, -5.7);
        cells.mobile[i] = true;
        cells.v[i] = DVec3::new(0.0, 0.0, -limit);
    }
    let margin = 0.1;
    let mut gpu = GpuStepper::create(
        Kernels::compile(ctx),
        &cells,
        &dynamics,
        &StepperSetup { distance: Some(&distance), wall_margin: margin, span: 2, ..Default::default() },
    )
    .unwrap();
    let mut cpu_cells = cells.clone();
    let mut cpu = CpuStepper::new(NeighbourSearch::Grid, 0.6);
    for _ in 0..30 {
        cpu.step(&mut cpu_cells, &dynamics);
        for i in 0..cpu_cells.len() {
            let (sp, inside) = q.project(cpu_cells.x[i]);
            let m = margin * cpu_cells.size[i];
            if !inside || sp.distance < m {
                let n = q.normal(&sp);
                cpu_cells.x[i] = sp.point - n * m;
                let vn = cpu_cells.v[i].dot(n).max(0.0);
                cpu_cells.v[i] -= n * vn;
            }
        }
    }
    gpu.step(30);
    let mut gpu_cells = cells.clone();
    gpu.download(&mut gpu_cells).unwrap();
    let lowest = gpu_cells.x.iter().map(|p| p.z).fold(f64::INFINITY, f64::min);
    let worst = cpu_cells.x.iter().zip(&gpu_cells.x).map(|(a, b)| a.distance(*b)).fold(0.0, f64::max);
    eprintln!("lowest cell z = {lowest:.6} (wall -6, margin {margin}); max |x_gpu - x_cpu| = {worst:.2e} d");
    for p in &gpu_cells.x {
        let (sp, inside) = q.project(*p);
        assert!(inside && sp.distance >= margin - 1e-4, "{p}: {} from the wall", sp.distance);
    }
    assert!(lowest < -6.0 + margin + 0.01, "the cells reached the wall");
    assert!(worst <= 1e-3, "{worst:e}");
}

/// The speed statistics match the downloaded velocities: moving count
/// exact, the count below the tolerance to a cell or two at the f32
/// boundary, the mean to 1e-5, the median to its quarter-octave bin.
#[test]
fn speed_statistics_match_the_cells() {
    let Some(ctx) = device() else { return };
    let cells = test_cells(9, 2, 0.3);
    let dynamics = Dynamics::default();
    let mut gpu = GpuStepper::new(ctx, &cells, &dynamics, 4).unwrap();
    gpu.step(5);
    let mut rel: Vec<f64> = gpu
        .download_live()
        .unwrap()
        .into_iter()
        .filter(|(_, c)| c.mobile == 1)
        .map(|(_, c)| c.velocity().length() * dynamics.dt / c.size as f64)
        .collect();
    rel.sort_by(f64::total_cmp);
    let median = rel[rel.len() / 2];
    let tolerance = rel[rel.len() / 3];
    let stats = gpu.speed_stats(tolerance * 1.000_01).unwrap();
    let below = rel.iter().filter(|&&r| r < tolerance * 1.000_01).count() as i64;
    let mean = rel.iter().sum::<f64>() / rel.len() as f64;
    eprintln!("{stats:?}; host: moving {}, below {below}, mean {mean:.4e}, median {median:.4e}", rel.len());
    assert_eq!(stats.moving as usize, rel.len());
    assert!((stats.below as i64 - below).abs() <= 2);
    assert!((stats.mean - mean).abs() <= 1e-5 * mean);
    assert!((stats.median / median).log2().abs() <= 0.25 + 1e-9, "{} vs {median}", stats.median);
    assert!(!stats.converged());
}

/// Blockers of a moving cell `i`: fixed cells and older ones closer than
/// `spacing` times the mean size.
fn blockers(c: &CellSet, i: usize, spacing: f64) -> BTreeSet<u32> {
    (0..c.len())
        .filter(|&j| j != i && (!c.mobile[j] || j < i) && c.x[i].distance(c.x[j]) < spacing * 0.5 * (c.size[i] + c.size[j]))
        .map(|j| j as u32)
        .collect()
}

/// Crowding records: exactly the moving cells with blockers, with those
/// blockers; deletion drops exactly the slots given. Also where the
/// records outnumber the record buffer's first room (4096): it grows; and
/// where they outnumber the most a buffer may hold: the ids are halved.
#[test]
fn crowding_records_and_deletion_match_brute_force() {
    for (side, every, limit) in [(9, 7, None), (17, 1, None), (17, 1, Some(1000))] {
        let Some(ctx) = device() else { return };
        crowding_case(ctx, side, every, limit);
    }
}

fn crowding_case(ctx: hexpack::gpu::GpuContext, side: usize, every: usize, limit: Option<u32>) {
    let mut cells = test_cells(side, 6, 0.3);
    // Near-duplicates: of moving cells, and next to fixed cells.
    let n = cells.len();
    for i in (0..n).step_by(every) {
        let p = cells.x[i] + DVec3::new(0.21, -0.13, 0.08);
        cells.x.push(p);
        cells.v.push(DVec3::ZERO);
        cells.frame.push(cells.frame[i]);
        cells.size.push(cells.size[i]);
        cells.mobile.push(true);
    }
    let spacing = 0.6;
    let mut gpu = GpuStepper::new(ctx, &cells, &Dynamics::default(), 4).unwrap();
    if let Some(l) = limit {
        gpu.limit_records(l);
    }
    let records = gpu.crowded(spacing).unwrap();
    let got: BTreeMap<u32, (u32, BTreeSet<u32>)> =
        records.iter().map(|r| (r.id, (r.count, r.listed().iter().copied().collect()))).collect();
    let want: BTreeMap<u32, BTreeSet<u32>> = (0..cells.len())
        .filter(|&i| cells.mobile[i])
        .map(|i| (i as u32, blockers(&cells, i, spacing)))
        .filter(|(_, b)| !b.is_empty())
        .collect();
    eprintln!("{} crowded cells of {}", want.len(), cells.len());
    assert!(want.len() > 20);
    assert_eq!(got.keys().collect::<Vec<_>>(), want.keys().collect::<Vec<_>>());
    for (id, b) in &want {
        let (count, listed) = &got[id];
        assert_eq!(*count as usize, b.len(), "cell {id}");
        assert!(listed.is_subset(b) && listed.len() == b.len().min(8), "cell {id}: {listed:?} vs {b:?}");
    }
    // Delete the crowded cells; the rest stay, unmoved.
    let slots: Vec<u32> = records.iter().map(|r| r.slot).collect();
    gpu.delete(&slots).unwrap();
    let live = gpu.download_live().unwrap();
    let ids: BTreeSet<u32> = live.iter().map(|(id, _)| *id).collect();
    let expect: BTreeSet<u32> = (0..cells.len() as u32).filter(|i| !want.contains_key(i)).collect();
    assert_eq!(ids, expect);
    assert_eq!(gpu.len() as usize, expect.len());
    for (id, c) in &live {
        assert!(c.position().distance(cells.x[*id as usize]) < 1e-5);
    }
    let again = gpu.crowded(spacing).unwrap();
    assert!(again.iter().all(|r| r.count as usize == blockers(&cells, r.id as usize, spacing).intersection(&expect).count()));
}

/// Sparse-spot candidates: the lattice points (midpoint rule on the field
/// grid) inside by the distance grid and free of cells, as a brute-force
/// f64 evaluation finds them, positions to 1e-5 d; then cells appended
/// there come back with new ids and fill the spots.
#[test]
fn candidates_and_appended_cells_match_brute_force() {
    let Some(ctx) = device() else { return };
    let g = cube(6.0);
    let q = g.query();
    let field =
        Field::from_specs(&g, &DirectionSpec::Cylindrical { point: DVec3::new(-9.0, 0.0, 0.0), axis: DVec3::Z }, &SizeSpec::Uniform(1.0));
    let bbox = g.surface.bbox().expanded(1.0);
    let grid = FieldGrid::sample(&field, bbox, 0.5, 1 << 20);
    let distance = DistanceGrid::sample(q, bbox, 0.25, 1 << 20);
    let full = test_cells(11, 9, 2.8);
    // Holes: every 9th cell taken out.
    let keep: Vec<usize> = (0..full.len()).filter(|i| i % 9 != 4).collect();
    let mut cells = CellSet {
        x: keep.iter().map(|&i| full.x[i]).collect(),
        v: vec![DVec3::ZERO; keep.len()],
        frame: keep.iter().map(|&i| grid.at(full.x[i]).frame).collect(),
        size: keep.iter().map(|&i| grid.at(full.x[i]).size).collect(),
        mobile: keep.iter().map(|&i| full.mobile[i]).collect(),
    };
    cells.v.iter_mut().for_each(|v| *v = DVec3::ZERO);
    let (accept, clear, slack) = (0.8, 0.45, 0.0);
    let setup = StepperSetup { field: Some(&grid), distance: Some(&distance), span: 3, ..Default::default() };
    let mut gpu = GpuStepper::create(Kernels::compile(ctx), &cells, &Dynamics::default(), &setup).unwrap();
    let found = gpu.candidates(accept, clear, slack, 0).unwrap();
    // The same set when a buffer may hold only a tenth of them (collected
    // over halves of the ids).
    let key = |c: &hexpack::packing::gpu::Candidate| (c.source, c.dir);
    let mut halved = {
        let mut again = GpuStepper::create(Kernels::compile(device().unwrap()), &cells, &Dynamics::default(), &setup).unwrap();
        again.limit_records((found.len() / 10).max(8) as u32);
        again.candidates(accept, clear, slack, 0).unwrap()
    };
    let mut sorted = found.clone();
    sorted.sort_unstable_by_key(key);
    halved.sort_unstable_by_key(key);
    assert!(halved == sorted, "{} candidates collected in halves, {} at once", halved.len(), sorted.len());
    // Brute force in f64.
    let mut want = BTreeMap::new();
    for i in 0..cells.len() {
        let (x, d, f) = (cells.x[i], cells.size[i], cells.frame[i]);
        for (a, axis) in [f.u, f.v, f.w].into_iter().enumerate() {
            for (s, dir) in [axis, -axis].into_iter().enumerate() {
                let m = grid.at(x + dir * (0.5 * d)).frame;
                let best = [m.u, m.v, m.w]
                    .into_iter()
                    .map(|b| if b.dot(dir) < 0.0 { -b } else { b })
                    .max_by(|p, r| p.dot(dir).total_cmp(&r.dot(dir)))
                    .unwrap();
                let p = x + best * d;
                if -distance.at(p) < clear * d - slack {
                    continue;
                }
                let size = grid.size_at(p);
                if (0..cells.len()).any(|j| p.distance(cells.x[j]) < accept * 0.5 * (size + cells.size[j])) {
                    continue;
                }
                want.insert((i as u32, (2 * a + s) as u32), p);
            }
        }
    }
    let got: BTreeMap<(u32, u32), DVec3> =
        found.iter().map(|c| ((c.source, c.dir), DVec3::new(c.pos[0] as f64, c.pos[1] as f64, c.pos[2] as f64))).collect();
    eprintln!("{} candidates (brute force {}) around {} holes", got.len(), want.len(), full.len() - keep.len());
    assert!(want.len() >= 20);
    assert_eq!(got.keys().collect::<Vec<_>>(), want.keys().collect::<Vec<_>>());
    for (k, p) in &want {
        assert!(p.distance(got[k]) < 1e-5, "{k:?}");
    }
    // Fill one spot per hole (the first candidate of each source in
    // order, skipping spots already taken), append, and look again.
    let mut taken: Vec<DVec3> = Vec::new();
    let mut new = Vec::new();
    for c in &found {
        let p = DVec3::new(c.pos[0] as f64, c.pos[1] as f64, c.pos[2] as f64);
        if taken.iter().all(|t| t.distance(p) >= accept * c.size as f64) {
            taken.push(p);
            new.push(GpuCell::new(p, &grid.at(p), true));
        }
    }
    let first = gpu.append(&new).unwrap();
    assert_eq!(first as usize, cells.len());
    let live = gpu.download_live().unwrap();
    assert_eq!(live.len(), cells.len() + new.len());
    for (id, c) in &live {
        if *id >= first {
            assert_eq!(c.pos, new[(*id - first) as usize].pos);
        }
    }
    let after = gpu.candidates(accept, clear, slack, 0).unwrap();
    eprintln!("{} cells appended; {} candidates left", new.len(), after.len());
    assert!(after.len() < found.len());
    for c in &after {
        let p = DVec3::new(c.pos[0] as f64, c.pos[1] as f64, c.pos[2] as f64);
        assert!(taken.iter().all(|t| t.distance(p) >= accept * 0.5 * (c.size as f64 + 0.8)), "a candidate in a filled spot");
    }
    // The buffer grew past its spare room and still steps.
    gpu.step(3);
    gpu.finish().unwrap();
}
