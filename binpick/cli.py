"""Command line: parse -> config -> call. No logic lives here."""

from __future__ import annotations

import argparse
import os
import shlex
import signal
import sys
from pathlib import Path

from binpick import cli_learn
from binpick.errors import BinpickError, Terminated, on_sigterm
from binpick.perception.configs import MODALITIES
from binpick.sweep import PROTOCOLS


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, no usage dump
        self.exit(2, f"binpick: error: {message} (see binpick {self.prog.split()[-1]} --help)\n")


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got '{text}'") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, got {value}")
    return value


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got '{text}'") from None
    if not value > 0:
        raise argparse.ArgumentTypeError(f"must be above 0, got {value}")
    return value


def _int(text: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got '{text}'") from None


def _seed(text: str) -> int:
    value = _int(text)
    if not 0 <= value < 2**32:
        raise argparse.ArgumentTypeError(f"seeds are whole numbers from 0 to 2**32 - 1, got {value}")
    return value


def _out_dir(text: str) -> Path:
    from binpick.files import check_out_dir

    try:
        return check_out_dir(text)
    except BinpickError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="binpick", description="Simulate a bin-picking cell and measure mean picks per hour.")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    run = sub.add_parser(
        "run",
        help="clear a cluttered source tote once and report success rate and MPPH",
        description="Clear a cluttered source tote into the destination tote with a simulated Panda, then print "
        "success rate, MPPH and where the cycle time went. Writes <out>/report.json and <out>/run.rrd.",
        epilog="Config keys can be set with --set, e.g. --set motion.speed_frac=0.5 --set scene.friction=0.6. "
        "Open a recording with: rerun <out>/run.rrd",
    )
    run.add_argument("--objects", type=_positive_int, help="objects in the pile (default 30)")
    run.add_argument("--seed", type=_seed, help="random seed for the scene and planning (default 0)")
    run.add_argument(
        "--proposer",
        metavar="NAME|MODULE:FACTORY",
        help="grasp policy: graspvdn (default), analytic, an installed plugin's name, or MODULE:FACTORY for your "
        "own (imported from the working directory; options with --set perception.options.KEY=VALUE)",
    )
    run.add_argument(
        "--policy-url",
        metavar="tcp://HOST:PORT",
        help="ask a policy server (binpick serve, or binpick.remote.serve) for grasps each cycle",
    )
    run.add_argument("--modality", choices=MODALITIES, help="GraspVDN input (default rgbd)")
    run.add_argument("--checkpoint", type=Path, help="GraspVDN weights to use instead of the shipped ones")
    run.add_argument("--object-set", help="random, random_train, random_test, procedural, or a directory of meshes")
    run.add_argument(
        "--reperceive",
        action=argparse.BooleanOptionalAction,
        help="look again from the wrist camera on the way down and refine the grasp (default off)",
    )
    run.add_argument(
        "--look-height",
        type=_positive_float,
        metavar="M",
        help="camera height above the grasp at the first extra look (default 0.35)",
    )
    run.add_argument("--looks", type=_positive_int, help="extra looks per approach (default 1)")
    run.add_argument("--config", type=Path, help="YAML config (default configs/cell_default.yaml)")
    run.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override one config key")
    run.add_argument("--out", type=_out_dir, help="output directory (default logs/<timestamp>/)")
    run.add_argument("--no-record", action="store_true", help="do not write the rerun recording")
    run.add_argument("--gui", action="store_true", help="watch in the pybullet GUI (needs a display)")
    run.add_argument("--quiet", action="store_true", help="no progress line, no table; report.json only")
    ds = sub.add_parser(
        "dataset",
        help="generate GraspVDN training scenes with ground-truth grasp labels from the simulator",
        description="Drop piles into the source tote, label grasps from the objects' true geometry and render "
        "wrist-camera views. One .npz per scene under --out; rerunning the same command resumes.",
    )
    ds.add_argument("--scenes", type=_positive_int, required=True, help="number of scenes (piles)")
    ds.add_argument("--out", type=_out_dir, required=True, help="output directory")
    cli_learn.add_pile_options(ds, _positive_int, _seed)
    sw = sub.add_parser(
        "sweep",
        help="run a grid of configurations x seeds in parallel; resumable",
        description="Run every configuration of the grid (--set KEY=V1,V2 is an axis, --set KEY=V a fixed "
        "setting) for every seed, over worker processes or a Ray cluster. Each episode's report.json and run.rrd "
        "land under <out>/<config>/seed_<s>/, and one line per episode in <out>/episodes.jsonl. Rerunning the same "
        "command skips finished episodes; an episode whose worker crashed is recorded as an error and runs again.",
        epilog="Example: binpick sweep --objects 30 --seeds 0:50 --set motion.speed_frac=0.5,1.0 "
        "--set perception.modality=rgb,depth --workers 2 --out logs/sweep. Then: binpick report logs/sweep",
    )
    sw.add_argument("--seeds", required=True, help="A:B (A to B-1), a comma list, or one seed")
    sw.add_argument("--objects", type=_positive_int, help="objects per pile (default: the config's 30)")
    sw.add_argument("--set", action="append", default=[], metavar="KEY=V[,V...]", help="a setting or a grid axis")
    sw.add_argument(
        "--variant",
        action="append",
        default=[],
        metavar="NAME=KEY=V[,KEY=V...]",
        help="a named configuration (repeat for several; combined with any grid); NAME= alone is the defaults",
    )
    sw.add_argument("--config", type=Path, help="YAML config (default configs/cell_default.yaml)")
    sw.add_argument(
        "--protocol",
        choices=sorted(PROTOCOLS),
        help="pile5: the VGN/GIGA clutter-removal protocol, rounds of 5 objects ending after 2 failures in a row",
    )
    sw.add_argument("--workers", type=_positive_int, default=os.cpu_count() or 1, help="worker processes")
    sw.add_argument("--ray", metavar="local|auto|ADDRESS", help="run on Ray instead: local, or join a cluster")
    sw.add_argument("--out", type=_out_dir, required=True, help="sweep directory")
    sw.add_argument("--no-record", action="store_true", help="do not write rerun recordings")
    sv = sub.add_parser(
        "serve",
        help="serve a grasp policy to binpick run --policy-url, from this process",
        description="Answer grasp requests from binpick run --policy-url tcp://HOST:PORT with a built-in or plugin "
        "proposer, over ZeroMQ. To serve a model of your own without the simulator installed, call "
        "binpick.remote.serve(callable, port) instead. Ctrl-C stops it.",
    )
    sv.add_argument("--proposer", required=True, metavar="NAME|MODULE:FACTORY", help="the policy to serve")
    sv.add_argument("--port", type=_positive_int, required=True, help="TCP port to listen on")
    sv.add_argument("--host", default="127.0.0.1", help="address to listen on (default 127.0.0.1; 0.0.0.0 for all)")
    sv.add_argument(
        "--option", action="append", default=[], metavar="KEY=VALUE", help="a keyword option for the factory"
    )
    rp = sub.add_parser(
        "report",
        help="write Markdown and HTML reports with plots for a sweep directory",
        description="Aggregate a sweep per configuration (means with 95%% confidence intervals of success rate "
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
    rp.add_argument("--out", type=_out_dir, help="with --compare: where compare.md/.html go (default: beside A)")
    bn = sub.add_parser(
        "bench",
        help="run the standard suite of scenarios for a proposer and write bench.json",
        description="Run the fixed, versioned binpick suite (clutter, the held-out test split, small objects at the "
        "far view, packed upright primitives, a pile of primitives, the straight-walled tote of the cell before) over "
        "fixed seeds, and write <out>/bench.json "
        "(success, clearance and MPPH with 95%% intervals per scenario, the suite and binpick versions, this "
        "machine's CPU) and the HTML report. Resumable: rerun the same command to finish.",
        epilog="Compare two runs with: binpick report --compare A/bench.json B/bench.json",
    )
    bn.add_argument("--proposer", metavar="NAME|MODULE:FACTORY", help="the policy to measure (default graspvdn)")
    bn.add_argument("--policy-url", metavar="tcp://HOST:PORT", help="measure a served policy instead")
    bn.add_argument("--quick", action="store_true", help="2 seeds per scenario instead of 5, for CI and first tries")
    bn.add_argument("--workers", type=_positive_int, default=os.cpu_count() or 1, help="worker processes")
    bn.add_argument("--out", type=_out_dir, required=True, help="bench directory")
    bn.add_argument("--record", action="store_true", help="also write rerun recordings (off: they are large)")
    tr = sub.add_parser(
        "train",
        help="train GraspVDN on scenes from binpick dataset",
        description="Train GraspVDN (Eq. 9 loss, Adam with LR steps, random rotation+scale augmentation) and "
        "report the accuracy metric (Eq. 17-18) on the validation scenes every epoch. Writes <out>/best.pt and "
        "<out>/last.pt; rerunning the same command resumes from last.pt.",
    )
    tr.add_argument(
        "--data",
        type=Path,
        required=True,
        action="append",
        help="training scenes (binpick dataset --out, or binpick trials --out: their outcomes become labels); "
        "repeat to train on several directories",
    )
    tr.add_argument("--val", type=Path, required=True, help="validation scenes (held-out objects)")
    tr.add_argument("--out", type=_out_dir, required=True, help="checkpoint directory")
    tr.add_argument("--config", type=Path, help="training YAML (default configs/train_cpu.yaml)")
    tr.add_argument("--modality", choices=MODALITIES, help="input modality (overrides the config)")
    tr.add_argument("--epochs", type=_positive_int, help="epochs (overrides the config)")
    tr.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override one config key")
    tr.add_argument("--init", type=Path, help="warm-start from another checkpoint (e.g. rgbd weights for rgb)")
    tr.add_argument("--export", type=Path, help="also write fp16 weights to this path, with a calibrated threshold")
    tr.add_argument("--export-from", choices=("best", "last"), default="best", help="checkpoint that --export writes")
    ev = sub.add_parser(
        "evaluate",
        help="report GraspVDN's accuracy A and mean error E (Eq. 17-18) on held-out scenes",
        description="Run a GraspVDN checkpoint on every view of held-out scenes and report the accuracy A "
        "(share of images with E below T_E) and the mean total error E of Eq. 17.",
    )
    ev.add_argument("--data", type=Path, required=True, help="test scenes (binpick dataset --out)")
    ev.add_argument("--checkpoint", type=Path, help="weights (default: the shipped ones for --modality)")
    ev.add_argument("--modality", choices=MODALITIES, default="rgbd", help="shipped weights to use")
    ev.add_argument(
        "--peak-threshold", type=float, help="heatmap peaks taken as detections (default: the checkpoint's, for A)"
    )
    ev.add_argument("--json", type=Path, help="also write the figures to this JSON file")
    cli_learn.add_parsers(sub, _positive_int, _seed, _out_dir)
    return parser


def main(argv: list[str] | None = None) -> int:
    # From the first moment: a stop while the scene is built or the network loads still releases the
    # output directory and removes a half-written recording.
    signal.signal(signal.SIGTERM, on_sigterm)
    code = _main(argv)
    recording = sys.modules.get("binpick.recording")
    if recording is not None and recording.ABANDONED:
        # A recording's writer is stuck on a full disk, and rerun's exit flush would wait on it forever.
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)
    return code


def _main(argv: list[str] | None) -> int:
    try:
        args = build_parser().parse_args(argv)
        return _run(args)
    except BinpickError as exc:
        print(f"binpick: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:  # before the episode's own handler is in place, e.g. during imports
        print("binpick: interrupted", file=sys.stderr)
        return 130
    except Terminated as exc:
        print(f"binpick: terminated{f' {exc}' if str(exc) else ''}", file=sys.stderr)
        return 143
    except Exception as exc:  # noqa: BLE001  (a bug: one line; the report of any episode is already saved)
        print(f"binpick: internal error: {type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''} "
              "(please report it; rerun with BINPICK_DEBUG=1 for the traceback)", file=sys.stderr)  # fmt: skip
        if os.environ.get("BINPICK_DEBUG"):
            raise
        return 1


def _run(args) -> int:
    commands = {
        "run": _episode,
        "dataset": _dataset,
        "train": _train,
        "evaluate": _evaluate,
        "sweep": _sweep,
        "report": _report,
        "serve": _serve,
        "bench": _bench,
        **cli_learn.COMMANDS,
    }
    return commands[args.command](args)


def _sweep(args) -> int:
    from binpick.sweep import SweepSpec, parse_seeds, parse_sets, parse_variants, run_sweep

    base, grid = parse_sets(args.set)
    variants = parse_variants(args.variant)
    spec = SweepSpec(
        objects=args.objects,
        config=str(args.config) if args.config else None,
        base=base,
        grid=grid,
        seeds=parse_seeds(args.seeds),
        variants=variants,
        protocol=args.protocol,
        record=not args.no_record,
    )
    counts, stopped = _episodes(args.out, lambda progress: run_sweep(spec, args.out, args.workers, args.ray, progress))
    if stopped:
        return stopped
    print(
        f"{counts['ok']} episodes ran, {counts['skipped']} were already done, {counts['error']} errored; "
        f"table: {args.out / 'episodes.jsonl'}; next: binpick report {args.out}"
    )
    return 1 if counts["error"] else 0


def _episodes(out: Path, run) -> tuple[object, int | None]:
    """run(progress) under a progress bar. Ctrl-C or SIGTERM stop the workers and keep every finished row:
    then (None, exit status)."""
    from binpick.display import TaskProgress

    bar = TaskProgress("episodes")
    signal.signal(signal.SIGTERM, on_sigterm)
    try:
        return run(lambda d, t, c: bar(d, t, _note(c))), None
    except (KeyboardInterrupt, Terminated) as exc:
        bar.close()
        what = "terminated" if isinstance(exc, Terminated) else "interrupted"
        print(f"{what}; finished episodes are in {out / 'episodes.jsonl'}; rerun to resume", file=sys.stderr)
        return None, 143 if isinstance(exc, Terminated) else 130
    finally:
        bar.close()


def _note(counts: dict) -> str:
    return f"{counts['error']} errored" if counts["error"] else ""


def _serve(args) -> int:
    from binpick.config import parse_options
    from binpick.remote import RemoteError
    from binpick.serving import serve_proposer

    options = parse_options(args.option)
    try:
        serve_proposer(
            args.proposer, args.port, args.host, options,
            ready=lambda url: print(f"serving {args.proposer} on {url}; Ctrl-C to stop", flush=True),
        )  # fmt: skip
    except RemoteError as exc:
        raise BinpickError(str(exc)) from None
    except KeyboardInterrupt:
        print("stopped", file=sys.stderr)
        return 130
    return 0


def _report(args) -> int:
    if args.compare:
        from binpick.bench import compare_table, load_bench, write_compare

        a, b = (load_bench(p) for p in args.compare)
        out = args.out or Path(a["path"]).parent / "compare"
        paths = write_compare(a, b, out)
        head, rows = compare_table(a, b)
        _print_table(head, rows)
        print(f"wrote {paths['markdown']} and {paths['html']}")
        return 0
    if args.dir is None:
        raise BinpickError("give a sweep or bench directory, or --compare A B")
    from binpick.report import write

    paths = write(args.dir)
    print(f"wrote {paths['markdown']} and {paths['html']}")
    return 0


def _print_table(head, rows) -> None:
    from rich.console import Console
    from rich.table import Table

    table = Table(*head)
    for r in rows:
        table.add_row(*r)
    Console().print(table)


def _bench(args) -> int:
    from binpick.bench import SCENARIOS, run_bench
    from binpick.report import write

    def run(progress):
        return run_bench(args.out, args.proposer, args.policy_url, args.quick, args.workers, args.record, progress)

    bench, stopped = _episodes(args.out, run)
    if stopped:
        return stopped
    paths = write(args.out)
    head = ["scenario", "episodes", "success per attempt", "clearance", "MPPH"]
    rows = []
    for s in SCENARIOS:
        r = bench["scenarios"][s.name]
        rows.append([s.name, str(r["episodes"]), _ci(r["success"], 3), _ci(r["clearance"], 3), _ci(r["mpph"], 0)])
    _print_table(head, rows)
    print(f"wrote {args.out / 'bench.json'} and {paths['html']}")
    return 1 if bench["counts"]["error"] else 0


def _ci(stat: dict, digits: int) -> str:
    from binpick.bench import format_interval

    return format_interval(stat, digits)


def _train(args) -> int:
    from binpick.dataset import load_scenes
    from binpick.display import TaskProgress
    from binpick.perception.graspvdn.train import export_fp16, load_train_config, train

    fields = {"model.modality": args.modality, "epochs": args.epochs}
    cfg = load_train_config(args.config, args.set, fields)
    train_files, val_files = [f for d in args.data for f in load_scenes(d)], load_scenes(args.val)
    bar = TaskProgress("training")
    try:
        train(
            train_files,
            val_files,
            args.out,
            cfg,
            progress=bar,
            log=bar.progress.console.print,
            init=args.init,
        )
    except KeyboardInterrupt:
        bar.close()  # before the message, so the live bar does not overwrite it
        print(f"interrupted; {args.out / 'last.pt'} holds the last finished epoch; rerun to resume", file=sys.stderr)
        return 130
    finally:
        bar.close()
    if args.export:
        from binpick.perception.graspvdn.proposer import load_model
        from binpick.perception.graspvdn.train import SceneImages, calibrate_threshold

        src = args.out / f"{args.export_from}.pt"
        threshold, acc = calibrate_threshold(load_model(src), SceneImages(val_files, cfg.model.modality), cfg)
        size = export_fp16(src, args.export, threshold)
        print(f"exported {args.export} ({size / 1e6:.1f} MB), peak threshold {threshold} (val A {acc:.3f})")
    return 0


def _evaluate(args) -> int:
    import json

    from binpick.dataset import load_scenes
    from binpick.perception.graspvdn.train import evaluate_checkpoint

    result = evaluate_checkpoint(args.checkpoint, args.modality, load_scenes(args.data), args.peak_threshold)
    print(
        f"{result['images']} images from {result['scenes']} scenes: accuracy A = {result['accuracy']:.3f} "
        f"(E < {result['threshold']}), mean E = {result['mean_error']:.3f}, detection recall = {result['recall']:.3f} "
        f"of {result['labelled_objects']} labelled objects at peak threshold {result['peak_threshold']}, "
        f"{result['ms_per_image']:.0f} ms per image"
    )
    if result["by_class"]:
        _print_table(
            ["objects seen", "count", "found (a peak on it)"],
            [[k, str(v["objects"]), f"{v['recall']:.3f}"] for k, v in result["by_class"].items()],
        )
    if args.json:
        args.json.write_text(json.dumps(result, indent=2))
    return 0


def _dataset(args) -> int:
    from binpick.config import load_config
    from binpick.dataset import DatasetSpec, build_dataset
    from binpick.display import TaskProgress

    cfg = load_config(args.config, args.set)
    spec = DatasetSpec(*cli_learn.pile_fields(args))
    bar = TaskProgress("scenes")
    try:
        summary = build_dataset(cfg, spec, args.out, args.scenes, args.workers, progress=bar)
    finally:
        bar.close()
    print(
        f"{summary['scenes']} scenes, {summary['images']} images, {summary['labels']} labels, "
        f"{summary['size_mb']} MB in {args.out}"
    )
    return 0


def _episode(args) -> int:
    from binpick.config import load_config
    from binpick.runner import default_out_dir, run_episode

    fields = {
        "scene.objects": args.objects,
        "seed": args.seed,
        "perception.proposer": args.proposer,
        "scene.object_set": args.object_set,
        "perception.modality": args.modality,
        "perception.checkpoint": str(args.checkpoint) if args.checkpoint else None,
        "perception.reperceive.enabled": args.reperceive,
        "perception.reperceive.height_m": args.look_height,
        "perception.reperceive.looks": args.looks,
    }
    if args.policy_url:
        if args.proposer:
            raise BinpickError("give --proposer or --policy-url, not both: the server names its own proposer")
        fields.update({"perception.proposer": "remote", "perception.url": args.policy_url})
    cfg = load_config(args.config, args.set, fields)
    show = None
    if not args.quiet:
        from binpick.display import LiveProgress

        show = LiveProgress()
    report = run_episode(cfg, args.out or default_out_dir(), record=not args.no_record, gui=args.gui, show=show)
    if not args.quiet:
        from rich.console import Console

        from binpick.display import summary_table

        console = Console()
        console.print(summary_table(report))
        console.print(f"report: {report['report_path']}")
        if report["recording"]:
            console.print(f"recording: rerun {shlex.quote(report['recording'])}")
    return {"interrupted": 130, "terminated": 143}.get(report["stop_reason"], 0)


if __name__ == "__main__":
    sys.exit(main())
