//! Helpers shared by the integration tests.

#![allow(dead_code)]

/// The Python with the independent readers and the Warp reference
/// (HEXPACK_PYTHON; ci/test.sh makes one in .venv), or None (the test
/// skips) unless HEXPACK_REQUIRE_PYTHON=1, where its absence fails.
pub fn python() -> Option<String> {
    match std::env::var("HEXPACK_PYTHON") {
        Ok(p) if !p.is_empty() => Some(p),
        _ => {
            if std::env::var("HEXPACK_REQUIRE_PYTHON").as_deref() == Ok("1") {
                panic!("HEXPACK_REQUIRE_PYTHON=1 but HEXPACK_PYTHON is not set");
            }
            eprintln!("skipping: HEXPACK_PYTHON not set");
            None
        }
    }
}

/// A Vulkan device (lavapipe in CI), or None (the test skips) unless
/// HEXPACK_REQUIRE_GPU=1, where its absence fails.
pub fn device() -> Option<hexpack::gpu::GpuContext> {
    match hexpack::gpu::GpuContext::new(hexpack::gpu::AdapterChoice::Any) {
        Ok(c) => Some(c),
        Err(e) => {
            if std::env::var("HEXPACK_REQUIRE_GPU").as_deref() == Ok("1") {
                panic!("HEXPACK_REQUIRE_GPU=1 but no device: {e}");
            }
            eprintln!("skipping: {e}");
            None
        }
    }
}

/// A jittered lattice with turned frames and graded sizes (sizes 0.8 to
/// 1.2 d across the block), centred on the origin: the cases where the
/// sub-bubble terms and the grid's reach matter. The frames turn up to
/// `turn` rad about z and about x across the block: 0.15 to 0.3 is a
/// smooth field the cells settle in (at 0.3 two runs of 100 iterations
/// already part by 1e-4 d: the packing amplifies rounding); 2.8 gives
/// frames of every orientation (every case of the kernels'
/// frame-to-quaternion conversion), too rough a field for trajectories to
/// stay close (the packing is chaotic there).
pub fn test_cells(n: usize, seed: u64, turn: f64) -> hexpack::packing::kernel::CellSet {
    use glam::DVec3;
    use hexpack::field::Frame;
    let mut c = hexpack::packing::kernel::CellSet::jittered_lattice(n, 1.0, 0.15, seed);
    let centre = DVec3::splat((n - 1) as f64 / 2.0);
    for i in 0..c.len() {
        c.x[i] -= centre;
        let p = c.x[i];
        c.size[i] = 1.0 + 0.2 * (p.x / centre.x);
        let q = glam::DQuat::from_rotation_z(turn * p.y / centre.y) * glam::DQuat::from_rotation_x(turn * p.z / centre.z);
        c.frame[i] = Frame::from_uv(q * DVec3::X, q * DVec3::Y);
    }
    c
}
