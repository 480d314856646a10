#!/usr/bin/python3
"""The soak's frame rate and resident memory over time (docs/performance.md, "Soak").

Reads the CSV that tests/integration/test_soak.cpp writes with ARSIM_SOAK_CSV (seconds, frames_per_second,
resident_mib and, from the stats topic, device_buffer_mib: one row per 10 s window) and writes docs/images/soak.png.
Each further CSV and label is drawn as the resident memory of an earlier run, for comparison.

    ARSIM_SOAK_SECONDS=1800 ARSIM_SOAK_CSV=docs/data/soak_30min.csv build/tests/test_soak
    docs/tools/plot_soak.py docs/data/soak_30min.csv [EARLIER.csv LABEL]...

Needs Debian's python3-matplotlib (hence /usr/bin/python3).
"""
import csv
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def read(path):
    rows = list(csv.DictReader(open(path)))
    minutes = [float(r["seconds"]) / 60 for r in rows]
    # Runs before the stats carried memory have no device column.
    device = [float(r["device_buffer_mib"]) for r in rows] if rows and "device_buffer_mib" in rows[0] else None
    return minutes, [float(r["frames_per_second"]) for r in rows], [float(r["resident_mib"]) for r in rows], device


def main():
    if len(sys.argv) < 2 or len(sys.argv) % 2 != 0:
        sys.exit("usage: plot_soak.py SOAK.csv [EARLIER.csv LABEL]...")
    t, fps, rss, device = read(sys.argv[1])
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(8, 5.5), sharex=True)
    top.plot(t, fps, color="tab:blue", lw=1)
    top.set_ylabel("frames a second\n(10 s windows)")
    top.set_ylim(0, max(fps) * 1.15)
    top.grid(alpha=0.3)
    bottom.plot(t, rss, color="tab:red", lw=1.5, label="resident set")
    if device:
        bottom.plot(t, device, color="tab:green", lw=1.5, label="device buffers")
    highest = max(rss)
    for (path, label), style in zip(zip(sys.argv[2::2], sys.argv[3::2]), ["--", ":", "-."]):
        t0, _, rss0, _ = read(path)
        bottom.plot(t0, rss0, color="tab:gray", lw=1, ls=style, label="resident set, " + label)
        highest = max(highest, max(rss0))
    bottom.set_ylim(0, highest * 1.15)
    bottom.legend(loc="lower right", fontsize=8)
    bottom.set_ylabel("server memory, MiB")
    bottom.set_xlabel("minutes")
    bottom.grid(alpha=0.3)
    fig.suptitle("Soak: a spawn and a remove every second, a viewer every 10 s, a stalled subscriber", fontsize=10)
    fig.tight_layout()
    out = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "images", "soak.png")
    fig.savefig(out, dpi=110)
    print("wrote", os.path.normpath(out))


if __name__ == "__main__":
    main()
