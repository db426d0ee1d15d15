# The device run (an H100 through the device tool): the card, `hexpack
# bench` at 100k / 1M / 10M cells (GPU against the CPU up to 1M), GPU
# memory, the kernels' registers, and the 1M-node pipeline of the
# mechanical part on the GPU. Run there from the repository root with
# `.gl` (the Vulkan loader's packages) and `.bin` (hexpack, built here,
# and mechanical_part.stl) carried; END=seconds caps it. Writes four files
# under $OUT (the device tool brings back only so many).
#
# MODE=tets runs the tet stage's figures instead (issue 30): the Delaunay
# kernel on one thread and on every core (`.bin/tetmesh`, the tetmesh
# bench built here: `cargo bench --bench tetmesh --no-run`, stripped), the
# tet stage on 1M and 10M lattice nodes, and the 1M-node pipeline of the
# mechanical part (its report holds the tet stage's seconds).
OUT=${OUT:-/tmp/out}; mkdir -p "$OUT"
export __GL_SHADER_DISK_CACHE=1 __GL_SHADER_DISK_CACHE_PATH=/tmp/nvc __GL_SHADER_DISK_CACHE_SKIP_CLEANUP=1
mkdir -p /tmp/nvc
for f in .gl/*.deb; do dpkg -x "$f" /; done; ldconfig
H=$PWD/.bin/hexpack
if [ "${MODE:-}" = tets ]; then
  nproc > "$OUT/tets.txt"
  timeout 150 .bin/tetmesh kernel 1000000 >> "$OUT/tets.txt" 2>&1
  CGAL=0 timeout 200 .bin/tetmesh scale 1000000,10000000 >> "$OUT/tets.txt" 2>&1
  (cd /tmp && timeout 200 $H mesh $OLDPWD/.bin/mechanical_part.stl --nodes 1000000 --backend gpu -o /tmp/m.msh --report $OUT/report.json > $OUT/pipe.txt 2>&1; echo "pipeline rc $? at $SECONDS" >> $OUT/pipe.txt)
  exit 0
fi
{ nvidia-smi --query-gpu=name,memory.total,driver_version,clocks.max.sm --format=csv
  $H gpu-info 2>&1 || { export VK_DRIVER_FILES=/usr/local/nvidia/share/vulkan/icd.d/nvidia_icd.json; $H gpu-info 2>&1; }
} > "$OUT/card.txt"
E=${END:-480}
(nvidia-smi --query-gpu=timestamp,memory.used,utilization.gpu --format=csv -lms 200 > /tmp/mem.txt) &
MON=$!
{
  timeout 240 $H bench --cells 100000,1000000,10000000 --cpu-max 1000000 --iterations 20 --warmup 100 2>&1
  timeout 120 $H bench --cells 10000000 --backends gpu --iterations 20 --warmup 100 --json 2>&1
} > "$OUT/bench.txt"
kill $MON
{ echo "bench done at $SECONDS"; echo "peak memory.used:"; sort -t, -k2 -n /tmp/mem.txt | tail -1; } >> "$OUT/bench.txt"
timeout 20 python3 benches/kernel_usage.py /tmp/nvc >> "$OUT/card.txt" 2>&1
left=$((E - SECONDS)); echo "pipeline gets $left s" > "$OUT/pipe.txt"
[ "$left" -gt 60 ] || exit 0
(cd /tmp && timeout $left $H mesh $OLDPWD/.bin/mechanical_part.stl --nodes 1000000 --backend gpu -o /tmp/m.msh --report /tmp/report.json >> $OUT/pipe.txt 2>&1; echo "pipeline rc $? at $SECONDS" >> $OUT/pipe.txt)
grep -E "^(backend|packing|tet mesh|hex-dominant|mesh|  hex|  prism|  tet|check|seconds|wrote|error|warning|pipeline)" $OUT/pipe.txt | tail -30
