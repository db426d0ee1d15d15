// Shared: the neighbourhood walk over the sorted cell buffer. The kernel
// file declares `prm: PackParams` and `starts: array<u32>` (bucket starts
// from scan.wgsl). A point's neighbourhood is the (2 span + 1)^2 rows of
// (2 span + 1) buckets around its bucket; the buckets of a row are
// contiguous in the sorted buffer, so each row is one slot range.

// Rows of the neighbourhood, numbered 0 .. neighbourhood_rows().
fn neighbourhood_rows() -> u32 {
    let w = 2u * prm.span + 1u;
    return w * w;
}

// Slots [x, y) of row `r` around bucket `c` (empty outside the grid).
fn row_slots(c: vec3<i32>, r: u32) -> vec2<u32> {
    let span = i32(prm.span);
    let w = 2u * prm.span + 1u;
    let dims = vec3<i32>(prm.dims);
    let y = c.y + i32(r % w) - span;
    let z = c.z + i32(r / w) - span;
    if (y < 0 || y >= dims.y || z < 0 || z >= dims.z) {
        return vec2<u32>(0u);
    }
    let row = u32(dims.x) * (u32(y) + u32(dims.y) * u32(z));
    return vec2<u32>(starts[row + u32(max(c.x - span, 0))], starts[row + u32(min(c.x + span, dims.x - 1)) + 1u]);
}
