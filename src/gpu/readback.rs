//! Copies of a small device buffer taken at the end of submissions and
//! mapped without waiting: the host reads an earlier submission's copy
//! while the device runs the later ones, instead of draining the queue for
//! every read (the drift-checked re-sort's check, `GpuStepper::step`).

use super::GpuError;
use std::sync::mpsc;

/// A ring of staging buffers, each holding the copy one submission took,
/// tagged with what the caller needs to know about when it was taken.
pub(crate) struct Snapshots<T> {
    slots: Vec<Slot<T>>,
    bytes: u64,
    /// The slot the next copy goes to (the oldest).
    next: usize,
}

struct Slot<T> {
    buf: wgpu::Buffer,
    /// The submission that holds the copy, and the map's outcome.
    pending: Option<Pending>,
    tag: Option<T>,
    /// The copy's bytes, once read.
    data: Option<Vec<u8>>,
}

struct Pending {
    submission: wgpu::SubmissionIndex,
    mapped: mpsc::Receiver<Result<(), wgpu::BufferAsyncError>>,
}

impl<T: Copy> Snapshots<T> {
    /// `count` staging buffers of `bytes` each.
    pub fn new(d: &wgpu::Device, count: usize, bytes: u64) -> Self {
        let bytes = bytes.next_multiple_of(4).max(4);
        let slots = (0..count.max(1))
            .map(|_| Slot {
                buf: d.create_buffer(&wgpu::BufferDescriptor {
                    label: Some("snapshot"),
                    size: bytes,
                    usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
                    mapped_at_creation: false,
                }),
                pending: None,
                tag: None,
                data: None,
            })
            .collect();
        Self { slots, bytes, next: 0 }
    }

    /// Records a copy of `src`'s first bytes into the oldest slot (waiting
    /// for that slot's earlier submission and unmapping it first, where it
    /// is still out); returns the slot for [`Self::submitted`].
    pub fn record(&mut self, d: &wgpu::Device, enc: &mut wgpu::CommandEncoder, src: &wgpu::Buffer) -> usize {
        let i = self.next;
        self.release(d, i);
        enc.copy_buffer_to_buffer(src, 0, &self.slots[i].buf, 0, self.bytes);
        i
    }

    /// Marks slot `slot` as taken by `submission` (call after the submit
    /// that holds [`Self::record`]'s copy) and asks for its mapping.
    pub fn submitted(&mut self, slot: usize, submission: wgpu::SubmissionIndex, tag: T) {
        let (tx, rx) = mpsc::channel();
        let s = &mut self.slots[slot];
        s.buf.map_async(wgpu::MapMode::Read, .., move |r| {
            let _ = tx.send(r);
        });
        s.pending = Some(Pending { submission, mapped: rx });
        s.tag = Some(tag);
        s.data = None;
        self.next = (slot + 1) % self.slots.len();
    }

    /// The slots holding copies, oldest first, with their tags.
    pub fn taken(&self) -> Vec<(usize, T)> {
        let n = self.slots.len();
        (0..n).map(|k| (self.next + k) % n).filter_map(|i| self.slots[i].tag.map(|t| (i, t))).collect()
    }

    /// The copy in slot `slot`, waiting for its submission alone (later
    /// ones keep running). An error where the map failed or the device
    /// reported one.
    pub fn read(&mut self, d: &wgpu::Device, slot: usize) -> Result<&[u8], GpuError> {
        let s = &mut self.slots[slot];
        if s.data.is_none() {
            let p = s.pending.take().ok_or_else(|| GpuError::Execution("snapshot slot holds no copy".into()))?;
            d.poll(wgpu::PollType::Wait { submission_index: Some(p.submission), timeout: None })
                .map_err(|e| GpuError::Execution(e.to_string()))?;
            let outcome = p
                .mapped
                .recv()
                .map_err(|e| GpuError::Execution(e.to_string()))
                .and_then(|r| r.map_err(|e| GpuError::Execution(e.to_string())));
            if let Err(e) = outcome {
                s.tag = None;
                return Err(e);
            }
            let bytes = s.buf.get_mapped_range(..).map_err(|e| GpuError::Execution(e.to_string()))?.to_vec();
            s.buf.unmap();
            s.data = Some(bytes);
        }
        Ok(s.data.as_deref().unwrap_or_default())
    }

    /// Makes slot `i` free for a copy: its map (if out) finished and
    /// undone.
    fn release(&mut self, d: &wgpu::Device, i: usize) {
        let s = &mut self.slots[i];
        if let Some(p) = s.pending.take() {
            // The outcome does not matter: the slot is overwritten.
            let _ = d.poll(wgpu::PollType::Wait { submission_index: Some(p.submission), timeout: None });
            if let Ok(Ok(())) = p.mapped.recv() {
                s.buf.unmap();
            }
        }
        s.tag = None;
        s.data = None;
    }
}
