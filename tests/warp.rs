//! hexpack's packing model against independent reference kernels written in
//! NVIDIA Warp (`tests/warp_reference.py`, PyPI warp-lang, Warp's CPU device,
//! all pairs, float64): forces on a fixed configuration and one integration
//! step, for the CPU backend (float64 but for the sub-bubble corner sums,
//! which are float32 lanes: to 1e-6 relative) and the GPU backend (float32
//! on lavapipe in CI, to 1e-5 relative).
//!
//! Needs HEXPACK_PYTHON with warp (ci/test.sh installs it); skipped without
//! it unless HEXPACK_REQUIRE_PYTHON=1.

use glam::DVec3;
use hexpack::field::Frame;
use hexpack::packing::gpu::GpuStepper;
use hexpack::packing::kernel::{CellSet, CpuStepper};
use hexpack::packing::{Dynamics, ForceModel, NeighbourSearch};
use std::io::Write;
use std::process::Command;

mod common;
use common::{device, python};

/// A jittered 7^3 lattice, frames turning across it, sizes 0.8-1.2,
/// random velocities: every term of the model is exercised.
fn cells() -> CellSet {
    let n = 7;
    let mut c = CellSet::jittered_lattice(n, 1.0, 0.2, 11);
    let centre = DVec3::splat((n - 1) as f64 / 2.0);
    let mut s = 99u64;
    let mut rnd = move || {
        s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (s >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    for i in 0..c.len() {
        c.x[i] -= centre;
        let p = c.x[i];
        c.size[i] = 1.0 + 0.2 * p.x / centre.x;
        let a = 0.4 * p.y / centre.y + 0.2 * p.z / centre.z;
        c.frame[i] = Frame::from_uv(DVec3::new(a.cos(), a.sin(), 0.2 * a), DVec3::new(-a.sin(), a.cos(), 0.1));
        if c.mobile[i] {
            c.v[i] = DVec3::new(rnd(), rnd(), rnd()) * 0.3;
        }
    }
    c
}

/// Runs the Warp reference; returns (forces, x', v') per cell.
fn reference(py: &str, c: &CellSet, dy: &Dynamics) -> Vec<[DVec3; 3]> {
    static CALLS: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
    let call = CALLS.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
    let dir = std::env::temp_dir().join(format!("hexpack-warp-{}-{call}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let input = dir.join("cells.txt");
    let output = dir.join("out.txt");
    let mut f = std::fs::File::create(&input).unwrap();
    let model = match dy.model {
        ForceModel::Paper => 0,
        ForceModel::Reciprocal => 1,
        ForceModel::MainOnly => panic!("not in the reference"),
    };
    writeln!(f, "{} {} {} {} {} {model}", dy.k, dy.mass, dy.damping, dy.dt, dy.max_step).unwrap();
    for i in 0..c.len() {
        let (x, fr, v) = (c.x[i], c.frame[i], c.v[i]);
        writeln!(
            f,
            "{:e} {:e} {:e} {:e} {:e} {:e} {:e} {:e} {:e} {:e} {:e} {:e} {:e} {} {:e} {:e} {:e}",
            x.x,
            x.y,
            x.z,
            c.size[i],
            fr.u.x,
            fr.u.y,
            fr.u.z,
            fr.v.x,
            fr.v.y,
            fr.v.z,
            fr.w.x,
            fr.w.y,
            fr.w.z,
            c.mobile[i] as u8,
            v.x,
            v.y,
            v.z
        )
        .unwrap();
    }
    drop(f);
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/warp_reference.py");
    let res = Command::new(py).arg(script).arg(&input).arg(&output).output().unwrap();
    assert!(res.status.success(), "{}", String::from_utf8_lossy(&res.stderr));
    let text = std::fs::read_to_string(&output).unwrap();
    let rows: Vec<[DVec3; 3]> = text
        .lines()
        .map(|l| {
            let v: Vec<f64> = l.split_whitespace().map(|t| t.parse().unwrap()).collect();
            [DVec3::new(v[0], v[1], v[2]), DVec3::new(v[3], v[4], v[5]), DVec3::new(v[6], v[7], v[8])]
        })
        .collect();
    std::fs::remove_dir_all(&dir).unwrap();
    assert_eq!(rows.len(), c.len());
    rows
}

fn worst(a: &[DVec3], b: impl Iterator<Item = DVec3>) -> f64 {
    a.iter().zip(b).map(|(p, q)| (*p - q).length()).fold(0.0, f64::max)
}

#[test]
fn cpu_backend_matches_the_warp_reference() {
    let Some(py) = python() else { return };
    let c = cells();
    for model in [ForceModel::Reciprocal, ForceModel::Paper] {
        let dy = Dynamics { model, ..Dynamics::default() };
        let r = reference(&py, &c, &dy);
        let f = CpuStepper::new(NeighbourSearch::Grid, 0.6).forces(&c, model);
        let scale = r.iter().map(|x| x[0].length()).fold(0.0, f64::max);
        let ef = worst(&f, r.iter().map(|x| x[0]));
        let mut stepped = c.clone();
        CpuStepper::new(NeighbourSearch::Grid, 0.6).step(&mut stepped, &dy);
        let ex = worst(&stepped.x, r.iter().map(|x| x[1]));
        let ev = worst(&stepped.v, r.iter().map(|x| x[2]));
        eprintln!("{model:?}: max |F| {scale:.3}; CPU - Warp: force {ef:.2e}, position {ex:.2e}, velocity {ev:.2e}");
        assert!(scale > 0.5);
        // The corner sums' f32 rounding (about 1e-7 of a push) bounds the
        // agreement; a model difference shows at 1e-3 and above.
        assert!(ef <= 1e-6 * scale && ex <= 1e-7 && ev <= 1e-6, "{model:?}: {ef:e} {ex:e} {ev:e}");
    }
}

#[test]
fn gpu_backend_matches_the_warp_reference() {
    let Some(py) = python() else { return };
    let Some(ctx) = device() else { return };
    let c = cells();
    let dy = Dynamics::default();
    let r = reference(&py, &c, &dy);
    let mut g = GpuStepper::new(ctx, &c, &dy, 4).unwrap();
    let f = g.forces().unwrap();
    let scale = r.iter().map(|x| x[0].length()).fold(0.0, f64::max);
    let ef = worst(&f, r.iter().map(|x| x[0]));
    g.step(1);
    let mut stepped = c.clone();
    g.download(&mut stepped).unwrap();
    let ex = worst(&stepped.x, r.iter().map(|x| x[1]));
    eprintln!("GPU - Warp: force {ef:.2e} (max |F| {scale:.3}), position after one step {ex:.2e} d");
    assert!(ef <= 1e-5 * scale, "{ef:e}");
    assert!(ex <= 1e-5, "{ex:e}");
}
