"""binpick evaluate: GraspVDN's accuracy A, mean error E and detection recall on held-out scenes."""

from __future__ import annotations

import json
from pathlib import Path

from binpick.cli.common import print_table
from binpick.perception.proposers import MODALITIES


def add(sub) -> None:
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
    ev.set_defaults(handler=evaluate)


def evaluate(args) -> int:
    from binpick.learn.graspvdn_train import evaluate_checkpoint
    from binpick.learn.scenes import load_scenes

    result = evaluate_checkpoint(args.checkpoint, args.modality, load_scenes(args.data), args.peak_threshold)
    print(
        f"{result['images']} images from {result['scenes']} scenes: accuracy A = {result['accuracy']:.3f} "
        f"(E < {result['threshold']}), mean E = {result['mean_error']:.3f}, detection recall = {result['recall']:.3f} "
        f"of {result['labelled_objects']} labelled objects at peak threshold {result['peak_threshold']}, "
        f"{result['ms_per_image']:.0f} ms per image"
    )
    if result["by_class"]:
        print_table(
            ["objects seen", "count", "found (a peak on it)"],
            [[k, str(v["objects"]), f"{v['recall']:.3f}"] for k, v in result["by_class"].items()],
        )
    if args.json:
        args.json.write_text(json.dumps(result, indent=2))
    return 0
