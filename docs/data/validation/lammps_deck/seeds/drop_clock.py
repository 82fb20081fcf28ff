#!/usr/bin/env python3
"""Issue 24: the parts of the mean drop rate, jamix against the deck (docs/validation.md, section 4).
For a jamix run with snapshots every tau and a deck's frames, over 20 tau to the end: the grains on the pile
(type 1 above the floor: a deck's pours in flight have types of their own), the mean height of the pile's top
tenth, and the mean -v_z over the pile. In steady flow the mean drop rate is Q times the height where grains
join the pile over their number, so the second over the first is what the packing gives the clock.
    jamix run docs/data/validation/lammps_deck/seeds/controlled3.toml --out J --fill-cache runs/fills \
      --set integration.duration=150 --set seed=5 --set output.snapshot_every=1.0 --quiet
    python3 drop_clock.py J/snapshots runs/lammps_validation/controlled3_s5/deck/frames
"""
import glob, statistics, sys


def load(path):
    lines = open(path).read().split("\n")
    n = int(lines[lines.index("ITEM: NUMBER OF ATOMS") + 1])
    head = next(k for k, l in enumerate(lines) if l.startswith("ITEM: ATOMS"))
    ix = {c: i for i, c in enumerate(lines[head].split()[2:])}
    return int(lines[1]), [l.split() for l in lines[head + 1:head + 1 + n]], ix


def clock(files, dt=2e-4, t_from=20.0, every_steps=5000):
    rows_out = []
    for f in files:
        step, rows, ix = load(f)
        if step * dt < t_from or step % every_steps:
            continue
        pile = [r for r in rows if r[ix["type"]] == "1" and float(r[ix["z"]]) > 0.0]
        zs = sorted(float(r[ix["z"]]) for r in pile)
        top = statistics.mean(zs[int(0.9 * len(zs)):])
        rows_out.append((len(pile), top, statistics.mean(-float(r[ix["vz"]]) for r in pile)))
    return [statistics.mean(c) for c in zip(*rows_out)]


for label, folder in (("jamix", sys.argv[1]), ("deck", sys.argv[2])):
    n, top, v = clock(glob.glob(folder + "/*.dump"))
    print(f"{label}: grains on the pile {n:.1f}, top tenth at {top:.3f} d, mean -v_z {v:.4f} d/tau, "
          f"height per grain {top / n:.6f} d")
