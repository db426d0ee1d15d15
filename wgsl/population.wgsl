// Population control statistics over the sorted cell buffer (paper Section
// 6: add cells where sparse, delete where crowded), so the host reads back
// a few numbers and the flagged cells instead of every cell:
//  - speed_stats: moving cells, how many are slower than the tolerance
//    (the convergence test: the median is below it exactly when more than
//    half are), per-workgroup sums of the relative speed (the mean) and a
//    quarter-octave histogram (the median, for the record);
//  - crowding: each moving cell closer than spacing x the mean size to a
//    fixed cell or an older one (smaller id), with up to 8 of those
//    blockers, so the host can replay the CPU's in-order deletion exactly;
//  - candidates: the lattice points x +- d along the frame axes (the CPU's
//    midpoint rule) that are inside by the distance grid and have no cell
//    within accept x the mean size: where the packing is sparse;
//  - mark_dead: cells the host deleted (sorted out of range by the next
//    sort);
//  - hold_all, release_near, zero_held: once the stage has settled, the
//    cells farther than a reach from every point the host lists (a
//    population pass's changes) are held still, the others move
//    (src/packing/sim.rs, `near`).
// Prepended: shared/cells.wgsl, shared/buckets.wgsl, shared/field_grid.wgsl,
// shared/distance_grid.wgsl.

struct PopParams {
    tolerance: f32,   // speed_stats: relative speed counted as converged
    spacing: f32,     // crowding / candidates: fraction of the mean size
    min_clear: f32,   // candidates: least distance inside, times d
    slack: f32,       // candidates: allowance for the distance grid's error
    from_id: u32,     // crowding / candidates: only cells with ids in
    cap: u32,         // records the output buffer holds
    count: u32,       // mark_dead: slots listed; release_near: points listed
    to_id: u32,       // [from_id, to_id) are looked at
}

struct CrowdRecord {
    slot: u32,
    id: u32,
    count: u32,       // blockers found (only the first 8 are listed)
    pad: u32,
    blockers: array<u32, 8>,
    pos: vec3<f32>,   // its centre
    pad1: u32,
}

struct Candidate {
    pos: vec3<f32>,
    size: f32,        // M's size at pos
    source: u32,      // id of the cell it grows from
    dir: u32,         // 2 axis + (1 if negative), axes u, v, w
    source_size: f32,
    pad: u32,
}

const HIST_BINS: u32 = 160u;   // quarter octaves below 1: 2^-40 .. 2^0
const STAT_HEAD: u32 = 4u;     // counters[0] moving, [1] below tolerance

@group(0) @binding(0) var<uniform> prm: PackParams;
@group(0) @binding(1) var<storage, read> cells: array<Cell>;
@group(0) @binding(2) var<storage, read> starts: array<u32>;
@group(0) @binding(3) var<storage, read> pos: array<vec4<f32>>;
@group(0) @binding(4) var<storage, read> ids: array<u32>;
@group(0) @binding(5) var<uniform> pop: PopParams;
// Output counters. Crowding and candidates: [0] records made (those numbered
// cap or more are not written; the host then grows the buffer and runs
// the kernel again). speed_stats: see STAT_HEAD.
@group(0) @binding(6) var<storage, read_write> counters: array<atomic<u32>>;
@group(0) @binding(7) var<storage, read_write> crowd_out: array<CrowdRecord>;
@group(0) @binding(8) var<storage, read_write> cand_out: array<Candidate>;
@group(0) @binding(9) var<storage, read_write> partial_sums: array<f32>;
@group(0) @binding(10) var<storage, read> dead_slots: array<u32>;
@group(0) @binding(11) var<storage, read_write> cells_rw: array<Cell>;

var<workgroup> wsum: array<f32, 64>;
var<workgroup> wcount: array<vec2<u32>, 64>;
var<workgroup> whist: array<atomic<u32>, 160>;

@compute @workgroup_size(64)
fn speed_stats(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
               @builtin(local_invocation_index) lid: u32, @builtin(workgroup_id) wid: vec3<u32>) {
    let i = flat_index(gid, nwg);
    for (var b = lid; b < HIST_BINS; b += 64u) {
        atomicStore(&whist[b], 0u);
    }
    var rel = 0.0;
    var counted = vec2<u32>(0u);
    if (i < prm.n) {
        let c = cells[i];
        if (c.mobile == 1u) {
            rel = length(c.vel) * prm.dt / c.size;
            counted = vec2<u32>(1u, select(0u, 1u, rel < pop.tolerance));
        }
    }
    wsum[lid] = rel;
    wcount[lid] = counted;
    workgroupBarrier();
    if (counted.x == 1u) {
        let bin = clamp(i32(floor(log2(max(rel, 1e-30)) * 4.0)) + i32(HIST_BINS), 0, i32(HIST_BINS) - 1);
        atomicAdd(&whist[u32(bin)], 1u);
    }
    for (var s = 32u; s > 0u; s >>= 1u) {
        if (lid < s) {
            wsum[lid] += wsum[lid + s];
            wcount[lid] += wcount[lid + s];
        }
        workgroupBarrier();
    }
    if (lid == 0u) {
        partial_sums[wid.x + wid.y * nwg.x] = wsum[0];
        atomicAdd(&counters[0], wcount[0].x);
        atomicAdd(&counters[1], wcount[0].y);
    }
    for (var b = lid; b < HIST_BINS; b += 64u) {
        let h = atomicLoad(&whist[b]);
        if (h > 0u) {
            atomicAdd(&counters[STAT_HEAD + b], h);
        }
    }
}

@compute @workgroup_size(64)
fn crowding(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = flat_index(gid, nwg);
    let me_m = cells[i].mobile;
    if (i >= prm.n || (me_m != 1u && me_m != HELD) || ids[i] < pop.from_id || ids[i] >= pop.to_id) {
        return;
    }
    let mp = pos[i];
    let my_id = ids[i];
    let c = vec3<i32>(bucket_coords(mp.xyz, prm));
    var rec: CrowdRecord;
    rec.slot = i;
    rec.id = my_id;
    rec.count = 0u;
    rec.pos = mp.xyz;
    for (var r = 0u; r < neighbourhood_rows(); r++) {
        let slots = row_slots(c, r);
        for (var j = slots.x; j < slots.y; j++) {
            if (j == i) {
                continue;
            }
            let op = pos[j];
            let rel = mp.xyz - op.xyz;
            let lim = pop.spacing * 0.5 * (mp.w + op.w);
            if (dot(rel, rel) >= lim * lim) {
                continue;
            }
            let other = ids[j];
            let m = cells[j].mobile;
            if (m == 0u || ((m == 1u || m == HELD) && other < my_id)) {
                if (rec.count < 8u) {
                    rec.blockers[rec.count] = other;
                }
                rec.count += 1u;
            }
        }
    }
    if (rec.count > 0u) {
        let k = atomicAdd(&counters[0], 1u);
        if (k < pop.cap) {
            crowd_out[k] = rec;
        }
    }
}

// True when a cell lies closer to p than spacing x the mean of its size and
// `size`.
fn occupied(p: vec3<f32>, size: f32) -> bool {
    let c = vec3<i32>(bucket_coords(p, prm));
    for (var r = 0u; r < neighbourhood_rows(); r++) {
        let slots = row_slots(c, r);
        for (var j = slots.x; j < slots.y; j++) {
            let op = pos[j];
            let rel = p - op.xyz;
            let lim = pop.spacing * 0.5 * (size + op.w);
            if (dot(rel, rel) < lim * lim) {
                return true;
            }
        }
    }
    return false;
}

@compute @workgroup_size(64)
fn candidates(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = flat_index(gid, nwg);
    if (i >= prm.n || ids[i] < pop.from_id || ids[i] >= pop.to_id) {
        return;
    }
    let me = cells[i];
    let d = me.size;
    let axes = array<vec3<f32>, 3>(me.u.xyz, me.v.xyz, cross(me.u.xyz, me.v.xyz));
    for (var a = 0u; a < 3u; a++) {
        for (var s = 0u; s < 2u; s++) {
            let dir = axes[a] * select(1.0, -1.0, s == 1u);
            // Midpoint rule (src/packing/seed.rs, midpoint_step): the axis
            // of M at the step's midpoint closest to dir.
            let node = grid_nearest(me.pos + dir * (0.5 * d));
            let m_axes = array<vec3<f32>, 3>(node.u.xyz, node.v.xyz, cross(node.u.xyz, node.v.xyz));
            var best = dir;
            var best_dot = -2.0;
            for (var k = 0u; k < 3u; k++) {
                var ax = m_axes[k];
                if (dot(ax, dir) < 0.0) {
                    ax = -ax;
                }
                let dd = dot(ax, dir);
                if (dd >= best_dot) {
                    best_dot = dd;
                    best = ax;
                }
            }
            let p = me.pos + best * d;
            if (-dist_at(p).w < pop.min_clear * d - pop.slack) {
                continue;
            }
            let size = grid_size(p);
            if (occupied(p, size)) {
                continue;
            }
            let k = atomicAdd(&counters[0], 1u);
            if (k < pop.cap) {
                cand_out[k] = Candidate(p, size, ids[i], 2u * a + s, d, 0u);
            }
        }
    }
}

@compute @workgroup_size(64)
fn mark_dead(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let k = flat_index(gid, nwg);
    if (k >= pop.count) {
        return;
    }
    cells_rw[dead_slots[k]].mobile = DEAD;
}

// A local relaxation in three passes, so the cost follows the points, not
// cells times points: every moving cell is held (hold_all), the cells
// within `spacing` (a reach, in world units) of a listed point are
// released by a walk of the buckets around each point (release_near; the
// buffer was sorted by the pass that made the points, so the buckets hold
// the cells where they are), and the cells still held stop (zero_held).
// Two points releasing one cell write the same value.
@compute @workgroup_size(64)
fn hold_all(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = flat_index(gid, nwg);
    if (i < prm.n && cells_rw[i].mobile == 1u) {
        cells_rw[i].mobile = HELD;
    }
}

@compute @workgroup_size(64)
fn release_near(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let k = flat_index(gid, nwg);
    if (k >= pop.count) {
        return;
    }
    let p = cand_out[k].pos;
    let r2 = pop.spacing * pop.spacing;
    // Buckets a side: the reach in bucket units, plus the one the point's
    // clamping onto the grid can move it by.
    let s = i32(ceil(pop.spacing / prm.h)) + 1;
    let c = vec3<i32>(bucket_coords(p, prm));
    let dims = vec3<i32>(prm.dims);
    let x0 = u32(max(c.x - s, 0));
    let x1 = u32(min(c.x + s, dims.x - 1));
    for (var z = max(c.z - s, 0); z <= min(c.z + s, dims.z - 1); z++) {
        for (var y = max(c.y - s, 0); y <= min(c.y + s, dims.y - 1); y++) {
            let slots = run_slots(u32(y), u32(z), x0, x1);
            for (var j = slots.x; j < slots.y; j++) {
                let d = pos[j].xyz - p;
                if (dot(d, d) < r2 && cells_rw[j].mobile == HELD) {
                    cells_rw[j].mobile = 1u;
                }
            }
        }
    }
}

@compute @workgroup_size(64)
fn zero_held(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = flat_index(gid, nwg);
    if (i < prm.n && cells_rw[i].mobile == HELD) {
        cells_rw[i].vel = vec3<f32>(0.0);
    }
}
