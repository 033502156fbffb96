#!/usr/bin/env python3
"""The LM-O summary of bench/classical: per object and method, ADD-0.1d correctness and the
rotation / translation errors of realreg and Open3D (rows of table.py's --json output) for
seed 0, and, when the run swept seeds (`--seeds S`), the successes per object over them."""

import json
import re
import sys


def main():
    rows = [json.loads(l) for l in open(sys.argv[1]) if l.strip()]
    rows = [r for r in rows if r["case"].startswith("(iii)")]
    objs, cells, seeded = [], {}, {}
    for r in rows:
        obj = int(re.search(r"object (\d+)", r["case"]).group(1))
        seed = re.search(r"seed (\d+)", r["case"])
        seed = int(seed.group(1)) if seed else 0
        if obj not in objs:
            objs.append(obj)
        impl = "realreg" if r["impl"] == "realreg" else "Open3D"
        seeded[(seed, obj, r["method"], impl)] = r
        if seed == 0:
            cells[(obj, r["method"], impl)] = r
    methods = ["teaser+icp", "fgr+icp", "ransac+icp", "ransac-open3d+icp"]
    realreg_only = ("teaser+icp", "ransac-open3d+icp")

    def cell(r):
        if r is None:
            return "–"
        if "missing" in r:
            return "✗ failed (error exit)" if str(r["missing"]).startswith("exit") else "missing"
        ok = "✓" if r.get("correct") else "✗"
        return f"{ok} {r['rot_err_deg']:.1f}° / {r['trans_err']:.1f} mm ({r['time_ms']:.0f} ms)"

    print("\n### (iii) LM-O scene 2 image 3, all 8 objects: ADD-0.1d (✓/✗), rotation / "
          "translation error, median time (coarse + ICP; Open3D's time includes its FPFH)\n")
    head = ["object"] + [f"{m} {i}" for m in methods for i in ("realreg", "Open3D")
                         if not (m in realreg_only and i == "Open3D")]
    print("| " + " | ".join(head) + " |")
    print("|" + "---|" * len(head))
    totals = {h: 0 for h in head[1:]}
    for obj in objs:
        line = [str(obj)]
        for m in methods:
            for i in ("realreg", "Open3D"):
                if m in realreg_only and i == "Open3D":
                    continue
                r = cells.get((obj, m, i))
                line.append(cell(r))
                if r and r.get("correct"):
                    totals[f"{m} {i}"] += 1
        print("| " + " | ".join(line) + " |")
    print("| **ADD-0.1d** | " + " | ".join(f"**{totals[h]}/{len(objs)}**" for h in head[1:]) + " |")
    seeds = sorted({k[0] for k in seeded})
    if len(seeds) > 1:
        over_seeds(seeded, seeds, objs, head[1:])


def over_seeds(seeded, seeds, objs, columns):
    """Per object and column (method, implementation): the seeds whose pose is within
    ADD(-S)-0.1d, out of all seeds; a seed whose run is missing counts as a failure."""
    print(f"\n### (iii) over seeds {seeds[0]}–{seeds[-1]}: seeds within ADD-0.1d, of {len(seeds)}\n")
    print("| object | " + " | ".join(columns) + " |")
    print("|" + "---|" * (len(columns) + 1))
    totals = {c: 0 for c in columns}
    for obj in objs:
        line = [str(obj)]
        for c in columns:
            m, impl = c.rsplit(" ", 1)
            k = sum(1 for s in seeds if (seeded.get((s, obj, m, impl)) or {}).get("correct"))
            totals[c] += k
            line.append(f"{k}/{len(seeds)}")
        print("| " + " | ".join(line) + " |")
    n = len(seeds) * len(objs)
    print("| **total** | " + " | ".join(f"**{totals[c]}/{n}**" for c in columns) + " |")
    print("| mean per seed | " + " | ".join(f"{totals[c] / len(seeds):.2f}/{len(objs)}" for c in columns) + " |")


if __name__ == "__main__":
    main()
