# The next device run for issue 6 (run there from the repository root with
# `.gl` and `.bin` carried, as benches/device-run.sh says; END=seconds caps
# it): the quick sweep of device-run.sh, the kernels' registers from the
# driver's cache (kernel_usage.py), A/Bs at 10M cells of the single push,
# the own frame by quaternion, turned frames, the prefetch and the corner
# skips, the ratio at 100k and 1M, the stage's layout at 1M, the 1M
# pipeline.
export __GL_SHADER_DISK_CACHE=1 __GL_SHADER_DISK_CACHE_PATH=/tmp/nvc __GL_SHADER_DISK_CACHE_SKIP_CLEANUP=1
mkdir -p /tmp/nvc
QUICK=1 NOBENCH=1 SKINS=0.1 CHECKS=2,4 PROBES=5 PREV_FLAGS="--tiles 0,1" BUDGET=120 bash benches/device-run.sh
.bin/hexpack gpu-info >/dev/null 2>&1 || export VK_DRIVER_FILES=/usr/local/nvidia/share/vulkan/icd.d/nvidia_icd.json
timeout 60 python3 benches/kernel_usage.py /tmp/nvc > $OUT/usage.txt 2>&1; head -c 3000 $OUT/usage.txt
H=.bin/hexpack
W="--cells 10000000 --cpu-max 0 --iterations 20 --timed-from 4,100 --skin 0.1 --resort-every 8 --resort-check 2 --span 3"
for f in "--same-frames 0" "--own-quat 1" "--turn 0.5" "--turn 0.5 --same-frames 0" "--turn 0.5 --own-quat 1" "--prefetch 0" "--skip-corners 0"; do echo "== $f"; timeout 60 $H bench-pack $W --pairs 0,1 --tiles 0,1 $f 2>&1; done | tee $OUT/extra.txt
echo "extra done at $SECONDS"
timeout 150 $H bench-pack --cells 100000,1000000 --cpu-max 1000000 --iterations 20 --timed-from 4,100 --resort-every 8 --resort-check 2 --span 3 --skin 0.1 --pairs 0,1 --tiles 0,1 2>&1 | tee $OUT/bench.txt
timeout 40 $H bench-pack --cells 1000000 --cpu-max 0 --iterations 20 --timed-from 4,100 --resort-every 4 --span 2 --skin 0.2 2>&1 | tee -a $OUT/bench.txt
echo "bench done at $SECONDS"
R=$PWD
left=$((${END:-575} - SECONDS)); echo "pipeline gets $left s"; [ "$left" -gt 200 ] || exit 0
(cd /tmp && timeout $left $R/.bin/hexpack mesh $R/.bin/mechanical_part.stl --nodes 1000000 --backend gpu -o /tmp/m.msh --report $OUT/report.json > $OUT/pipe.txt 2>&1; echo "pipeline rc $? at $SECONDS" >> $OUT/pipe.txt)
tr '\r' '\n' < $OUT/pipe.txt | grep -E "^(backend|packing|tet mesh|hex-dominant|mesh|  hex|  prism|  tet|check|seconds|wrote|error|warning|pipeline)" | tail -30
