#!/bin/bash
# The GPU measurements of issue 6 on a device machine (run there from the
# repository root, with `.gl` (Vulkan loader debs) and `.bin` (the stripped
# release binary and mechanical_part.stl) carried; both are git-ignored):
#   here:  cargo build --release && mkdir -p .bin && strip -o .bin/hexpack target/release/hexpack
#          cp ../shared/geometry/mechanical_part.stl .bin/
#          (optionally earlier builds as .bin/hexpack-prev and -base, for A/Bs)
#   there: bash benches/device-run.sh        (BUDGET=seconds, NODES=pipeline size)
# Writes card.txt, gpuinfo.txt, probe.txt (neighbour-list layouts at 10M
# cells, with bench-pack's device split of the iteration), mem.txt
# (nvidia-smi samples), bench.txt (100k, 1M, 10M against the CPU backend,
# and the walk baseline) and pipe.txt (the 1M-node pipeline with
# per-stage times) under $OUT.
R=$PWD
OUT=${OUT:-/tmp/out}; mkdir -p "$OUT"
for f in .gl/*.deb; do dpkg -x "$f" /; done; ldconfig
nvidia-smi --query-gpu=name,memory.total,driver_version,clocks.max.sm --format=csv | tee "$OUT/card.txt"
nproc | tee -a "$OUT/card.txt"
.bin/hexpack gpu-info > "$OUT/gpuinfo.txt" 2>&1 || {
    export VK_DRIVER_FILES=/usr/local/nvidia/share/vulkan/icd.d/nvidia_icd.json
    .bin/hexpack gpu-info > "$OUT/gpuinfo.txt" 2>&1
}
cat "$OUT/gpuinfo.txt"
short() { sed -e 's/GPU NVIDIA [^:]*://' -e 's/cell-iterations.s; upload/cell-it\/s; upload/'; }
W0="--cells 10000000 --cpu-max 0 --iterations 20 --timed-from 4,100"
W="$W0 --skin 0.2"
B=${BUDGET:-570}
# fits N: whether a step of at most N seconds still ends inside BUDGET.
fits() { [ $((SECONDS + $1)) -lt "$B" ]; }
# Most telling first (what comes back if the machine is taken back early or
# the budget runs out; each later step runs only where it fits):
# 1. at 10M cells, every 8 re-checked every 4, span 3 and 4, skins 0.1 and
#    0.2: each pair once (--pairs 1, float atomics) or both ways, the
#    threads in tile order (--tiles 1) or slot order;
# 2. the GPU / CPU ratio at 100k and 1M, 10M again, GPU memory (nvidia-smi);
# 3. the bisect builds, the step's parts (probes 4 and 5) in both thread
#    orders, the A/B against the previous build (.bin/hexpack-prev);
# (NOBENCH=1 leaves 2 out; PREFETCHES=0,1 sweeps the listed steps' record
# prefetch in 1, SKIPS=0,1 the corner skips, CHECKS=2,4 the drift checks' interval;
# PROBES the probes of 3; PREV_FLAGS adds flags to the A/B, e.g. "--tiles 0,1" for a
# previous build that has them.)
# (QUICK=1, little device time left: span 3 alone in 1, then 2
# and 3.)
# 4. every 16 and 32, sub-buckets, turned frames, force models, the older
#    build (.bin/hexpack-base), the walk baseline, then the 1M pipeline.
SPANS=3,4; SKINS=${SKINS:-0.1,0.2}; [ -n "$QUICK" ] && SPANS=3
timeout 150 .bin/hexpack bench-pack $W0 --skin "$SKINS" --resort-every 8 --resort-check "${CHECKS:-4}" --span "$SPANS" --pairs 0,1 --tiles 0,1 --prefetch "${PREFETCHES:-1}" --skip-corners "${SKIPS:-1}" 2>&1 | short | tee "$OUT/probe.txt"
echo "sweep done at $SECONDS s" | tee -a "$OUT/probe.txt"
if [ -z "$NOBENCH" ]; then
    (nvidia-smi --query-gpu=timestamp,memory.used,utilization.gpu --format=csv -lms 200 > "$OUT/mem.txt") &
    MON=$!
    timeout 200 .bin/hexpack bench-pack --cells 100000,1000000,10000000 --cpu-max 1000000 --iterations 20 --timed-from 4,100 \
        --resort-every "${RESORT:-8}" --resort-check "${CHECK:-4}" --span 3 --skin 0.2 --pairs 0,1 --tiles 0,1 2>&1 | short | tee "$OUT/bench.txt"
    kill $MON
    echo "bench done at $SECONDS s" | tee -a "$OUT/bench.txt"
fi
# Which commit since 79ee717 made the step slower (the carried builds
# that are there, oldest first; flags all of them have).
for b in base 0dc3376 b7ab7a2 5a893b1; do
    if [ -x ".bin/hexpack-$b" ] && fits 20; then
        echo "== $b: .bin/hexpack-$b" | tee -a "$OUT/probe.txt"
        timeout 20 ".bin/hexpack-$b" bench-pack $W --resort-every 8 --span 3 2>&1 | short | tee -a "$OUT/probe.txt"
    fi
done
# What the step's parts cost at 10M, both ways and each pair once, in both
# thread orders: probe 4 the lists' and the listed records' reads (no pair
# force), probe 5 each cell's own reads, writes and integration alone.
fits 40 && timeout 40 .bin/hexpack bench-pack $W --resort-every 8 --resort-check 4 --span 3 --pairs 0,1 --tiles 0,1 --probe "${PROBES:-4,5}" 2>&1 | short | tee -a "$OUT/probe.txt"
if [ -x .bin/hexpack-prev ] && fits 40; then
    echo "== prev: .bin/hexpack-prev" | tee -a "$OUT/probe.txt"
    timeout 40 .bin/hexpack-prev bench-pack $W --resort-every 8 --resort-check 4 --span 3 --pairs 0,1 ${PREV_FLAGS} 2>&1 | short | tee -a "$OUT/probe.txt"
fi
[ -n "$QUICK" ] && exit 0
fits 60 && timeout 60 .bin/hexpack bench-pack $W --resort-every 16,32 --resort-check 4 --span 3 --pairs 0,1 --tiles 0,1 2>&1 | short | tee -a "$OUT/probe.txt"
fits 40 && timeout 40 .bin/hexpack bench-pack $W --resort-every 8 --resort-check 4 --span 3 --sub 2 --pairs 0,1 --tiles 0,1 2>&1 | short | tee -a "$OUT/probe.txt"
fits 40 && timeout 40 .bin/hexpack bench-pack $W --resort-every "${RESORT:-8}" --resort-check "${CHECK:-4}" --span 3 --pairs 0,1 --tiles 0,1 --turn 0.5 2>&1 | short | tee -a "$OUT/probe.txt"
fits 40 && timeout 40 .bin/hexpack bench-pack $W --resort-every "${RESORT:-8}" --resort-check "${CHECK:-4}" --span 3 --pairs 0,1 --tiles 1 --force-model main-only,paper 2>&1 | short | tee -a "$OUT/probe.txt"
if [ -x .bin/hexpack-base ] && fits 40; then
    echo "== base: .bin/hexpack-base" | tee -a "$OUT/probe.txt"
    timeout 40 .bin/hexpack-base bench-pack $W --resort-every 8,16 --span 3 2>&1 | short | tee -a "$OUT/probe.txt"
fi
fits 40 && timeout 40 .bin/hexpack bench-pack --cells 10000000 --cpu-max 0 --iterations 20 --timed-from 4,100 --resort-every 2 --span 2 \
    --skin off 2>&1 | short | tee -a "$OUT/bench.txt"
echo "probes done at $SECONDS s" | tee -a "$OUT/bench.txt"
left=$(( B - SECONDS ))
if [ "$left" -gt 200 ]; then
    (cd /tmp && timeout "$left" "$R/.bin/hexpack" mesh "$R/.bin/mechanical_part.stl" --nodes "${NODES:-1000000}" \
        --backend gpu -o /tmp/m.msh --report "$OUT/report.json" > "$OUT/pipe.txt" 2>&1)
    echo "pipeline rc $? at $SECONDS s" >> "$OUT/pipe.txt"
    tr '\r' '\n' < "$OUT/pipe.txt" | grep -E "^(backend|packing|tet mesh|hex-dominant|mesh|  hex|  prism|  tet|check|seconds|wrote|error|warning|pipeline)" | tail -40
fi
