// Stable counting sort of the cells by uniform-grid bucket (the sorted
// cell buffer): keys + counts per bucket, then (after scan.wgsl turned the
// counts into starts) a scatter that writes the cells in bucket order with
// their original ids, each bucket's cells in their previous relative order
// (so the force sums' order, and so a GPU run, repeats bit for bit).
// Prepended: shared/cells.wgsl.

@group(0) @binding(0) var<uniform> prm: PackParams;
@group(0) @binding(1) var<storage, read> cells_in: array<Cell>;
@group(0) @binding(2) var<storage, read_write> keys: array<u32>;
@group(0) @binding(3) var<storage, read_write> counts: array<atomic<u32>>;

@compute @workgroup_size(64)
fn cell_keys(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = flat_index(gid, nwg);
    if (i >= prm.n) {
        return;
    }
    // Deleted cells go to the sentinel bucket past the grid: sorted last,
    // where no bucket range reaches them.
    var k = prm.buckets;
    if (cells_in[i].mobile != DEAD) {
        k = sort_key(cells_in[i].pos, prm);
    }
    keys[i] = k;
    atomicAdd(&counts[k], 1u);
}

// Scatter into bucket order: starts = exclusive scan of the counts;
// fill counts the cells placed per bucket so far.
// (counts, zeroed again, serves as the fill counter here.)
@group(0) @binding(4) var<storage, read> starts: array<u32>;
@group(0) @binding(5) var<storage, read_write> dst: array<Cell>;
@group(0) @binding(6) var<storage, read> src_ids: array<u32>;
@group(0) @binding(7) var<storage, read_write> dst_ids: array<u32>;
@group(0) @binding(8) var<storage, read_write> dst_pos: array<vec4<f32>>;
@group(0) @binding(9) var<storage, read_write> dst_view: array<CellView>;

// Writes cell `i` of the old order into `slot` of the new one.
fn place(slot: u32, i: u32) {
    let c = cells_in[i];
    dst[slot] = c;
    dst_pos[slot] = vec4<f32>(c.pos, c.size);
    dst_view[slot] = CellView(vec4<f32>(c.pos, c.size), frame_quat(c.u.xyz, c.v.xyz));
    dst_ids[slot] = src_ids[i];
}

// The next free slot of cell i's bucket, taken in the order the threads
// arrive (bucket_order then restores the old order within the bucket).
fn claim_slot(i: u32) -> u32 {
    let k = keys[i];
    return starts[k] + atomicAdd(&counts[k], 1u);
}

// The scatter, in three passes. scatter_slots writes each cell's old
// slot into a slot of its bucket (in arrival order); bucket_order sorts
// each bucket's old slots ascending, so its cells keep their old relative
// order; gather moves the cells there.
@group(0) @binding(12) var<storage, read_write> perm: array<u32>;

@compute @workgroup_size(64)
fn scatter_slots(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = flat_index(gid, nwg);
    if (i >= prm.n) {
        return;
    }
    perm[claim_slot(i)] = i;
}

// Insertion sort of bucket k's old slots (a bucket holds a few cells). The deleted cells' key is left as it is: its slots are past the
// live count once the deletion is done, and no kernel reads them.
@compute @workgroup_size(64)
fn bucket_order(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let k = flat_index(gid, nwg);
    if (k >= prm.buckets) {
        return;
    }
    let a = starts[k];
    let b = starts[k + 1u];
    for (var s = a + 1u; s < b; s++) {
        let v = perm[s];
        var t = s;
        for (; t > a; t--) {
            let w = perm[t - 1u];
            if (w <= v) {
                break;
            }
            perm[t] = w;
        }
        perm[t] = v;
    }
}

@compute @workgroup_size(64)
fn gather(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let s = flat_index(gid, nwg);
    if (s >= prm.n) {
        return;
    }
    place(s, perm[s]);
}
