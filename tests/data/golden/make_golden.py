#!/usr/bin/env python3
"""Golden contact forces from an independent engine (Debian's LAMMPS `lmp`).

A compressed cluster of 96 mobile grains (simple cubic lattice of spacing 1 d,
random diameters 0.995-1.015 d, so most neighbours overlap by up to 0.015 d),
with random velocities and spins, held in a box of frozen grains (floor, lid and
two side walls of diameter 1.15 d), periodic in y. Confinement keeps the
contacts closed while the grains jostle and slide, so tangential history builds
up and many contacts reach the Coulomb cap. LAMMPS runs
`pair_style gran/hooke/history` with `fix nve/sphere`, `fix freeze` on the box
and gravity, for dampflag 0 and 1; its dumps (ids, masses, radii, positions,
velocities, spins, forces, torques at full precision, sorted by id) are the
reference that tests/dem/test_golden_lammps.cpp reproduces. CI reads only the
committed dumps and needs no LAMMPS.

Run from this folder:   python3 make_golden.py      (needs `lmp` on PATH)
"""
import random
import subprocess

SEED = 20261212
NX, NY, NZ = 6, 4, 4     # mobile lattice: 96 grains
SPACING = 1.0            # [d] lattice spacing
PERIOD_Y = NY * SPACING  # [d] periodic depth (4 > 2 x (largest diameter 1.15 + skin 0.1))
WALL_D = 1.15            # [d] frozen grains of the largest diameter, as in the silo
WALL_GAP = 1.07          # [d] centre distance from a wall grain to its lattice neighbour (touching: ~1.075)
STEPS = 1000
DUMP_EVERY = 100


def build(rng):
    atoms = []  # (id, type, diameter, x, y, z, vx, vy, vz, wx, wy, wz)
    x0, z0 = 1.0, 0.5
    xs = [x0 + i * SPACING for i in range(NX)]
    zs = [z0 + k * SPACING for k in range(NZ)]
    ys = [0.5 + j * SPACING for j in range(NY)]

    def wall(x, y, z):
        atoms.append((len(atoms) + 1, 2, WALL_D, x, y, z, 0, 0, 0, 0, 0, 0))

    for y in ys:
        for x in xs:  # floor and lid
            wall(x, y, z0 - WALL_GAP)
            wall(x, y, zs[-1] + WALL_GAP)
        for z in zs:  # side walls
            wall(x0 - WALL_GAP, y, z)
            wall(xs[-1] + WALL_GAP, y, z)
    for x in xs:
        for y in ys:
            for z in zs:
                d = rng.uniform(0.995, 1.015)
                j = [rng.uniform(-0.002, 0.002) for _ in range(3)]
                v = [rng.uniform(-1.0, 1.0) for _ in range(3)]
                w = [rng.uniform(-4.0, 4.0) for _ in range(3)]
                atoms.append((len(atoms) + 1, 1, d, x + j[0], (y + j[1]) % PERIOD_Y, z + j[2], *v, *w))
    return atoms


def write_data(atoms, path):
    with open(path, "w") as f:
        f.write("jamix golden cluster (make_golden.py, seed %d)\n\n" % SEED)
        f.write("%d atoms\n2 atom types\n\n" % len(atoms))
        f.write("-3.0 10.0 xlo xhi\n0.0 %.17g ylo yhi\n-3.0 7.0 zlo zhi\n\n" % PERIOD_Y)
        f.write("Atoms # sphere\n\n")
        for a in atoms:
            # id type diameter density x y z ; density 6/pi makes a d = 1 sphere weigh 1
            f.write("%d %d %.17g %.17g %.17g %.17g %.17g\n" % (a[0], a[1], a[2], 6.0 / 3.141592653589793, a[3], a[4], a[5]))
        f.write("\nVelocities\n\n")
        for a in atoms:
            f.write("%d %.17g %.17g %.17g %.17g %.17g %.17g\n" % (a[0], *a[6:12]))


INPUT = """# jamix golden data: gran/hooke/history, dampflag {dampflag}
units           lj
atom_style      sphere
dimension       3
boundary        f p f
newton          on
comm_modify     vel yes
atom_modify     map array
read_data       cluster.data
pair_style      gran/hooke/history 200000.0 NULL 50.0 NULL 0.5 {dampflag}
pair_coeff      * *
neighbor        0.1 bin
neigh_modify    delay 0 every 1 check yes
timestep        0.0001
group           mobile type 1
group           box type 2
fix             integrate mobile nve/sphere
fix             hold box freeze
fix             fall mobile gravity 1.0 vector 0 0 -1
dump            out all custom {every} golden_dampflag{dampflag}.dump id type mass radius x y z vx vy vz omegax omegay omegaz fx fy fz tqx tqy tqz
dump_modify     out sort id format float %.17g
thermo          100
run             {steps}
"""


def main():
    rng = random.Random(SEED)
    write_data(build(rng), "cluster.data")
    for dampflag in (0, 1):
        name = "in.golden_dampflag%d" % dampflag
        with open(name, "w") as f:
            f.write(INPUT.format(dampflag=dampflag, every=DUMP_EVERY, steps=STEPS))
        subprocess.run(["lmp", "-in", name, "-log", "log.golden_dampflag%d" % dampflag, "-screen", "none"], check=True)


if __name__ == "__main__":
    main()
