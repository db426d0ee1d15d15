// Shared: the signed distance to the surface on a regular grid
// (src/geometry/distance_grid.rs, DistanceGrid; negative inside),
// trilinear with the interpolant's gradient, as DistanceGrid::
// at_with_gradient on the CPU. Bound in group 1 beside the field grid.

struct DistanceGridInfo {
    origin: vec4<f32>,   // xyz = node (0,0,0), w = spacing
    dims: vec4<u32>,     // xyz = nodes per axis, w = unused
}

@group(1) @binding(2) var<storage, read> dist_values: array<f32>;
@group(1) @binding(3) var<uniform> dist_info: DistanceGridInfo;

fn dist_value(x: u32, y: u32, z: u32) -> f32 {
    return dist_values[x + dist_info.dims.x * (y + dist_info.dims.y * z)];
}

// xyz = gradient, w = signed distance.
fn dist_at(p: vec3<f32>) -> vec4<f32> {
    let maxc = vec3<f32>(dist_info.dims.xyz - vec3<u32>(1u));
    let c = clamp((p - dist_info.origin.xyz) / dist_info.origin.w, vec3<f32>(0.0), maxc);
    let b = min(floor(c), max(maxc - vec3<f32>(1.0), vec3<f32>(0.0)));
    let f = min(c - b, vec3<f32>(1.0));
    let x0 = u32(b.x);
    let y0 = u32(b.y);
    let z0 = u32(b.z);
    let x1 = min(x0 + 1u, dist_info.dims.x - 1u);
    let y1 = min(y0 + 1u, dist_info.dims.y - 1u);
    let z1 = min(z0 + 1u, dist_info.dims.z - 1u);
    let c000 = dist_value(x0, y0, z0);
    let c100 = dist_value(x1, y0, z0);
    let c010 = dist_value(x0, y1, z0);
    let c110 = dist_value(x1, y1, z0);
    let c001 = dist_value(x0, y0, z1);
    let c101 = dist_value(x1, y0, z1);
    let c011 = dist_value(x0, y1, z1);
    let c111 = dist_value(x1, y1, z1);
    let c00 = mix(c000, c100, f.x);
    let c10 = mix(c010, c110, f.x);
    let c01 = mix(c001, c101, f.x);
    let c11 = mix(c011, c111, f.x);
    let c0 = mix(c00, c10, f.y);
    let c1 = mix(c01, c11, f.y);
    let gx = mix(mix(c100 - c000, c110 - c010, f.y), mix(c101 - c001, c111 - c011, f.y), f.z);
    let gy = mix(c10 - c00, c11 - c01, f.z);
    let gz = c1 - c0;
    return vec4<f32>(vec3<f32>(gx, gy, gz) / dist_info.origin.w, mix(c0, c1, f.z));
}
