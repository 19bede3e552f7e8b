"""How far a tuning's numbers move with the device count (the same seed and population).

    python benchmarks/device_count_drift.py [--budget 160] [--population 8]

Runs `jaxctrl tune` (PSO) on one and on two CPU devices for a smooth law (pid) and a chattering
one (smcb) and prints the largest relative differences of the best cost, the best gains and the
per-iteration history. Rollouts batched over a different number of rows are compiled into
different XLA loops, whose floating-point sums may round differently; a sign() or a steep
tanh() boundary layer can turn such last-bit differences into different trajectories.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np


def _run(devices, controller, budget, population, out):
    cmd = [sys.executable, "-m", "jaxctrl.cli", "--devices", str(devices), "tune", "--controller", controller,
           "--tuner", "pso", "--population", str(population), "--budget", str(budget), "--seed", "0",
           "--t1", "1.5", "--no-progress", "--out", str(out)]
    subprocess.run(cmd, check=True, capture_output=True, text=True)
    return json.loads((out / "result.json").read_text())["pso"]


def _rel(a, b):
    a, b = np.asarray(a, float), np.asarray(b, float)
    return float(np.max(np.abs(a - b) / np.maximum(np.abs(b), 1e-300)))


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--budget", type=int, default=160)
    parser.add_argument("--population", type=int, default=8)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        print("| law | best cost (1 device) | rel. diff best cost | rel. diff gains | rel. diff history (best) |")
        print("|---|---|---|---|---|")
        for law in ("pid", "smcb"):
            one = _run(1, law, args.budget, args.population, Path(tmp) / f"{law}1")
            two = _run(2, law, args.budget, args.population, Path(tmp) / f"{law}2")
            gains = [two["best_params"][k] for k in one["best_params"]]
            print(f"| {law} | {one['best_cost']:.6g} | {_rel(two['best_cost'], one['best_cost']):.2e} | "
                  f"{_rel(gains, list(one['best_params'].values())):.2e} | "
                  f"{_rel(two['history']['best'], one['history']['best']):.2e} |")


if __name__ == "__main__":
    main()
