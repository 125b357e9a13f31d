"""The layout of one grasp trial (`binpick trials`), shared by the trials and the networks trained on them."""

TRIAL_COLUMNS = (
    "view", "source", "rank", "u", "v", "x", "y", "z", "ox", "oy", "oz", "ax", "ay", "az",
    "width_m", "score", "success", "cause", "body", "held", "seconds",
)  # fmt: skip
COL = {name: i for i, name in enumerate(TRIAL_COLUMNS)}
