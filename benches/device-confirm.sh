# The device run that confirms issue 6's 10M-cell bar with the kernels'
# defaults (record prefetch off, own frame by quaternion) and times the
# rest with them: the GPU / CPU ratio, GPU memory and the 1M pipeline.
# Run there from the repository root with `.gl` and `.bin` carried;
# END=seconds caps it. Writes at most six files under $OUT (the device tool
# brings back only so many).
OUT=${OUT:-/tmp/out}; mkdir -p "$OUT"
export __GL_SHADER_DISK_CACHE=1 __GL_SHADER_DISK_CACHE_PATH=/tmp/nvc __GL_SHADER_DISK_CACHE_SKIP_CLEANUP=1
mkdir -p /tmp/nvc
for f in .gl/*.deb; do dpkg -x "$f" /; done; ldconfig
H=.bin/hexpack
{ nvidia-smi --query-gpu=name,memory.total,driver_version,clocks.max.sm --format=csv
  $H gpu-info 2>&1 || { export VK_DRIVER_FILES=/usr/local/nvidia/share/vulkan/icd.d/nvidia_icd.json; $H gpu-info 2>&1; }
} > "$OUT/card.txt"
E=${END:-480}
W="--cells 10000000 --cpu-max 0 --iterations 20 --timed-from 4,100 --skin 0.1 --resort-every 8 --resort-check 2 --span 3"
{
  echo "== the defaults (prefetch off, own frame by quaternion), pairs 0,1"
  timeout 60 $H bench-pack $W --pairs 0,1 2>&1
  echo "== A/B own-quat 1,0,1,0, both ways"
  timeout 60 $H bench-pack $W --pairs 0 --own-quat 1,0,1,0 2>&1
  echo "== A/B prefetch 0,1, both ways"
  timeout 40 $H bench-pack $W --pairs 0 --prefetch 0,1 2>&1
  echo "== turned frames (--turn 0.5)"
  timeout 40 $H bench-pack $W --pairs 0,1 --turn 0.5 2>&1
  echo "confirm done at $SECONDS"
} > "$OUT/confirm.txt"
(nvidia-smi --query-gpu=timestamp,memory.used,utilization.gpu --format=csv -lms 200 > /tmp/mem.txt) &
MON=$!
timeout 150 $H bench-pack --cells 100000,1000000,10000000 --cpu-max 1000000 --iterations 20 --timed-from 4,100 \
    --skin 0.1 --resort-every 8 --resort-check 2 --span 3 --pairs 0,1 > "$OUT/bench.txt" 2>&1
kill $MON
{ echo "bench done at $SECONDS"; echo "peak memory.used:"; sort -t, -k2 -n /tmp/mem.txt | tail -1; } >> "$OUT/bench.txt"
timeout 20 python3 benches/kernel_usage.py /tmp/nvc > "$OUT/usage.txt" 2>&1
R=$PWD
left=$((E - SECONDS)); echo "pipeline gets $left s" > "$OUT/pipe.txt"
[ "$left" -gt 60 ] || exit 0
(cd /tmp && timeout $left $R/.bin/hexpack mesh $R/.bin/mechanical_part.stl --nodes 1000000 --backend gpu -o /tmp/m.msh --report /tmp/report.json >> $OUT/pipe.txt 2>&1; echo "pipeline rc $? at $SECONDS" >> $OUT/pipe.txt)
tr '\r' '\n' < $OUT/pipe.txt | grep -E "^(backend|packing|tet mesh|hex-dominant|mesh|  hex|  prism|  tet|check|seconds|wrote|error|warning|pipeline)" | tail -30
