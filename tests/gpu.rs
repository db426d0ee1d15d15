//! The GPU path in CI: a wgpu device on lavapipe (software Vulkan) runs the
//! smoke kernel, and every WGSL file validates with naga, with host structs
//! matching naga's layout.
//!
//! Without a Vulkan adapter the device test is skipped with a message, unless
//! HEXPACK_REQUIRE_GPU=1 (set by ci/test.sh), where it fails.

use hexpack::field::GridNode;
use hexpack::packing::gpu::shaders::{self, Module};

mod common;
use common::{device, test_cells};

#[test]
fn smoke_kernel_runs_on_a_vulkan_adapter() {
    let Some(ctx) = device() else { return };
    eprintln!("adapter: {}", ctx.describe());
    let input: Vec<f32> = (0..1000).map(|i| i as f32 * 0.5).collect();
    let out = ctx.smoke(&input).unwrap();
    assert_eq!(out.len(), input.len());
    for (x, y) in input.iter().zip(&out) {
        assert_eq!(*y, 2.0 * x + 1.0);
    }
}

/// The re-sort's prefix scan (wgsl/scan.wgsl) against the sequential one,
/// over one to three levels of blocks, in rows of 65535 workgroups (the
/// dispatch limit) and of 3 (blocks numbered over rows of a 2-D dispatch,
/// the rows' surplus workgroups idle; how the scan runs past 65535 blocks,
/// 67M buckets).
#[test]
fn scan_matches_the_sequential_prefix_sum_in_rows_of_workgroups() {
    let Some(ctx) = device() else { return };
    let k = hexpack::packing::gpu::Kernels::compile(ctx);
    for len in [0usize, 1, 1000, 1024, 1025, 7 * 1024 + 5, 1024 * 1024 + 3000] {
        let values: Vec<u32> = (0..len).map(|i| ((i * 2_654_435_761) >> 7) as u32 % 9).collect();
        let mut want = Vec::with_capacity(len);
        let mut sum = 0u32;
        for &v in &values {
            want.push(sum);
            sum += v;
        }
        for row in [65535, 3] {
            let got = k.exclusive_scan(&values, row).unwrap();
            assert!(got == want, "scan of {len} values in rows of {row} workgroups differs");
        }
    }
}

fn parse(src: &str, name: &str) -> naga::Module {
    naga::front::wgsl::parse_str(src).unwrap_or_else(|e| panic!("{name}: {}", e.emit_to_string(src)))
}

fn validate(src: &str, name: &str) -> (naga::Module, naga::valid::ModuleInfo) {
    let module = parse(src, name);
    let info = naga::valid::Validator::new(naga::valid::ValidationFlags::all(), naga::valid::Capabilities::all())
        .validate(&module)
        .unwrap_or_else(|e| panic!("{name}: {}", e.emit_to_string(src)));
    (module, info)
}

#[test]
fn every_shader_validates() {
    validate(hexpack::gpu::SMOKE_WGSL, "smoke.wgsl");
    for (name, src) in [
        ("shared/field_grid.wgsl", shaders::FIELD_GRID),
        ("shared/distance_grid.wgsl", shaders::DISTANCE_GRID),
        ("shared/cells.wgsl", shaders::CELLS),
    ] {
        validate(src, name);
    }
    for m in Module::ALL {
        validate(&m.source(), m.file());
    }
}

/// Every kernel's declared binding table (packing::gpu::kernels) is the
/// shader's: each binding names the WGSL variable at its slot, and the
/// table holds exactly the globals of its group the entry point uses
/// (wgpu's derived layout has those and no others).
#[test]
fn binding_tables_match_the_shaders() {
    use hexpack::packing::gpu::kernels::ALL;
    use std::collections::BTreeMap;
    let mut modules = std::collections::HashMap::new();
    for (k, grids) in ALL {
        let (module, info) = modules.entry(k.module).or_insert_with(|| validate(&k.module.source(), k.module.file()));
        let index = module
            .entry_points
            .iter()
            .position(|e| e.name == k.entry)
            .unwrap_or_else(|| panic!("{} has no entry point {}", k.module.file(), k.entry));
        let uses = info.get_entry_point(index);
        for (group, table) in [(0u32, k.bindings), (1, grids.unwrap_or(&[]))] {
            let used: BTreeMap<u32, String> = module
                .global_variables
                .iter()
                .filter(|(h, _)| !uses[*h].is_empty())
                .filter_map(|(_, v)| {
                    v.binding.as_ref().filter(|b| b.group == group).map(|b| (b.binding, v.name.clone().unwrap_or_default()))
                })
                .collect();
            let declared: BTreeMap<u32, String> = table.iter().map(|b| (b.slot, b.name.to_string())).collect();
            assert_eq!(declared.len(), table.len(), "{}: a slot declared twice", k.entry);
            assert_eq!(declared, used, "{} group {group}: the table against the shader", k.entry);
        }
    }
}

/// The lists' state words are defined once (packing::gpu::ListState) and
/// reach the kernels that read them as WGSL constants of the same values.
#[test]
fn list_state_words_reach_the_kernels() {
    use hexpack::packing::gpu::ListState;
    let want = [
        ("E_SLOTS", ListState::E_SLOTS),
        ("BUILDS", ListState::BUILDS),
        ("OVERFLOWS", ListState::OVERFLOWS),
        ("DRIFT", ListState::DRIFT),
        ("WHOLE", ListState::WHOLE),
        ("LSTATE_WORDS", ListState::WORDS),
    ];
    for m in [Module::Bubbles, Module::Lists] {
        let module = parse(&m.source(), m.file());
        for (name, value) in want {
            let (_, c) =
                module.constants.iter().find(|(_, c)| c.name.as_deref() == Some(name)).unwrap_or_else(|| panic!("{name} in {}", m.file()));
            let naga::Expression::Literal(naga::Literal::U32(v)) = module.global_expressions[c.init] else {
                panic!("{name} is not a u32 literal")
            };
            assert_eq!(v, value, "{name} in {}", m.file());
        }
    }
    for m in Module::ALL {
        for name in ["OVERFLOWS", "WHOLE", "DRIFT"] {
            assert!(!m.body().contains(&format!("const {name}")), "{} defines {name} itself", m.file());
        }
    }
}

#[test]
fn grid_node_layout_matches_wgsl() {
    let module = parse(shaders::FIELD_GRID, "field_grid.wgsl");
    let mut layouter = naga::proc::Layouter::default();
    layouter.update(module.to_ctx()).unwrap();
    let (handle, ty) = module.types.iter().find(|(_, t)| t.name.as_deref() == Some("GridNode")).expect("GridNode in field_grid.wgsl");
    let naga::TypeInner::Struct { members, span } = &ty.inner else { panic!("GridNode is not a struct") };
    assert_eq!(*span as usize, std::mem::size_of::<GridNode>());
    assert_eq!(layouter[handle].size as usize, std::mem::size_of::<GridNode>());
    let offsets: Vec<u32> = members.iter().map(|m| m.offset).collect();
    assert_eq!(offsets, [std::mem::offset_of!(GridNode, u) as u32, std::mem::offset_of!(GridNode, v) as u32]);
}

fn struct_layout(module: &naga::Module, name: &str) -> (usize, Vec<u32>) {
    let mut layouter = naga::proc::Layouter::default();
    layouter.update(module.to_ctx()).unwrap();
    let (handle, ty) = module.types.iter().find(|(_, t)| t.name.as_deref() == Some(name)).unwrap_or_else(|| panic!("{name} in the shader"));
    let naga::TypeInner::Struct { members, span } = &ty.inner else { panic!("{name} is not a struct") };
    assert_eq!(*span, layouter[handle].size);
    (*span as usize, members.iter().map(|m| m.offset).collect())
}

#[test]
fn packing_structs_match_wgsl() {
    use hexpack::packing::gpu::{GpuCell, PackParams, ScanInfo};
    use std::mem::{offset_of, size_of};
    let cells = parse(shaders::CELLS, "cells.wgsl");
    let (size, offsets) = struct_layout(&cells, "Cell");
    assert_eq!(size, size_of::<GpuCell>());
    assert_eq!(
        offsets,
        [
            offset_of!(GpuCell, pos),
            offset_of!(GpuCell, size),
            offset_of!(GpuCell, vel),
            offset_of!(GpuCell, mobile),
            offset_of!(GpuCell, u),
            offset_of!(GpuCell, v)
        ]
        .map(|o| o as u32)
    );
    let (size, offsets) = struct_layout(&cells, "PackParams");
    assert_eq!(size, size_of::<PackParams>());
    assert_eq!(
        offsets,
        [
            offset_of!(PackParams, origin),
            offset_of!(PackParams, h),
            offset_of!(PackParams, dims),
            offset_of!(PackParams, n),
            offset_of!(PackParams, k),
            offset_of!(PackParams, mass),
            offset_of!(PackParams, damping),
            offset_of!(PackParams, dt),
            offset_of!(PackParams, max_step),
            offset_of!(PackParams, model),
            offset_of!(PackParams, buckets),
            offset_of!(PackParams, flags),
            offset_of!(PackParams, wall_margin),
            offset_of!(PackParams, span),
            offset_of!(PackParams, list_width),
            offset_of!(PackParams, list_stride),
            offset_of!(PackParams, skin),
            offset_of!(PackParams, list_near),
            offset_of!(PackParams, reach_max),
            offset_of!(PackParams, pad),
        ]
        .map(|o| o as u32)
    );
    // Both grids' info blocks are one host struct.
    use hexpack::packing::gpu::GridInfo;
    for (src, name) in [(shaders::FIELD_GRID, "FieldGridInfo"), (shaders::DISTANCE_GRID, "DistanceGridInfo")] {
        let (size, offsets) = struct_layout(&parse(src, name), name);
        assert_eq!(size, size_of::<GridInfo>(), "{name}");
        assert_eq!(offsets, [offset_of!(GridInfo, origin) as u32, offset_of!(GridInfo, dims) as u32], "{name}");
    }
    // The population kernels' records.
    use hexpack::packing::gpu::{Candidate, CrowdRecord, PopParams};
    let pop_src = Module::Population.source();
    let pop = parse(&pop_src, "population.wgsl");
    let (size, offsets) = struct_layout(&pop, "PopParams");
    assert_eq!(size, size_of::<PopParams>());
    assert_eq!(
        offsets,
        [
            offset_of!(PopParams, tolerance),
            offset_of!(PopParams, spacing),
            offset_of!(PopParams, min_clear),
            offset_of!(PopParams, slack),
            offset_of!(PopParams, from_id),
            offset_of!(PopParams, cap),
            offset_of!(PopParams, count),
            offset_of!(PopParams, to_id),
        ]
        .map(|o| o as u32)
    );
    let (size, offsets) = struct_layout(&pop, "CrowdRecord");
    assert_eq!(size, size_of::<CrowdRecord>());
    assert_eq!(
        offsets,
        [
            offset_of!(CrowdRecord, slot),
            offset_of!(CrowdRecord, id),
            offset_of!(CrowdRecord, count),
            offset_of!(CrowdRecord, pad),
            offset_of!(CrowdRecord, blockers),
            offset_of!(CrowdRecord, pos),
            offset_of!(CrowdRecord, pad1)
        ]
        .map(|o| o as u32)
    );
    let (size, offsets) = struct_layout(&pop, "Candidate");
    assert_eq!(size, size_of::<Candidate>());
    assert_eq!(
        offsets,
        [
            offset_of!(Candidate, pos),
            offset_of!(Candidate, size),
            offset_of!(Candidate, source),
            offset_of!(Candidate, dir),
            offset_of!(Candidate, source_size),
            offset_of!(Candidate, pad),
        ]
        .map(|o| o as u32)
    );
    let scan = parse(shaders::SCAN, "scan.wgsl");
    let (size, offsets) = struct_layout(&scan, "ScanInfo");
    assert_eq!(size, size_of::<ScanInfo>());
    assert_eq!(offsets, [offset_of!(ScanInfo, len) as u32, 4, 8, 12]);
}

#[test]
fn gpu_and_cpu_forces_agree() {
    use hexpack::packing::gpu::GpuStepper;
    use hexpack::packing::kernel::CpuStepper;
    use hexpack::packing::{Dynamics, NeighbourSearch};
    let Some(ctx) = device() else { return };
    let cells = test_cells(10, 3, 2.8);
    let dynamics = Dynamics::default();
    let cpu = CpuStepper::new(NeighbourSearch::Grid, 0.6).forces(&cells, dynamics.model);
    let mut gpu = GpuStepper::new(ctx, &cells, &dynamics, 4).unwrap();
    let g = gpu.forces().unwrap();
    let scale = cpu.iter().map(|f| f.length()).fold(0.0, f64::max);
    let worst = cpu.iter().zip(&g).map(|(a, b)| (*a - *b).length()).fold(0.0, f64::max);
    eprintln!("max |F| {scale:.3}, max |F_gpu - F_cpu| {worst:.3e} ({:.2e} relative)", worst / scale);
    assert!(scale > 0.1);
    assert!(worst <= 1e-5 * scale, "relative force error {:.2e}", worst / scale);
}

/// Cells of one frame and size take the paper's single push in the
/// reciprocal model, on both backends (the exact branch of
/// `pair_force` and `add_pair`): on a block of two frames and two sizes (so
/// both branches run, also within one wave), the walked GPU forces and one
/// listed step agree with the CPU to 1e-5 relative.
#[test]
fn one_frame_pairs_take_the_single_push_on_both_backends() {
    use glam::DVec3;
    use hexpack::field::Frame;
    use hexpack::packing::gpu::{GpuStepper, Kernels, StepperSetup};
    use hexpack::packing::kernel::{CellSet, CpuStepper};
    use hexpack::packing::{Dynamics, NeighbourSearch};
    let Some(ctx) = device() else { return };
    let mut cells = CellSet::jittered_lattice(10, 1.0, 0.15, 5);
    let a = Frame::from_uv(DVec3::new(1.0, 0.4, 0.0), DVec3::new(-0.4, 1.0, 0.1));
    let b = Frame::from_uv(DVec3::new(0.2, 1.0, 0.3), DVec3::new(1.0, -0.2, 0.0));
    for i in 0..cells.len() {
        let p = cells.x[i];
        cells.frame[i] = if p.x < 4.5 { a } else { b };
        cells.size[i] = if p.z > 6.5 { 1.1 } else { 1.0 };
    }
    let dyn_ = Dynamics::default();
    let cpu = CpuStepper::new(NeighbourSearch::Grid, 0.6).forces(&cells, dyn_.model);
    let scale = cpu.iter().map(|f| f.length()).fold(0.0, f64::max);
    assert!(scale > 0.1);
    let mut kernels = Some(Kernels::compile(ctx));
    {
        for listed in [false, true] {
            let setup = StepperSetup { resort_every: 4, span: 2, skin: if listed { Some(0.2) } else { None }, ..Default::default() };
            let mut gpu = GpuStepper::create(kernels.take().unwrap(), &cells, &dyn_, &setup).unwrap();
            let g: Vec<DVec3> = if listed {
                gpu.step(1);
                let mut after = cells.clone();
                gpu.download(&mut after).unwrap();
                (0..cells.len()).map(|i| after.v[i] * dyn_.mass / (dyn_.k * cells.size[i] * dyn_.dt)).collect()
            } else {
                gpu.forces().unwrap()
            };
            let (mut worst, mut compared) = (0.0f64, 0);
            for (i, want) in cpu.iter().enumerate() {
                let limit = dyn_.max_step * cells.size[i] / dyn_.dt;
                if !cells.mobile[i] || (listed && g[i].length() * dyn_.k * cells.size[i] * dyn_.dt / dyn_.mass >= limit * (1.0 - 1e-4)) {
                    continue;
                }
                worst = worst.max((g[i] - *want).length());
                compared += 1;
            }
            eprintln!("lists {listed}: {compared} cells compared, max |F_gpu - F_cpu| {worst:.3e} ({:.2e} relative)", worst / scale);
            assert!(compared > 300, "{compared} cells compared");
            assert!(worst <= 1e-5 * scale, "relative force error {:.2e}", worst / scale);
            kernels = Some(gpu.into_kernels());
        }
    }
}

/// The listed steps apply the CPU's forces: from cells at rest, one step
/// with lists gives each moving cell the velocity F k d dt / m of the
/// CPU's force F, to 1e-5 relative as the walked force kernel (cells whose
/// step the cap clips aside), with frames of every orientation.
#[test]
fn listed_steps_apply_the_cpu_forces() {
    use hexpack::packing::gpu::{GpuStepper, Kernels, StepperSetup};
    use hexpack::packing::kernel::CpuStepper;
    use hexpack::packing::{Dynamics, NeighbourSearch};
    let Some(ctx) = device() else { return };
    let cells = test_cells(10, 3, 2.8);
    let dyn_ = Dynamics::default();
    let cpu = CpuStepper::new(NeighbourSearch::Grid, 0.6).forces(&cells, dyn_.model);
    let scale = cpu.iter().map(|f| f.length()).fold(0.0, f64::max);
    let setup = StepperSetup { resort_every: 4, span: 2, ..Default::default() };
    let mut gpu = GpuStepper::create(Kernels::compile(ctx), &cells, &dyn_, &setup).unwrap();
    gpu.step(1);
    let mut after = cells.clone();
    gpu.download(&mut after).unwrap();
    let (mut worst, mut compared) = (0.0f64, 0);
    for (i, want) in cpu.iter().enumerate() {
        let limit = dyn_.max_step * cells.size[i] / dyn_.dt;
        let v = after.v[i];
        if !cells.mobile[i] {
            assert_eq!(v, glam::DVec3::ZERO);
            continue;
        }
        if v.length() >= limit * (1.0 - 1e-4) {
            continue;
        }
        let f = v * dyn_.mass / (dyn_.k * cells.size[i] * dyn_.dt);
        worst = worst.max((f - *want).length());
        compared += 1;
    }
    eprintln!("{compared} cells compared, max |F_gpu - F_cpu| {worst:.3e} ({:.2e} relative)", worst / scale);
    assert!(compared > 300, "{compared} cells below the cap");
    assert!(worst <= 1e-5 * scale, "relative force error {:.2e}", worst / scale);
}

/// 100 iterations on both backends, for the bucket layouts the GPU can
/// use: (re-sort every 4, 27 buckets of the full reach), (every
/// iteration, 125 buckets of half the reach), (every 2, 343 buckets), each
/// with the neighbour lists and walking the buckets every step; lists
/// with a skin so thin and re-sorts so rare that motion forces most builds,
/// and a few more spans, skins and intervals.
#[test]
fn gpu_and_cpu_trajectories_agree_over_100_iterations() {
    use hexpack::packing::gpu::{GpuStepper, Kernels, StepperSetup};
    use hexpack::packing::kernel::CpuStepper;
    use hexpack::packing::{Dynamics, NeighbourSearch};
    let Some(ctx) = device() else { return };
    let start = test_cells(10, 5, 0.15);
    let mut cpu_cells = start.clone();
    let dynamics = Dynamics::default();
    let mut cpu = CpuStepper::new(NeighbourSearch::Grid, 0.6);
    for _ in 0..100 {
        cpu.step(&mut cpu_cells, &dynamics);
    }
    let moved = start.x.iter().zip(&cpu_cells.x).map(|(a, b)| a.distance(*b)).fold(0.0, f64::max);
    assert!(moved > 0.05, "the cells did move");
    let mut kernels = Some(Kernels::compile(ctx));
    let layouts = [(4, 1), (1, 2), (2, 3)].into_iter().flat_map(|(e, s)| [(e, s, Some(0.3)), (e, s, None)]).chain([
        (50, 2, Some(0.02)),
        (8, 2, Some(0.2)),
        (16, 1, None),
        (4, 3, Some(0.1)),
        (8, 3, Some(0.02)),
    ]);
    for (resort_every, span, skin) in layouts {
        let mut gpu_cells = start.clone();
        let setup = StepperSetup { resort_every, span, skin, ..Default::default() };
        let mut gpu = GpuStepper::create(kernels.take().unwrap(), &gpu_cells, &dynamics, &setup).unwrap();
        gpu.step(100);
        gpu.download(&mut gpu_cells).unwrap();
        let lists = gpu.list_stats().unwrap();
        let worst = cpu_cells.x.iter().zip(&gpu_cells.x).zip(&cpu_cells.size).map(|((a, b), d)| a.distance(*b) / d).fold(0.0, f64::max);
        eprintln!("re-sort every {resort_every}, span {span}, skin {skin:?}: largest move {moved:.3} d, max |x_gpu - x_cpu| = {worst:.3e} d after 100 iterations ({} sorts, lists {lists:?})", gpu.sorts);
        assert!(worst <= 1e-3, "trajectories differ by {worst:.3e} d");
        // No field: every cell keeps its frame, though the listed steps
        // write only the first step after each sort's whole records.
        let turned = start.frame.iter().zip(&gpu_cells.frame).map(|(a, b)| a.u.distance(b.u).max(a.v.distance(b.v))).fold(0.0, f64::max);
        assert!(turned <= 1e-6, "frames changed by {turned:.3e}");
        assert_eq!(lists.is_some(), skin.is_some());
        if let Some(l) = lists {
            // Every sort forces a build; the thin skin needs more.
            assert!(l.builds >= gpu.sorts);
            if skin == Some(0.02) {
                assert!(l.builds > 2 * gpu.sorts, "{} builds, {} sorts", l.builds, gpu.sorts);
            }
        }
        kernels = Some(gpu.into_kernels());
    }
}

/// The neighbour lists hold the cells the walk finds, in the walk's order:
/// 100 steps with lists and walking every step agree to rounding (the
/// kernels compile the pair force apart, so a fused multiply-add may fall
/// differently), with forced rebuilds as well as motion-driven ones, and
/// with overflowed lists (the 0.5 skin, also in a room of 32 halves).
#[test]
fn listed_and_walked_steps_agree() {
    use hexpack::packing::gpu::{GpuStepper, Kernels, StepperSetup};
    use hexpack::packing::Dynamics;
    let Some(ctx) = device() else { return };
    let start = test_cells(9, 11, 0.15);
    let dynamics = Dynamics::default();
    let mut kernels = Some(Kernels::compile(ctx));
    let mut runs = Vec::new();
    let runs_of = [(None, None), (Some(0.05), None), (Some(0.5), None), (Some(0.5), Some(32))];
    for (skin, list_room) in runs_of {
        let mut cells = start.clone();
        let setup = StepperSetup { resort_every: 8, span: 2, skin, list_room, ..Default::default() };
        let mut gpu = GpuStepper::create(kernels.take().unwrap(), &cells, &dynamics, &setup).unwrap();
        gpu.step(100);
        gpu.download(&mut cells).unwrap();
        let lists = gpu.list_stats().unwrap();
        eprintln!("skin {skin:?}, room {list_room:?}: {} sorts, lists {lists:?}", gpu.sorts);
        if skin == Some(0.5) {
            assert!(lists.is_some_and(|l| l.overflows > 0), "the wide skin overflows some lists");
        }
        runs.push(cells);
        kernels = Some(gpu.into_kernels());
    }
    for (k, run) in runs.iter().enumerate().skip(1) {
        let worst = runs[0].x.iter().zip(&run.x).map(|(a, b)| a.distance(*b)).fold(0.0, f64::max);
        eprintln!("run {k}: max |x_listed - x_walked| = {worst:.3e}");
        assert!(worst <= 1e-5, "listed and walked steps differ by {worst:.3e}");
    }
}

/// The list build walks only as far beyond the reach and skin as the
/// cells have drifted since the last re-sort (wgsl/lists.wgsl, DRIFT): the
/// device's bound (the motion summed at each build, plus the motion since
/// the last) covers every cell's displacement from where it was sorted,
/// and stays of its size (a rebuild every few steps, no re-sort).
#[test]
fn list_drift_bound_covers_the_motion() {
    use hexpack::packing::gpu::{GpuStepper, Kernels, StepperSetup};
    use hexpack::packing::Dynamics;
    let Some(ctx) = device() else { return };
    let mut cells = test_cells(9, 5, 0.3);
    let sorted = cells.x.clone();
    let dynamics = Dynamics::default();
    let setup = StepperSetup { resort_every: 1000, span: 2, skin: Some(0.02), ..Default::default() };
    let mut gpu = GpuStepper::create(Kernels::compile(ctx), &cells, &dynamics, &setup).unwrap();
    let mut last = 0.0;
    for round in 0..8 {
        gpu.step(4);
        gpu.download(&mut cells).unwrap();
        let l = gpu.list_stats().unwrap().unwrap();
        let moved = sorted.iter().zip(&cells.x).map(|(a, b)| a.distance(*b)).fold(0.0, f64::max);
        let bound = l.drift + l.motion;
        eprintln!("round {round}: moved {moved:.4} d, drift bound {:.4} + motion {:.4} ({} builds)", l.drift, l.motion, l.builds);
        assert!(moved <= bound * (1.0 + 1e-5) + 1e-6, "moved {moved} past the bound {bound}");
        last = moved;
        if round == 7 {
            assert_eq!(gpu.sorts, 1, "no re-sort in the test");
            assert!(l.builds > 8, "{} builds", l.builds);
            assert!(bound < 4.0 * moved + 0.02, "bound {bound} far above the motion {moved}");
        }
    }
    assert!(last > 0.05, "the cells moved {last}");
}

/// Lists whose slot steps pass 16 bits (stored as escapes, wgsl/lists.wgsl):
/// a slab of 218k cells 330 x 330 x 2, whose bucket layers are more than
/// 65535 slots apart and whose slots mostly pass 65535, steps with lists
/// as it does walking (to an ulp of its coordinates).
#[test]
fn listed_steps_decode_long_slot_steps() {
    use glam::DVec3;
    use hexpack::field::Frame;
    use hexpack::packing::gpu::{GpuStepper, Kernels, StepperSetup};
    use hexpack::packing::kernel::CellSet;
    use hexpack::packing::Dynamics;
    let Some(ctx) = device() else { return };
    let mut cells = CellSet::default();
    let mut s = 99u64;
    let mut rnd = move || {
        s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (s >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    for k in 0..2 {
        for j in 0..330 {
            for i in 0..330 {
                cells.x.push(DVec3::new(i as f64, j as f64, k as f64) + DVec3::new(rnd(), rnd(), rnd()) * 0.2);
                cells.v.push(DVec3::ZERO);
                cells.frame.push(Frame::IDENTITY);
                cells.size.push(1.0);
                cells.mobile.push(true);
            }
        }
    }
    let dynamics = Dynamics::default();
    let mut kernels = Some(Kernels::compile(ctx));
    let mut runs = Vec::new();
    for skin in [None, Some(0.3)] {
        let mut c = cells.clone();
        let setup = StepperSetup { resort_every: 2, span: 1, skin, ..Default::default() };
        let mut gpu = GpuStepper::create(kernels.take().unwrap(), &c, &dynamics, &setup).unwrap();
        let slab = c.len() as f64 / gpu.params().dims[2] as f64;
        assert!(slab > 70_000.0, "a bucket layer holds {slab:.0} slots");
        gpu.step(3);
        gpu.download(&mut c).unwrap();
        if let Some(l) = gpu.list_stats().unwrap() {
            assert_eq!(l.overflows, 0);
        }
        runs.push(c);
        kernels = Some(gpu.into_kernels());
    }
    let worst = runs[0].x.iter().zip(&runs[1].x).map(|(a, b)| a.distance(*b)).fold(0.0, f64::max);
    let moved = cells.x.iter().zip(&runs[0].x).map(|(a, b)| a.distance(*b)).fold(0.0, f64::max);
    // Coordinates reach 330, where one f32 ulp is 3e-5: a force rounded
    // differently (the kernels are compiled apart) moves a cell by an ulp.
    let ulp = f32::EPSILON as f64 * 256.0;
    eprintln!("moved {moved:.3}, max |x_listed - x_walked| = {worst:.3e} ({:.1} ulp)", worst / ulp);
    assert!(worst <= 2.0 * ulp, "listed and walked steps differ by {worst:.3e}");
}

/// The whole pipeline with the interior packing on the GPU (lavapipe in CI)
/// and on the CPU: both meshes valid, hex volume fractions within 2 points.
#[test]
fn gpu_and_cpu_backends_give_equally_good_meshes() {
    use hexpack::field::{DirectionSpec, SizeSpec};
    use hexpack::geometry::{shapes, Geometry, GeometryOptions};
    use hexpack::mesher::{mesh, MeshOptions};
    use hexpack::packing::{Backend, PackOptions};
    if device().is_none() {
        return;
    }
    let g = Geometry::from_soup(&shapes::MechanicalPart::default().soup(), &GeometryOptions::default()).unwrap();
    let mut hex = Vec::new();
    for backend in [Backend::Cpu, Backend::Gpu] {
        let opts = MeshOptions {
            direction: DirectionSpec::Boundary,
            size: SizeSpec::Auto { nodes: 900 },
            pack: PackOptions { backend, ..PackOptions::default() },
            ..MeshOptions::default()
        };
        let out = mesh(&g, &opts, &mut |_| {}).unwrap();
        assert!(out.report.check.ok(), "{backend:?}: {}", out.report.check.summary());
        assert_eq!(out.packing.gpu.is_some(), backend == Backend::Gpu, "{:?}", out.packing.warnings);
        eprintln!("{backend:?}: {} nodes, hex volume {:.1} %", out.mesh.nodes.len(), out.report.table.hex.volume_percent);
        hex.push(out.report.table.hex.volume_percent);
    }
    assert!((hex[0] - hex[1]).abs() <= 2.0, "hex volume CPU {:.1} % vs GPU {:.1} %", hex[0], hex[1]);
}

/// With the field grid bound, the kernel re-samples frame and size after
/// every step as the CPU does (`FieldGrid::at`): 20 steps of a block under
/// a cylindrical, graded field agree with the CPU loop to 1e-3 d.
#[test]
fn gpu_resamples_the_field_grid_like_the_cpu() {
    use glam::DVec3;
    use hexpack::field::{DirectionSpec, Field, FieldGrid, SizeSpec};
    use hexpack::geometry::{shapes, Aabb, Geometry, GeometryOptions};
    use hexpack::packing::gpu::GpuStepper;
    use hexpack::packing::kernel::CpuStepper;
    use hexpack::packing::{Dynamics, NeighbourSearch};
    let Some(ctx) = device() else { return };
    let g = Geometry::from_soup(&shapes::cuboid(DVec3::splat(-6.0), DVec3::splat(6.0)), &GeometryOptions::default()).unwrap();
    let field = Field::from_specs(
        &g,
        &DirectionSpec::Cylindrical { point: DVec3::new(-9.0, 0.0, 0.0), axis: DVec3::Z },
        &SizeSpec::Graded { from: DVec3::new(-6.0, 0.0, 0.0), from_size: 0.9, to: DVec3::new(6.0, 0.0, 0.0), to_size: 1.1 },
    );
    let grid = FieldGrid::sample(&field, Aabb { min: DVec3::splat(-7.0), max: DVec3::splat(7.0) }, 0.5, 1 << 20);
    let mut cpu_cells = test_cells(9, 8, 0.3);
    for i in 0..cpu_cells.len() {
        let m = grid.at(cpu_cells.x[i]);
        cpu_cells.frame[i] = m.frame;
        cpu_cells.size[i] = m.size;
    }
    let mut gpu_cells = cpu_cells.clone();
    let dynamics = Dynamics::default();
    let mut cpu = CpuStepper::new(NeighbourSearch::Grid, 0.6);
    for _ in 0..20 {
        cpu.step(&mut cpu_cells, &dynamics);
        for i in 0..cpu_cells.len() {
            if cpu_cells.mobile[i] {
                let m = grid.at(cpu_cells.x[i]);
                cpu_cells.frame[i] = m.frame;
                cpu_cells.size[i] = m.size;
            }
        }
    }
    let mut gpu = GpuStepper::with_field(ctx, &gpu_cells, &dynamics, 4, &grid).unwrap();
    gpu.step(20);
    gpu.download(&mut gpu_cells).unwrap();
    let worst = cpu_cells.x.iter().zip(&gpu_cells.x).map(|(a, b)| a.distance(*b)).fold(0.0, f64::max);
    eprintln!("field-grid re-sampling: max |x_gpu - x_cpu| = {worst:.3e} d after 20 steps");
    assert!(worst <= 1e-3, "{worst:e}");
}

/// The listed step follows the walked one through what population control
/// does to the buffers: crowded cells deleted, new ones appended past the
/// spare room (the buffers grow, the lists are built again), then more
/// steps; the same cells by id end within rounding of each other.
#[test]
fn steps_follow_through_deletion_and_growth() {
    use glam::DVec3;
    use hexpack::packing::gpu::{GpuCell, GpuStepper, Kernels, StepperSetup};
    use hexpack::packing::Dynamics;
    let Some(ctx) = device() else { return };
    let mut cells = test_cells(9, 13, 0.15);
    let n = cells.len();
    // Near-duplicates, for the crowding pass to delete.
    for i in (0..n).step_by(11) {
        let p = cells.x[i] + DVec3::new(0.19, -0.11, 0.07);
        cells.x.push(p);
        cells.v.push(DVec3::ZERO);
        cells.frame.push(cells.frame[i]);
        cells.size.push(cells.size[i]);
        cells.mobile.push(true);
    }
    let dynamics = Dynamics::default();
    let centre = cells.x.iter().copied().sum::<DVec3>() / cells.len() as f64;
    let mut kernels = Some(Kernels::compile(ctx));
    let mut runs = Vec::new();
    for skin in [None, Some(0.2)] {
        let setup = StepperSetup { resort_every: 8, span: 2, skin, ..Default::default() };
        let mut gpu = GpuStepper::create(kernels.take().unwrap(), &cells, &dynamics, &setup).unwrap();
        gpu.step(5);
        let crowded = gpu.crowded(0.6).unwrap();
        let mut deleted: Vec<u32> = crowded.iter().map(|r| r.id).collect();
        deleted.sort_unstable();
        gpu.delete(&crowded.iter().map(|r| r.slot).collect::<Vec<_>>()).unwrap();
        gpu.step(5);
        // New cells on a shell around the block's centre, more than the
        // spare room holds.
        let new: Vec<GpuCell> = (0..64)
            .map(|k| {
                let t = k as f64 * 0.7;
                let p = centre + DVec3::new(t.cos() * (1.5 + 0.02 * k as f64), t.sin() * 1.5, (k as f64 / 64.0 - 0.5) * 3.0);
                GpuCell::new(p, &hexpack::field::Metric { frame: hexpack::field::Frame::IDENTITY, size: 1.0 }, true)
            })
            .collect();
        gpu.append(&new).unwrap();
        gpu.step(40);
        let mut live = gpu.download_live().unwrap();
        live.sort_by_key(|(id, _)| *id);
        eprintln!(
            "skin {skin:?}: {} deleted, {} live, {} sorts, lists {:?}",
            deleted.len(),
            live.len(),
            gpu.sorts,
            gpu.list_stats().unwrap()
        );
        runs.push((deleted, live));
        kernels = Some(gpu.into_kernels());
    }
    let a = &runs[0];
    assert!(a.0.len() > 5, "the crowding pass deleted {} cells", a.0.len());
    for (k, b) in runs.iter().enumerate().skip(1) {
        assert_eq!(a.0, b.0, "the same cells deleted");
        assert_eq!(a.1.len(), b.1.len());
        let mut worst: f64 = 0.0;
        for ((ia, ca), (ib, cb)) in a.1.iter().zip(&b.1) {
            assert_eq!(ia, ib);
            worst = worst.max(ca.position().distance(cb.position()));
        }
        eprintln!("run {k}: max |x_listed - x_walked| = {worst:.3e}");
        assert!(worst <= 1e-5, "run {k} and the walked step differ by {worst:.3e}");
    }
}

/// Re-sorts are stable (wgsl/sort.wgsl: scatter_slots, bucket_order,
/// gather): after the first sort of the uploaded cells (ids in slot order)
/// each bucket's cells are in id order, and the GPU stage's packing of a
/// part comes out the same, bit for bit, on every run.
#[test]
fn stable_sorts_make_gpu_runs_repeat() {
    use hexpack::field::{DirectionSpec, Field, SizeSpec};
    use hexpack::geometry::{shapes, Geometry, GeometryOptions};
    use hexpack::packing::gpu::{GpuStepper, Kernels, StepperSetup};
    use hexpack::packing::{pack, Backend, Dynamics, PackOptions};
    let Some(ctx) = device() else { return };
    let cells = test_cells(14, 5, 0.2);
    let setup = StepperSetup { resort_every: 4, span: 2, ..Default::default() };
    let gpu = GpuStepper::create(Kernels::compile(ctx), &cells, &Dynamics::default(), &setup).unwrap();
    let p = gpu.params();
    let (o, h) = (glam::Vec3::from_array(p.origin), p.h);
    let mut last: Option<(u32, u32)> = None;
    let mut same_bucket = 0;
    for (id, c) in gpu.download_live().unwrap() {
        let t = (glam::Vec3::from_array(c.pos) - o) / h;
        let f = t.floor().as_uvec3().min(glam::UVec3::from_array(p.dims) - 1);
        let bucket = f.x + p.dims[0] * (f.y + p.dims[1] * f.z);
        let near_face = (0..3).any(|k| (t[k] - t[k].round()).abs() < 1e-4);
        if let Some((b, prev)) = last.filter(|&(b, _)| b == bucket && !near_face) {
            assert!(id > prev, "bucket {b}: id {id} after {prev}");
            same_bucket += 1;
        }
        last = Some((bucket, id));
    }
    assert!(same_bucket > cells.len() / 4, "{same_bucket} cells follow one of their bucket");
    drop(gpu);

    let g = Geometry::from_soup(&shapes::MechanicalPart::default().soup(), &GeometryOptions::default()).unwrap();
    let field = Field::from_specs(&g, &DirectionSpec::Boundary, &SizeSpec::Auto { nodes: 900 });
    let opts = PackOptions { backend: Backend::Gpu, ..PackOptions::default() };
    let runs: Vec<_> = (0..2).map(|_| pack(&g, &field, &opts, &mut |_| {}).unwrap()).collect();
    assert!(runs[0].gpu.is_some(), "{:?}", runs[0].warnings);
    assert_eq!(runs[0].cells.len(), runs[1].cells.len());
    assert!(runs[0].cells == runs[1].cells, "two GPU runs packed differently");
    assert_eq!(runs[0].history.len(), runs[1].history.len());
}
