"""`jaxctrl reproduce`: every thesis table and figure kind, beside the printed values.

    jaxctrl reproduce [all|chapter2|chapter3|chapter4|chapter5|TABLE_ID ...] [--quick]
                      [--out DIR] [--update-reproduction REPRODUCTION.md] [--no-progress]

Writes DIR/report.md (tables, figures, the claims' verdicts), DIR/report.json, DIR/claims.md
and DIR/figures/*.png; an interrupted run resumes with its finished items (DIR/items/).
"""

from __future__ import annotations

import sys


def add_parser(sub):
    p = sub.add_parser("reproduce", help="re-run the thesis's tables and figures, claims tested")
    p.add_argument("selection", nargs="*", default=["all"], metavar="WHAT",
                   help="all (default), chapter2..chapter5, table numbers (e.g. 4.8.3) or items")
    p.add_argument("--quick", action="store_true",
                   help="shorter horizons and smaller budgets (within 15 min on 2 cores)")
    p.add_argument("--out", default="results/reproduce", metavar="DIR")
    p.add_argument("--update-reproduction", default=None, metavar="FILE",
                   help="write the claims table into FILE (REPRODUCTION.md) between its markers")
    p.add_argument("--no-progress", action="store_true")
    return p


def cmd_reproduce(args, usage_error) -> int:
    from pathlib import Path

    from ..thesis import reproduce as rep
    from ..thesis.claims import update_reproduction

    from . import checks as check

    try:
        items = rep.select(args.selection)
    except ValueError as err:
        raise usage_error(str(err)) from None
    check.output_dir("--out", args.out)
    if args.update_reproduction:
        check.output_file("--update-reproduction", args.update_reproduction)
    out = Path(args.out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise usage_error(f"--out {args.out}: cannot create the folder ({err.strerror})") from None
    expected = rep.expected_seconds(items, args.quick)
    print(f"jaxctrl reproduce: {len(items)} items ({'quick' if args.quick else 'full'} mode), "
          f"expected about {expected / 60:.0f} min on a 2-core CPU", file=sys.stderr)
    command = "jaxctrl reproduce " + " ".join(
        [*args.selection, *(["--quick"] if args.quick else []), "--out", args.out])
    report = rep.reproduce(args.selection, out, quick=args.quick, progress=not args.no_progress,
                           command=command)
    print((out / "claims.md").read_text())
    if args.update_reproduction:
        from ..thesis.claims import format_claims

        update_reproduction(args.update_reproduction, format_claims(report["claims"], command))
        print(f"updated the claims in {args.update_reproduction}")
    print(f"wrote {out}/report.md, report.json, claims.md, figures/ "
          f"({report['total_seconds']:.0f} s)")
    return 0
