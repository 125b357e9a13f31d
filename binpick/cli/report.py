"""binpick report: Markdown and HTML reports of a sweep or bench directory, or two benches side by side."""

from __future__ import annotations

import sys
from pathlib import Path

from binpick.cli.common import out_dir, print_table
from binpick.core.errors import BinpickError


def add(sub) -> None:
    rp = sub.add_parser(
        "report",
        help="write Markdown and HTML reports with plots for a sweep directory",
        description="Aggregate a sweep per configuration (means with 95% confidence intervals of success rate "
        "and MPPH, clearance, cycle breakdown, failure reasons, GSR and DR) and write <dir>/report.md and a "
        "self-contained <dir>/report.html with plots, listing every failed pick with the command that opens "
        "its recording there.",
    )
    rp.add_argument("dir", type=Path, nargs="?", help="a directory written by binpick sweep or binpick bench")
    rp.add_argument(
        "--compare",
        nargs=2,
        type=Path,
        metavar=("A", "B"),
        help="table and plot two bench.json files (or bench directories) side by side",
    )
    rp.add_argument("--out", type=out_dir, help="with --compare: where compare.md/.html go (default: beside A)")
    rp.set_defaults(handler=report)


def report(args) -> int:
    if args.compare:
        from binpick.experiments.bench import compare_table, load_bench, write_compare

        a, b = (load_bench(p) for p in args.compare)
        out = args.out or Path(a["path"]).parent / "compare"
        paths = write_compare(a, b, out)
        for note in paths["notes"]:
            print(f"binpick: warning: {note}", file=sys.stderr)
        print_table(*compare_table(a, b))
        print(f"wrote {paths['markdown']} and {paths['html']}")
        return 0
    if args.dir is None:
        raise BinpickError("give a sweep or bench directory, or --compare A B")
    if args.dir.name == "episodes.jsonl" and args.dir.is_file():
        args.dir = args.dir.parent  # the sweep's table named instead of its directory
    if not args.dir.exists():
        raise BinpickError(f"{args.dir}: no such directory; give the --out of a binpick sweep or bench")
    if not args.dir.is_dir():
        raise BinpickError(f"{args.dir} is a file; give the directory a binpick sweep or bench wrote into")
    from binpick.experiments.report import write

    paths = write(args.dir)
    print(f"wrote {paths['markdown']} and {paths['html']}")
    return 0
