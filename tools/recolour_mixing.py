#!/usr/bin/env python3
"""M at the box heights of a run's dumps under its own colours and under the
contiguous band layout, from one and the same trajectory.

Colours do not act on the dynamics, so a centred-band run (the wall strips
uncoloured, colour -1) can be read as if its outer bands reached the walls:
every uncoloured grain left of the silo's middle is given band 1's colour, every
one right of it band 5's. For the grains of the fill that is exactly the
contiguous layout (bands meeting half-way between orifices, the outer ones
reaching the walls). For the feed it differs in where a replacement lands:
here an uncoloured leaver's replacement goes into the wall strip, in a
contiguous run anywhere in band 1 or 5 (docs/reproduction.md says so where it
uses this). The difference of the two M on the same dumps is paired: the
realization's own fluctuations cancel.

The meter is the one of study/analysis/mixing.hpp: boxes 4 d high and 18 d
wide centred over each orifice, phi_k = N_k(t) / N_k(0) of own-colour mobile
grains, M = (1 - <phi>) / (1 - 1/n). Check: under the run's own colours M
must equal the run's mixing.csv row at the dump's time (printed beside it).

    python3 tools/recolour_mixing.py RUN_DIR [--heights 4 6 8 30] [--from-drop 40]
"""
import argparse
import csv
import glob
import json
import os


def read_dump(path):
    with open(path) as f:
        lines = f.read().split("\n")
    t = float(lines[lines.index("ITEM: TIME") + 1])
    head = next(i for i, l in enumerate(lines) if l.startswith("ITEM: ATOMS"))
    cols = lines[head].split()[2:]
    ix, iz, it, ic = cols.index("x"), cols.index("z"), cols.index("type"), cols.index("color")
    grains = []
    for l in lines[head + 1:]:
        if not l:
            continue
        v = l.split()
        if v[it] != "1":  # frozen wall and floor grains never count
            continue
        grains.append((float(v[ix]), float(v[iz]), int(v[ic])))
    return t, grains


def counts(grains, centres, z, width, height, colour_of):
    n = [0] * len(centres)
    for x, gz, c in grains:
        if not (z - height / 2 <= gz < z + height / 2):
            continue
        c = colour_of(x, c)
        for k, xc in enumerate(centres):
            if k == c and xc - width / 2 <= x < xc + width / 2:
                n[k] += 1
    return n


def mixing(n_t, n_0):
    phi = [a / b for a, b in zip(n_t, n_0)]
    k = len(phi)
    return (1 - sum(phi) / k) / (1 - 1 / k)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("run")
    ap.add_argument("--heights", type=float, nargs="+", default=[4.0, 6.0, 8.0, 30.0])
    ap.add_argument("--from-drop", type=float, default=40.0, help="dumps from this mean drop [d] on")
    a = ap.parse_args()
    scene = json.load(open(os.path.join(a.run, "summary.json")))["scene"] if os.path.exists(
        os.path.join(a.run, "summary.json")) else None
    silo = scene["silo"] if scene else {"orifices": 5, "spacing": 15.0, "edge": 22.5}
    n = silo["orifices"]
    centres = [silo["edge"] + k * silo["spacing"] for k in range(n)]
    middle = centres[0] + 0.5 * (centres[-1] - centres[0])
    own = lambda x, c: c
    contiguous = lambda x, c: c if c >= 0 else (0 if x < middle else n - 1)
    rows = {}
    with open(os.path.join(a.run, "mixing.csv")) as f:
        for r in csv.DictReader(f):
            rows[round(float(r["t"]), 4)] = r
    _, g0 = read_dump(os.path.join(a.run, "snapshots", "silo_initial.dump"))
    ref = {(h, m): counts(g0, centres, h, 18.0, 4.0, f) for h in a.heights for m, f in (("own", own), ("contig", contiguous))}
    print("t,drop," + ",".join(f"M_own_z{h:g},M_contig_z{h:g},run_M_z{h:g}" for h in a.heights))
    sums = {}
    nd = 0
    for path in sorted(glob.glob(os.path.join(a.run, "snapshots", "silo_t*.dump"))):
        t, g = read_dump(path)
        row = rows.get(round(t, 4)) or rows.get(round(t, 4) + 0.0001) or rows.get(round(t, 4) - 0.0001)
        if row is None or float(row["drop"]) < a.from_drop:
            continue
        nd += 1
        out = [f"{t:.2f}", f"{float(row['drop']):.2f}"]
        for h in a.heights:
            for m, f in (("own", own), ("contig", contiguous)):
                v = mixing(counts(g, centres, h, 18.0, 4.0, f), ref[(h, m)])
                sums.setdefault((h, m), []).append(v)
                out.append(f"{v:.5f}")
            out.append(row.get(f"M_z{h:g}", "nan"))
        print(",".join(out))
    for h in a.heights:
        o, c = sums.get((h, "own"), []), sums.get((h, "contig"), [])
        if not o:
            continue
        d = [y - x for x, y in zip(o, c)]
        mean = lambda v: sum(v) / len(v)
        sd = lambda v: (sum((x - mean(v)) ** 2 for x in v) / (len(v) - 1)) ** 0.5 if len(v) > 1 else float("nan")
        print(f"# z = {h:g} d over {nd} dumps: M own {mean(o):.3f}, contiguous {mean(c):.3f}, "
              f"difference {mean(d):+.3f} +- {sd(d) / len(d) ** 0.5:.3f} (paired, dump to dump)")


if __name__ == "__main__":
    main()
