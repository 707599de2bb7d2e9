"""Writes the particle scenario of bench/run's simulation-loop comparison: the Table 1 gains, ten
vehicles circling from a scattered start around a static Gaussian cloud of 10,000 particles
(sigma 6 m x 4 m, as mission/benches/sim.rs), for 300 s at dt 0.1 s (3000 steps), tau = 5,
omega_max = 1 rad/s. The particles are written out as points, so `circum sim` and sim.py read
the very same ones.

    python particles.py OUT.toml [--vehicles N] [--particles P] [--seed S]
"""

import argparse
import math

import numpy as np


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out")
    ap.add_argument("--vehicles", type=int, default=10)
    ap.add_argument("--particles", type=int, default=10_000)
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args()
    rng = np.random.default_rng(args.seed)
    pts = rng.normal(0.0, 1.0, size=(args.particles, 2)) * [6.0, 4.0]
    lines = [
        f"# Written by bench/numpy/particles.py (seed {args.seed}): not a mission to fly.",
        f'name = "{args.vehicles} vehicles around {args.particles} particles"',
        "duration = 300.0",
        f"seed = {args.seed}",
        "[control]",
        "k_rho = 0.3\nk_beta = 1.5\nk_gamma = 0.5\nv_nom = 2.5\nv_min = 1.0\nv_max = 3.0\ndt = 0.1",
        "[formation]",
        "radius = 8.0\ntau = 5\nrho_o = 2.0\nomega_max = 1.0",
        "[[targets]]",
        "points = [" + ", ".join(f"[{x!r}, {y!r}]" for x, y in pts.tolist()) + "]",
    ]
    for i in range(args.vehicles):
        a = 2.0 * math.pi * i / args.vehicles + rng.uniform(-0.3, 0.3)
        r = rng.uniform(20.0, 30.0)
        th = rng.uniform(-math.pi, math.pi)
        lines.append(
            f"[[vehicles]]\nid = {i}\n"
            f"pose = {{ x = {float(r * math.cos(a))!r}, y = {float(r * math.sin(a))!r}, theta = {float(th)!r} }}\n"
            'start = "circumnavigate"'
        )
    with open(args.out, "w") as f:
        f.write("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
