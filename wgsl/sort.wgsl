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

@compute @workgroup_size(64)
fn scatter(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = flat_index(gid, nwg);
    if (i >= prm.n) {
        return;
    }
    let k = keys[i];
    let slot = starts[k] + atomicAdd(&counts[k], 1u);
    let c = cells_in[i];
    dst[slot] = c;
    dst_pos[slot] = vec4<f32>(c.pos, c.size);
    dst_view[slot] = CellView(vec4<f32>(c.pos, c.size), frame_quat(c.u.xyz, c.v.xyz));
    dst_ids[slot] = src_ids[i];
}
