"""Do the ground-truth labels agree with physics? Execute labelled grasps in full cell episodes.

    python -m benchmarks.label_agreement --objects 30 --seeds 0 1 2

Prints how many executed labelled grasps delivered their object to the destination tote.
"""

import argparse

from binpick.config import load_config
from binpick.learn.scenes import verify_labels


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--objects", type=int, default=30)
    ap.add_argument("--object-set", default="random")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    args = ap.parse_args()
    cfg = load_config(overrides=[f"scene.objects={args.objects}", f"scene.object_set={args.object_set}"])
    r = verify_labels(cfg, args.seeds)
    print(
        f"{args.objects} objects ({args.object_set}), seeds {r['seeds']}: {r['succeeded']}/{r['executed']} "
        f"labelled grasps succeeded when executed, agreement {r['agreement']:.2f}"
    )


if __name__ == "__main__":
    main()
