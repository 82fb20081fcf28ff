#!/usr/bin/env python3
"""What one paper variant costs on this machine (docs/performance.md, "What a variant costs").

cost [core-hours] = grains * (tau of the variant / dt) / throughput / 3600

Every input is a measured value or a `jamix plan` output named beside it; run
this file to print the table (Markdown) that docs/performance.md shows.
"""

THROUGHPUT = 1.0e7  # [grain-steps/s per core] production runs, one thread each, two side by side:
# regime_causes kn=2e6 1.18e7, regime_restitution 0.99e7 (summary.json grain_steps_per_s);
# runs sharing the cores with builds fell to 0.4-0.6e7. The bench's quiet figure is 2.0e7.
TWO_THREADS = 1.65  # [-] one run on 2 threads against 1 (docs/performance.md, Results)

# dt at t_c/50 for each stiffness (`jamix plan`: 2.46e-5 tau at k_n = 2e6; dt ~ 1/sqrt(k_n)).
DT50 = {2e6: 2.46e-5, 2e5: 2.46e-5 * 10 ** 0.5, 2e4: 2.46e-5 * 10.0}

# Variants: grains (mobile + wall, `jamix plan`: scenes/controlled.toml at 160 d; scenes/multipass.toml with
# --set silo.orifice_width=3 --set silo.spacing=15 --set silo.edge=22.5 at 80 d; scenes/random.toml and
# scenes/multipass_random.toml), mean drop [d], measured drop rate [d/tau].
VARIANTS = [
    # controlled geometry (D = 3 d, w = 15 d, L = 105 d): drop rate of docs/data/reproduction
    # T0 (all open) 0.130 and T38.4 (one of 2 and 4 closed) 0.103 d/tau (20 d column, k_n = 2e3)
    ("single pass, 160 d, controlled T = 0, 600 d of drop", 57207, 600.0, 0.130),
    ("single pass, 160 d, controlled T = 38.4, 600 d of drop", 57207, 600.0, 0.103),
    ("multipass, 80 d, controlled (one orifice closed), 10 cycles = 800 d", 28779, 800.0, 0.103),
    # random mechanism (gap 2.3 d, w = 14.875 d, L = 74.5 d): runs/random, 160 d, 18.1 d in 295 tau
    ("single pass, 160 d, random (2.3 d gap), 600 d of drop", 41248, 600.0, 0.0614),
    ("multipass, 80 d, random (2.3 d gap), 10 cycles = 800 d", 20756, 800.0, 0.0614),
]

LEVELS = [  # (name, k_n, steps per collision)
    ("paper: k_n = 2e6, t_c/50", 2e6, 50),
    ("paper_step20: 2e6, t_c/20", 2e6, 20),
    ("soft_2e5: t_c/50", 2e5, 50),
    ("2e5, t_c/20", 2e5, 20),
    ("soft_2e4: t_c/50", 2e4, 50),
    ("2e4, t_c/20", 2e4, 20),
]


def core_hours(grains, drop, rate, kn, spc, throughput):
    dt = DT50[kn] * 50.0 / spc
    return grains * (drop / rate / dt) / throughput / 3600.0


def main():
    import argparse
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--throughput", type=float, default=THROUGHPUT,
                        help="grain-steps/s per core (default %(default).2g, the production figure before issue 21's "
                             "levers; docs/performance.md gives the figure after them)")
    throughput = parser.parse_args().throughput
    head = "| variant | tau | " + " | ".join(name for name, _, _ in LEVELS) + " |"
    print(head)
    print("|" + "---|" * (2 + len(LEVELS)))
    for label, grains, drop, rate in VARIANTS:
        cells = []
        for _, kn, spc in LEVELS:
            h = core_hours(grains, drop, rate, kn, spc, throughput)
            cells.append(f"{h:,.0f}" if h >= 10 else f"{h:.1f}")
        print(f"| {label} | {drop / rate:,.0f} | " + " | ".join(cells) + " |")
    print()
    print(f"core-hours at {throughput:.2e} grain-steps/s per core; one run on both cores takes "
          f"1/{TWO_THREADS} of them in wall hours")


if __name__ == "__main__":
    main()
