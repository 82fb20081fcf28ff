#!/usr/bin/env python3
"""Issue 19: where M comes from, box by box. For each run folder given, reads the first and last
snapshot (snapshots/silo_initial.dump, silo_final.dump; not committed: they are in runs/) and prints
phi_i = N_i(t) / N_i(0) for the paper's five boxes (18 d wide, 4 d high, centred over each orifice of the
controlled geometry: edge 22.5 d, w = 15 d) at z = 4 and 8 d, and M from them. One sample (the last
snapshot), so a noisy one: mixing.csv's M is the time series of the same quantity.
    python3 box_fractions.py runs/sp_causes/band_centered ... > box_fractions.txt
"""
import sys

CENTERS = [22.5 + 15.0 * k for k in range(5)]  # [d] orifice centres
HALF_WIDTH, HALF_HEIGHT = 9.0, 2.0              # [d] half of the 18 d x 4 d box


def load(path):
    lines = open(path).read().split("\n")
    n = int(lines[lines.index("ITEM: NUMBER OF ATOMS") + 1])
    head = next(k for k, l in enumerate(lines) if l.startswith("ITEM: ATOMS"))
    ix = {c: i for i, c in enumerate(lines[head].split()[2:])}
    return [l.split() for l in lines[head + 1:head + 1 + n]], ix


def own_colour_counts(path, z0):
    rows, ix = load(path)
    counts = [0] * len(CENTERS)
    for r in rows:
        k = int(r[ix["color"]])
        if r[ix["type"]] == "2" or not 0 <= k < len(CENTERS):
            continue
        if abs(float(r[ix["x"]]) - CENTERS[k]) <= HALF_WIDTH and abs(float(r[ix["z"]]) - z0) <= HALF_HEIGHT:
            counts[k] += 1
    return counts


print("run | z [d] | phi_1 .. phi_5 (last snapshot) | M from them")
for run in sys.argv[1:]:
    for z0 in (4.0, 8.0):
        n0 = own_colour_counts(run + "/snapshots/silo_initial.dump", z0)
        n1 = own_colour_counts(run + "/snapshots/silo_final.dump", z0)
        phi = [b / a for a, b in zip(n0, n1)]
        m = (1.0 - sum(phi) / len(phi)) / (1.0 - 1.0 / len(phi))
        print(f"{run.rstrip('/').split('/')[-1]} | {z0:g} | " + " ".join(f"{p:.2f}" for p in phi) + f" | {m:.3f}")
