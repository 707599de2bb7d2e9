"""The paper's controller simulation in NumPy, vectorised over vehicles and targets: the baseline
`circum sim` is measured against in bench/run.

    python sim.py CONFIG.toml [--check TRAJECTORY.csv] [--tolerance M]

It reads a circum mission file and simulates it the way `mission::sim` does (mission/src/sim.rs,
agent.rs, control.rs, geometry.rs): every vehicle starts circling (start = "circumnavigate"),
each step it predicts its pose tau steps ahead at its last command and tracks the target nearest
to that point (sec. 2.4), takes its errors about that target (eq. 5-9), its phase error to the
predecessor and the successor's about the cluster's centroid (eq. 10, order by Alg. 1), commands
v by eq. 22 (the cos(beta) guard, the chain ends dropped, clamped) and omega by eq. 16 (its rho
feedback saturated, omega_max, the standoff escape), then all poses take the Euler step of
eq. 2-4. Only what the bench scenarios use is supported (static targets in one cluster, every
vehicle circling from the start, one radius); anything else is refused.

Prints the loop's wall time (only the loop: no parsing, no output) and the last step's rows;
with --check, compares them with the last rows of a `circum sim` trajectory.csv and exits 1 if
any pose, rho, beta or e differs by more than the tolerance (default 1e-6).
"""

import argparse
import csv
import math
import sys
import time
import tomllib

import numpy as np

TAU = 2.0 * math.pi
COS_BETA_EPS = 0.05  # control.rs: below it eq. 22 holds v_nom
MIN_STANDOFF_FLOOR = 1e-3


def wrap_pi(a):
    """(-pi, pi], as geometry::wrap_pi (rem_euclid, then minus 2 pi above pi)."""
    w = np.mod(a, TAU)
    return np.where(w > math.pi, w - TAU, w)


def wrap_two_pi(a):
    w = np.mod(a, TAU)
    return np.where(w >= TAU, 0.0, w)


class Scenario:
    """What the loop needs from a mission file, with the defaults mission::config applies."""

    def __init__(self, path):
        with open(path, "rb") as f:
            cfg = tomllib.load(f)
        c, fm = cfg["control"], cfg["formation"]
        self.k_rho, self.k_beta, self.k_gamma = c["k_rho"], c["k_beta"], c["k_gamma"]
        self.v_nom, self.v_min, self.v_max, self.dt = c["v_nom"], c["v_min"], c["v_max"], c["dt"]
        self.steps = max(round(cfg["duration"] / self.dt), 0)
        self.r_des = fm["radius"]
        self.sign = {"clockwise": 1.0, "counter_clockwise": -1.0}[fm.get("direction", "clockwise")]
        if "tau" not in fm:
            sys.exit("sim.py: give formation.tau (the derived tau is not implemented here)")
        self.tau = fm["tau"]
        self.omega_max = fm.get("omega_max")
        self.min_standoff = max(fm.get("min_standoff", self.r_des / 4.0), MIN_STANDOFF_FLOOR)
        self.heading_gain = 1.0
        # control::default_rho_saturation: the rho whose steady approach angle is pi/3.
        self.rho_sat = math.pi / 3.0 * self.k_beta / self.k_rho
        groups = cfg["targets"]
        if len(groups) != 1 or "points" not in groups[0] or groups[0].get("jumps"):
            sys.exit("sim.py: only one [[targets]] group of static points is supported")
        pts = [p for p in groups[0]["points"]]
        self.tx = np.array([p[0] for p in pts], dtype=float)
        self.ty = np.array([p[1] for p in pts], dtype=float)
        # allocation::cluster_circle sums in order, as Python's sum does.
        self.cx = sum(p[0] for p in pts) / len(pts)
        self.cy = sum(p[1] for p in pts) / len(pts)
        vs = cfg["vehicles"]
        if any(v.get("start") != "circumnavigate" or "radius" in v for v in vs):
            sys.exit("sim.py: every vehicle must start circling at the formation radius")
        self.ids = [v["id"] for v in vs]
        self.x0 = np.array([v["pose"]["x"] for v in vs], dtype=float)
        self.y0 = np.array([v["pose"]["y"] for v in vs], dtype=float)
        self.th0 = np.array([v["pose"].get("theta", 0.0) for v in vs], dtype=float)
        n = len(vs)
        self.delta_gamma = fm.get("phase_offset", TAU / n)
        # allocation::find_order: by bearing about X_o in [0, 2 pi), ties by index.
        kappa = [
            float(wrap_two_pi(math.atan2(y - self.cy, x - self.cx)))
            for x, y in zip(self.x0, self.y0)
        ]
        ranked = sorted(range(n), key=lambda i: (kappa[i], i))
        order = np.zeros(n, dtype=int)
        for k, i in enumerate(ranked):
            order[i] = k if self.sign > 0 else (n - k) % n
        self.order = order


def simulate(s):
    """The loop: returns the last step's (x, y, theta, v, omega, rho, beta, e) per vehicle."""
    n = len(s.ids)
    x, y, th = s.x0.copy(), s.y0.copy(), s.th0.copy()
    v_est, om_est = np.zeros(n), np.zeros(n)
    by_order = np.argsort(s.order)  # vehicle index of each order
    has_prev = s.order > 0
    has_next = s.order < n - 1
    prev = by_order[np.maximum(s.order - 1, 0)]
    succ = by_order[np.minimum(s.order + 1, n - 1)]
    dt, sign, r_des = s.dt, s.sign, s.r_des
    tx, ty = s.tx[None, :], s.ty[None, :]
    last = None
    for _ in range(s.steps):
        # Sec. 2.4: the pose tau steps ahead at the last command, its nearest target.
        px, py, pth = x, y, th
        for _ in range(s.tau):
            px, py, pth = (
                px + v_est * np.cos(pth) * dt,
                py + v_est * np.sin(pth) * dt,
                pth + om_est * dt,
            )
        d2 = (px[:, None] - tx) ** 2 + (py[:, None] - ty) ** 2
        j = np.argmin(d2, axis=1)
        ox, oy = s.tx[j], s.ty[j]
        # Eq. 5-9 about the tracked target.
        r = np.hypot(x - ox, y - oy)
        gamma_t = np.arctan2(y - oy, x - ox)
        theta_des = wrap_pi(gamma_t - sign * (math.pi / 2))
        beta = wrap_pi(sign * (theta_des - th))
        rho = r_des - r
        # Eq. 10 about the centroid: own e to the predecessor, the successor's to us.
        gamma = np.arctan2(y - s.cy, x - s.cx)
        e_own = wrap_pi(s.delta_gamma - wrap_two_pi(sign * (gamma - gamma[prev])))
        e_next = wrap_pi(s.delta_gamma - wrap_two_pi(sign * (gamma[succ] - gamma)))
        de = np.where(has_next, e_next, 0.0) - np.where(has_prev, e_own, 0.0)
        # Eq. 22 with the cos(beta) guard and the clamp.
        cos_b = np.cos(beta)
        with np.errstate(divide="ignore", invalid="ignore"):
            v22 = (r_des - rho) / (r_des * cos_b) * (s.v_nom + r_des * s.k_gamma / dt * de)
        v_hold = min(max(s.v_nom, s.v_min), s.v_max)
        v22 = np.where(np.isnan(v22), v_hold, np.clip(v22, s.v_min, s.v_max))
        v = np.where(cos_b <= COS_BETA_EPS, v_hold, v22)
        # Eq. 16, its rho feedback saturated.
        rho_fb = np.clip(rho, -s.rho_sat, s.rho_sat)
        eq16 = -v * cos_b / (r_des - rho) + s.k_beta / dt * beta + s.k_rho / dt * rho
        omega = sign * (eq16 + s.k_rho / dt * (rho_fb - rho))
        if s.omega_max is not None:
            omega = np.clip(omega, -s.omega_max, s.omega_max)
        # The standoff escape: radially out at v_min.
        inside = ~(r >= s.min_standoff)
        if inside.any():
            away = s.heading_gain * wrap_pi(gamma_t - th)
            if s.omega_max is not None:
                away = np.clip(away, -s.omega_max, s.omega_max)
            v = np.where(inside, s.v_min, v)
            omega = np.where(inside, away, omega)
        last = (x, y, wrap_pi(th), v, omega, rho, beta, np.where(has_prev, e_own, np.nan))
        # Eq. 2-4: position with the old heading, then the heading.
        x, y, th = x + v * np.cos(th) * dt, y + v * np.sin(th) * dt, th + omega * dt
        v_est, om_est = v, omega
    return last


def last_rows(path, n):
    """The last n rows of a trajectory.csv, by vehicle id."""
    rows = {}
    with open(path, newline="") as f:
        for row in csv.DictReader(f):
            rows[int(row["vehicle"])] = row
    return rows


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("config")
    ap.add_argument("--check", metavar="TRAJECTORY_CSV")
    ap.add_argument("--tolerance", type=float, default=1e-6)
    args = ap.parse_args()
    s = Scenario(args.config)
    t0 = time.perf_counter()
    last = simulate(s)
    took = time.perf_counter() - t0
    print(f"numpy loop: {len(s.ids)} vehicles, {len(s.tx)} targets, {s.steps} steps in {took:.4f} s")
    if not args.check:
        return
    rust = last_rows(args.check, len(s.ids))
    names = ["x", "y", "theta", "v", "omega", "rho", "beta", "e"]
    worst = (0.0, None)
    for i, vid in enumerate(s.ids):
        row = rust[vid]
        for name, ours in zip(names, last):
            theirs = float(row[name]) if row[name] != "" else math.nan
            a = float(ours[i])
            if math.isnan(a) and math.isnan(theirs):
                continue
            diff = abs(a - theirs)
            if name == "theta":
                diff = abs(float(wrap_pi(a - theirs)))
            if not diff <= worst[0]:
                worst = (diff, f"vehicle {vid} {name}: numpy {a!r}, rust {theirs!r}")
    print(f"check against {args.check}: largest difference {worst[0]:.3g} ({worst[1]})")
    if not worst[0] <= args.tolerance:
        print(f"MISMATCH: over the tolerance {args.tolerance:g}", file=sys.stderr)
        sys.exit(1)


if __name__ == "__main__":
    main()
