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
# Most telling first (what comes back if the machine is taken back early):
# re-sort policy x interval x sub-bucket order at span 3, then span 4, turned frames,
# the force models (the pair force's share), and the walk baseline.
# Re-sorting when the drift needs it (read back every 4 or 8 iterations)
# against the fixed interval, at span 3, bucket order and 2^3 sub-buckets.
# QUICK=1 (little device time left): the essentials only, skin 0.2 here,
# no span 4, turned frames, force models, base A/B, walk baseline or pipeline.
# Each pair's force once (--pairs 1, float atomics) against both ways.
timeout 150 .bin/hexpack bench-pack $W --resort-every 8,16 --resort-check 0,4 --span 3 --sub 1,2 --pairs 0,1 2>&1 | short | tee "$OUT/probe.txt"
[ -z "$QUICK" ] && timeout 60 .bin/hexpack bench-pack $W0 --skin 0.1 --resort-every 8,16 --resort-check 4 --span 3 --pairs 0,1 2>&1 | short | tee -a "$OUT/probe.txt"
[ -z "$QUICK" ] && timeout 60 .bin/hexpack bench-pack $W --resort-every 32 --resort-check 0,8 --span 3 --sub 1,2 2>&1 | short | tee -a "$OUT/probe.txt"
# Earlier builds for an A/B in the same run, where carried (-prev: the
# step before its walk went to its own kernel; -base: an older one).
if [ -x .bin/hexpack-prev ]; then
    echo "== prev: .bin/hexpack-prev" | tee -a "$OUT/probe.txt"
    timeout 40 .bin/hexpack-prev bench-pack $W --resort-every 8,16 --resort-check 0,4 --span 3 2>&1 | short | tee -a "$OUT/probe.txt"
fi
if [ -x .bin/hexpack-base ] && [ -z "$QUICK" ]; then
    echo "== base: .bin/hexpack-base" | tee -a "$OUT/probe.txt"
    timeout 40 .bin/hexpack-base bench-pack $W --resort-every 8,16 --span 3 2>&1 | short | tee -a "$OUT/probe.txt"
fi
[ -z "$QUICK" ] && {
timeout 60 .bin/hexpack bench-pack $W --resort-every 16 --resort-check 0,4 --span 4 --sub 1,2 2>&1 | short | tee -a "$OUT/probe.txt"
timeout 40 .bin/hexpack bench-pack $W --resort-every "${RESORT:-16}" --resort-check "${CHECK:-4}" --span 3 --pairs 0,1 --turn 0.5 2>&1 | short | tee -a "$OUT/probe.txt"
timeout 40 .bin/hexpack bench-pack $W --resort-every "${RESORT:-16}" --resort-check "${CHECK:-4}" --span 3 --force-model main-only,paper 2>&1 | short | tee -a "$OUT/probe.txt"
}
(nvidia-smi --query-gpu=timestamp,memory.used,utilization.gpu --format=csv -lms 200 > "$OUT/mem.txt") &
MON=$!
timeout 240 .bin/hexpack bench-pack --cells 100000,1000000,10000000 --cpu-max 1000000 --iterations 20 --timed-from 4,100 \
    --resort-every "${RESORT:-16}" --resort-check "${CHECK:-4}" --span 3 --skin 0.2 --pairs 0,1 2>&1 | short | tee "$OUT/bench.txt"
kill $MON
[ -z "$QUICK" ] && timeout 40 .bin/hexpack bench-pack --cells 10000000 --cpu-max 0 --iterations 20 --timed-from 4,100 --resort-every 2 --span 2 \
    --skin off 2>&1 | short | tee -a "$OUT/bench.txt"
echo "bench done at $SECONDS s" | tee -a "$OUT/bench.txt"
left=$(( ${BUDGET:-570} - SECONDS ))
if [ "$left" -gt 10 ] && [ -z "$QUICK" ]; then
    (cd /tmp && timeout "$left" "$R/.bin/hexpack" mesh "$R/.bin/mechanical_part.stl" --nodes "${NODES:-1000000}" \
        --backend gpu -o /tmp/m.msh --report "$OUT/report.json" > "$OUT/pipe.txt" 2>&1)
    echo "pipeline rc $? at $SECONDS s" >> "$OUT/pipe.txt"
    tr '\r' '\n' < "$OUT/pipe.txt" | grep -E "^(backend|packing|tet mesh|hex-dominant|mesh|  hex|  prism|  tet|check|seconds|wrote|error|warning|pipeline)" | tail -40
fi
