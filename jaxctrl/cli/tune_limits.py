"""`jaxctrl tune`'s flags for limits and robustness, parsed into `tune.objective`'s options:
the constraints (`--max-torque`, `--max-torque-rate`, `--constraint`) and the robust batch
(`--uncertainty`, `--n-uncertain`, `--disturbance-levels`, `--aggregate`)."""

from __future__ import annotations

import math


def parse_robust(args, usage_error, seed=None) -> dict:
    """The robust batch's options of `tune.objective` from the flags ({} without them)."""
    out = {}
    if not (math.isfinite(args.uncertainty) and 0.0 <= args.uncertainty < 1.0):
        raise usage_error(f"--uncertainty must be in [0, 1), got {args.uncertainty}")
    if args.uncertainty:
        if args.n_uncertain < 1:
            raise usage_error(f"--n-uncertain must be an integer >= 1, got {args.n_uncertain}")
        out.update(uncertainty=args.uncertainty, n_uncertain=args.n_uncertain,
                   seed=args.seed if seed is None else seed)
    if args.disturbance_levels is not None:
        try:
            levels = [float(v) for v in args.disturbance_levels.split(",")]
        except ValueError:
            raise usage_error("--disturbance-levels expects percentages P,P,..., got "
                              f"{args.disturbance_levels!r}") from None
        if not levels or not all(math.isfinite(v) and v >= 0 for v in levels):
            raise usage_error(f"--disturbance-levels must be percentages >= 0, got {args.disturbance_levels!r}")
        out["disturbance_levels"] = levels
    agg = args.aggregate
    if agg not in ("mean", "max"):
        alpha = agg[5:] if agg.startswith("cvar:") else ""
        try:
            ok = 0.0 < float(alpha) < 1.0
        except ValueError:
            ok = False
        if not ok:
            raise usage_error(f"--aggregate must be max, mean or cvar:A with 0 < A < 1, got {agg!r}")
    out["aggregate"] = agg
    return out


def parse_constraints(args, usage_error) -> dict:
    """{"max_torque": ..., "max_torque_rate": ..., "max_error": (E, after)} from the flags."""
    limits = {}
    if args.max_torque is not None:
        try:
            values = [float(v) for v in args.max_torque.split(",")]
        except ValueError:
            raise usage_error(f"--max-torque expects N or N,N,... (N m), got {args.max_torque!r}") from None
        if not all(math.isfinite(v) and v > 0 for v in values):
            raise usage_error(f"--max-torque must be positive, got {args.max_torque!r}")
        limits["max_torque"] = values
    if args.max_torque_rate is not None:
        if not (math.isfinite(args.max_torque_rate) and args.max_torque_rate > 0):
            raise usage_error(f"--max-torque-rate must be positive, got {args.max_torque_rate}")
        limits["max_torque_rate"] = args.max_torque_rate
    for item in args.constraint:
        name, _, rest = item.partition("=")
        value, _, after = rest.partition("@")
        try:
            if name.strip() != "max_error":
                raise ValueError
            e, t = float(value), float(after) if after else 0.0
        except ValueError:
            raise usage_error(f"--constraint expects max_error=E[@T], got {item!r}") from None
        if not (math.isfinite(e) and e > 0 and math.isfinite(t) and t >= 0):
            raise usage_error(f"--constraint max_error needs E > 0 and T >= 0, got {item!r}")
        limits["max_error"] = (e, t)
    return limits
