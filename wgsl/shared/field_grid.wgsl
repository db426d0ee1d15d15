// Shared type: one node of the background field grid (src/field/grid.rs,
// GridNode). u = (u.x, u.y, u.z, edge length d), v = (v.x, v.y, v.z, 0);
// w = cross(u.xyz, v.xyz). Frames are read from the nearest node
// (zeroth-order interpolation, paper Section 5).

struct GridNode {
    u: vec4<f32>,
    v: vec4<f32>,
}

struct FieldGridInfo {
    origin: vec4<f32>,   // xyz = node (0,0,0), w = spacing
    dims: vec4<u32>,     // xyz = nodes per axis, w = unused
}

@group(0) @binding(0) var<storage, read> grid_nodes: array<GridNode>;
@group(0) @binding(1) var<uniform> grid_info: FieldGridInfo;

fn grid_nearest(p: vec3<f32>) -> GridNode {
    let maxc = vec3<f32>(grid_info.dims.xyz - vec3<u32>(1u));
    let c = clamp(floor((p - grid_info.origin.xyz) / grid_info.origin.w + vec3<f32>(0.5)), vec3<f32>(0.0), maxc);
    let i = u32(c.x) + grid_info.dims.x * (u32(c.y) + grid_info.dims.y * u32(c.z));
    return grid_nodes[i];
}
