# Two hexpack builds side by side on the device host (issue 31), run from
# the repository root with `.bin` carried (and `.gl`, the Vulkan loader's
# packages, for MODE=gpu): the builds .bin/$A and .bin/$B_BUILD (hp_new and
# hp_next by default),
# each built here and stripped, and .bin/mechanical_part.stl.
#  MODE=gpu: `pack --nodes 1000000 --backend gpu` with A, B, A, B (the
#            GPU's interior stage), then B's 1M pipeline on the GPU, and the
#            CUDA reference (.bin/cuda_lists_bench.py, if carried) beside
#            B's `bench --backends gpu`;
#  MODE=cpu: `bench --backends cpu` at 100k and 1M with A, B, A, B, then
#            the 1M mesh on the CPU backend with each.
OUT=${OUT:-/tmp/out}; mkdir -p "$OUT"
B=$PWD/.bin; S=$B/mechanical_part.stl
X=${A:-hp_new}; Y=${B_BUILD:-hp_next}
cd /tmp
if [ "${MODE:-gpu}" = cpu ]; then
  { nproc; grep -m1 "model name" /proc/cpuinfo; } > $OUT/cpu.txt
  for b in $X $Y $X $Y; do
    echo "== $b" >> $OUT/cpu.txt
    timeout 60 $B/$b bench --backends cpu --cells 100000,1000000 --iterations 20 --warmup 4 >> $OUT/cpu.txt 2>&1
  done
  for b in $X $Y; do
    echo "== $b at $SECONDS" >> $OUT/mesh.txt
    timeout 170 $B/$b mesh $S --nodes 1000000 --backend cpu -o /tmp/m.msh >> $OUT/mesh.txt 2>&1; echo "rc $?" >> $OUT/mesh.txt
  done
  exit 0
fi
export __GL_SHADER_DISK_CACHE=1 __GL_SHADER_DISK_CACHE_PATH=/tmp/nvc __GL_SHADER_DISK_CACHE_SKIP_CLEANUP=1
mkdir -p /tmp/nvc /tmp/rep
(cd "$OLDPWD" && for f in .gl/*.deb; do dpkg -x "$f" /; done); ldconfig
{ nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv; nproc
  $B/$Y gpu-info 2>&1 || { export VK_DRIVER_FILES=/usr/local/nvidia/share/vulkan/icd.d/nvidia_icd.json; $B/$Y gpu-info 2>&1; }
} > "$OUT/card.txt"
grep -qi nvidia "$OUT/card.txt" || export VK_DRIVER_FILES=/usr/local/nvidia/share/vulkan/icd.d/nvidia_icd.json
for b in $X $Y $X $Y; do
  echo "== $b at $SECONDS" >> $OUT/pack.txt
  timeout 100 $B/$b pack $S --nodes 1000000 --backend gpu -o /tmp/c.vtu --report /tmp/rep/pack_$b.$SECONDS.json >> $OUT/pack.txt 2>&1
  echo "rc $?" >> $OUT/pack.txt
done
echo "pipeline at $SECONDS" > $OUT/pipe.txt
timeout 150 $B/$Y mesh $S --nodes 1000000 --backend gpu -o /tmp/m.msh --report /tmp/rep/mesh.json >> $OUT/pipe.txt 2>&1; echo "rc $? at $SECONDS" >> $OUT/pipe.txt
timeout 60 $B/$Y check /tmp/m.msh >> $OUT/pipe.txt 2>&1
if [ -f $B/cuda_lists_bench.py ]; then
  timeout 100 python3 $B/cuda_lists_bench.py 1000000 10000000 > $OUT/peer.txt 2>&1
  timeout 100 $B/$Y bench --cells 1000000,10000000 --backends gpu --iterations 20 --warmup 100 >> $OUT/peer.txt 2>&1
fi
tar czf $OUT/reports.tgz -C /tmp rep
