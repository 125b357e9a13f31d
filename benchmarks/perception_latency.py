"""Perception latency per image: GraspVDN (every shipped modality) beside the analytic proposer, on the
same wrist-camera frames of 30-object piles, in one run; and the grasp-quality re-ranking of the analytic
proposer's candidates, where its weights are shipped.

    .venv/bin/python -m benchmarks.perception_latency [--scenes 3] [--repeats 5] [--threads 2] [--device cpu] [--write]

Each proposer sees every frame `repeats` times after one warm-up call; the median time per call is
reported, with its ratio to the analytic baseline. `--device cuda` times the network alone on a GPU.
`--write` saves the medians of the default proposers (GraspVDN on its shipped modality, the analytic one) to
binpick/perception/latency.json, which sets their compute slots in clock=budget mode (issue 37: the slot is a
measurement, and the report says whose).
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import torch

from binpick.cell import perception_request
from binpick.cell.workcell import Workcell
from binpick.config import load_config
from binpick.perception import quality
from binpick.perception.analytic import propose_analytic
from binpick.perception.graspvdn.proposer import GraspVDNProposer, shipped_checkpoint
from binpick.perception.proposers import MODALITIES


def frames(n: int, objects: int):
    out = []
    for seed in range(n):
        wc = Workcell(load_config(overrides=[f"seed={seed}", f"scene.objects={objects}"]))
        wc.reset_arm(wc.q_observe)
        out.append(perception_request(wc, wc.render(rng=wc.camera_rng), wc.cfg.perception.max_grasps))  # as sensed
        wc.close()
    return out


def time_calls(fn, requests, repeats: int) -> float:
    fn(requests[0])
    times = []
    for _ in range(repeats):
        for req in requests:
            t0 = time.perf_counter()
            fn(req)
            times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", type=int, default=3)
    ap.add_argument("--objects", type=int, default=30)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--device", default="cpu", help="cpu, or cuda to time the network on a GPU")
    ap.add_argument("--write", action="store_true", help="save the medians as the proposers' compute slots")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    requests = frames(args.scenes, args.objects)
    rows = [("analytic", time_calls(propose_analytic, requests, args.repeats))]
    for modality in reversed(MODALITIES):
        if not shipped_checkpoint(modality).is_file():
            continue
        proposer = GraspVDNProposer(modality=modality)
        if args.device != "cpu":
            proposer.model.to(args.device)
            x = torch.zeros(
                1, proposer.model.stem[0].in_channels, *proposer.cfg.input_hw, device=args.device, dtype=torch.float64
            )

            def net(_, m=proposer.model, x=x):
                with torch.no_grad():
                    m(x)
                torch.cuda.synchronize()

            rows.append((f"graspvdn-{modality} network on {args.device}", time_calls(net, requests, args.repeats)))
            continue
        rows.append((f"graspvdn-{modality}", time_calls(proposer, requests, args.repeats)))
    if quality.WEIGHTS.is_file():  # the re-ranking alone, on the analytic proposer's candidates of each frame
        candidates = {id(r): propose_analytic(r) for r in requests}
        rows.append(("rerank: quality (crops and network)", time_calls(
            lambda r: quality.rerank(r.frame, candidates[id(r)], 0.0), requests, args.repeats)))  # fmt: skip
    base = rows[0][1]
    print(f"{len(requests)} frames of {args.objects}-object piles, {args.repeats} repeats, {args.threads} threads")
    print(f"{'proposer':38s} {'ms/image':>9s} {'vs analytic':>12s}")
    for name, t in rows:
        print(f"{name:38s} {t * 1e3:9.1f} {base / t:11.2f}x")
    if args.write and args.device == "cpu":
        write_slots(dict(rows), args, len(requests))


def write_slots(medians: dict[str, float], args, frames_n: int) -> None:
    import json
    import platform

    from binpick.experiments.provenance import commit, machine
    from binpick.perception.graspvdn.config import GraspVDNConfig
    from binpick.perception.slots import LATENCY

    at = commit(Path(__file__).resolve().parents[1])
    m = machine()
    source = (f"median of {frames_n * args.repeats} calls on {frames_n} frames of {args.objects}-object piles, "
              f"benchmarks/perception_latency.py --write at {at} on {m['cpu']} ({m['cores']} cores), "
              f"{args.threads} torch threads, torch {torch.__version__}")  # fmt: skip
    table = {
        "source": source,
        "python": platform.python_version(),
        "median_s": {
            "graspvdn": round(medians[f"graspvdn-{GraspVDNConfig().modality}"], 4),
            "analytic": round(medians["analytic"], 4),
        },  # fmt: skip
    }
    LATENCY.write_text(json.dumps(table, indent=1) + "\n")
    print(f"wrote {LATENCY}")


if __name__ == "__main__":
    main()
