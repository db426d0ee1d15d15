//! GPU access through wgpu (Vulkan), for any stage that runs kernels:
//! device creation with the adapter's own limits ([`GpuContext`]), errors
//! ([`GpuError`]), read-back, buffer and pipeline helpers
//! ([`resources`]), dispatch shapes ([`dispatch`]) and a smoke kernel
//! proving the compute path end to end. Nothing here knows a pipeline
//! stage: each stage keeps its kernels (the packing's are in
//! `packing::gpu`). Absence of an adapter is an ordinary error
//! ([`GpuError::NoAdapter`]), so callers can fall back to the CPU path
//! with a message.

pub mod dispatch;
pub mod resources;

use std::borrow::Cow;
use wgpu::util::DeviceExt;

pub use dispatch::WORKGROUP_SIZE;

/// The smoke kernel's source: out = 2 in + 1 (wgsl/smoke.wgsl).
pub const SMOKE_WGSL: &str = include_str!("../../wgsl/smoke.wgsl");

/// Why the GPU path is unavailable or failed.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum GpuError {
    #[error("no GPU adapter found ({0})")]
    NoAdapter(String),
    #[error("could not create a device on {adapter}: {message}")]
    Device { adapter: String, message: String },
    #[error("GPU execution failed: {0}")]
    Execution(String),
}

/// Which adapters are acceptable.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum AdapterChoice {
    /// Any adapter, software ones (lavapipe) included.
    Any,
    /// Only a hardware GPU (discrete or integrated).
    HardwareOnly,
}

/// A device and queue with what we know about the adapter.
pub struct GpuContext {
    pub device: wgpu::Device,
    pub queue: wgpu::Queue,
    pub info: wgpu::AdapterInfo,
    pub limits: wgpu::Limits,
    /// Everything the adapter offers (for `gpu-info`; the device is
    /// created with no optional feature).
    pub adapter_features: wgpu::Features,
    /// The first uncaptured device error or the device-lost reason, if any
    /// (wgpu would panic on an uncaptured error; we record it and report
    /// it from [`GpuContext::check`] so callers can fall back).
    failure: std::sync::Arc<std::sync::Mutex<Option<String>>>,
}

impl GpuContext {
    /// Opens the best Vulkan adapter acceptable under `choice`, requesting
    /// the adapter's own limits (wgpu's defaults cap storage bindings at
    /// 128 MiB, too little for large cell counts).
    pub fn new(choice: AdapterChoice) -> Result<Self, GpuError> {
        let instance = wgpu::Instance::new(wgpu::InstanceDescriptor {
            backends: wgpu::Backends::VULKAN,
            ..wgpu::InstanceDescriptor::new_without_display_handle()
        });
        let adapters = pollster::block_on(instance.enumerate_adapters(wgpu::Backends::VULKAN));
        let rank = |a: &wgpu::Adapter| match a.get_info().device_type {
            wgpu::DeviceType::DiscreteGpu => 0,
            wgpu::DeviceType::IntegratedGpu => 1,
            wgpu::DeviceType::VirtualGpu => 2,
            wgpu::DeviceType::Cpu => 3,
            wgpu::DeviceType::Other => 4,
        };
        let names: Vec<String> = adapters.iter().map(|a| a.get_info().name).collect();
        let adapter =
            adapters.into_iter().filter(|a| choice == AdapterChoice::Any || rank(a) <= 1).min_by_key(|a| rank(a)).ok_or_else(|| {
                GpuError::NoAdapter(if names.is_empty() {
                    "no Vulkan driver; install mesa-vulkan-drivers for the software adapter".into()
                } else {
                    format!("only software adapters: {}", names.join(", "))
                })
            })?;
        let info = adapter.get_info();
        let limits = adapter.limits();
        let adapter_features = adapter.features();
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("hexpack"),
            required_features: wgpu::Features::empty(),
            required_limits: limits.clone(),
            ..Default::default()
        }))
        .map_err(|e| GpuError::Device { adapter: info.name.clone(), message: e.to_string() })?;
        let failure = std::sync::Arc::new(std::sync::Mutex::new(None::<String>));
        let record = failure.clone();
        device.on_uncaptured_error(std::sync::Arc::new(move |e: wgpu::Error| {
            if let Ok(mut f) = record.lock() {
                f.get_or_insert_with(|| e.to_string());
            }
        }));
        let record = failure.clone();
        device.set_device_lost_callback(move |reason, message| {
            if let Ok(mut f) = record.lock() {
                f.get_or_insert_with(|| format!("device lost ({reason:?}): {message}"));
            }
        });
        Ok(Self { device, queue, info, limits, adapter_features, failure })
    }

    /// An error if the device reported one (out of memory, validation,
    /// device lost) since it was opened.
    pub fn check(&self) -> Result<(), GpuError> {
        match self.failure.lock().ok().and_then(|f| f.clone()) {
            Some(m) => Err(GpuError::Execution(m)),
            None => Ok(()),
        }
    }

    /// Waits for the work submitted so far; an error if the device failed.
    pub fn finish(&self) -> Result<(), GpuError> {
        self.device.poll(wgpu::PollType::wait_indefinitely()).map(|_| ()).map_err(|e| GpuError::Execution(e.to_string()))?;
        self.check()
    }

    /// The most bytes one storage binding (and one buffer) may hold.
    pub fn max_binding(&self) -> u64 {
        self.limits.max_storage_buffer_binding_size.min(self.limits.max_buffer_size)
    }

    /// One line naming the adapter, for logs.
    pub fn describe(&self) -> String {
        format!("{} ({:?}, {:?}, driver {})", self.info.name, self.info.device_type, self.info.backend, self.info.driver_info)
    }

    /// Runs the smoke kernel: returns `2 x + 1` for each input.
    pub fn smoke(&self, input: &[f32]) -> Result<Vec<f32>, GpuError> {
        if input.is_empty() {
            return Ok(Vec::new());
        }
        let d = &self.device;
        let module = d.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("smoke"),
            source: wgpu::ShaderSource::Wgsl(Cow::Borrowed(SMOKE_WGSL)),
        });
        let pipeline = d.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
            label: Some("smoke"),
            layout: None,
            module: &module,
            entry_point: Some("main"),
            compilation_options: Default::default(),
            cache: None,
        });
        let bytes = (input.len() * 4) as u64;
        let src = d.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("smoke-in"),
            contents: bytemuck::cast_slice(input),
            usage: wgpu::BufferUsages::STORAGE,
        });
        let dst = d.create_buffer(&wgpu::BufferDescriptor {
            label: Some("smoke-out"),
            size: bytes,
            usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC,
            mapped_at_creation: false,
        });
        let bind = d.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("smoke"),
            layout: &pipeline.get_bind_group_layout(0),
            entries: &[
                wgpu::BindGroupEntry { binding: 0, resource: src.as_entire_binding() },
                wgpu::BindGroupEntry { binding: 1, resource: dst.as_entire_binding() },
            ],
        });
        let mut enc = d.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("smoke") });
        {
            let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor { label: Some("smoke"), timestamp_writes: None });
            pass.set_pipeline(&pipeline);
            pass.set_bind_group(0, &bind, &[]);
            pass.dispatch_workgroups((input.len() as u32).div_ceil(WORKGROUP_SIZE), 1, 1);
        }
        self.queue.submit([enc.finish()]);
        let out = self.read_buffer(&dst, bytes)?;
        Ok(bytemuck::pod_collect_to_vec::<u8, f32>(&out))
    }

    /// The first `bytes` of `buf` (a COPY_SRC buffer) once the work
    /// submitted so far has run.
    pub fn read_buffer(&self, buf: &wgpu::Buffer, bytes: u64) -> Result<Vec<u8>, GpuError> {
        let d = &self.device;
        let bytes = bytes.next_multiple_of(4);
        let staging = d.create_buffer(&wgpu::BufferDescriptor {
            label: Some("readback"),
            size: bytes.max(16),
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let mut enc = d.create_command_encoder(&Default::default());
        if bytes > 0 {
            enc.copy_buffer_to_buffer(buf, 0, &staging, 0, bytes);
        }
        self.queue.submit([enc.finish()]);
        let (tx, rx) = std::sync::mpsc::channel();
        staging.map_async(wgpu::MapMode::Read, .., move |r| {
            let _ = tx.send(r);
        });
        d.poll(wgpu::PollType::wait_indefinitely()).map_err(|e| GpuError::Execution(e.to_string()))?;
        rx.recv().map_err(|e| GpuError::Execution(e.to_string()))?.map_err(|e| GpuError::Execution(e.to_string()))?;
        self.check()?;
        let view = staging.get_mapped_range(..).map_err(|e| GpuError::Execution(e.to_string()))?;
        let out = view[..bytes as usize].to_vec();
        drop(view);
        staging.unmap();
        Ok(out)
    }
}
