//! Buffers, shader modules, pipelines and bind groups, the way every GPU
//! stage makes them: storage buffers usable as copy source and target,
//! modules compiled with wgpu's bounds checks only, and bind groups built
//! from a kernel's declared binding table ([`Binding`]) rather than from
//! hand-numbered lists at each call.

use std::borrow::Cow;
use wgpu::util::DeviceExt;

/// One binding of a kernel's bind group: its slot, the WGSL variable's
/// name (tests check both against the shader through naga) and what the
/// host binds there, a stage's own resource tag `R`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Binding<R> {
    pub slot: u32,
    pub name: &'static str,
    pub res: R,
}

/// A compute kernel: its entry point and the bindings of its group 0.
#[derive(Clone, Copy, Debug)]
pub struct KernelDef<M: 'static, R: 'static> {
    /// The module (a stage's tag) that holds the entry point.
    pub module: M,
    pub entry: &'static str,
    pub bindings: &'static [Binding<R>],
}

/// A bind group of `group` of `pipe` with each binding of `table` bound
/// to the buffer `resolve` gives for its resource.
pub fn bind_table<'a, R: Copy>(
    d: &wgpu::Device,
    pipe: &wgpu::ComputePipeline,
    group: u32,
    table: &[Binding<R>],
    resolve: impl Fn(R) -> &'a wgpu::Buffer,
) -> wgpu::BindGroup {
    let entries: Vec<wgpu::BindGroupEntry> =
        table.iter().map(|b| wgpu::BindGroupEntry { binding: b.slot, resource: resolve(b.res).as_entire_binding() }).collect();
    d.create_bind_group(&wgpu::BindGroupDescriptor { label: None, layout: &pipe.get_bind_group_layout(group), entries: &entries })
}

/// A storage buffer of at least `size` bytes (16 at least, a multiple of
/// 4), usable as copy source and target.
pub fn storage(d: &wgpu::Device, label: &str, size: u64) -> wgpu::Buffer {
    d.create_buffer(&wgpu::BufferDescriptor {
        label: Some(label),
        size: size.max(16).next_multiple_of(4),
        usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    })
}

/// A uniform buffer holding `value` (rewritable).
pub fn uniform<T: bytemuck::Pod>(d: &wgpu::Device, label: &str, value: &T) -> wgpu::Buffer {
    d.create_buffer_init(&wgpu::util::BufferInitDescriptor {
        label: Some(label),
        contents: bytemuck::bytes_of(value),
        usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
    })
}

/// A read-only storage buffer holding `bytes`.
pub fn storage_init(d: &wgpu::Device, label: &str, bytes: &[u8]) -> wgpu::Buffer {
    d.create_buffer_init(&wgpu::util::BufferInitDescriptor { label: Some(label), contents: bytes, usage: wgpu::BufferUsages::STORAGE })
}

/// A shader module from WGSL, compiled with wgpu's buffer bounds checks
/// but without its loop and integer-division guards: every kernel's loops
/// count over finite ranges (bucket slots, rows, corners, scan levels)
/// and every integer divisor is a nonzero row width or bucket count, so
/// those guards change no result and only cost time (benches/RESULTS.md).
pub fn module(d: &wgpu::Device, name: &str, src: String) -> wgpu::ShaderModule {
    let desc = wgpu::ShaderModuleDescriptor { label: Some(name), source: wgpu::ShaderSource::Wgsl(Cow::Owned(src)) };
    let runtime = wgpu::ShaderRuntimeChecks { force_loop_bounding: false, int_div_checks: false, ..wgpu::ShaderRuntimeChecks::checked() };
    // SAFETY: the guards left out protect against nothing the kernels do
    // (finite loops, nonzero divisors; see above); bounds checks stay.
    unsafe { d.create_shader_module_trusted(desc, runtime) }
}

/// The compute pipeline of entry point `entry` of `m`, its layout derived
/// from the shader.
pub fn pipeline(d: &wgpu::Device, m: &wgpu::ShaderModule, entry: &str) -> wgpu::ComputePipeline {
    d.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
        label: Some(entry),
        layout: None,
        module: m,
        entry_point: Some(entry),
        compilation_options: Default::default(),
        cache: None,
    })
}
