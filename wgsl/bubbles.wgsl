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
// shared/distance_grid.wgsl, and the lists' state words (OVERFLOWS, WHOLE;
// src/packing/gpu/layout.rs, ListState).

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
// The slots whose lists overflowed at the last build (lists.wgsl; their
// count is lstate's OVERFLOWS word).
@group(0) @binding(13) var<storage, read> overflowed: array<u32>;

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

// The twin of src/packing/lanes.rs, sub_push, in the pushing cell's frame:
// the push, in the pushing cell's own frame, on a main bubble of size d_recv
// at offset p (in that frame) from the centre of a cell of size d_own, by
// that cell's 8 sub-bubbles. The offset to the corner with signs s is
// p - s half, so each axis has two differences, a = p - half (corners on
// the + side) and b = p + half (- side): the eight squared distances are
// sums of their squares, and the push sum_c (p - s_c half) g_c is, per
// axis, a (sum of g on the + side) + b (sum on the - side).
// Corners out of range push nothing, and most are: only the corners on
// the near side of the axis where |p| is largest can reach a neighbour in
// the lattice's face, edge and corner directions, and none reach one two
// cells away. So the axes are taken in an order with that axis last, the
// four near-side corners are summed, the far four only when the nearest of
// them is in range, and nothing when the nearest corner is not. The tests
// are exact (sums rounded the same way, rounding is monotone): a skipped
// corner is one whose push would be zero. The lanes of a wave run a group
// of corners when any of them needs it.
fn sub_push(p: vec3<f32>, d_recv: f32, d_own: f32) -> vec3<f32> {
    let half = 0.5 * d_own;
    let rsum = 0.5 * d_recv + 0.5 * SUB_DIAMETER * d_own;
    let inv_rsum = 1.0 / rsum;
    let lim2 = (W_MAX * rsum) * (W_MAX * rsum);
    // The axis of largest |p| last: (y, z, x) when it is x, (z, x, y) when y.
    let ap = abs(p);
    let last_x = ap.x >= ap.y && ap.x >= ap.z;
    let last_y = !last_x && ap.y >= ap.z;
    let c = select(select(p, p.zxy, last_y), p.yzx, last_x);
    let a = c - vec3<f32>(half);
    let b = c + vec3<f32>(half);
    let a2 = a * a;
    let b2 = b * b;
    let near_xy = min(a2.x, b2.x) + min(a2.y, b2.y);
    // The last axis's near and far differences.
    let zn = select(b.z, a.z, c.z >= 0.0);
    let zf = select(a.z, b.z, c.z >= 0.0);
    let zn2 = zn * zn;
    let zf2 = zf * zf;
    if (near_xy + zn2 >= lim2) {
        return vec3<f32>(0.0);
    }
    // Corner bits: x on the + side (bit 0), y on the + side (bit 1), the
    // last axis on its far side (bit 2).
    let s00 = b2.x + b2.y;
    let s10 = a2.x + b2.y;
    let s01 = b2.x + a2.y;
    let s11 = a2.x + a2.y;
    let g0 = corner_push(s00 + zn2, inv_rsum, lim2);
    let g1 = corner_push(s10 + zn2, inv_rsum, lim2);
    let g2 = corner_push(s01 + zn2, inv_rsum, lim2);
    let g3 = corner_push(s11 + zn2, inv_rsum, lim2);
    var g4 = 0.0;
    var g5 = 0.0;
    var g6 = 0.0;
    var g7 = 0.0;
    if (near_xy + zf2 < lim2) {
        g4 = corner_push(s00 + zf2, inv_rsum, lim2);
        g5 = corner_push(s10 + zf2, inv_rsum, lim2);
        g6 = corner_push(s01 + zf2, inv_rsum, lim2);
        g7 = corner_push(s11 + zf2, inv_rsum, lim2);
    }
    let x_plus = (g1 + g3) + (g5 + g7);
    let x_minus = (g0 + g2) + (g4 + g6);
    let y_plus = (g2 + g3) + (g6 + g7);
    let y_minus = (g0 + g1) + (g4 + g5);
    let z_near = (g0 + g1) + (g2 + g3);
    let z_far = (g4 + g5) + (g6 + g7);
    let l = vec3<f32>(a.x * x_plus + b.x * x_minus, a.y * y_plus + b.y * y_minus, zn * z_near + zf * z_far);
    // Back to (x, y, z).
    return select(select(l, l.yzx, last_y), l.zxy, last_x);
}

// The cell whose force is summed: centre and size, and its frame as a
// quaternion (the views' form): the reciprocal term is computed in this
// frame, rotated into and out of it by q (4 numbers held through the list
// loop where the axes would take 9: fewer registers, more threads in
// flight, for a few more multiplies a pair; benches/RESULTS.md).
struct Own {
    pos: vec4<f32>,
    q: vec4<f32>,
}

// From the record of the cell in slot i and its view's quaternion (its
// cur_pos entry holds the same centre and size: the sort and the step
// write both together).
fn own_cell(i: u32, cell: Cell) -> Own {
    return Own(vec4<f32>(cell.pos, cell.size), cur_view[i].quat);
}

// From the cell's 32-byte view (centre, size, frame quaternion), for the
// kernels that need nothing else of the cell: half the bytes of its
// record.
fn own_view(view: CellView) -> Own {
    return Own(view.pos, view.quat);
}

// The pair forces on a cell so far: in world coordinates, and the
// reciprocal model's term in the cell's own frame (linear in the pushes,
// so rotated to world coordinates once, by `total`, not once a pair).
struct Acc {
    world: vec3<f32>,
    local: vec3<f32>,
}

fn total(own: Own, acc: Acc) -> vec3<f32> {
    return acc.world + quat_rotate(own.q, acc.local);
}

// The twin of src/packing/lanes.rs, pair_lanes (paper Section 6), added to
// `acc`: the force on `own` from a cell (centre and size op, frame qb)
// already known to be within reach (dist2 > 0), main bubble f(w) plus the
// sub-bubble term of the model.
fn pair_force(acc: ptr<function, Acc>, rel: vec3<f32>, dist2: f32, own: Own, op: vec4<f32>, qb: vec4<f32>) {
    let da = own.pos.w;
    let db = op.w;
    let inv_dist = inverseSqrt(dist2);
    let main = rel * (bubble_force(dist2 * inv_dist * 2.0 / (da + db)) * inv_dist);
    if (prm.model == 2u) {
        (*acc).world += main;
        return;
    }
    let from_b = quat_rotate(qb, sub_push(quat_unrotate(qb, rel), da, db));
    // The paper's push; and the reciprocal model's between cells of one
    // frame and size, where A's push on B is the opposite of B's on A
    // (src/packing/lanes.rs, pair_lanes).
    if (prm.model == 0u || (da == db && all(qb == own.q))) {
        (*acc).world += main + from_b;
        return;
    }
    // Reciprocal: half B's push on A minus half A's push on B, the latter
    // in A's frame (the offset of B from A is -rel).
    let p = -quat_unrotate(own.q, rel);
    (*acc).world += main + 0.5 * from_b;
    (*acc).local -= 0.5 * sub_push(p, db, da);
}

// Neighbours listed before their pair forces are summed (a chunk; longer
// lists are summed chunk by chunk, in the same order). The list is each
// thread's private array: a workgroup-memory list cut the occupancy the
// latency-bound walk needs and ran slower (benches/RESULTS.md).
const LIST: u32 = 64u;

// Adds the pair forces on `own` (cell i) from the `count` listed cells, in
// order.
fn add_listed(list: ptr<function, array<u32, LIST>>, count: u32, own: Own, acc: ptr<function, Acc>) {
    for (var k = 0u; k < count; k++) {
        let j = (*list)[k];
        let v = cur_view[j];
        let rel = own.pos.xyz - v.pos.xyz;
        pair_force(acc, rel, dot(rel, rel), own, v.pos, v.quat);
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
fn push(list: ptr<function, array<u32, LIST>>, count: ptr<function, u32>, j: u32, own: Own, acc: ptr<function, Acc>) {
    (*list)[*count] = j;
    *count += 1u;
    if (*count == LIST) {
        add_listed(list, *count, own, acc);
        *count = 0u;
    }
}

// The force on cell i (`own`): the walk over the buckets within reach (the
// ball of span bucket sides, row by row) only tests distances and lists
// the cells within reach; the pair forces are then summed over the list.
// The lanes of a wave thus run the costly pair force together instead of
// each waiting on the others' in-reach neighbours, candidate by candidate.
fn total_force(i: u32, own: Own) -> vec3<f32> {
    let mp = own.pos;
    let c = vec3<i32>(bucket_coords(mp.xyz, prm));
    let t = bucket_point(mp.xyz);
    // Slack for the rounding of t (a few ulps of the bucket count).
    let radius = f32(prm.span) + 1e-2;
    var acc = Acc(vec3<f32>(0.0), vec3<f32>(0.0));
    var list: array<u32, LIST>;
    var count = 0u;
    for (var r = 0u; r < neighbourhood_rows(); r++) {
        let slots = row_slots_near(t, c, r, radius);
        for (var j = slots.x; j < slots.y; j++) {
            if (within_reach(i, mp, j, cur_pos[j])) {
                push(&list, &count, j, own, &acc);
            }
        }
    }
    add_listed(&list, count, own, &acc);
    return total(own, acc);
}

// The walked force on cell i, zero for a fixed cell (forces, step and
// overflow_forces all take it so).
fn walked_force(i: u32, me: Cell) -> vec3<f32> {
    if (me.mobile != 1u) {
        return vec3<f32>(0.0);
    }
    return total_force(i, own_cell(i, me));
}

@compute @workgroup_size(64)
fn forces(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = flat_index(gid, nwg);
    if (i >= prm.n) {
        return;
    }
    let me = cur[i];
    let f = walked_force(i, me);
    force_out[i] = vec4<f32>(f, 0.0);
}

// Half h of list row `row`.
fn list_half(row: u32, h: u32) -> u32 {
    return (nlist[(h >> 1u) * prm.list_stride + row] >> ((h & 1u) << 4u)) & 0xffffu;
}

// A segment of a list being read (halves h .. end of row `row`): the next
// half's index, the last slot decoded (steps count from it), the word
// holding half h (loaded when h is even, so each word is read once); the
// current entry's slot and record, and whether another follows. (Loading
// the next entry's record before the current pair force cost more in
// registers than its overlap bought: benches/RESULTS.md.)
struct Entries {
    h: u32,
    end: u32,
    prev: u32,
    word: u32,
    j: u32,
    v: CellView,
    more: bool,
}

// The slot of the entry of list row `row` at half (*e).h (an escape takes
// three halves), the cursor advanced past it.
fn next_slot(row: u32, e: ptr<function, Entries>) -> u32 {
    let h = (*e).h;
    if ((h & 1u) == 0u) {
        (*e).word = nlist[(h >> 1u) * prm.list_stride + row];
    }
    let step = ((*e).word >> ((h & 1u) << 4u)) & 0xffffu;
    var j = (*e).prev + step;
    var next = h + 1u;
    if (step == 0u) {
        let hi = nlist[((h + 2u) >> 1u) * prm.list_stride + row];
        j = list_half(row, h + 1u) | (((hi >> (((h + 2u) & 1u) << 4u)) & 0xffffu) << 16u);
        next = h + 3u;
        // Where the next half (h + 3) is odd it shares this word with h + 2
        // (where it is even, the next call loads its word).
        (*e).word = hi;
    }
    (*e).h = next;
    (*e).prev = j;
    return j;
}

// Halves h0 .. h1 (h0 < h1) of list row `row`, at the first entry.
fn open_entries(row: u32, h0: u32, h1: u32) -> Entries {
    var e: Entries;
    e.h = h0;
    e.end = h1;
    e.prev = 0xffffffffu;
    e.j = next_slot(row, &e);
    e.v = cur_view[e.j];
    e.more = e.h < h1;
    return e;
}

// Moves to the next entry; false past the last.
fn next_entry(row: u32, e: ptr<function, Entries>) -> bool {
    if (!(*e).more) {
        return false;
    }
    (*e).j = next_slot(row, e);
    (*e).v = cur_view[(*e).j];
    (*e).more = (*e).h < (*e).end;
    return true;
}

// Adds the pair forces on `own` (cell i, its list in row `row`) from the
// listed cells within reach now, over the list's halves h0 .. h1 (one
// segment, lists.wgsl), in order.
fn add_segment(i: u32, row: u32, h0: u32, h1: u32, own: Own, acc: ptr<function, Acc>) {
    if (h0 >= h1) {
        return;
    }
    var e = open_entries(row, h0, h1);
    loop {
        if (within_reach(i, own.pos, e.j, e.v.pos)) {
            let rel = own.pos.xyz - e.v.pos.xyz;
            pair_force(acc, rel, dot(rel, rel), own, e.v.pos, e.v.quat);
        }
        if (!next_entry(row, &e)) {
            break;
        }
    }
}

// The force on cell i (`own`) from its neighbour list (row `row`): the
// listed cells within reach now, the first segment's then the second's.
// An overflowed list's force was found by walking the buckets
// (overflow_forces, run just before the step) and is read back.
fn listed_force(i: u32, row: u32, own: Own) -> vec3<f32> {
    let counts = ncount[row];
    let near = counts & 0xffffu;
    let far = counts >> 16u;
    if (list_overflowed(counts, prm)) {
        return force_out[i].xyz;
    }
    var acc = Acc(vec3<f32>(0.0), vec3<f32>(0.0));
    add_segment(i, row, 0u, near, own, &acc);
    add_segment(i, row, prm.list_near, prm.list_near + far, own, &acc);
    return total(own, acc);
}

// The force on each cell whose list overflowed at the last build, by the
// walk over the buckets, into force_out for step_listed: one thread a
// listed slot (the dispatch has as many, lists.wgsl overflow_args).
@compute @workgroup_size(64)
fn overflow_forces(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let t = flat_index(gid, nwg);
    if (t >= atomicLoad(&lstate[OVERFLOWS])) {
        return;
    }
    let i = overflowed[t];
    let me = cur[i];
    let f = walked_force(i, me);
    force_out[i] = vec4<f32>(f, 0.0);
}

// What the integration reads of a cell every step: centre, size, velocity
// and state, the record's first 32 bytes (one memory sector).
struct Motion {
    pos: vec3<f32>,
    size: f32,
    vel: vec3<f32>,
    mobile: u32,
}

fn motion_of(i: u32) -> Motion {
    let c = &cur[i];
    return Motion((*c).pos, (*c).size, (*c).vel, (*c).mobile);
}

// Whether this step writes whole records (lstate[WHOLE], set by `decide`,
// lists.wgsl): the first step after a re-sort or a growth, whose target
// buffers hold another order. After it both buffers hold every slot's
// frame, which only the field's re-sampling changes, so later steps write
// a cell's first 32 bytes and its view's centre alone.
fn whole_records() -> bool {
    return atomicLoad(&lstate[WHOLE]) != 0u;
}

// m x'' = F - c x' for cell i (its state m, its force f): the new state
// written to the next buffers (the frame too where `whole` or the field
// re-samples it); returns the new centre and size.
fn integrate(i: u32, m: Motion, f: vec3<f32>, whole: bool) -> vec4<f32> {
    if (m.mobile != 1u) {
        var me = cur[i];
        me.vel = vec3<f32>(0.0);
        next[i] = me;
        let fixed = vec4<f32>(me.pos, me.size);
        next_pos[i] = fixed;
        next_view[i] = cur_view[i];
        return fixed;
    }
    let accel = (f * (prm.k * m.size) - m.vel * prm.damping) / prm.mass;
    var v = m.vel + accel * prm.dt;
    let limit = prm.max_step * m.size / prm.dt;
    let v2 = dot(v, v);
    if (v2 > limit * limit) {
        v *= limit / sqrt(v2);
    }
    var x = m.pos + v * prm.dt;
    if ((prm.flags & 2u) != 0u) {
        let sd = dist_at(x);
        let margin = prm.wall_margin * m.size;
        let g2 = dot(sd.xyz, sd.xyz);
        if (sd.w > -margin && g2 > 0.0) {
            let n = sd.xyz / sqrt(g2);
            x -= n * (sd.w + margin);
            v -= n * max(dot(v, n), 0.0);
        }
    }
    var size = m.size;
    if ((prm.flags & 1u) != 0u) {
        let node = grid_nearest(x);
        size = grid_size(x);
        next[i].u = vec4<f32>(node.u.xyz, 0.0);
        next[i].v = vec4<f32>(node.v.xyz, 0.0);
        // The quaternion as the sort writes it (the same function of the
        // same axes).
        next_view[i].quat = frame_quat(node.u.xyz, node.v.xyz);
    } else if (whole) {
        next[i].u = cur[i].u;
        next[i].v = cur[i].v;
        next_view[i].quat = cur_view[i].quat;
    }
    next[i].pos = x;
    next[i].size = size;
    next[i].vel = v;
    next[i].mobile = m.mobile;
    let np = vec4<f32>(x, size);
    next_pos[i] = np;
    next_view[i].pos = np;
    return np;
}

// One step, the neighbours found by walking the buckets.
@compute @workgroup_size(64)
fn step(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = flat_index(gid, nwg);
    if (i >= prm.n) {
        return;
    }
    let me = cur[i];
    let f = walked_force(i, me);
    // Without lists no `decide` runs: whole records every step.
    _ = integrate(i, Motion(me.pos, me.size, me.vel, me.mobile), f, true);
}

var<workgroup> wg_e: array<f32, 64>;

// One step, the neighbours read from the lists (thread i steps the cell in
// slot i, whose list is row i); each workgroup's max e (lists.wgsl) goes to
// one of the E_SLOTS words of lstate.
@compute @workgroup_size(64)
fn step_listed(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(local_invocation_index) lid: u32, @builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = flat_index(gid, nwg);
    var e = 0.0;
    if (i < prm.n) {
        let m = motion_of(i);
        var f = vec3<f32>(0.0);
        if (m.mobile == 1u) {
            // The frame from the view (which the neighbours read too), not
            // the record's second half.
            f = listed_force(i, i, own_view(cur_view[i]));
        }
        e = motion_since_build(i, integrate(i, m, f, whole_records()));
    }
    reduce_motion(lid, wid, e);
}

// Cell i's e (lists.wgsl) at its new centre and size np.
fn motion_since_build(i: u32, np: vec4<f32>) -> f32 {
    let bp = build_pos[i];
    return length(np.xyz - bp.xyz) + REACH * abs(np.w - bp.w);
}

// The workgroup's max e (each thread's e) into one of the E_SLOTS words of
// lstate (all threads of the workgroup call it).
fn reduce_motion(lid: u32, wid: vec3<u32>, e: f32) {
    wg_e[lid] = e;
    workgroupBarrier();
    for (var s = 32u; s > 0u; s >>= 1u) {
        if (lid < s) {
            wg_e[lid] = max(wg_e[lid], wg_e[lid + s]);
        }
        workgroupBarrier();
    }
    if (lid == 0u) {
        atomicMax(&lstate[(wid.x + wid.y) % E_SLOTS], bitcast<u32>(wg_e[0]));
    }
}
