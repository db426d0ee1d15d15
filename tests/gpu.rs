//! The GPU path in CI: a wgpu device on lavapipe (software Vulkan) runs the
//! smoke kernel, and every WGSL file validates with naga, with host structs
//! matching naga's layout.
//!
//! Without a Vulkan adapter the device test is skipped with a message, unless
//! HEXPACK_REQUIRE_GPU=1 (set by ci/test.sh), where it fails.

use hexpack::field::GridNode;
use hexpack::gpu::{shaders, AdapterChoice, GpuContext};

#[test]
fn smoke_kernel_runs_on_a_vulkan_adapter() {
    let ctx = match GpuContext::new(AdapterChoice::Any) {
        Ok(c) => c,
        Err(e) => {
            if std::env::var("HEXPACK_REQUIRE_GPU").as_deref() == Ok("1") {
                panic!("HEXPACK_REQUIRE_GPU=1 but no device: {e}");
            }
            eprintln!("skipping: {e}");
            return;
        }
    };
    eprintln!("adapter: {}", ctx.describe());
    let input: Vec<f32> = (0..1000).map(|i| i as f32 * 0.5).collect();
    let out = ctx.smoke(&input).unwrap();
    assert_eq!(out.len(), input.len());
    for (x, y) in input.iter().zip(&out) {
        assert_eq!(*y, 2.0 * x + 1.0);
    }
}

fn parse(src: &str, name: &str) -> naga::Module {
    naga::front::wgsl::parse_str(src).unwrap_or_else(|e| panic!("{name}: {}", e.emit_to_string(src)))
}

#[test]
fn every_shader_validates() {
    for (name, src) in shaders::ALL {
        let module = parse(src, name);
        naga::valid::Validator::new(naga::valid::ValidationFlags::all(), naga::valid::Capabilities::all())
            .validate(&module)
            .unwrap_or_else(|e| panic!("{name}: {}", e.emit_to_string(src)));
    }
}

#[test]
fn grid_node_layout_matches_wgsl() {
    let module = parse(shaders::FIELD_GRID, "field_grid.wgsl");
    let mut layouter = naga::proc::Layouter::default();
    layouter.update(module.to_ctx()).unwrap();
    let (handle, ty) = module
        .types
        .iter()
        .find(|(_, t)| t.name.as_deref() == Some("GridNode"))
        .expect("GridNode in field_grid.wgsl");
    let naga::TypeInner::Struct { members, span } = &ty.inner else {
        panic!("GridNode is not a struct")
    };
    assert_eq!(*span as usize, std::mem::size_of::<GridNode>());
    assert_eq!(layouter[handle].size as usize, std::mem::size_of::<GridNode>());
    let offsets: Vec<u32> = members.iter().map(|m| m.offset).collect();
    assert_eq!(offsets, [std::mem::offset_of!(GridNode, u) as u32, std::mem::offset_of!(GridNode, v) as u32]);
}
