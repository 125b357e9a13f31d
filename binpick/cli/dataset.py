"""binpick dataset: GraspVDN training scenes with ground-truth grasp labels."""

from __future__ import annotations

from binpick.cli.common import add_pile_options, out_dir, pile_fields, positive_int, under_progress


def add(sub) -> None:
    ds = sub.add_parser(
        "dataset",
        help="generate GraspVDN training scenes with ground-truth grasp labels from the simulator",
        description="Drop piles into the source tote, label grasps from the objects' true geometry and render "
        "wrist-camera views. One .npz per scene under --out; rerunning the same command resumes.",
    )
    ds.add_argument("--scenes", type=positive_int, required=True, help="number of scenes (piles)")
    ds.add_argument("--out", type=out_dir, required=True, help="output directory")
    add_pile_options(ds)
    ds.set_defaults(handler=dataset)


def dataset(args) -> int:
    from binpick.config import load_config
    from binpick.learn.scenes import DatasetSpec, build_dataset

    cfg = load_config(args.config, args.set)
    spec = DatasetSpec(*pile_fields(args))
    summary, stopped = under_progress(
        "scenes",
        lambda bar: build_dataset(cfg, spec, args.out, args.scenes, args.workers, progress=bar),
        f"the finished scenes are in {args.out}; rerun the same command to go on",
    )
    if stopped:
        return stopped
    print(
        f"{summary['scenes']} scenes, {summary['images']} images, {summary['labels']} labels, "
        f"{summary['size_mb']} MB in {args.out}"
    )
    return 0
