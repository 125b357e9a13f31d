"""The commands that make learning data and train on it: trials and train-quality (cli.py stays thin)."""

from __future__ import annotations

import json
import os
from pathlib import Path

from binpick.errors import BinpickError


def add_pile_options(parser, positive_int, seed) -> None:
    """The piles that `dataset` and `trials` drop: which objects, how many, which seed stream; and how to run."""
    parser.add_argument(
        "--object-set", default="random_train", help="objects to use (default random_train; random_test for val)"
    )
    parser.add_argument("--min-objects", type=positive_int, default=4, help="smallest pile (default 4)")
    parser.add_argument("--max-objects", type=positive_int, default=30, help="largest pile (default 30)")
    parser.add_argument("--seed-offset", type=seed, default=0, help="seed stream; use a different one per split")
    parser.add_argument("--workers", type=positive_int, default=os.cpu_count() or 1, help="worker processes")
    parser.add_argument("--config", type=Path, help="cell YAML config (camera, hand, totes, scene physics)")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override one config key")


def pile_fields(args) -> tuple:
    """(object set, min objects, max objects, seed offset) from add_pile_options' flags, checked."""
    if args.min_objects > args.max_objects:
        raise BinpickError("--min-objects must not exceed --max-objects")
    return args.object_set, args.min_objects, args.max_objects, args.seed_offset


def add_parsers(sub, positive_int, seed, out_dir) -> None:
    tr = sub.add_parser(
        "trials",
        help="grasp trials in piles, judged by the simulator (data for the grasp-quality network)",
        description="Drop piles as binpick dataset does; on each view, try grasps drawn from GraspVDN's, the analytic "
        "baseline's and the ground-truth labeller's candidates with the cell's own hand (descend, close, lift, "
        "shake) and keep the image, the grasp and the outcome with its cause. One .npz per scene under --out; "
        "rerunning the same command resumes.",
        epilog="Example: binpick trials --trials 3000 --out data/trials --workers 2",
    )
    tr.add_argument("--trials", type=positive_int, required=True, help="about this many trials in all")
    tr.add_argument("--out", type=out_dir, required=True, help="output directory")
    add_pile_options(tr, positive_int, seed)
    tr.add_argument("--per-source", type=positive_int, default=3, help="trials per proposer per view (default 3)")
    tr.add_argument(
        "--top-k", type=positive_int, default=10, help="draw from each proposer's best K (default 10; more: harder)"
    )
    tr.add_argument("--ray", metavar="local|auto|ADDRESS", help="run on Ray instead: local, or join a cluster")
    tr.add_argument("--json", type=Path, help="also write the summary to this JSON file")
    tq = sub.add_parser(
        "train-quality",
        help="train the grasp-quality network on grasp trials (for perception.rerank=quality)",
        description="Crop every trial's depth image around its grasp, train the small network on the outcomes "
        "(the last 15%% of the trial scenes validate, the best epoch by AUC is kept), report accuracy and AUC on "
        "held-out trials and write fp16 weights.",
        epilog="Example: binpick train-quality --trials data/trials --test data/trials_test "
        "--out binpick/perception/weights/quality.pt",
    )
    tq.add_argument("--trials", type=Path, required=True, help="training trials (binpick trials --out)")
    tq.add_argument("--test", type=Path, help="held-out trials (other objects) to report accuracy and AUC on")
    tq.add_argument("--out", type=Path, required=True, help="where to write the fp16 weights")
    tq.add_argument("--epochs", type=positive_int, default=30, help="epochs (default 30)")
    tq.add_argument("--seed", type=seed, default=0, help="initialisation and shuffling seed")
    tq.add_argument("--json", type=Path, help="also write the curve and figures to this JSON file")


def trials(args) -> int:
    from binpick.config import load_config
    from binpick.display import TaskProgress
    from binpick.trials import TrialSpec, build_trials

    cfg = load_config(args.config, args.set)
    spec = TrialSpec(*pile_fields(args), args.per_source, args.top_k)
    bar = TaskProgress("trial scenes")
    try:
        summary = build_trials(cfg, spec, args.out, args.trials, args.workers, progress=bar, ray=args.ray)
    except KeyboardInterrupt:
        bar.close()
        print(f"interrupted; the finished scenes are in {args.out}; rerun the same command to go on")
        return 130
    finally:
        bar.close()
    rate = f", {summary['trials_per_s']} trials/s" if summary.get("trials_per_s") else ""
    per = ", ".join(f"{s} {v['success']} of {v['trials']}" for s, v in summary["by_source"].items() if v["trials"])
    print(f"{summary['trials']} trials in {args.out}{rate}; success {summary['success']} ({per})")
    if args.json:
        args.json.write_text(json.dumps(summary, indent=2))
    return 0


def train_quality(args) -> int:
    from binpick.perception.quality_train import export, fit, predict, scores, split_scenes, trial_crops
    from binpick.trials import load_trials

    train, val = split_scenes(trial_crops(load_trials(args.trials)))
    if not len(val["y"]) or not len(train["y"]):
        raise BinpickError(f"too few trial scenes in {args.trials} to hold some out for validation")
    print(f"{len(train['y'])} training trials (success {train['y'].mean():.3f}), {len(val['y'])} validation")
    net, curve = fit(train, val, epochs=args.epochs, seed=args.seed)
    result = {"curve": curve, "val": scores(val["y"], predict(net, val))}
    if args.test:
        test = trial_crops(load_trials(args.test))
        p = predict(net, test)
        result["test"] = scores(test["y"], p)
        print(f"held-out trials: {result['test']}")
    meta = {"val_auc": result["val"]["auc"], "val_accuracy": result["val"]["accuracy"], "threshold": 0.5}
    size = export(net, args.out, meta)
    print(f"wrote {args.out} ({size / 1e3:.0f} kB); validation {result['val']}")
    if args.json:
        args.json.write_text(json.dumps(result, indent=2))
    return 0


COMMANDS = {"trials": trials, "train-quality": train_quality}
