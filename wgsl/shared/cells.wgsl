// Shared types of the packing kernels (src/packing/gpu/layout.rs: GpuCell,
// PackParams; layouts checked against naga in tests/gpu.rs).
//
// A cell (paper Section 6): centre and edge length d, velocity and whether
// it moves (mobile: 0 fixed, 1 moving, 2 deleted by population control),
// frame axes u and v (w = cross(u, v)). 64 bytes.
struct Cell {
    pos: vec3<f32>,
    size: f32,
    vel: vec3<f32>,
    mobile: u32,
    u: vec4<f32>,
    v: vec4<f32>,
}

// The uniform grid over the cells (span x bucket side h >= the interaction
// reach of the largest cell plus the neighbour lists' skin plus the drift
// allowed between re-sorts), the dynamics (src/packing/model.rs, Dynamics)
// and the neighbour lists' shape (lists.wgsl).
struct PackParams {
    origin: vec3<f32>,
    h: f32,
    dims: vec3<u32>,
    n: u32,
    k: f32,
    mass: f32,
    damping: f32,
    dt: f32,
    max_step: f32,
    model: u32,     // 0 paper, 1 reciprocal, 2 main only
    buckets: u32,   // grid buckets; bucket `buckets` holds deleted cells (sorted last)
    flags: u32,     // bit 0: re-sample frame and size from the field grid each step;
                    // bit 1: keep cells wall_margin d inside by the distance grid
    wall_margin: f32,
    span: u32,      // buckets searched either side (the bucket side is reach / span)
    list_width: u32,  // neighbour-list halves a cell has room for (0: no lists)
    list_stride: u32, // words between a cell's list words (the buffer capacity)
    skin: f32,        // list radius beyond the reach (absolute, lists.wgsl)
    list_near: u32,   // halves of that room for the cells within reach at the build
    reach_max: f32,   // REACH times the largest size a cell can take (absolute)
    pad0: u32,
}

// What a neighbour's pair force reads of a cell, in one 32-byte record
// (one memory sector): centre and size, and the frame as a quaternion
// (frame_quat).
struct CellView {
    pos: vec4<f32>,
    quat: vec4<f32>,
}

const DEAD: u32 = 2u;
// A moving cell held still by a local relaxation (hold_far): pushes like a
// fixed one, deleted and grown from like a moving one.
const HELD: u32 = 3u;

// Interaction cut-off in units of max(d_a, d_b) (src/packing/model.rs,
// REACH): no two cells farther apart interact.
const REACH: f32 = 2.1650635;

// The flat index of a thread of a 64-wide kernel: dispatches past 65535
// workgroups run as rows of nwg.x workgroups (nwg.x * 64 threads a row).
fn flat_index(gid: vec3<u32>, nwg: vec3<u32>) -> u32 {
    return gid.x + gid.y * nwg.x * 64u;
}

// Whether a neighbour list (its ncount word, lists.wgsl: near halves low,
// far high) outgrew its room at the build: the build lists its slot as
// overflowed and the step reads the walk's force for it instead (one test
// for both).
fn list_overflowed(counts: u32, prm: PackParams) -> bool {
    return (counts & 0xffffu) > prm.list_near || prm.list_near + (counts >> 16u) > prm.list_width;
}

fn bucket_coords(p: vec3<f32>, prm: PackParams) -> vec3<u32> {
    let c = clamp(floor((p - prm.origin) / prm.h), vec3<f32>(0.0), vec3<f32>(prm.dims - vec3<u32>(1u)));
    return vec3<u32>(c);
}

fn bucket_index(c: vec3<u32>, prm: PackParams) -> u32 {
    return c.x + prm.dims.x * (c.y + prm.dims.y * c.z);
}

// A cell's sort key: its bucket.
fn sort_key(p: vec3<f32>, prm: PackParams) -> u32 {
    return bucket_index(bucket_coords(p, prm), prm);
}

// A cell's frame as a unit quaternion (x, y, z, w): the rotation taking
// the local axes to u, v, w = cross(u, v). The pair force reads the
// neighbours' frames this way, 16 bytes instead of 32 (Shepperd's method,
// from the largest diagonal term for accuracy).
fn frame_quat(u: vec3<f32>, v: vec3<f32>) -> vec4<f32> {
    let w = cross(u, v);
    let tr = u.x + v.y + w.z;
    var q: vec4<f32>;
    if (tr > 0.0) {
        let s = 2.0 * sqrt(tr + 1.0);
        q = vec4<f32>(v.z - w.y, w.x - u.z, u.y - v.x, 0.25 * s * s) / s;
    } else if (u.x > v.y && u.x > w.z) {
        let s = 2.0 * sqrt(1.0 + u.x - v.y - w.z);
        q = vec4<f32>(0.25 * s * s, v.x + u.y, w.x + u.z, v.z - w.y) / s;
    } else if (v.y > w.z) {
        let s = 2.0 * sqrt(1.0 + v.y - u.x - w.z);
        q = vec4<f32>(v.x + u.y, 0.25 * s * s, w.y + v.z, w.x - u.z) / s;
    } else {
        let s = 2.0 * sqrt(1.0 + w.z - u.x - v.y);
        q = vec4<f32>(w.x + u.z, w.y + v.z, 0.25 * s * s, u.y - v.x) / s;
    }
    return normalize(q);
}

// x rotated by q (local to world coordinates).
fn quat_rotate(q: vec4<f32>, x: vec3<f32>) -> vec3<f32> {
    let t = 2.0 * cross(q.xyz, x);
    return x + q.w * t + cross(q.xyz, t);
}

// x rotated by the inverse of q (world to local coordinates).
fn quat_unrotate(q: vec4<f32>, x: vec3<f32>) -> vec3<f32> {
    let t = 2.0 * cross(x, q.xyz);
    return x + q.w * t + cross(t, q.xyz);
}
