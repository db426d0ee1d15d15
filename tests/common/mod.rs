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
