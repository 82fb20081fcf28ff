#!/usr/bin/env python3
"""Issue 24's several-seed check: jamix against its exported LAMMPS deck on the two tiny scenes
(run.sh beside this file). Reads each seed's compare-flow report (compare_<scene>_s<seed>.json)
and both mixing.csv files (mixing_<engine>_<scene>_s<seed>.csv) beside this file, prints Markdown.

M per run: the mean of M over the last third of the drop range both engines reached (the rows of
mixing.csv are correlated, so one run's M is one number); pooled over seeds: mean and its standard
error from the seeds' spread, and the paired difference LAMMPS - jamix with its standard error.
"""
import csv, glob, json, math, os, re, statistics

here = os.path.dirname(os.path.abspath(__file__))


def late_M(path, drop_hi):
    rows = [(float(r["drop"]), float(r["M"])) for r in csv.DictReader(open(path))]
    lo = 2.0 / 3.0 * drop_hi
    vals = [m for d, m in rows if lo <= d <= drop_hi]
    return statistics.mean(vals)


def max_drop(path):
    return max(float(r["drop"]) for r in csv.DictReader(open(path)))


def mean_se(xs):
    if len(xs) < 2:
        return statistics.mean(xs), float("nan")
    return statistics.mean(xs), statistics.stdev(xs) / math.sqrt(len(xs))


for scene in ("single_pass_controlled", "multipass", "multipass_fall", "multipass_fall150", "multipass_rest",
              "multipass_rest150", "controlled3", "controlled3_pile", "controlled3_rest", "controlled3_lowest"):
    if not glob.glob(os.path.join(here, f"compare_{scene}_s*.json")):
        continue
    seeds = sorted(int(re.search(r"_s(\d+)\.json$", f).group(1))
                   for f in glob.glob(os.path.join(here, f"compare_{scene}_s*.json")))
    print(f"### {scene}: seeds {', '.join(map(str, seeds))}\n")
    n_o = len(json.load(open(os.path.join(here, f"compare_{scene}_s{seeds[0]}.json")))["orifices"])
    print("| seed | orifice 1: jamix / LAMMPS [1/tau] (sigmas) | " + " | ".join(f"orifice {k}" for k in range(2, n_o + 1))
          + " | all | M, last third of the drop: jamix / LAMMPS |")
    print("|---" * (n_o + 3) + "|")
    d_flow = {}
    d_M, Mj, Ml = [], [], []
    for s in seeds:
        c = json.load(open(os.path.join(here, f"compare_{scene}_s{s}.json")))
        cells = []
        for o in c["orifices"] + [c["total"]]:
            key = str(o["orifice"])
            d_flow.setdefault(key, []).append((o["b"] - o["a"]) / o["a"])
            cells.append(f"{o['a']:.2f} / {o['b']:.2f} ({o['sigmas']:.1f})")
        fj = os.path.join(here, f"mixing_jamix_{scene}_s{s}.csv")
        fl = os.path.join(here, f"mixing_lammps_{scene}_s{s}.csv")
        hi = min(max_drop(fj), max_drop(fl))
        mj, ml = late_M(fj, hi), late_M(fl, hi)
        Mj.append(mj), Ml.append(ml), d_M.append(ml - mj)
        print(f"| {s} | " + " | ".join(cells) + f" | {mj:.3f} / {ml:.3f} |")
    print()
    for key, xs in d_flow.items():
        m, se = mean_se(xs)
        print(f"- flow, orifice {key}: LAMMPS - jamix = {100 * m:+.1f} % +- {100 * se:.1f} % (mean over seeds +- its standard error)")
    m, se = mean_se(d_M)
    print(f"- M: jamix {statistics.mean(Mj):.3f}, LAMMPS {statistics.mean(Ml):.3f}; LAMMPS - jamix = {m:+.3f} +- {se:.3f}")
    print()
