"""The training curve, written beside the checkpoints after every epoch: history.json and curve.png."""

from __future__ import annotations

import json
from pathlib import Path


def write(out: Path, history: list[dict]) -> None:
    (out / "history.json").write_text(json.dumps(history, indent=1) + "\n")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    epochs = [row["epoch"] + 1 for row in history]
    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 3.4))
    # Eq. 9 weighs the scalarmap by epoch / zeta: the training loss grows as that term comes in, while the
    # validation loss is taken at the final weighting throughout, so only it compares across epochs.
    a.plot(epochs, [row["train_loss"] for row in history], "o-", label="train (scalar term weighted epoch/zeta)")
    a.plot(epochs, [row["loss"] for row in history], "o-", label="validation (final weighting)")
    a.set_yscale("log")
    a.set_title("loss (Eq. 9)")
    a.set_xlabel("epoch")
    a.legend(fontsize=8)
    b.plot(epochs, [row["accuracy"] for row in history], "o-", label="A (Eq. 18), peaks above 0.3")
    b.plot(epochs, [row["mean_error"] for row in history], "o-", label="mean E (Eq. 17)")
    b.plot(epochs, [row.get("recall", float("nan")) for row in history], "o-", label="detection recall")
    b.set_ylim(0, 1)
    b.set_title("validation")
    b.set_xlabel("epoch")
    b.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "curve.png", dpi=110)
    plt.close(fig)
