"""binpick train: GraspVDN on scenes from binpick dataset (and outcomes from binpick trials)."""

from __future__ import annotations

from pathlib import Path

from binpick.cli.common import out_dir, positive_int, under_progress
from binpick.perception.proposers import MODALITIES


def add(sub) -> None:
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
    tr.add_argument("--out", type=out_dir, required=True, help="checkpoint directory")
    tr.add_argument("--config", type=Path, help="training YAML: a file, or a packaged one by name (default train_cpu)")
    tr.add_argument("--modality", choices=MODALITIES, help="input modality (overrides the config)")
    tr.add_argument("--epochs", type=positive_int, help="epochs (overrides the config)")
    tr.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override one config key")
    tr.add_argument("--init", type=Path, help="warm-start from another checkpoint (e.g. rgbd weights for rgb)")
    tr.add_argument("--export", type=Path, help="also write fp16 weights to this path, with a calibrated threshold")
    tr.add_argument("--export-from", choices=("best", "last"), default="best", help="checkpoint that --export writes")
    tr.set_defaults(handler=train)


def train(args) -> int:
    from binpick.learn.graspvdn_train import export_fp16, load_train_config
    from binpick.learn.graspvdn_train import train as fit
    from binpick.learn.scenes import load_scenes

    fields = {"model.modality": args.modality, "epochs": args.epochs}
    cfg = load_train_config(args.config, args.set, fields)
    train_files, val_files = [f for d in args.data for f in load_scenes(d)], load_scenes(args.val)

    def work(bar):
        fit(train_files, val_files, args.out, cfg, progress=bar, log=bar.progress.console.print, init=args.init)

    kept = f"{args.out / 'last.pt'} holds the last finished epoch; rerun to resume"
    _, stopped = under_progress("training", work, kept)
    if stopped:
        return stopped
    if args.export:
        from binpick.learn.graspvdn_train import SceneImages, calibrate_threshold
        from binpick.perception.graspvdn.proposer import load_model

        src = args.out / f"{args.export_from}.pt"
        threshold, acc = calibrate_threshold(load_model(src), SceneImages(val_files, cfg.model.modality), cfg)
        size = export_fp16(src, args.export, threshold)
        print(f"exported {args.export} ({size / 1e6:.1f} MB), peak threshold {threshold} (val A {acc:.3f})")
    return 0
