#!/usr/bin/env bash
# Achieved device-memory bandwidth of the solver's neighbour-loop kernels on a
# 1M-particle fluid tank, read from the hardware counters by Nsight Compute
# (issue #3 asks for it against the card's peak). Runs on the GPU machine after
# deploy/gpu-session.sh (or gpu-run.sh) has built build-gpu; writes one CSV per
# kernel and a Markdown table to $OUT.
# Usage there: deploy/gpu-bandwidth.sh [PARTICLES]
set -uo pipefail
cd "$(dirname "$0")/.."
out=${OUT:-$PWD/build-gpu/out}
n=${1:-1000000}
ncu=$(command -v ncu || ls /usr/local/cuda/bin/ncu /opt/nvidia/nsight-compute/*/ncu 2>/dev/null | head -1)
if [ -z "$ncu" ]; then
  echo "gpu-bandwidth: no ncu on this machine" | tee "$out/bandwidth.md"
  exit 1
fi
export LD_LIBRARY_PATH="${ARSIM_DEPS_PREFIX:-/tmp/arsim-deps}/usr/lib/x86_64-linux-gnu${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"
metrics=gpu__time_duration.sum,dram__bytes_read.sum,dram__bytes_write.sum,dram__throughput.avg.pct_of_peak_sustained_elapsed,lts__t_bytes.sum
# Each launch is in an NVTX range of its kernel's name (cuda/core/parallel.h).
# Skip the first frames' launches so the tank has settled into its steady state.
# The neighbour loops of a fluid (a fluid alone has no particle_contacts launch).
for k in fluid_lambda_neighbours fluid_lambda fluid_position_delta fluid_viscosity; do
  timeout 45 "$ncu" --clock-control none --nvtx --nvtx-include "$k/" --launch-skip 30 --launch-count 3 \
    --metrics "$metrics" --csv --page raw \
    build-gpu/server/arsim-bench-solver --scaling --min-particles "$n" --max-particles "$n" --frames 3 \
    >"$out/ncu_$k.csv" 2>"$out/ncu_$k.err"
  echo "ncu $k: rc $?"
done
python3 - "$out" <<'EOF'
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
            raise SystemExit(f"gpu-bandwidth: unknown unit {units[key]!r} of {key} in {path}")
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
