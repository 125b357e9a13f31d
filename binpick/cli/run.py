"""binpick run: clear one pile and report success, clearance and MPPH."""

from __future__ import annotations

import argparse
import shlex
from pathlib import Path

from binpick.cli.common import add_config_options, out_dir, positive_float, positive_int, seed
from binpick.core.errors import BinpickError
from binpick.perception.proposers import MODALITIES


def add(sub) -> None:
    run = sub.add_parser(
        "run",
        help="clear a cluttered source tote once and report success rate and MPPH",
        description="Clear a cluttered source tote into the destination tote with a simulated Panda, then print "
        "success rate, MPPH and where the cycle time went. Writes <out>/report.json and <out>/run.rrd.",
        epilog="Config keys can be set with --set, e.g. --set motion.speed_frac=0.5 --set scene.friction=0.6. "
        "Open a recording with: rerun <out>/run.rrd",
    )
    run.add_argument("--objects", type=positive_int, help="objects in the pile (default 30)")
    run.add_argument("--seed", type=seed, help="random seed for the scene and planning (default 0)")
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
    run.add_argument("--modality", choices=MODALITIES, help="GraspVDN input (default rgbd, or the checkpoint's)")
    run.add_argument("--checkpoint", type=Path, help="GraspVDN weights to use instead of the shipped ones")
    run.add_argument("--object-set", help="random, random_train, random_test, procedural, or a directory of meshes")
    run.add_argument(
        "--reperceive",
        action=argparse.BooleanOptionalAction,
        help="look again from the wrist camera on the way down and refine the grasp (default off)",
    )
    run.add_argument(
        "--look-height",
        type=positive_float,
        metavar="M",
        help="camera height above the grasp at the first extra look (default 0.35)",
    )
    run.add_argument("--looks", type=positive_int, help="extra looks per approach (default 1)")
    run.add_argument(
        "--ideal-sensing",
        action="store_true",
        help="exact depth and a perfectly calibrated camera, instead of the RealSense D435 model (docs/fidelity.md)",
    )
    add_config_options(run)
    run.add_argument("--out", type=out_dir, help="output directory (default logs/<timestamp>/)")
    run.add_argument("--no-record", action="store_true", help="do not write the rerun recording")
    run.add_argument("--gui", action="store_true", help="watch in the pybullet GUI (needs a display)")
    run.add_argument("--quiet", action="store_true", help="no progress line, no table; report.json only")
    run.set_defaults(handler=episode)


def episode(args) -> int:
    from binpick.config import load_config
    from binpick.experiments.runner import default_out_dir, run_episode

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
        "camera.sensor.model": "ideal" if args.ideal_sensing else None,
    }
    if args.policy_url:
        if args.proposer:
            raise BinpickError("give --proposer or --policy-url, not both: the server names its own proposer")
        fields.update({"perception.proposer": "remote", "perception.url": args.policy_url})
    cfg = load_config(args.config, args.set, fields)
    if args.out is not None and (args.out / "report.json").exists():
        raise BinpickError(
            f"--out {args.out} holds a finished run (its report.json); give a new directory, or delete that one "
            "first: a run never replaces results it did not write"
        )
    show = None
    if not args.quiet:
        from binpick.observe.display import LiveProgress

        show = LiveProgress()
    report = run_episode(cfg, args.out or default_out_dir(), record=not args.no_record, gui=args.gui, show=show)
    if not args.quiet:
        from rich.console import Console

        from binpick.observe.display import summary_table

        console = Console()
        console.print(summary_table(report))
        console.print(f"report: {report['report_path']}")
        if report["recording"]:
            console.print(f"recording: rerun {shlex.quote(report['recording'])}")
    return {"interrupted": 130, "terminated": 143}.get(report["stop_reason"], 0)
