// Exclusive prefix scan of u32 values (bucket counts -> bucket starts):
// each workgroup scans a block of 1024 (4 per thread, Hillis-Steele over
// the 256 thread totals) and writes the block total; the host scans the
// totals the same way, level by level, and adds them back. Blocks are
// numbered wid.x + wid.y * nwg.x (2-D dispatch past 65535 workgroups);
// those past the last do nothing.

// `data` of `len` values; block totals into `sums`.
struct ScanInfo {
    len: u32,
    pad0: u32,
    pad1: u32,
    pad2: u32,
}

@group(0) @binding(0) var<uniform> scan_info: ScanInfo;
@group(0) @binding(1) var<storage, read_write> data: array<u32>;
@group(0) @binding(2) var<storage, read_write> sums: array<u32>;

var<workgroup> partial: array<u32, 256>;

fn block_index(wid: vec3<u32>, nwg: vec3<u32>) -> u32 {
    return wid.x + wid.y * nwg.x;
}

@compute @workgroup_size(256)
fn scan_blocks(@builtin(local_invocation_id) lid: vec3<u32>, @builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let block = block_index(wid, nwg);
    if (block * 1024u >= scan_info.len) {
        return;
    }
    let base = block * 1024u + lid.x * 4u;
    var v: array<u32, 4>;
    var total = 0u;
    for (var j = 0u; j < 4u; j++) {
        let idx = base + j;
        var x = 0u;
        if (idx < scan_info.len) {
            x = data[idx];
        }
        v[j] = total;
        total += x;
    }
    partial[lid.x] = total;
    workgroupBarrier();
    // Inclusive Hillis-Steele scan of the 256 thread totals.
    for (var off = 1u; off < 256u; off = off * 2u) {
        var add = 0u;
        if (lid.x >= off) {
            add = partial[lid.x - off];
        }
        workgroupBarrier();
        partial[lid.x] += add;
        workgroupBarrier();
    }
    let before = partial[lid.x] - total;
    for (var j = 0u; j < 4u; j++) {
        let idx = base + j;
        if (idx < scan_info.len) {
            data[idx] = before + v[j];
        }
    }
    if (lid.x == 255u) {
        sums[block] = partial[255];
    }
}

@compute @workgroup_size(256)
fn add_block_sums(@builtin(local_invocation_id) lid: vec3<u32>, @builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let block = block_index(wid, nwg);
    if (block * 1024u >= scan_info.len) {
        return;
    }
    let add = sums[block];
    for (var j = 0u; j < 4u; j++) {
        let idx = block * 1024u + lid.x * 4u + j;
        if (idx < scan_info.len) {
            data[idx] += add;
        }
    }
}

