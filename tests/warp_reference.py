"""Reference kernels for hexpack's packing model, written independently in
NVIDIA Warp (PyPI warp-lang), run on Warp's CPU device in CI.

The model (paper Section 6, hexpack src/packing/model.rs): a cell of edge
length d, centre x and frame (u, v, w) has a main bubble of diameter d and
eight sub-bubbles of diameter (sqrt 3 - 1) d at x + R (+-d/2)^3. Between a
main bubble A and a bubble B with radii rA, rB, w = |xB - xA| / (rA + rB)
and f(w) = 1.25 w^3 - 2.375 w^2 + 1.125 on [0, 1.5], 0 beyond, acting on A
along xA - xB. The reciprocal form adds, for the pair (A, B), half of B's
sub-bubbles' push on A's main bubble minus half of A's sub-bubbles' push on
B's main bubble. One step of m x'' = k d F - c x' is semi-implicit Euler
with the speed capped at max_step d / dt.

All pairs are visited (no neighbour search), in float64.

Usage: python warp_reference.py CELLS.txt OUT.txt
CELLS.txt: a line "k mass damping dt max_step model" (model 0 paper, 1
reciprocal), then one line per cell: x y z d ux uy uz vx vy vz wx wy wz
mobile vx vy vz. OUT.txt: one line per cell: fx fy fz x' y' z' vx' vy' vz'.
"""

import sys

import numpy as np
import warp as wp

# float64 constants (a bare Python float in a kernel is float32).
SUB_HALF = wp.constant(wp.float64(0.5 * 0.7320508075688772))
W_MAX = wp.constant(wp.float64(1.5))


@wp.func
def bubble(w: wp.float64) -> wp.float64:
    if w < wp.float64(0.0) or w > W_MAX:
        return wp.float64(0.0)
    return (wp.float64(1.25) * w - wp.float64(2.375)) * w * w + wp.float64(1.125)


@wp.func
def subs_on_main(x_recv: wp.vec3d, d_recv: wp.float64, x_own: wp.vec3d, d_own: wp.float64, u: wp.vec3d, v: wp.vec3d, w: wp.vec3d) -> wp.vec3d:
    # Push of the own cell's eight sub-bubbles on the receiving main bubble.
    total = wp.vec3d(wp.float64(0.0), wp.float64(0.0), wp.float64(0.0))
    half = wp.float64(0.5) * d_own
    rsum = wp.float64(0.5) * d_recv + SUB_HALF * d_own
    for c in range(8):
        sx = wp.float64(1.0) if (c & 1) != 0 else wp.float64(-1.0)
        sy = wp.float64(1.0) if (c & 2) != 0 else wp.float64(-1.0)
        sz = wp.float64(1.0) if (c & 4) != 0 else wp.float64(-1.0)
        corner = x_own + (u * sx + v * sy + w * sz) * half
        diff = x_recv - corner
        l = wp.length(diff)
        if l > wp.float64(0.0) and l < W_MAX * rsum:
            total = total + diff * (bubble(l / rsum) / l)
    return total


@wp.kernel
def forces(
    x: wp.array(dtype=wp.vec3d),
    d: wp.array(dtype=wp.float64),
    u: wp.array(dtype=wp.vec3d),
    v: wp.array(dtype=wp.vec3d),
    w: wp.array(dtype=wp.vec3d),
    mobile: wp.array(dtype=wp.int32),
    model: int,
    out: wp.array(dtype=wp.vec3d),
):
    i = wp.tid()
    f = wp.vec3d(wp.float64(0.0), wp.float64(0.0), wp.float64(0.0))
    if mobile[i] != 0:
        for j in range(x.shape[0]):
            if j != i:
                rel = x[i] - x[j]
                dist = wp.length(rel)
                if dist > wp.float64(0.0):
                    f = f + rel * (bubble(dist / (wp.float64(0.5) * (d[i] + d[j]))) / dist)
                    from_j = subs_on_main(x[i], d[i], x[j], d[j], u[j], v[j], w[j])
                    if model == 0:
                        f = f + from_j
                    else:
                        from_i = subs_on_main(x[j], d[j], x[i], d[i], u[i], v[i], w[i])
                        f = f + (from_j - from_i) * wp.float64(0.5)
    out[i] = f


@wp.kernel
def step(
    x: wp.array(dtype=wp.vec3d),
    vel: wp.array(dtype=wp.vec3d),
    d: wp.array(dtype=wp.float64),
    f: wp.array(dtype=wp.vec3d),
    mobile: wp.array(dtype=wp.int32),
    k: wp.float64,
    mass: wp.float64,
    damping: wp.float64,
    dt: wp.float64,
    max_step: wp.float64,
    x_out: wp.array(dtype=wp.vec3d),
    v_out: wp.array(dtype=wp.vec3d),
):
    i = wp.tid()
    if mobile[i] == 0:
        x_out[i] = x[i]
        v_out[i] = wp.vec3d(wp.float64(0.0), wp.float64(0.0), wp.float64(0.0))
        return
    a = (f[i] * (k * d[i]) - vel[i] * damping) / mass
    nv = vel[i] + a * dt
    limit = max_step * d[i] / dt
    s = wp.length(nv)
    if s > limit:
        nv = nv * (limit / s)
    v_out[i] = nv
    x_out[i] = x[i] + nv * dt


def main():
    src, dst = sys.argv[1], sys.argv[2]
    with open(src) as fh:
        k, mass, damping, dt, max_step, model = (float(t) for t in fh.readline().split())
    a = np.loadtxt(src, skiprows=1, ndmin=2)
    wp.init()
    dev = "cpu"
    vec = lambda cols: wp.array(a[:, cols].copy(), dtype=wp.vec3d, device=dev)
    x, u, v, w, vel = vec([0, 1, 2]), vec([4, 5, 6]), vec([7, 8, 9]), vec([10, 11, 12]), vec([14, 15, 16])
    d = wp.array(a[:, 3].copy(), dtype=wp.float64, device=dev)
    mobile = wp.array(a[:, 13].astype(np.int32), dtype=wp.int32, device=dev)
    n = a.shape[0]
    f = wp.zeros(n, dtype=wp.vec3d, device=dev)
    wp.launch(forces, dim=n, inputs=[x, d, u, v, w, mobile, int(model)], outputs=[f], device=dev)
    xo = wp.zeros(n, dtype=wp.vec3d, device=dev)
    vo = wp.zeros(n, dtype=wp.vec3d, device=dev)
    wp.launch(step, dim=n, inputs=[x, vel, d, f, mobile, k, mass, damping, dt, max_step], outputs=[xo, vo], device=dev)
    np.savetxt(dst, np.hstack([f.numpy(), xo.numpy(), vo.numpy()]), fmt="%.17g")


if __name__ == "__main__":
    main()
