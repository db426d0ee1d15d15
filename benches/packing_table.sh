#!/usr/bin/env bash
# Regenerates the packing-figures table of benches/RESULTS.md:
#   benches/packing_table.sh [path/to/hexpack] [geometry dir]
# Each row: one `hexpack pack` run with `--report`, formatted from the JSON.
set -euo pipefail
BIN="${1:-target/release/hexpack}"
G="${2:-../shared/geometry}"
OUT="$(mktemp -d)"
trap 'rm -rf "$OUT"' EXIT
row() {
    local name="$1"; shift
    "$BIN" pack "$@" -o "$OUT/c.vtu" --report "$OUT/r.json" >/dev/null 2>&1
    python3 - "$name" "$OUT/r.json" <<'PY'
import json, sys
name, path = sys.argv[1], sys.argv[2]
r = json.load(open(path))
m, st = r["metrics"], r["stages"]
its = " / ".join(str(s["iterations"]) for s in st)
print(f"| {name} | {m['cells']} | {m['interior']} | {m['median_nn']:.3f} | {m['min_pair']:.3f} | "
      f"{100*m['regular_fraction']:.1f}% | {m['max_surface_offset']:.1e} | {m['interior_outside']} | {m['iterations']} ({its}) |")
PY
}
echo "| case | cells | interior | median NN | closest | regular | offset | outside | iterations (per stage) |"
echo "|---|---|---|---|---|---|---|---|---|"
for dir in boundary boundary-nearest; do
    row "mechanical_part --nodes 2000 --direction $dir" "$G/mechanical_part.stl" --nodes 2000 --direction $dir
    row "mechanical_part --nodes 10000 --direction $dir" "$G/mechanical_part.stl" --nodes 10000 --direction $dir
    row "mechanical_part graded '0,0,5.5=1.1;0,0,16=2.2' --direction $dir" "$G/mechanical_part.stl" --size-grade '0,0,5.5=1.1;0,0,16=2.2' --direction $dir
    row "mechanical_part graded '0,0,5.5=0.7;0,0,16=1.4' --direction $dir" "$G/mechanical_part.stl" --size-grade '0,0,5.5=0.7;0,0,16=1.4' --direction $dir
    row "l_bracket --nodes 2000 --direction $dir" "$G/l_bracket.stl" --nodes 2000 --direction $dir
    row "l_bracket --nodes 10000 --direction $dir" "$G/l_bracket.stl" --nodes 10000 --direction $dir
done
row "mechanical_part --nodes 2000 --direction global" "$G/mechanical_part.stl" --nodes 2000 --direction global
row "mechanical_part --nodes 10000 --direction global" "$G/mechanical_part.stl" --nodes 10000 --direction global
