// Shared: the neighbourhood walk over the sorted cell buffer. The kernel
// file declares `prm: PackParams` and `starts: array<u32>` (bucket starts
// from scan.wgsl). A point's neighbourhood is the (2 span + 1)^2 rows of
// (2 span + 1) buckets around its bucket; the buckets of a row are
// consecutive in the sorted buffer (x fastest), so each row is one slot
// range. (A blocked numbering, compact clumps of buckets for a wave, split
// rows into pieces and ran slower: benches/RESULTS.md.)

// Rows of the neighbourhood, numbered 0 .. neighbourhood_rows().
fn neighbourhood_rows() -> u32 {
    let w = 2u * prm.span + 1u;
    return w * w;
}

// Slots of the buckets x0 ..= x1 of row (y, z).
fn run_slots(y: u32, z: u32, x0: u32, x1: u32) -> vec2<u32> {
    let row = prm.dims.x * (y + prm.dims.y * z);
    return vec2<u32>(starts[row + x0], starts[row + x1 + 1u]);
}

// Row `r` of the neighbourhood of bucket `c`: its (y, z), or (-1, -1)
// where it lies outside the grid.
fn row_yz(c: vec3<i32>, r: u32) -> vec2<i32> {
    let span = i32(prm.span);
    let w = 2u * prm.span + 1u;
    let y = c.y + i32(r % w) - span;
    let z = c.z + i32(r / w) - span;
    if (y < 0 || y >= i32(prm.dims.y) || z < 0 || z >= i32(prm.dims.z)) {
        return vec2<i32>(-1);
    }
    return vec2<i32>(y, z);
}

// Slots [x, y) of row `r` around bucket `c` (empty outside the grid).
fn row_slots(c: vec3<i32>, r: u32) -> vec2<u32> {
    let yz = row_yz(c, r);
    if (yz.x < 0) {
        return vec2<u32>(0u);
    }
    let span = i32(prm.span);
    return run_slots(u32(yz.x), u32(yz.y), u32(max(c.x - span, 0)), u32(min(c.x + span, i32(prm.dims.x) - 1)));
}

// A point's position in bucket units, clamped onto the grid box (cells
// outside the grid sit in its edge buckets; clamping both ends onto the
// box shortens no distance that matters: it is non-expansive).
fn bucket_point(p: vec3<f32>) -> vec3<f32> {
    return clamp((p - prm.origin) / prm.h, vec3<f32>(0.0), vec3<f32>(prm.dims));
}

// Slots of row `r` around bucket `c`, of the buckets whose box lies within
// `radius` bucket sides of the point `t` (bucket_point): the rows and row
// ends the ball cannot reach are left out, about 2/3 of the
// (2 span + 1)^3 block's volume for radius = span.
fn row_slots_near(t: vec3<f32>, c: vec3<i32>, r: u32, radius: f32) -> vec2<u32> {
    let yz = row_yz(c, r);
    if (yz.x < 0) {
        return vec2<u32>(0u);
    }
    let y = yz.x;
    let z = yz.y;
    let span = i32(prm.span);
    let gy = max(max(f32(y) - t.y, t.y - f32(y + 1)), 0.0);
    let gz = max(max(f32(z) - t.z, t.z - f32(z + 1)), 0.0);
    let e2 = radius * radius - gy * gy - gz * gz;
    if (e2 < 0.0) {
        return vec2<u32>(0u);
    }
    let e = sqrt(e2);
    let x0 = max(max(i32(floor(t.x - e)), c.x - span), 0);
    let x1 = min(min(i32(floor(t.x + e)), c.x + span), i32(prm.dims.x) - 1);
    if (x0 > x1) {
        return vec2<u32>(0u);
    }
    return run_slots(u32(y), u32(z), u32(x0), u32(x1));
}
