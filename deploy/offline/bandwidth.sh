#!/usr/bin/env bash
# Achieved device-memory bandwidth of the solver's neighbour-loop kernels on a
# fluid tank (default 1M particles), read from the hardware counters by Nsight
# Compute, against the card's peak. Runs on the GPU host after install.sh (and
# as bench.sh's "bandwidth" step); writes one CSV per kernel (ncu_KERNEL.csv,
# its messages in ncu_KERNEL.err) and a Markdown table, bandwidth.md.
# Usage: bandwidth.sh [--out DIR] [--build DIR] [PARTICLES]
#   --out DIR    where the results go (default BUILD/results)
#   --build DIR  the build tree (default src/build-cuda beside this script's src/,
#                or build-cuda of the checkout this script is in)
# Needs ncu (Nsight Compute, part of the CUDA toolkit) on PATH, in
# /usr/local/cuda/bin or /opt/nvidia/nsight-compute/*/, and counters access
# (root, or the driver's NVreg_RestrictProfilingToAdminUsers=0).
set -uo pipefail
here=$(cd "$(dirname "$0")" && pwd)

out=""
build=""
n=1000000
while [ $# -gt 0 ]; do
  case $1 in
    --out) out=$2; shift 2 ;;
    --build) build=$2; shift 2 ;;
    -h|--help) sed -n '2,/^set -uo/p' "$0" | sed '$d; s/^# \{0,1\}//'; exit 0 ;;
    [0-9]*) n=$1; shift ;;
    *) echo "bandwidth: unknown argument '$1' (see --help)" >&2; exit 2 ;;
  esac
done
if [ -z "$build" ]; then
  if [ -f "$here/src/CMakeLists.txt" ]; then build=$here/src/build-cuda; else build=$here/../../build-cuda; fi
fi
solver=$build/bin/arsim-bench-solver
[ -x "$solver" ] || { echo "bandwidth: $solver is not built: run install.sh first" >&2; exit 2; }
[ -n "$out" ] || out=$build/results
mkdir -p "$out"
# The libraries install.sh unpacked (already there when bench.sh runs this).
prefix=$(cat "$build/arsim-deps-prefix" 2>/dev/null || true)
# shellcheck disable=SC1091
[ -n "$prefix" ] && [ -f "$prefix/env.sh" ] && . "$prefix/env.sh"

ncu=$(command -v ncu || find /usr/local/cuda/bin /opt/nvidia/nsight-compute -maxdepth 2 -name ncu -type f 2>/dev/null | sort | tail -1)
if [ -z "$ncu" ]; then
  echo "bandwidth: no ncu on this host" | tee "$out/bandwidth.md"
  exit 1
fi
metrics=gpu__time_duration.sum,dram__bytes_read.sum,dram__bytes_write.sum,dram__throughput.avg.pct_of_peak_sustained_elapsed,lts__t_bytes.sum
# Each launch is in an NVTX range of its kernel's name (cuda/core/parallel.h);
# --launch-by-launch keeps the solver from replaying frames as graphs, whose
# kernels carry no range. Skip the first frames' launches so the tank has
# settled into its steady state.
# The neighbour loops of a fluid (a fluid alone has no particle_contacts launch).
status=0
for k in fluid_lambda_neighbours fluid_lambda fluid_position_delta fluid_viscosity; do
  timeout 45 "$ncu" --clock-control none --nvtx --nvtx-include "$k/" --launch-skip 30 --launch-count 3 \
    --metrics "$metrics" --csv --page raw \
    "$solver" --launch-by-launch --scaling --min-particles "$n" --max-particles "$n" --frames 3 \
    >"$out/ncu_$k.csv" 2>"$out/ncu_$k.err"
  rc=$?
  echo "bandwidth: ncu $k: rc $rc"
  [ "$rc" = 0 ] || status=1
done
python3 - "$out" <<'EOF' || status=1
import csv, glob, io, os, sys
out = sys.argv[1]
rows = []
for path in sorted(glob.glob(os.path.join(out, "ncu_*.csv"))):
    name = os.path.basename(path)[4:-4]
    text = open(path).read()
    start = text.find('"ID"')
    if start < 0:
        rows.append(f"| {name} | no counters (see ncu_{name}.err) | | | | |")
        continue
    table = list(csv.DictReader(io.StringIO(text[start:])))
    units, data = table[0], table[1:]
    def col(r, key):
        # ncu names units either way, depending on its version.
        scales = {"byte": 1, "Kbyte": 1e3, "Mbyte": 1e6, "Gbyte": 1e9, "Tbyte": 1e12,
                  "B": 1, "KB": 1e3, "MB": 1e6, "GB": 1e9, "TB": 1e12,
                  "nsecond": 1e-9, "usecond": 1e-6, "msecond": 1e-3, "second": 1,
                  "ns": 1e-9, "us": 1e-6, "ms": 1e-3, "s": 1, "%": 1}
        if units[key] not in scales:
            raise SystemExit(f"bandwidth: unknown unit {units[key]!r} of {key} in {path}")
        scale = scales[units[key]]
        return float(r[key].replace(",", "")) * scale
    t = sum(col(r, "gpu__time_duration.sum") for r in data) / len(data)
    dram = sum(col(r, "dram__bytes_read.sum") + col(r, "dram__bytes_write.sum") for r in data) / len(data)
    l2 = sum(col(r, "lts__t_bytes.sum") for r in data) / len(data)
    pct = sum(col(r, "dram__throughput.avg.pct_of_peak_sustained_elapsed") for r in data) / len(data)
    rows.append(f"| {name} | {t*1e3:.3f} | {dram/1e6:.1f} | {dram/t/1e9:.0f} | {pct:.1f} | {l2/t/1e9:.0f} |")
md = ("| kernel (mean of 3 launches) | ms | DRAM MB read + written | DRAM GB/s | % of peak DRAM throughput | L2 GB/s |\n"
      "|---|---|---|---|---|---|\n" + "\n".join(rows) + "\n")
open(os.path.join(out, "bandwidth.md"), "w").write(md)
print(md)
EOF
exit $status
