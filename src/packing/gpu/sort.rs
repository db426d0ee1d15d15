//! The re-sort of the resident cells into bucket order (wgsl/sort.wgsl,
//! scan.wgsl): bucket keys and counts, an exclusive scan of the counts
//! into bucket starts, then the stable scatter (each cell's old slot into
//! its bucket, each bucket's old slots sorted, the cells gathered), so a
//! bucket keeps its cells' previous order and a GPU run repeats bit for
//! bit. Deleted cells go to a sentinel bucket past the grid: sorted last,
//! out of the live count.

use super::kernels::{self, Kernels, Res};
use super::layout::ScanInfo;
use super::stepper::{GpuStepper, Sides};
use crate::gpu::dispatch::{groups, workgroup_grid, MAX_GROUPS};
use crate::gpu::resources::{storage, uniform};
use crate::gpu::GpuError;
use wgpu::util::DeviceExt;

/// Values per scan block (wgsl/scan.wgsl).
const SCAN_BLOCK: u32 = 1024;

/// One level of the scan: its block sums and bind groups.
struct ScanLevel {
    blocks: u32,
    _sums: wgpu::Buffer,
    bind_scan: wgpu::BindGroup,
    bind_add: Option<wgpu::BindGroup>,
}

/// The exclusive prefix scan of a u32 buffer in place (wgsl/scan.wgsl):
/// a level over the data, then one over each level's block sums until one
/// block is left; the block sums are added back level by level.
pub struct Scan {
    levels: Vec<ScanLevel>,
    /// Bytes of the block sums.
    pub bytes: u64,
}

impl Scan {
    /// The levels for the first `len` values of `data`.
    pub fn new(k: &Kernels, data: &wgpu::Buffer, len: u32) -> Self {
        let d = &k.ctx.device;
        let mut levels: Vec<ScanLevel> = Vec::new();
        let mut len = len;
        let mut bytes = 0;
        loop {
            let blocks = len.div_ceil(SCAN_BLOCK);
            let sums = storage(d, "scan-sums", blocks as u64 * 4);
            bytes += blocks as u64 * 4;
            let info = uniform(d, "scan-info", &ScanInfo { len, pad: [0; 3] });
            let data = levels.last().map(|l| &l._sums).unwrap_or(data);
            let resolve = |r: Res| match r {
                Res::ScanInfo => &info,
                Res::ScanData => data,
                Res::ScanSums => &sums,
                other => unreachable!("the scan binds no {other:?}"),
            };
            let bind_scan = k.bind(&kernels::SCAN_BLOCKS, resolve);
            let bind_add = (blocks > 1).then(|| k.bind(&kernels::ADD_BLOCK_SUMS, resolve));
            levels.push(ScanLevel { blocks, _sums: sums, bind_scan, bind_add });
            if blocks <= 1 {
                break;
            }
            len = blocks;
        }
        Self { levels, bytes }
    }

    /// Records the scan in a pass, at most `row` workgroups a dispatch row
    /// (MAX_GROUPS but in tests).
    pub fn encode(&self, p: &mut wgpu::ComputePass, k: &Kernels, row: u32) {
        p.set_pipeline(k.pipe(&kernels::SCAN_BLOCKS));
        for l in &self.levels {
            p.set_bind_group(0, &l.bind_scan, &[]);
            let (x, y) = workgroup_grid(l.blocks, row);
            p.dispatch_workgroups(x, y, 1);
        }
        p.set_pipeline(k.pipe(&kernels::ADD_BLOCK_SUMS));
        for l in self.levels.iter().rev() {
            if let Some(b) = &l.bind_add {
                p.set_bind_group(0, b, &[]);
                let (x, y) = workgroup_grid(l.blocks, row);
                p.dispatch_workgroups(x, y, 1);
            }
        }
    }
}

impl Kernels {
    /// The exclusive prefix scan the re-sort runs over the bucket counts,
    /// of `values`, dispatched in rows of at most `row` workgroups (the
    /// re-sort's limit is 65535 a dimension; a smaller one tests the 2-D
    /// numbering on small inputs).
    pub fn exclusive_scan(&self, values: &[u32], row: u32) -> Result<Vec<u32>, GpuError> {
        let d = &self.ctx.device;
        let data = d.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("scan-data"),
            contents: if values.is_empty() { &[0u8; 4] } else { bytemuck::cast_slice(values) },
            usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC,
        });
        let scan = Scan::new(self, &data, values.len() as u32);
        let mut enc = d.create_command_encoder(&Default::default());
        {
            let mut p = enc.begin_compute_pass(&Default::default());
            scan.encode(&mut p, self, row.max(1));
        }
        self.ctx.queue.submit([enc.finish()]);
        let out = self.ctx.read_buffer(&data, values.len() as u64 * 4)?;
        Ok(bytemuck::pod_collect_to_vec::<u8, u32>(&out))
    }
}

impl GpuStepper {
    /// Records `times` re-sorts in one submission (the bench times the
    /// sort apart from the step this way).
    pub fn resort(&mut self, times: u32) {
        let mut enc = self.k.ctx.device.create_command_encoder(&Default::default());
        for _ in 0..times {
            self.encode_sort(&mut enc);
        }
        self.k.ctx.queue.submit([enc.finish()]);
    }

    /// Records and submits a re-sort.
    pub(super) fn sort_now(&mut self) {
        let mut enc = self.k.ctx.device.create_command_encoder(&Default::default());
        self.encode_sort(&mut enc);
        self.k.ctx.queue.submit([enc.finish()]);
    }

    /// Records a re-sort: keys and counts, scan, the stable scatter into
    /// the other buffers (which become current), then the lists'
    /// invalidation (their slots moved).
    pub(super) fn encode_sort(&mut self, enc: &mut wgpu::CommandEncoder) {
        let sides = Sides { cells: self.cur, ids: self.id_cur };
        let n = self.params.n;
        let slots = self.params.buckets as u64 + 2;
        let r = &self.res;
        let k = &self.k;
        let bind = |kernel: &kernels::Kernel| k.bind(kernel, |x| r.buffer(x, sides));
        enc.clear_buffer(&r.counts, 0, None);
        let (x, y) = groups(n);
        {
            let mut p = enc.begin_compute_pass(&Default::default());
            p.set_pipeline(k.pipe(&kernels::CELL_KEYS));
            p.set_bind_group(0, &bind(&kernels::CELL_KEYS), &[]);
            p.dispatch_workgroups(x, y, 1);
        }
        enc.copy_buffer_to_buffer(&r.counts, 0, &r.starts, 0, slots * 4);
        {
            let mut p = enc.begin_compute_pass(&Default::default());
            self.scan.encode(&mut p, k, MAX_GROUPS);
        }
        enc.clear_buffer(&r.counts, 0, None);
        {
            let mut p = enc.begin_compute_pass(&Default::default());
            p.set_pipeline(k.pipe(&kernels::SCATTER_SLOTS));
            p.set_bind_group(0, &bind(&kernels::SCATTER_SLOTS), &[]);
            p.dispatch_workgroups(x, y, 1);
            p.set_pipeline(k.pipe(&kernels::BUCKET_ORDER));
            p.set_bind_group(0, &bind(&kernels::BUCKET_ORDER), &[]);
            let (kx, ky) = groups(self.params.buckets);
            p.dispatch_workgroups(kx, ky, 1);
            p.set_pipeline(k.pipe(&kernels::GATHER));
            p.set_bind_group(0, &bind(&kernels::GATHER), &[]);
            p.dispatch_workgroups(x, y, 1);
        }
        self.encode_invalidate(enc);
        self.cur = 1 - self.cur;
        self.id_cur = 1 - self.id_cur;
        self.since_sort = 0;
        self.sorts += 1;
    }
}
