"""hexpack against Gmsh on one part, back to back (issue 31).

    .venv/bin/python benches/vs_gmsh.py [PART.stl] [NODES,...] [--hexdom] [--repeat=N]

For each node count: hexpack's whole `mesh --backend cpu` (file written),
then Gmsh 4's HXT tet mesh (`Mesh.Algorithm3D = 10`, two threads) of the
same STL at a size giving about as many nodes, and with `--hexdom` Gmsh's
hex-dominant mode (`Mesh.Algorithm3D = 9`, its packing of
parallelepipeds, recombined into hexes: `Mesh.Recombine3DAll = 1`).
Every tool runs in its own process, timed from start to file written
(Gmsh's time includes reading the STL and rebuilding surfaces from it:
`classifySurfaces` + `createGeometry`, as a user meshing an STL must).

Gmsh's element size is calibrated before the timed runs (two untimed
HXT runs, scaling the size by the cube root of the node-count ratio).
Each tool then runs N times (`--repeat`, default 3), interleaved, and each
is timed by its fastest run: on a shared machine the other tenants only
ever add time, so the minimum is the figure least moved by them. The ratio
printed is hexpack's time over Gmsh's, from the same session.
"""

import json
import math
import os
import re
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)


def gmsh_child(stl, h, algo, hexdom, out):
    """Runs in a child process: one Gmsh mesh, prints JSON {nodes, seconds}."""
    t0 = time.perf_counter()
    import gmsh

    gmsh.initialize(["gmsh", "-nopopup"])
    gmsh.option.setNumber("General.Terminal", 0)
    gmsh.option.setNumber("General.NumThreads", 2)
    gmsh.merge(stl)
    # Surfaces from the STL triangles split at sharp edges (40 degrees),
    # reparametrised so Gmsh can remesh them at the asked size.
    gmsh.model.mesh.classifySurfaces(math.radians(40), True, True, math.pi)
    gmsh.model.mesh.createGeometry()
    surfaces = [s[1] for s in gmsh.model.getEntities(2)]
    loop = gmsh.model.geo.addSurfaceLoop(surfaces)
    gmsh.model.geo.addVolume([loop])
    gmsh.model.geo.synchronize()
    gmsh.option.setNumber("Mesh.MeshSizeMin", h)
    gmsh.option.setNumber("Mesh.MeshSizeMax", h)
    gmsh.option.setNumber("Mesh.Algorithm3D", algo)
    if hexdom:
        gmsh.option.setNumber("Mesh.Recombine3DAll", 1)
    gmsh.model.mesh.generate(3)
    gmsh.write(out)
    if hexdom:
        kinds, tags, _ = gmsh.model.mesh.getElements(3)
        hexes = sum(len(t) for k, t in zip(kinds, tags) if k == 5)
        if hexes == 0:
            raise SystemExit("Gmsh's hex-dominant mode made no hexes")
    nodes = len(gmsh.model.mesh.getNodes()[0])
    gmsh.finalize()
    print(json.dumps({"nodes": nodes, "seconds": time.perf_counter() - t0}))


# Seconds after which a Gmsh child is given up (a hex-dominant run of 20k
# nodes takes 10-35 s on this 2-core machine).
GMSH_TIMEOUT = 150


def run_gmsh(stl, h, algo=10, hexdom=False):
    """One Gmsh run in a child process. Its packing mode (9) now and then
    crashes for a given size, and near 8k nodes of the mechanical part at
    every size within 6 %; then again at sizes 2 % apart, out to 12 %
    (None: it crashed at all of them). The node count it reports shows
    how far the size that ran is from the one asked."""
    factors = (1.0, 0.98, 1.02, 0.96, 1.04, 0.94, 1.06, 0.92, 1.08, 0.90, 1.10, 0.88, 1.12)
    for factor in factors:
        with tempfile.TemporaryDirectory() as d:
            out = os.path.join(d, "g.msh")
            cmd = [sys.executable, os.path.abspath(__file__), "--child", stl, repr(h * factor), str(algo), str(int(hexdom)), out]
            # In the temporary folder: the packing mode writes a debug file
            # (new_points.pos) into the working directory.
            try:
                r = subprocess.run(cmd, capture_output=True, text=True, cwd=d, timeout=GMSH_TIMEOUT)
            except subprocess.TimeoutExpired:
                # It hangs as well as crashes (near 8k nodes of the
                # mechanical part, 2026-12-24): treated alike.
                print(f"Gmsh ran past {GMSH_TIMEOUT} s at size {h * factor}; trying another size", file=sys.stderr)
                continue
            # Gmsh may print to stdout itself: the report is the last line
            # that is a JSON object.
            report = next((line for line in reversed(r.stdout.splitlines()) if line.startswith("{")), None)
            if r.returncode == 0 and report is not None:
                return {**json.loads(report), "h": h * factor}
    print(f"Gmsh failed {len(factors)} times near size {h}", file=sys.stderr)
    return None


def run_hexpack(exe, stl, nodes):
    with tempfile.TemporaryDirectory() as d:
        out = os.path.join(d, "h.msh")
        t0 = time.perf_counter()
        r = subprocess.run([exe, "mesh", stl, "--nodes", str(nodes), "--backend", "cpu", "-o", out], capture_output=True, text=True, check=True)
        seconds = time.perf_counter() - t0
        log = r.stdout + r.stderr
    got = int(re.search(r"^mesh: (\d+) nodes", log, re.M).group(1))
    stages = re.search(r"^seconds: (.*)$", log, re.M).group(1)
    hexvol = re.search(r"^  hex +\d+ \( *[\d.]+ %\) +[\d.]+ \( *([\d.]+) %\)", log, re.M).group(1)
    volume = float(re.search(r"\(input ([\d.]+),", log).group(1))
    return {"nodes": got, "seconds": seconds, "stages": stages, "hex_volume": hexvol, "volume": volume}


def calibrate(stl, nodes, volume, algo=10, hexdom=False, tries=2):
    """An element size giving about `nodes` nodes in that Gmsh mesh."""
    # A tet mesh of edge h has about 0.7 h^3 of volume a node.
    h = (volume / nodes / 0.7) ** (1 / 3)
    for _ in range(tries):
        got = run_gmsh(stl, h, algo, hexdom)
        if got is None:
            return None
        h *= (got["nodes"] / nodes) ** (1 / 3)
    return h


def main():
    args = [a for a in sys.argv[1:] if not a.startswith("--")]
    hexdom = "--hexdom" in sys.argv
    repeat = next((int(a.split("=")[1]) for a in sys.argv if a.startswith("--repeat=")), 3)
    stl = os.path.abspath(args[0]) if args else os.path.join(ROOT, "..", "shared", "geometry", "mechanical_part.stl")
    counts = [int(n) for n in args[1].split(",")] if len(args) > 1 else [20000]
    exe = os.path.join(ROOT, "target", "release", "hexpack")
    if not os.path.exists(exe):
        subprocess.run(["cargo", "build", "--release", "--quiet"], cwd=ROOT, check=True)
    # The part's volume, from hexpack's own report of the input.
    volume = run_hexpack(exe, stl, 1000)["volume"]
    print(f"part {stl} (volume {volume}); hexpack --backend cpu vs Gmsh {'HXT and hex-dominant' if hexdom else 'HXT'}, {os.cpu_count()} cores, fastest of {repeat}")

    def fastest(runs):
        runs = [r for r in runs if r is not None]
        return min(runs, key=lambda r: r["seconds"]) if runs else None

    for n in counts:
        h = calibrate(stl, n, volume)
        hh = calibrate(stl, n, volume, algo=9, hexdom=True, tries=1) if hexdom else None
        hps, gs, ghs = [], [], []
        for _ in range(repeat):
            hps.append(run_hexpack(exe, stl, n))
            gs.append(run_gmsh(stl, h))
            if hh:
                # The size that ran (a crash may have moved it) for the
                # next repeats, so they time the same mesh.
                ghs.append(run_gmsh(stl, hh, algo=9, hexdom=True))
                hh = ghs[-1]["h"] if ghs[-1] else hh
        hp, g, gh = fastest(hps), fastest(gs), fastest(ghs)
        line = (f"{n:>8} asked: hexpack {hp['nodes']} nodes {hp['seconds']:.2f} s (hex volume {hp['hex_volume']} %; {hp['stages']}) | "
                f"Gmsh HXT {g['nodes']} nodes {g['seconds']:.2f} s | hexpack / HXT {hp['seconds'] / g['seconds']:.2f}")
        if hexdom:
            if gh is None:
                print(line + " | Gmsh hex-dominant crashed", flush=True)
                continue
            ratio = hp['seconds'] / gh['seconds']
            # Where a crash moved Gmsh's size, the per-node ratio compares
            # like with like (both times grow about linearly in the nodes).
            per_node = ratio * gh['nodes'] / hp['nodes']
            line += f" | Gmsh hex-dominant {gh['nodes']} nodes {gh['seconds']:.2f} s | hexpack / hex-dominant {ratio:.2f} (per node {per_node:.2f})"
        print(line, flush=True)


if __name__ == "__main__":
    if len(sys.argv) > 1 and sys.argv[1] == "--child":
        s, h, algo, hexdom, out = sys.argv[2:7]
        gmsh_child(s, float(h), int(algo), hexdom == "1", out)
    else:
        main()
