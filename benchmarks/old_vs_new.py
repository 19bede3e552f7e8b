"""README's headline figures, an older commit against this checkout, side by side in one run.

The older commit is checked out with `git worktree` (into --worktree, default
/tmp/jaxctrl-old-<commit>); each figure runs `_headline.py` in a fresh process on the old tree
and on this one, alternately, `--repeats` times each, on the same machine and the same
installed JAX, so that the machine's drift falls on both alike. Reports the best of the repeats
and new / old per figure (time ratios: < 1 is faster; throughput ratios: > 1 is faster).

    python benchmarks/old_vs_new.py [--old 1a9e0b2] [--figures pso,throughput,compare,gradient]
                                    [--repeats 2] [--out benchmarks/results/old_vs_new.json]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
# (key, larger is better): what each figure compares
KEYS = {
    "pso": [("cold_s", False), ("warm_s", False)],
    "throughput": [("two_link_smcb_256", True), ("otdirm_bsmc_256", True),
                   ("two_link_smcb_1024", True), ("otdirm_bsmc_1024", True),
                   ("ratio_256", True), ("ratio_1024", True)],
    "compare": [("command_s", False)],
    "gradient": [("compile_s", False)],
}


def _worktree(commit, path):
    path = Path(path or f"/tmp/jaxctrl-old-{commit[:12]}")
    if not (path / "jaxctrl").is_dir():
        subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", str(path), commit],
                       check=True, capture_output=True)
    return path


def _run(tree, figure):
    env = dict(os.environ, PYTHONPATH=str(tree))
    proc = subprocess.run([sys.executable, str(HERE / "_headline.py"), figure], cwd="/tmp",
                          env=env, capture_output=True, text=True)
    if proc.returncode != 0:
        raise RuntimeError(f"{figure} on {tree} failed:\n{proc.stderr[-3000:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--old", default="1a9e0b2")
    p.add_argument("--worktree", default=None)
    p.add_argument("--figures", default="pso,throughput,compare,gradient")
    p.add_argument("--repeats", type=int, default=2)
    p.add_argument("--out", default=str(HERE / "results" / "old_vs_new.json"))
    args = p.parse_args()
    old_tree = _worktree(args.old, args.worktree)
    trees = {"old": old_tree, "new": ROOT}
    results = {"old_commit": args.old, "figures": {}}
    for figure in args.figures.split(","):
        runs = {"old": [], "new": []}
        for _ in range(args.repeats):
            for side in ("old", "new"):
                runs[side].append(_run(trees[side], figure))
                print(f"{figure} {side}: {runs[side][-1]}", flush=True)
        rows = {}
        for key, larger_better in KEYS[figure]:
            pick = max if larger_better else min
            old = pick(r[key] for r in runs["old"])
            new = pick(r[key] for r in runs["new"])
            rows[key] = {"old": old, "new": new, "new_over_old": new / old,
                         "larger_is_better": larger_better}
            print(f"  {figure:10s} {key:22s} old {old:12.4g}  new {new:12.4g}  new/old {new / old:6.3f}",
                  flush=True)
        results["figures"][figure] = {"runs": runs, "best": rows}
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(results, indent=1))
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
