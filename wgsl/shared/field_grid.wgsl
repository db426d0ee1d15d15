// Shared type: one node of the background field grid (src/field/grid.rs,
// GridNode). u = (u.x, u.y, u.z, edge length d), v = (v.x, v.y, v.z, 0);
// w = cross(u.xyz, v.xyz). Frames are read from the nearest node
// (zeroth-order interpolation, paper Section 5), sizes trilinearly, as
// FieldGrid::at does on the CPU. Bound in group 1 (group 0 is the kernel's
// own).

struct GridNode {
    u: vec4<f32>,
    v: vec4<f32>,
}

struct FieldGridInfo {
    origin: vec4<f32>,   // xyz = node (0,0,0), w = spacing
    dims: vec4<u32>,     // xyz = nodes per axis, w = unused
}

@group(1) @binding(0) var<storage, read> grid_nodes: array<GridNode>;
@group(1) @binding(1) var<uniform> grid_info: FieldGridInfo;

fn grid_nearest(p: vec3<f32>) -> GridNode {
    let maxc = vec3<f32>(grid_info.dims.xyz - vec3<u32>(1u));
    let c = clamp(floor((p - grid_info.origin.xyz) / grid_info.origin.w + vec3<f32>(0.5)), vec3<f32>(0.0), maxc);
    let i = u32(c.x) + grid_info.dims.x * (u32(c.y) + grid_info.dims.y * u32(c.z));
    return grid_nodes[i];
}

fn grid_node(x: u32, y: u32, z: u32) -> GridNode {
    return grid_nodes[x + grid_info.dims.x * (y + grid_info.dims.y * z)];
}

// Trilinear edge length at p (FieldGrid::size_at).
fn grid_size(p: vec3<f32>) -> f32 {
    let maxc = vec3<f32>(grid_info.dims.xyz - vec3<u32>(1u));
    let c = clamp((p - grid_info.origin.xyz) / grid_info.origin.w, vec3<f32>(0.0), maxc);
    let b = floor(c);
    let f = c - b;
    let x0 = u32(b.x);
    let y0 = u32(b.y);
    let z0 = u32(b.z);
    let x1 = min(x0 + 1u, grid_info.dims.x - 1u);
    let y1 = min(y0 + 1u, grid_info.dims.y - 1u);
    let z1 = min(z0 + 1u, grid_info.dims.z - 1u);
    let c00 = mix(grid_node(x0, y0, z0).u.w, grid_node(x1, y0, z0).u.w, f.x);
    let c10 = mix(grid_node(x0, y1, z0).u.w, grid_node(x1, y1, z0).u.w, f.x);
    let c01 = mix(grid_node(x0, y0, z1).u.w, grid_node(x1, y0, z1).u.w, f.x);
    let c11 = mix(grid_node(x0, y1, z1).u.w, grid_node(x1, y1, z1).u.w, f.x);
    return mix(mix(c00, c10, f.y), mix(c01, c11, f.y), f.z);
}
