// Neighbour lists (Verlet lists) for the step kernel (bubbles.wgsl,
// step_listed): each cell's list holds the cells within its reach plus a
// skin, in the walk's slot order, so that a step reads a list instead of
// walking the buckets and testing every candidate. A list stays exact while
// no pair it leaves out can have come within reach: with e = |x - x0| +
// REACH |d - d0| per cell (x0, d0 its centre and size when the lists were
// built), a pair's distance shrinks by at most e_a + e_b and its reach grows
// by at most as much, so the lists hold while 2 max e <= skin. The step
// kernel reduces max e; `decide` turns it into the workgroup counts of
// `build_lists`'s indirect dispatch (none when the lists hold), so the
// lists are rebuilt on the device exactly when needed, without a readback. A re-sort moves every slot, so it ends with
// `invalidate` (max e set to infinity). A list longer than its room keeps
// its true count and its slot in `overflowed`; for those cells alone a
// separate kernel (bubbles.wgsl, overflow_forces, dispatched by
// `overflow_args`) walks the buckets before the step, which reads their
// forces back: the step kernel carries no walk, and so no walk's
// registers.
//
// Encoding: the entries ascend (the walk visits rows, and slots within
// rows, in slot order), so each is stored as its 16-bit step from the one
// before (from 0xffffffff for the first, so no step is 0); a step past
// 0xffff is stored as a 0 then the slot's low and high halves. Halves
// 2m and 2m + 1 of list row t share word m * list_stride + t (low half
// first): neighbouring lanes read neighbouring words, and a thread writes
// only its own words. Row t is the list of the cell in slot t; its count
// is ncount[t]. Counts and room are in halves.
// Prepended: shared/cells.wgsl, shared/buckets.wgsl, and the lists' state
// words (E_SLOTS, BUILDS, OVERFLOWS, DRIFT, WHOLE; src/packing/gpu/layout.rs,
// ListState).

// lstate words: 0 .. E_SLOTS the step's max e per workgroup (spread over
// slots against atomic contention), then the builds so far and the lists
// that overflowed their room at the last build, then DRIFT: a bound on how
// far any cell has moved since the last re-sort (an f32), which the
// build's walk reaches beyond the reach and skin, then WHOLE: whether the
// coming step writes whole records (bubbles.wgsl, whole_records: after a
// re-sort or a growth).

@group(0) @binding(0) var<uniform> prm: PackParams;
@group(0) @binding(1) var<storage, read> cur_pos: array<vec4<f32>>;
@group(0) @binding(2) var<storage, read> starts: array<u32>;
@group(0) @binding(3) var<storage, read_write> nlist: array<u32>;
@group(0) @binding(4) var<storage, read_write> ncount: array<u32>;
@group(0) @binding(5) var<storage, read_write> build_pos: array<vec4<f32>>;
@group(0) @binding(6) var<storage, read_write> lstate: array<atomic<u32>>;
@group(0) @binding(7) var<storage, read> cur_cells: array<Cell>;
// Indirect dispatch arguments: words 0..3 the build's workgroup counts
// (none when no rebuild is due, so a step without one launches no build
// threads), 4..7 overflow_forces' (one thread an overflowed list).
@group(0) @binding(10) var<storage, read_write> build_args: array<u32>;
// The slots whose lists overflowed at the last build, in no order
// (lstate[OVERFLOWS] of them).
@group(0) @binding(11) var<storage, read_write> overflowed: array<u32>;

// The 2-D workgroup grid of src/gpu/dispatch.rs, groups(), for `threads`
// threads in workgroups of 64, as dispatch arguments at word `at`.
fn write_groups(at: u32, threads: u32, on: bool) {
    let g = max((threads + 63u) / 64u, 1u);
    var gx = g;
    var gy = 1u;
    if (g > 65535u) {
        gx = 65535u;
        gy = (g + 65534u) / 65535u;
    }
    build_args[at] = select(0u, gx, on);
    build_args[at + 1u] = select(0u, gy, on);
    build_args[at + 2u] = 1u;
}

// One thread: whether the last step's max e calls for a rebuild (NaN
// does), as the build's dispatch arguments; the max e slots emptied for
// the next step. At a rebuild the drift bound grows by max e, the motion
// since the last build (right after a re-sort max e is infinite and the
// drift zero: the cells are where they were sorted).
@compute @workgroup_size(1)
fn decide() {
    var m = 0u;
    for (var s = 0u; s < E_SLOTS; s++) {
        m = max(m, atomicLoad(&lstate[s]));
        atomicStore(&lstate[s], 0u);
    }
    let e = bitcast<f32>(m);
    let rebuild = !(2.0 * e <= prm.skin);
    // Max e infinite (or NaN): the lists were invalidated since the last
    // step, by a re-sort or a growth, after which the step's target
    // buffers hold another order.
    atomicStore(&lstate[WHOLE], select(0u, 1u, m >= 0x7f800000u));
    write_groups(0u, prm.n, rebuild);
    if (rebuild) {
        atomicAdd(&lstate[BUILDS], 1u);
        atomicStore(&lstate[OVERFLOWS], 0u);
        if (m != 0x7f800000u) {
            let drift = bitcast<f32>(atomicLoad(&lstate[DRIFT]));
            atomicStore(&lstate[DRIFT], bitcast<u32>(drift + e));
        }
    }
}

// One thread, after the build (or none): overflow_forces' arguments, one
// thread an overflowed list (none when no list overflowed).
@compute @workgroup_size(1)
fn overflow_args() {
    let count = atomicLoad(&lstate[OVERFLOWS]);
    write_groups(4u, count, count > 0u);
}

// One thread, after a re-sort: the lists name old slots, so the next step
// rebuilds them; no cell has moved since the sort.
@compute @workgroup_size(1)
fn invalidate() {
    atomicStore(&lstate[0], 0x7f800000u);
    atomicStore(&lstate[DRIFT], 0u);
}

// One of a list's two segments being written, as (h, end, word, prev): the
// next half's index (over the whole list), the end of its room, the word
// being filled and the last slot written (steps count from it). A vector,
// so the build picks a segment with one select and appends at one place.
fn segment(start: u32, end: u32) -> vec4<u32> {
    return vec4<u32>(start, end, 0u, 0xffffffffu);
}

// Appends half v to segment s of list row `row`; the word goes out when
// both its halves are in (segments start at even halves), nothing past the
// room.
fn put_half(row: u32, s: vec4<u32>, v: u32) -> vec4<u32> {
    var t = s;
    let k = s.x;
    if ((k & 1u) == 0u) {
        t.z = v;
    } else {
        t.z |= v << 16u;
        if (k < s.y) {
            nlist[(k >> 1u) * prm.list_stride + row] = t.z;
        }
    }
    t.x = k + 1u;
    return t;
}

// Appends slot j (above the last) as its step, or an escape and its halves.
fn append(row: u32, s: vec4<u32>, j: u32) -> vec4<u32> {
    let step = j - s.w;
    var t = s;
    if (step <= 0xffffu) {
        t = put_half(row, t, step);
    } else {
        t = put_half(row, t, 0u);
        t = put_half(row, t, j & 0xffffu);
        t = put_half(row, t, j >> 16u);
    }
    t.w = j;
    return t;
}

// Writes a last word holding one half.
fn flush(row: u32, s: vec4<u32>) {
    if ((s.x & 1u) == 1u && s.x <= s.y) {
        nlist[(s.x >> 1u) * prm.list_stride + row] = s.z;
    }
}

// Cell i's list: the cells within REACH max(d_i, d_j) + skin (coincident
// ones too: they may part), in the walk's order (bucket rows, then slots),
// found among the buckets within reach + skin + drift of the cell (a cell
// sits in the bucket of where it was at the re-sort; the bucket side
// allows for the most drift the re-sort interval permits, and the walk
// reaches only as far as the cells have actually drifted),
// in two segments: first those within reach now (the `list_near` halves
// of room at the start), then those only within the skin (the rest of the
// room). Neighbouring lanes thus mostly meet an entry within reach at the
// same point of their lists, and run the pair force together, instead of
// each waiting on the others' pair forces entry by entry. Fixed cells
// feel no force and get an empty list. ncount holds the near segment's
// halves in its low 16 bits, the far one's above.
@compute @workgroup_size(64)
fn build_lists(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    // Thread i builds the list of the cell in slot i (row i).
    let i = flat_index(gid, nwg);
    if (i >= prm.n) {
        return;
    }
    let row = i;
    let mp = cur_pos[i];
    build_pos[i] = mp;
    var near = segment(0u, prm.list_near);
    var far = segment(prm.list_near, prm.list_width);
    if (cur_cells[i].mobile == 1u) {
        let c = vec3<i32>(bucket_coords(mp.xyz, prm));
        let t = bucket_point(mp.xyz);
        let drift = bitcast<f32>(atomicLoad(&lstate[DRIFT]));
        let radius = min(f32(prm.span), (prm.reach_max + prm.skin + drift) / prm.h) + 1e-2;
        for (var r = 0u; r < neighbourhood_rows(); r++) {
            let slots = row_slots_near(t, c, r, radius);
            for (var j = slots.x; j < slots.y; j++) {
                let op = cur_pos[j];
                let rel = mp.xyz - op.xyz;
                let d2 = dot(rel, rel);
                let reach = REACH * max(mp.w, op.w);
                let listed = reach + prm.skin;
                if (j != i && d2 < listed * listed) {
                    let to_near = d2 < reach * reach;
                    let t = append(row, select(far, near, to_near), j);
                    near = select(near, t, to_near);
                    far = select(t, far, to_near);
                }
            }
        }
    }
    flush(row, near);
    flush(row, far);
    let count_near = near.x;
    let count_far = far.x - prm.list_near;
    let counts = min(count_near, 0xffffu) | (min(count_far, 0xffffu) << 16u);
    ncount[row] = counts;
    if (list_overflowed(counts, prm)) {
        // Each slot is counted once a build, so the index stays below n.
        overflowed[atomicAdd(&lstate[OVERFLOWS], 1u)] = i;
    }
}
