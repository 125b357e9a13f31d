"""The layout of one grasp trial (`binpick trials`), shared by the trials and the networks trained on them."""

TRIAL_COLUMNS = (
    "view", "source", "rank", "u", "v", "x", "y", "z", "ox", "oy", "oz", "ax", "ay", "az",
    "width_m", "score", "success", "cause", "body", "held", "seconds",
    "pinned", "touching", "walled", "shape",  # the target's context (sim/grasp_truth.py Context), for judging
)  # fmt: skip
SHAPES = ("compact", "flat", "long")
COL = {name: i for i, name in enumerate(TRIAL_COLUMNS)}
