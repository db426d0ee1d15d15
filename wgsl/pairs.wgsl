// Each pair's force found once (Newton's third law; the reciprocal and
// main-only models, whose pair forces are equal and opposite: paper
// Section 6's main bubble force is, and the reciprocal model's sub-bubble
// term is half B's push on A minus half A's push on B by construction).
// The lists hold each pair once (lists.wgsl, flags bit 2): every cell lists
// the cells of higher slots, a fixed cell only the moving ones (fixed
// cells feel no force, but give their moving neighbours their share).
// `pair_forces` sums a cell's listed pairs in order, adds the sum to the
// cell's own entry of `pair_acc` and the opposite of each pair to the
// other cell's (float atomics: the adds land in any order, to rounding the
// same sum); `integrate_pairs` reads the entry, empties it for the next
// step and integrates as step_listed does. About half the pair forces of
// step_listed, for an atomic add of three floats a pair.
// Overflowed lists: `overflow_pairs` walks the buckets for those cells (their
// full force, into force_out) and adds the opposite of each pair's force to
// the cells of higher slots, which do not list them; their own pair_acc
// entries are ignored (their list-holding neighbours of lower slots added
// pairs the walk has counted). A fixed cell's list may overflow too: its
// walk's own force is then unused, its scatter not.
// Appended to bubbles.wgsl (and what it prepends); compiled only where the
// adapter has float atomics (wgpu's SHADER_FLOAT32_ATOMIC).

// Each slot's force: its own listed pairs' sum and the opposites of its
// lower neighbours' pair forces, x, y, z at 4 i .. 4 i + 2 (16 bytes a
// cell), zero between steps.
@group(0) @binding(14) var<storage, read_write> pair_acc: array<atomic<f32>>;

// The pair force on `own` from the cell (centre and size op, frame qb)
// within reach, in world coordinates.
fn pair_world(rel: vec3<f32>, own: Own, op: vec4<f32>, qb: vec4<f32>) -> vec3<f32> {
    var a = Acc(vec3<f32>(0.0), vec3<f32>(0.0));
    add_pair(&a, rel, dot(rel, rel), own, op, qb);
    return total(own, a);
}

// Adds f to slot j's accumulator.
fn accumulate(j: u32, f: vec3<f32>) {
    atomicAdd(&pair_acc[4u * j], f.x);
    atomicAdd(&pair_acc[4u * j + 1u], f.y);
    atomicAdd(&pair_acc[4u * j + 2u], f.z);
}

// Adds -f, the pair force on slot j, to its accumulator.
fn scatter(j: u32, f: vec3<f32>) {
    accumulate(j, -f);
}

// The pair forces on `own` (cell i, its list in row `row`) from its listed
// cells within reach now over halves h0 .. h1 (one segment), each also
// scattered to the other cell; read as add_segment reads.
fn pair_segment(i: u32, row: u32, h0: u32, h1: u32, own: Own) -> vec3<f32> {
    var sum = vec3<f32>(0.0);
    if (h0 >= h1) {
        return sum;
    }
    var e = open_entries(row, h0, h1);
    loop {
        if (PROBE == 4u) {
            sum += e.v.pos.xyz * 1e-30;
        } else if (within_reach(i, own.pos, e.j, e.v.pos)) {
            let f = pair_world(own.pos.xyz - e.v.pos.xyz, own, e.v.pos, e.v.quat);
            sum += f;
            scatter(e.j, f);
        }
        if (!next_entry(row, &e)) {
            break;
        }
    }
    return sum;
}

// Each cell's listed pair forces (a moving cell's own share of its total)
// into its pair_acc entry, their opposites into the other cells' (a fixed
// cell's list is there for these alone).
@compute @workgroup_size(64)
fn pair_forces(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let row = flat_index(gid, nwg);
    if (row >= prm.n) {
        return;
    }
    let i = thread_slot(row);
    let counts = ncount[row];
    if (list_overflowed(counts, prm)) {
        return;
    }
    // The cell's view, not its 64-byte record: the pair forces need its
    // centre, size and frame alone (whether it moves matters only to the
    // integration, which ignores a fixed cell's own share).
    let own = own_view(cur_view[i]);
    if (PROBE == 5u) {
        accumulate(i, own.pos.xyz * 1e-30);
        return;
    }
    let f = pair_segment(i, row, 0u, counts & 0xffffu, own) + pair_segment(i, row, prm.list_near, prm.list_near + (counts >> 16u), own);
    // The own share joins the others' in the accumulator (whose line the
    // neighbours' adds keep in the cache), instead of a store to force_out
    // and a load back.
    accumulate(i, f);
}

// The whole force on each cell whose list overflowed, by the walk, into
// force_out; the opposites of its pairs with higher slots into their
// pair_acc entries (one thread an overflowed slot, as overflow_forces).
@compute @workgroup_size(64)
fn overflow_pairs(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let t = flat_index(gid, nwg);
    if (t >= atomicLoad(&lstate[OVERFLOWS])) {
        return;
    }
    let i = overflowed[t];
    let me = cur[i];
    let own = own_cell(i, me);
    let mp = own.pos;
    let c = vec3<i32>(bucket_coords(mp.xyz, prm));
    let tp = bucket_point(mp.xyz);
    let radius = f32(prm.span) + 1e-2;
    var sum = vec3<f32>(0.0);
    for (var r = 0u; r < neighbourhood_rows(); r++) {
        let slots = row_slots_near(tp, c, r, radius);
        for (var j = slots.x; j < slots.y; j++) {
            if (within_reach(i, mp, j, cur_pos[j])) {
                let v = cur_view[j];
                let f = pair_world(mp.xyz - v.pos.xyz, own, v.pos, v.quat);
                sum += f;
                if (j > i) {
                    scatter(j, f);
                }
            }
        }
    }
    force_out[i] = vec4<f32>(sum, 0.0);
}

// One step's integration: a moving cell's force is its own share plus its
// pair_acc entry (or, where its list overflowed, the walk's force alone);
// every slot's entry emptied; max e reduced as step_listed does.
@compute @workgroup_size(64)
fn integrate_pairs(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(local_invocation_index) lid: u32, @builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let row = flat_index(gid, nwg);
    var e = 0.0;
    if (row < prm.n) {
        let i = thread_slot(row);
        let m = motion_of(i);
        let r = vec3<f32>(atomicLoad(&pair_acc[4u * i]), atomicLoad(&pair_acc[4u * i + 1u]), atomicLoad(&pair_acc[4u * i + 2u]));
        atomicStore(&pair_acc[4u * i], 0.0);
        atomicStore(&pair_acc[4u * i + 1u], 0.0);
        atomicStore(&pair_acc[4u * i + 2u], 0.0);
        var f = vec3<f32>(0.0);
        if (m.mobile == 1u) {
            f = select(r, force_out[i].xyz, list_overflowed(ncount[row], prm));
        }
        e = motion_since_build(i, integrate(i, m, f, whole_records()));
    }
    reduce_motion(lid, wid, e);
}
