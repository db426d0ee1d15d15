// Counting sort of the cells by uniform-grid bucket (the sorted cell
// buffer): keys + counts per bucket (or per sub-bucket, PackParams.sub),
// then (after scan.wgsl turned the counts into starts) a scatter that
// writes the cells in key order with their original ids. Prepended:
// shared/cells.wgsl.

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
    var k = prm.buckets * prm.sub * prm.sub * prm.sub;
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
// arrive (both scatters claim slots this way).
fn claim_slot(i: u32) -> u32 {
    let k = keys[i];
    return starts[k] + atomicAdd(&counts[k], 1u);
}

// The fast scatter: each cell into the next free slot of its bucket.
// Within a bucket the cells land in the order the threads arrive, so the
// order (and the force sums' rounding after it) can differ from run to run.
@compute @workgroup_size(64)
fn scatter(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = flat_index(gid, nwg);
    if (i >= prm.n) {
        return;
    }
    place(claim_slot(i), i);
}

// The stable scatter (the default: a stable counting sort, the same order
// on every run), in three passes. scatter_slots writes each cell's old
// slot into a slot of its bucket (in arrival order); bucket_order sorts
// each bucket's old slots ascending, so its cells keep their old relative
// order; gather moves the cells there. Costs an extra 4-byte write and
// read a cell and one thread a key over the fast scatter.
@group(0) @binding(12) var<storage, read_write> perm: array<u32>;

@compute @workgroup_size(64)
fn scatter_slots(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = flat_index(gid, nwg);
    if (i >= prm.n) {
        return;
    }
    perm[claim_slot(i)] = i;
}

// Insertion sort of key k's old slots (a bucket or sub-bucket holds a few
// cells). The deleted cells' key is left as it is: its slots are past the
// live count once the deletion is done, and no kernel reads them.
@compute @workgroup_size(64)
fn bucket_order(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let k = flat_index(gid, nwg);
    if (k >= prm.buckets * prm.sub * prm.sub * prm.sub) {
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

// The thread order of the listed kernels (shared/order.wgsl), after the
// scatter: the buckets taken tile by tile (tiles of T^3 buckets, T =
// prm.tile, tiles and the buckets in a tile in x-fastest order), each
// bucket's cells in slot order, the deleted cells last. Order key k <
// order_keys() is local bucket k % T^3 of tile k / T^3 (pads past the
// grid's edge hold no cells); key order_keys() stands for the deleted
// cells. order_counts writes each key's cell count to order_starts, which
// scan.wgsl turns into starts; order_fill writes the slots.
@group(0) @binding(10) var<storage, read_write> order_starts: array<u32>;
@group(0) @binding(11) var<storage, read_write> order_out: array<u32>;

fn tile_grid() -> vec3<u32> {
    let t = prm.tile;
    return (prm.dims + vec3<u32>(t - 1u)) / t;
}

fn order_keys() -> u32 {
    let g = tile_grid();
    return g.x * g.y * g.z * prm.tile * prm.tile * prm.tile;
}

// Slots [x, y) of order key k's cells (empty for a pad).
fn order_range(k: u32) -> vec2<u32> {
    let s3 = prm.sub * prm.sub * prm.sub;
    if (k == order_keys()) {
        let d = prm.buckets * s3;
        return vec2<u32>(starts[d], starts[d + 1u]);
    }
    let t = prm.tile;
    let t3 = t * t * t;
    let g = tile_grid();
    let tile = k / t3;
    let l = k % t3;
    let c = vec3<u32>(tile % g.x, (tile / g.x) % g.y, tile / (g.x * g.y)) * t + vec3<u32>(l % t, (l / t) % t, l / (t * t));
    if (any(c >= prm.dims)) {
        return vec2<u32>(0u);
    }
    let b = c.x + prm.dims.x * (c.y + prm.dims.y * c.z);
    return vec2<u32>(starts[b * s3], starts[(b + 1u) * s3]);
}

@compute @workgroup_size(64)
fn order_counts(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let k = flat_index(gid, nwg);
    if (k > order_keys()) {
        return;
    }
    let r = order_range(k);
    order_starts[k] = r.y - r.x;
}

@compute @workgroup_size(64)
fn order_fill(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let k = flat_index(gid, nwg);
    if (k > order_keys()) {
        return;
    }
    let r = order_range(k);
    let at = order_starts[k];
    for (var s = r.x; s < r.y; s++) {
        order_out[at + s - r.x] = s;
    }
}
