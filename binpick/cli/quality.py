"""binpick train-quality: the grasp-quality network, trained on grasp trials."""

from __future__ import annotations

import json
from pathlib import Path

from binpick.cli.common import positive_int, seed
from binpick.core.errors import BinpickError


def add(sub) -> None:
    tq = sub.add_parser(
        "train-quality",
        help="train the grasp-quality network on grasp trials (for perception.rerank=quality)",
        description="Crop every trial's depth image around its grasp, train the small network on the outcomes "
        "(the last 15% of the trial scenes validate, the best epoch by AUC is kept), report accuracy and AUC on "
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
    tq.set_defaults(handler=train_quality)


def train_quality(args) -> int:
    from binpick.learn.quality_train import export, fit, predict, scores, split_scenes, trial_crops
    from binpick.learn.trials import load_trials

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
