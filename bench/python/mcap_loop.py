"""The Python baseline for `circum replay stats`: a plain loop over circum MCAP logs with the
official `mcap` reader, decoding each message's JSON (and nothing more: no alignment, no
statistics, so the baseline does less work than replay).

    python mcap_loop.py [--repeat N] LOG...

Prints one line: `messages seconds`, the best of N runs (default 1) of the whole loop.
"""

import argparse
import json
import time

from mcap.reader import make_reader


def loop(paths):
    n = 0
    for path in paths:
        with open(path, "rb") as f:
            for _schema, _channel, message in make_reader(f).iter_messages():
                json.loads(message.data)
                n += 1
    return n


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=1)
    ap.add_argument("logs", nargs="+")
    args = ap.parse_args()
    best = None
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        n = loop(args.logs)
        took = time.perf_counter() - t0
        best = took if best is None else min(best, took)
    print(f"{n} {best:.6f}")


if __name__ == "__main__":
    main()
