"""bench/run's side-by-side runs against the Python baselines, printing `bench-figure:` lines
(issue 15's speed ratios). Everything runs on one core except `circum sim`'s headline run, which
has the machine's cores as a user's run would (it writes its vehicles' logs on writer threads);
its one-core time is printed beside it:

- `circum replay stats LOG` (the whole process, best of 3) against a plain Python loop over the
  same log with the official `mcap` reader decoding each message's JSON (bench/python/mcap_loop.py);
- `circum sim FIG2 --out DIR` with its logs and figures (the whole process, best of 3, on all
  cores and on one) against the NumPy loop of the same scenario (bench/numpy/sim.py, one core:
  NumPy runs its array operations on one thread);
- the Rust simulation loop alone (mission/benches/sim_loop.rs, run here, pinned like the rest,
  best of 5) against the NumPy loop, 10 vehicles x 10,000 particles x 3000 steps
  (bench/numpy/particles.py).

Each NumPy run is checked against the `circum sim` trajectory.csv of the same scenario (last
rows within 1e-6); a mismatch fails the script (exit 1), as does a missing figure.

    python bench/compare.py --circum BIN --work DIR --replay-log LOG --fig2 TOML \
        --particles TOML
"""

import argparse
import os
import re
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))


ALL_CPUS = os.sched_getaffinity(0)


def timed(cmd, all_cpus=False, **kw):
    """Seconds `cmd` takes, on this script's one core or (all_cpus) on every core it began with."""
    if all_cpus:
        kw["preexec_fn"] = lambda: os.sched_setaffinity(0, ALL_CPUS)
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, **kw)
    return time.perf_counter() - t0


def numpy_loop(config, check_csv):
    """The NumPy loop's seconds, checked against a circum trajectory.csv (exits on mismatch)."""
    out = subprocess.run(
        [sys.executable, os.path.join(HERE, "numpy", "sim.py"), config, "--check", check_csv],
        capture_output=True,
        text=True,
    )
    sys.stdout.write(out.stdout)
    sys.stderr.write(out.stderr)
    if out.returncode != 0:
        sys.exit(f"compare.py: the NumPy simulation of {config} does not match circum sim's")
    seconds = float(re.search(r"steps in ([0-9.]+) s", out.stdout).group(1))
    diff = re.search(r"largest difference (\S+)", out.stdout).group(1)
    return seconds, diff


def figure(label, value):
    print(f"bench-figure: {label} | {value}", flush=True)


def replay(args):
    runs = [timed([args.circum, "replay", "stats", args.replay_log]) for _ in range(3)]
    out = subprocess.run(
        [sys.executable, os.path.join(HERE, "python", "mcap_loop.py"), args.replay_log],
        check=True,
        capture_output=True,
        text=True,
    ).stdout.split()
    n, py = int(out[0]), float(out[1])
    rust = min(runs)
    figure(
        "replay stats, whole process, one core (goal >= 2 M msg/s)",
        f"{n / rust / 1e6:.2f} M msg/s ({n} msg in {rust:.3f} s, best of 3)",
    )
    figure(
        "Python: mcap reader + json.loads loop over the same log, one core",
        f"{n / py / 1e3:.1f} k msg/s ({n} msg in {py:.2f} s)",
    )
    figure("replay stats / Python loop (goal >= 20x)", f"{py / rust:.1f}x")


def sim_whole(args):
    def best_of_3(all_cpus):
        runs = []
        for k in range(3):
            out = os.path.join(args.work, f"fig2-{k}")
            subprocess.run(["rm", "-rf", out], check=True)
            runs.append(timed([args.circum, "sim", args.fig2, "--out", out], all_cpus))
        return min(runs)

    one_core = best_of_3(False)
    rust = best_of_3(True)
    py, diff = numpy_loop(args.fig2, os.path.join(args.work, "fig2-0", "trajectory.csv"))
    figure(
        f"circum sim fig2-ten-robots, whole process with logs and figures, {len(ALL_CPUS)} cores",
        f"{rust:.3f} s (best of 3)",
    )
    figure(
        "circum sim fig2-ten-robots, the same on one core",
        f"{one_core:.3f} s (best of 3)",
    )
    figure(
        "NumPy loop, fig2-ten-robots (10 vehicles, 1 target, 3000 steps), one core",
        f"{py:.3f} s (last rows within {diff} of circum sim's)",
    )
    figure(
        f"NumPy loop / circum sim whole process, {len(ALL_CPUS)} cores (goal > 1x)",
        f"{py / rust:.2f}x (one core: {py / one_core:.2f}x)",
    )


def sim_loop(args):
    text = subprocess.run(
        ["cargo", "bench", "--locked", "-q", "-p", "mission", "--bench", "sim_loop", "--",
         args.particles],
        check=True,
        capture_output=True,
        text=True,
        cwd=os.path.dirname(HERE),
    ).stdout
    m = re.search(r"^loop-seconds " + re.escape(args.particles) + r" ([0-9.]+)$", text, re.M)
    if not m:
        sys.exit(f"compare.py: mission's sim_loop bench printed no loop-seconds line:\n{text}")
    rust = float(m.group(1))
    out = os.path.join(args.work, "particles")
    subprocess.run(["rm", "-rf", out], check=True)
    subprocess.run(
        [args.circum, "sim", args.particles, "--out", out, "--no-log", "--no-figures"],
        check=True,
        stdout=subprocess.DEVNULL,
    )
    py, diff = numpy_loop(args.particles, os.path.join(out, "trajectory.csv"))
    figure(
        "NumPy loop, 10 vehicles x 10000 particles x 3000 steps, one core",
        f"{py:.2f} s (last rows within {diff} of circum sim's)",
    )
    figure(
        "NumPy loop / Rust simulation loop, 10 x 10000 x 3000 (goal >= 100x)",
        f"{py / rust:.0f}x (Rust loop {rust * 1e3:.1f} ms)",
    )


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    for flag in ["--circum", "--work", "--replay-log", "--fig2", "--particles"]:
        ap.add_argument(flag, required=True)
    args = ap.parse_args()
    os.makedirs(args.work, exist_ok=True)
    # One core for this script and every process it starts (the last one it may use), except
    # the runs that ask for all (timed(..., all_cpus=True)).
    cpu = max(ALL_CPUS)
    os.sched_setaffinity(0, {cpu})
    print(f"pinned to cpu {cpu}", flush=True)
    replay(args)
    sim_whole(args)
    sim_loop(args)


if __name__ == "__main__":
    main()
