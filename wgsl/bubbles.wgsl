// Bubble forces and integration over the sorted cell buffer (paper Section
// 6; the same model as src/packing/model.rs, in f32): for each cell, the
// cells within reach among the (2 span + 1)^3 buckets around its own (the
// rows trimmed to the ball), main bubble f(w) plus the sub-bubble pushes
// (model 0: as the paper, 1: reciprocal, 2: main only),
// then m x'' = F - c x' by semi-implicit Euler with the step cap, and
// (flags bit 0) the frame and size re-sampled from the field grid at the
// new position, as the CPU does every iteration, and (flags bit 1) the cell
// kept wall_margin d inside the domain: where the distance grid says it is
// closer (or outside) it moves back along the distance gradient and loses
// its outward velocity, as the CPU's projection does.
// Prepended: shared/cells.wgsl, shared/buckets.wgsl, shared/field_grid.wgsl,
// shared/distance_grid.wgsl.

// Measurement probe (src/gpu/packing.rs, KernelOptions::probe): 0 the
// model; 1 the neighbourhood walk and listing alone; 2 the walk and the
// distance tests alone (nothing listed); 3 the model, but an overflowed
// neighbour list is cut to its room instead of walking the buckets (wrong
// for those cells: for timing what the walk's presence in step_listed
// costs).
override PROBE: u32 = 0u;

const SUB_DIAMETER: f32 = 0.7320508;
const W_MAX: f32 = 1.5;

@group(0) @binding(0) var<uniform> prm: PackParams;
@group(0) @binding(1) var<storage, read> cur: array<Cell>;
@group(0) @binding(2) var<storage, read> starts: array<u32>;
@group(0) @binding(3) var<storage, read_write> next: array<Cell>;
@group(0) @binding(4) var<storage, read_write> force_out: array<vec4<f32>>;
// Centres and sizes alone (16 bytes a cell), the candidates' distance test
// reads only these; the frames are loaded for cells within reach.
@group(0) @binding(5) var<storage, read> cur_pos: array<vec4<f32>>;
@group(0) @binding(6) var<storage, read_write> next_pos: array<vec4<f32>>;
// Centre, size and frame quaternion of each cell in one 32-byte record
// (cells.wgsl, CellView): what the pair force reads of a neighbour, one
// memory sector where two buffers would take two.
@group(0) @binding(7) var<storage, read> cur_view: array<CellView>;
@group(0) @binding(8) var<storage, read_write> next_view: array<CellView>;
// The neighbour lists (lists.wgsl; step_listed only): slot i's list as
// 16-bit steps, halves 2m and 2m + 1 in word m * list_stride + i
// (neighbouring lanes read neighbouring words), its length in halves, its
// centre and size when the lists were built, and the lists' state (the
// max e slots).
@group(0) @binding(9) var<storage, read> nlist: array<u32>;
@group(0) @binding(10) var<storage, read> ncount: array<u32>;
@group(0) @binding(11) var<storage, read> build_pos: array<vec4<f32>>;
@group(0) @binding(12) var<storage, read_write> lstate: array<atomic<u32>>;

fn bubble_force(w: f32) -> f32 {
    if (w < 0.0 || w > W_MAX) {
        return 0.0;
    }
    return (1.25 * w - 2.375) * w * w + 1.125;
}

// f(l / rsum) / l for a sub-bubble at squared distance l2 (zero at or past
// the cut-off W_MAX rsum, and for l2 = 0 as the CPU skips it).
fn corner_push(l2: f32, inv_rsum: f32, lim2: f32) -> f32 {
    let inv_l = inverseSqrt(l2);
    let w = l2 * inv_l * inv_rsum;
    let g = ((1.25 * w - 2.375) * w * w + 1.125) * inv_l;
    return select(0.0, g, l2 < lim2 && l2 > 0.0);
}

// Push on a main bubble of size d_recv at offset rel from the centre of a
// cell of size d_own and frame q (a quaternion), by that cell's 8
// sub-bubbles. In the cell's frame the offset to the corner with signs s is
// p - s half, so each axis has two differences, a = p - half (corners on the
// + side) and b = p + half (- side): the eight squared distances are sums
// of their squares, and the push sum_c (p - s_c half) g_c is, per axis,
// a (sum of g on the + side) + b (sum on the - side). Branch-free: the
// lanes of a wave run the corners in step whichever are in range.
fn sub_push(rel: vec3<f32>, d_recv: f32, d_own: f32, q: vec4<f32>) -> vec3<f32> {
    let p = quat_unrotate(q, rel);
    let half = 0.5 * d_own;
    let rsum = 0.5 * d_recv + 0.5 * SUB_DIAMETER * d_own;
    let inv_rsum = 1.0 / rsum;
    let lim2 = (W_MAX * rsum) * (W_MAX * rsum);
    let a = p - vec3<f32>(half);
    let b = p + vec3<f32>(half);
    let a2 = a * a;
    let b2 = b * b;
    // Corner c has x on the + side when bit 0 is set, y bit 1, z bit 2
    // (the CPU's CORNERS order).
    let s00 = b2.x + b2.y;
    let s10 = a2.x + b2.y;
    let s01 = b2.x + a2.y;
    let s11 = a2.x + a2.y;
    let g0 = corner_push(s00 + b2.z, inv_rsum, lim2);
    let g1 = corner_push(s10 + b2.z, inv_rsum, lim2);
    let g2 = corner_push(s01 + b2.z, inv_rsum, lim2);
    let g3 = corner_push(s11 + b2.z, inv_rsum, lim2);
    let g4 = corner_push(s00 + a2.z, inv_rsum, lim2);
    let g5 = corner_push(s10 + a2.z, inv_rsum, lim2);
    let g6 = corner_push(s01 + a2.z, inv_rsum, lim2);
    let g7 = corner_push(s11 + a2.z, inv_rsum, lim2);
    let all = ((g0 + g1) + (g2 + g3)) + ((g4 + g5) + (g6 + g7));
    let plus = vec3<f32>((g1 + g3) + (g5 + g7), (g2 + g3) + (g6 + g7), (g4 + g5) + (g6 + g7));
    let local = a * plus + b * (vec3<f32>(all) - plus);
    return quat_rotate(q, local);
}

// Pair force for cells already known to be within reach (dist2 > 0).
fn pair_force(rel: vec3<f32>, dist2: f32, da: f32, qa: vec4<f32>, db: f32, qb: vec4<f32>) -> vec3<f32> {
    let inv_dist = inverseSqrt(dist2);
    let main = rel * (bubble_force(dist2 * inv_dist * 2.0 / (da + db)) * inv_dist);
    if (prm.model == 2u) {
        return main;
    }
    let from_b = sub_push(rel, da, db, qb);
    if (prm.model == 0u) {
        return main + from_b;
    }
    return main + (from_b - sub_push(-rel, db, da, qa)) * 0.5;
}

// Neighbours listed before their pair forces are summed (a chunk; longer
// lists are summed chunk by chunk, in the same order). The list is each
// thread's private array: a workgroup-memory list cut the occupancy the
// latency-bound walk needs and ran 2x slower (benches/RESULTS.md).
const LIST: u32 = 64u;

// Adds the pair forces on cell i from the `count` listed cells, in order.
fn add_listed(list: ptr<function, array<u32, LIST>>, count: u32, mp: vec4<f32>, mq: vec4<f32>, f: ptr<function, vec3<f32>>) {
    if (PROBE == 1u) {
        // Keep the list live without a pair force.
        if (count > 0u) {
            (*f).x += f32((*list)[count - 1u]) * 1e-30;
        }
        return;
    }
    if (PROBE == 2u) {
        (*f).x += f32(count) * 1e-30;
        return;
    }
    for (var k = 0u; k < count; k++) {
        let j = (*list)[k];
        let op = cur_pos[j];
        let rel = mp.xyz - op.xyz;
        *f += pair_force(rel, dot(rel, rel), mp.w, mq, op.w, cur_view[j].quat);
    }
}

// True when the cell in slot j (centre and size op) is within reach of
// cell i (centre and size mp) and not i itself.
fn within_reach(i: u32, mp: vec4<f32>, j: u32, op: vec4<f32>) -> bool {
    let rel = mp.xyz - op.xyz;
    let dist2 = dot(rel, rel);
    let reach = REACH * max(mp.w, op.w);
    return j != i && dist2 < reach * reach && dist2 != 0.0;
}

// Lists slot j (the list summed and emptied when full).
fn push(list: ptr<function, array<u32, LIST>>, count: ptr<function, u32>, j: u32, mp: vec4<f32>, mq: vec4<f32>, f: ptr<function, vec3<f32>>) {
    if (PROBE == 2u) {
        *count = (*count + 1u) % LIST;
        return;
    }
    (*list)[*count] = j;
    *count += 1u;
    if (*count == LIST) {
        add_listed(list, *count, mp, mq, f);
        *count = 0u;
    }
}

// The force on cell i: the walk over the buckets within reach (the ball of
// span bucket sides, row by row) only tests distances and lists the cells
// within reach; the pair forces are then summed over the list. The lanes
// of a wave thus run the costly pair force together instead of each
// waiting on the others' in-reach neighbours, candidate by candidate.
fn total_force(i: u32) -> vec3<f32> {
    let mp = cur_pos[i];
    let mq = cur_view[i].quat;
    let c = vec3<i32>(bucket_coords(mp.xyz, prm));
    let t = bucket_point(mp.xyz);
    // Slack for the rounding of t (a few ulps of the bucket count).
    let radius = f32(prm.span) + 1e-2;
    var f = vec3<f32>(0.0);
    var list: array<u32, LIST>;
    var count = 0u;
    for (var r = 0u; r < neighbourhood_rows(); r++) {
        let slots = row_slots_near(t, c, r, radius);
        for (var j = slots.x; j < slots.y; j++) {
            if (within_reach(i, mp, j, cur_pos[j])) {
                push(&list, &count, j, mp, mq, &f);
            }
        }
    }
    add_listed(&list, count, mp, mq, &f);
    return f;
}

@compute @workgroup_size(64)
fn forces(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    // 2-D dispatch past 65535 workgroups: rows of nwg.x * 64 cells.
    let i = gid.x + gid.y * nwg.x * 64u;
    if (i >= prm.n) {
        return;
    }
    var f = vec3<f32>(0.0);
    if (cur[i].mobile == 1u) {
        f = total_force(i);
    }
    force_out[i] = vec4<f32>(f, 0.0);
}

// Half h of slot i's list.
fn list_half(i: u32, h: u32) -> u32 {
    return (nlist[(h >> 1u) * prm.list_stride + i] >> ((h & 1u) << 4u)) & 0xffffu;
}

// Adds to f the pair forces on cell i (centre mp, frame mq) from the
// listed cells within reach now, over the list's halves h0 .. h1 (one
// segment, lists.wgsl), in order.
fn add_segment(i: u32, h0: u32, h1: u32, mp: vec4<f32>, mq: vec4<f32>, f: ptr<function, vec3<f32>>) {
    var prev = 0xffffffffu;
    var h = h0;
    while (h < h1) {
        let step = list_half(i, h);
        var j = prev + step;
        if (step == 0u) {
            j = list_half(i, h + 1u) | (list_half(i, h + 2u) << 16u);
            h += 2u;
        }
        h += 1u;
        prev = j;
        let op = cur_view[j].pos;
        if (within_reach(i, mp, j, op)) {
            let rel = mp.xyz - op.xyz;
            *f += pair_force(rel, dot(rel, rel), mp.w, mq, op.w, cur_view[j].quat);
        }
    }
}

// The force on cell i from its neighbour list: the listed cells within
// reach now, the first segment's then the second's. An overflowed list
// walks the buckets instead.
fn listed_force(i: u32) -> vec3<f32> {
    let counts = ncount[i];
    var near = counts & 0xffffu;
    var far = counts >> 16u;
    if (near > prm.list_near || prm.list_near + far > prm.list_width) {
        if (PROBE != 3u) {
            return total_force(i);
        }
        near = min(near, prm.list_near);
        far = min(far, prm.list_width - prm.list_near);
    }
    let mp = cur_pos[i];
    let mq = cur_view[i].quat;
    var f = vec3<f32>(0.0);
    add_segment(i, 0u, near, mp, mq, &f);
    add_segment(i, prm.list_near, prm.list_near + far, mp, mq, &f);
    return f;
}

// m x'' = F - c x' for cell i (its state `cell`, its force f): the new state
// written to the next buffers; returns the new centre and size.
fn integrate(i: u32, cell: Cell, f: vec3<f32>) -> vec4<f32> {
    var me = cell;
    if (me.mobile != 1u) {
        me.vel = vec3<f32>(0.0);
        next[i] = me;
        let fixed = vec4<f32>(me.pos, me.size);
        next_pos[i] = fixed;
        next_view[i] = cur_view[i];
        return fixed;
    }
    let accel = (f * (prm.k * me.size) - me.vel * prm.damping) / prm.mass;
    var v = me.vel + accel * prm.dt;
    let limit = prm.max_step * me.size / prm.dt;
    let v2 = dot(v, v);
    if (v2 > limit * limit) {
        v *= limit / sqrt(v2);
    }
    var x = me.pos + v * prm.dt;
    if ((prm.flags & 2u) != 0u) {
        let sd = dist_at(x);
        let margin = prm.wall_margin * me.size;
        let g2 = dot(sd.xyz, sd.xyz);
        if (sd.w > -margin && g2 > 0.0) {
            let n = sd.xyz / sqrt(g2);
            x -= n * (sd.w + margin);
            v -= n * max(dot(v, n), 0.0);
        }
    }
    me.vel = v;
    me.pos = x;
    var q = cur_view[i].quat;
    if ((prm.flags & 1u) != 0u) {
        let node = grid_nearest(me.pos);
        me.u = vec4<f32>(node.u.xyz, 0.0);
        me.v = vec4<f32>(node.v.xyz, 0.0);
        me.size = grid_size(me.pos);
        q = frame_quat(me.u.xyz, me.v.xyz);
    }
    next[i] = me;
    let np = vec4<f32>(me.pos, me.size);
    next_pos[i] = np;
    next_view[i] = CellView(np, q);
    return np;
}

// One step, the neighbours found by walking the buckets.
@compute @workgroup_size(64)
fn step(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    // 2-D dispatch past 65535 workgroups: rows of nwg.x * 64 cells.
    let i = gid.x + gid.y * nwg.x * 64u;
    if (i >= prm.n) {
        return;
    }
    let me = cur[i];
    var f = vec3<f32>(0.0);
    if (me.mobile == 1u) {
        f = total_force(i);
    }
    _ = integrate(i, me, f);
}

var<workgroup> wg_e: array<f32, 64>;

// One step, the neighbours read from the lists; each workgroup's max e
// (lists.wgsl) goes to one of the E_SLOTS words of lstate.
@compute @workgroup_size(64)
fn step_listed(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(local_invocation_index) lid: u32, @builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    // 2-D dispatch past 65535 workgroups: rows of nwg.x * 64 cells.
    let i = gid.x + gid.y * nwg.x * 64u;
    var e = 0.0;
    if (i < prm.n) {
        let me = cur[i];
        var f = vec3<f32>(0.0);
        if (me.mobile == 1u) {
            f = listed_force(i);
        }
        let np = integrate(i, me, f);
        let bp = build_pos[i];
        e = length(np.xyz - bp.xyz) + REACH * abs(np.w - bp.w);
    }
    wg_e[lid] = e;
    workgroupBarrier();
    for (var s = 32u; s > 0u; s >>= 1u) {
        if (lid < s) {
            wg_e[lid] = max(wg_e[lid], wg_e[lid + s]);
        }
        workgroupBarrier();
    }
    if (lid == 0u) {
        atomicMax(&lstate[(wid.x + wid.y) % 32u], bitcast<u32>(wg_e[0]));
    }
}
