// Smoke kernel: proves a compute device works end to end (upload, dispatch,
// read back). Dispatch: one invocation per element, workgroups of
// WORKGROUP_SIZE (64, src/gpu/mod.rs). Bindings: 0 = input f32 array
// (read), 1 = output f32 array (read_write); out[i] = 2 * in[i] + 1.

@group(0) @binding(0) var<storage, read> input: array<f32>;
@group(0) @binding(1) var<storage, read_write> output: array<f32>;

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) id: vec3<u32>) {
    let i = id.x;
    if (i < arrayLength(&input)) {
        output[i] = 2.0 * input[i] + 1.0;
    }
}
