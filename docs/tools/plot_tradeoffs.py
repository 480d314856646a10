#!/usr/bin/python3
"""Draws what accuracy costs in time, from the benchmarks' JSON, as the PNG figures of docs/performance.md.

  docs/tools/plot_tradeoffs.py [--data docs/data] [--out docs/images]

Reads, where present (each file is what the named command writes with --json):
  fusion_voxel_sweep.json   deploy/bench.sh's voxel-size sweep        (arsim-bench-fusion --voxel-sizes A,B,...)
  fusion_icp_sweep.json     deploy/bench.sh's ICP-iteration sweep     (arsim-bench-fusion --icp-iterations "A;B;...")
  solver_sweep.json         the fluid tank's substeps x iterations    (arsim-bench-solver --sweep)
and writes fusion_tradeoffs.png and solver_tradeoffs.png. Needs Debian's python3-matplotlib (hence /usr/bin/python3).
"""
import argparse
import json
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def load(path):
    with open(path) as f:
        return json.load(f)


def machine(doc):
    device = doc.get("device", "")
    return f"{doc.get('backend', '?')} backend, {device}" if device else doc.get("backend", "?")


def fusion_points(doc, label_of):
    points = []
    for run in doc["runs"]:
        if "ate" not in run:
            continue
        points.append((run["track_integrate_raycast_ms"], 100.0 * run["ate"]["rmse_m"], label_of(run),
                       1000.0 * run["surface_error"]["mean_m"] if "surface_error" in run else None))
    return points


def voxel_label(run):
    return f"{1000.0 * run['config']['volume']['voxel_size_m']:g} mm"


def icp_label(run):
    return ",".join(str(i) for i in run["config"]["tracking"]["iterations"])


def annotate(ax, points):
    # Every other label below its point: neighbours at about the same time stay legible.
    for i, (x, y, label, *_) in enumerate(points):
        ax.annotate(label, (x, y), textcoords="offset points", xytext=(5, 4 if i % 2 == 0 else -11), fontsize=8)


def plot_fusion(data, out):
    voxel_path = os.path.join(data, "fusion_voxel_sweep.json")
    icp_path = os.path.join(data, "fusion_icp_sweep.json")
    if not (os.path.exists(voxel_path) and os.path.exists(icp_path)):
        print(f"plot_tradeoffs: {voxel_path} or {icp_path} missing: no fusion figure", file=sys.stderr)
        return None
    voxel, icp = load(voxel_path), load(icp_path)
    fig, axes = plt.subplots(1, 3, figsize=(13, 4), constrained_layout=True)

    points = fusion_points(voxel, voxel_label)
    ax = axes[0]
    ax.plot([p[0] for p in points], [p[1] for p in points], "o-", color="tab:blue")
    annotate(ax, points)
    ax.set_xscale("log")
    ax.set_xlabel("track + integrate + raycast, ms a frame (log)")
    ax.set_ylabel("ATE RMSE, cm")
    ax.set_title("voxel size (ICP 10,5,4)")

    ax = axes[1]
    with_surface = [p for p in points if p[3] is not None]
    ax.plot([p[0] for p in with_surface], [p[3] for p in with_surface], "s-", color="tab:green")
    annotate(ax, [(p[0], p[3], p[2]) for p in with_surface])
    ax.set_xscale("log")
    ax.set_xlabel("track + integrate + raycast, ms a frame (log)")
    ax.set_ylabel("mesh to true surface, mean mm")
    ax.set_title("voxel size: the surface")

    points = fusion_points(icp, icp_label)
    ax = axes[2]
    tracking = [(run["stages"]["track"]["median_ms"], 100.0 * run["ate"]["rmse_m"], icp_label(run))
                for run in icp["runs"] if "ate" in run]
    tracking.sort()
    ax.plot([p[0] for p in tracking], [p[1] for p in tracking], "o-", color="tab:orange")
    annotate(ax, tracking)
    ax.set_xlabel("track, ms a frame")
    ax.set_ylabel("ATE RMSE, cm")
    voxel_mm = 1000.0 * icp["runs"][0]["config"]["volume"]["voxel_size_m"]
    ax.set_title(f"ICP iterations a level, fine to coarse ({voxel_mm:g} mm)")

    fig.suptitle(f"Fusion on {voxel['source']}, {voxel['frames']} frames, a {voxel['volume_size_m']:.3g} m volume: "
                 f"{machine(voxel)}", fontsize=10)
    path = os.path.join(out, "fusion_tradeoffs.png")
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_solver(data, out):
    path = os.path.join(data, "solver_sweep.json")
    if not os.path.exists(path):
        print(f"plot_tradeoffs: {path} missing: no solver figure", file=sys.stderr)
        return None
    doc = load(path)
    sweep = doc["sweep"]
    fig, axes = plt.subplots(1, 2, figsize=(11, 4), constrained_layout=True)
    panels = [("mean_compression", 100.0, "mean compression above rest density, %", "density error"),
              ("rms_speed", 100.0, "rms speed of a tank that should be still, cm/s", "residual motion")]
    for index, (ax, (key, scale, ylabel, title)) in enumerate(zip(axes, panels)):
        for solves in sorted({c["substeps"] * c["iterations"] for c in sweep}):
            group = sorted((c for c in sweep if c["substeps"] * c["iterations"] == solves), key=lambda c: c["median_ms"])
            ax.plot([c["median_ms"] for c in group], [scale * c[key] for c in group], "o-",
                    label=f"{solves} solves a frame")
            for c in group:
                default = c["substeps"] == 6 and c["iterations"] == 2
                ax.annotate(f"{c['substeps']}x{c['iterations']}" + (" (default)" if default else ""),
                            (c["median_ms"], scale * c[key]), textcoords="offset points", xytext=(5, 4), fontsize=8)
        ax.set_xlabel("ms a 60 Hz frame")
        ax.set_ylabel(ylabel)
        ax.set_title(f"substeps x iterations: {title}")
        if index == 0:  # the same colours in both panels
            ax.legend(fontsize=8, loc="upper right")
    particles = sweep[0].get("particles", "?")
    fig.suptitle(f"Particle solver, a fluid tank at rest ({particles} particles) after 2 s: {machine(doc)}",
                 fontsize=10)
    out_path = os.path.join(out, "solver_tradeoffs.png")
    fig.savefig(out_path, dpi=110)
    plt.close(fig)
    return out_path


def main():
    here = os.path.dirname(os.path.abspath(__file__))
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", default=os.path.join(here, "..", "data"), help="folder of the benchmarks' JSON")
    parser.add_argument("--out", default=os.path.join(here, "..", "images"), help="folder for the PNG files")
    args = parser.parse_args()
    os.makedirs(args.out, exist_ok=True)
    written = [p for p in (plot_fusion(args.data, args.out), plot_solver(args.data, args.out)) if p]
    for p in written:
        print(f"plot_tradeoffs: wrote {os.path.relpath(p)}")
    return 0 if written else 1


if __name__ == "__main__":
    sys.exit(main())
