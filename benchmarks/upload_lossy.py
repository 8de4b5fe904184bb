"""A 32-vehicle x 576-item upload on links losing 20 % each way, adaptive and with the default settings,
beside the same fleet on loss-free links, all in one run (issue 13, items 3 and 4).

    python benchmarks/upload_lossy.py                   # 32 x 576, 20 % loss each way, median of 1
    python benchmarks/upload_lossy.py --repeat 3 --loss 0.2 --vehicles 32 --items 576

Every row uploads a fresh plan to every vehicle and verifies it by read-back; "confirmed" is the
independent check of upload_fleet.py: each mock is asked what it holds, and that is compared with the
plan here.  The mocks run in a child process (benchmarks/upload_fleet.py's ``Mocks``).  Rows:

- loss-free, default settings (``--timeout 1.5 --retries 5``): the reference;
- lossy, ``--adaptive --retries 10`` (what the README advises for lossy radios);
- lossy, default settings.

The last columns give each row's time against the loss-free row, and the default row's against the
adaptive one (the issue's target: within 2x).
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys

import numpy as np

from upload_fleet import Mocks, measure  # benchmarks/ is the script's folder, so on sys.path


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--vehicles", type=int, default=32)
    p.add_argument("--items", type=int, default=576)
    p.add_argument("--loss", type=float, default=0.2, help="loss each way on the lossy links")
    p.add_argument("--repeat", type=int, default=1)
    p.add_argument("--seed", type=int, default=1)
    args = p.parse_args(argv)
    rng = np.random.default_rng(args.seed)
    print(f"# {args.vehicles} vehicles x {args.items} items, verified by read-back; backend pymavlink; "
          f"mocks in a child process; {os.cpu_count()} cores; median of {args.repeat}")
    print(f"{'links':>14} {'settings':>26} {'seconds':>8} {'verified':>9} {'confirmed':>9} "
          f"{'uploader CPU s':>14} {'mocks CPU s':>11} {'vs loss-free':>12} {'vs adaptive':>11}")
    rows = [(0.0, "default (1.5 s, 5 retries)", False, 5),
            (args.loss, "--adaptive --retries 10", True, 10),
            (args.loss, "default (1.5 s, 5 retries)", False, 5)]
    seconds: dict[int, float] = {}
    mocks_by_loss: dict[float, Mocks] = {}
    try:
        for k, (loss, label, adaptive, retries) in enumerate(rows):
            mocks = mocks_by_loss.get(loss)
            if mocks is None:
                mocks = mocks_by_loss[loss] = Mocks(args.vehicles, 1, loss, 0.0, args.seed)
            runs = [measure(mocks.links, mocks, args.items, rng, adaptive=adaptive, retries=retries,
                            backend="pymavlink") for _ in range(args.repeat)]
            wall, cpu, mock_cpu = (statistics.median(r[i] for r in runs) for i in range(3))
            verified, confirmed = min(r[3] for r in runs), min(r[4] for r in runs)
            seconds[k] = wall
            links = "loss-free" if loss == 0 else f"{loss:.0%} loss each way"
            vs_free = f"{wall / seconds[0]:.2f}x" if k else ""
            vs_adaptive = f"{wall / seconds[1]:.2f}x" if k == 2 else ""
            print(f"{links:>14} {label:>26} {wall:8.2f} {verified:>5}/{args.vehicles:<3} "
                  f"{confirmed:>5}/{args.vehicles:<3} {cpu:14.2f} {mock_cpu:11.2f} {vs_free:>12} {vs_adaptive:>11}",
                  flush=True)
    finally:
        for mocks in mocks_by_loss.values():
            mocks.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
