# A short device run for issue 6 when little device time is left (run there
# from the repository root with `.gl` and `.bin` carried; END=seconds caps
# it). Most telling first: the 10M-cell iteration in the layouts that were
# fastest (skin 0.1, every 8 re-checked every 2, span 3; each pair once or
# both ways; tile or slot order) and with turned frames; A/Bs of the single
# push, the own frame by quaternion, the prefetch and the stable re-sort; the
# kernels' registers
# (kernel_usage.py); then the GPU / CPU
# ratio at 100k and 1M with GPU memory at 10M; then the 1M-node pipeline
# (or, without room for it, the parallel front's bench, .bin/tetmesh-bench
# from `cargo bench --bench tetmesh --no-run`).
OUT=${OUT:-/tmp/out}; mkdir -p "$OUT"
export __GL_SHADER_DISK_CACHE=1 __GL_SHADER_DISK_CACHE_PATH=/tmp/nvc __GL_SHADER_DISK_CACHE_SKIP_CLEANUP=1
mkdir -p /tmp/nvc
for f in .gl/*.deb; do dpkg -x "$f" /; done; ldconfig
nvidia-smi --query-gpu=name,memory.total,driver_version,clocks.max.sm --format=csv | tee "$OUT/card.txt"
.bin/hexpack gpu-info > "$OUT/gpuinfo.txt" 2>&1 || {
    export VK_DRIVER_FILES=/usr/local/nvidia/share/vulkan/icd.d/nvidia_icd.json
    .bin/hexpack gpu-info > "$OUT/gpuinfo.txt" 2>&1
}
cat "$OUT/gpuinfo.txt"
H=.bin/hexpack
E=${END:-480}
W="--cells 10000000 --cpu-max 0 --iterations 20 --timed-from 4,100 --skin 0.1 --resort-every 8 --resort-check 2 --span 3"
timeout 90 $H bench-pack $W --pairs 0,1 --tiles 0,1 2>&1 | tee "$OUT/probe.txt"
# The same-card A/B against an earlier build (.bin/hexpack-prev, e.g. 7506dc4,
# the last one measured on an H100), in the flags both have.
W4="--cells 10000000 --cpu-max 0 --iterations 20 --timed-from 4,100 --skin 0.1 --resort-every 8 --resort-check 4 --span 3 --pairs 0,1"
if [ -x .bin/hexpack-prev ]; then
    for b in hexpack-prev hexpack; do echo "== $b"; timeout 40 .bin/$b bench-pack $W4 2>&1; done | tee -a "$OUT/probe.txt"
fi
timeout 40 $H bench-pack $W --pairs 0,1 --tiles 1 --turn 0.5 2>&1 | tee -a "$OUT/probe.txt"
echo "sweep done at $SECONDS" | tee -a "$OUT/probe.txt"
for f in "--same-frames 0" "--own-quat 1" "--prefetch 0" "--stable-sort 0"; do echo "== $f"; timeout 30 $H bench-pack $W --pairs 0,1 --tiles 1 $f 2>&1; done | tee "$OUT/extra.txt"
timeout 20 python3 benches/kernel_usage.py /tmp/nvc > "$OUT/usage.txt" 2>&1
echo "extra done at $SECONDS" | tee -a "$OUT/extra.txt"
(nvidia-smi --query-gpu=timestamp,memory.used,utilization.gpu --format=csv -lms 200 > "$OUT/mem.txt") &
MON=$!
timeout 150 $H bench-pack --cells 100000,1000000,10000000 --cpu-max 1000000 --iterations 20 --timed-from 4,100 \
    --skin 0.1 --resort-every 8 --resort-check 2 --span 3 --pairs 0,1 --tiles 1 2>&1 | tee "$OUT/bench.txt"
kill $MON
echo "bench done at $SECONDS" | tee -a "$OUT/bench.txt"
R=$PWD
# The front's block settings to time: one block, the default (8 blocks at
# 300k nodes) and 16 blocks (for this host's 16 cores).
FB=0,25000,18750/16
left=$((E - SECONDS)); echo "pipeline gets $left s"
if [ "$left" -le 190 ]; then
    # No room for the pipeline: the parallel front on this host's cores
    # instead (jittered lattice, the block settings of FB).
    [ "$left" -gt 60 ] && [ -x .bin/tetmesh-bench ] || exit 0
    BLOCKS=$FB timeout $((left - 5)) .bin/tetmesh-bench scale 300000 2>&1 | tee "$OUT/front.txt"
    exit 0
fi
(cd /tmp && timeout $left $R/.bin/hexpack mesh $R/.bin/mechanical_part.stl --nodes 1000000 --backend gpu -o /tmp/m.msh --report $OUT/report.json > $OUT/pipe.txt 2>&1; echo "pipeline rc $? at $SECONDS" >> $OUT/pipe.txt)
left=$((E - SECONDS))
if [ "$left" -gt 70 ] && [ -x .bin/tetmesh-bench ]; then
    # The default blocks with the team's picks, then without (the build
    # before team.rs), then 16 blocks and one block.
    BLOCKS=25000 timeout $((left - 5)) .bin/tetmesh-bench scale 300000 > "$OUT/front.txt" 2>&1
    left=$((E - SECONDS))
    [ "$left" -gt 30 ] && [ -x .bin/tetmesh-bench-prev ] && { echo "== before team.rs"; BLOCKS=25000 timeout $((left - 5)) .bin/tetmesh-bench-prev scale 300000; } >> "$OUT/front.txt" 2>&1
    left=$((E - SECONDS))
    [ "$left" -gt 30 ] && BLOCKS=18750/16,0 timeout $((left - 5)) .bin/tetmesh-bench scale 300000 >> "$OUT/front.txt" 2>&1
fi
tr '\r' '\n' < $OUT/pipe.txt | grep -E "^(backend|packing|tet mesh|hex-dominant|mesh|  hex|  prism|  tet|check|seconds|wrote|error|warning|pipeline)" | tail -30
