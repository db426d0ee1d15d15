// Shared: which cell a thread of the listed kernels (lists.wgsl build,
// bubbles.wgsl step_listed, pairs.wgsl) takes. The buffer stays in bucket
// order (rows of buckets, x fastest: a row of the neighbourhood walk is
// one slot range), so 64 consecutive slots are a line of cells about 64 d
// long, and the cells a workgroup's lists name, and which it must read,
// fill a box about that long and 5 d across. With flags bit 3 the threads
// take the cells tile by tile instead (tiles of prm.tile^3 buckets, about
// a workgroup's cells; `order` from sort.wgsl's order_fill at each
// re-sort): the same lists' union is a box about 8 d a side, half the
// cells to read. Thread t's list is row t of the list buffer; slot
// numbers (the lists' entries, cell data) are unchanged.
// The kernel file declares `prm: PackParams`.

@group(0) @binding(15) var<storage, read> order: array<u32>;

fn thread_slot(t: u32) -> u32 {
    if ((prm.flags & 8u) != 0u) {
        return order[t];
    }
    return t;
}
