# GraspVDN's learning round of issue 38, run stage by stage with benchmarks/round.py (see records/rounds/r38/card.md).
# Sized so that each stage takes about an hour or less on 2 CPU cores. Seed offsets give each split its own scenes,
# apart from every earlier dataset (offsets 0-2) and from the cell's episode seeds.
name: r38
out: records/rounds/r38          # committed: manifests, the trial table, the coverage check, weights, the card
work: data/rounds/r38         # not committed: scene files and checkpoints, regenerated from their seeds
workers: 2
train: {scenes: 300, object_set: random_train, seed_offset: 380}
val: {scenes: 24, object_set: random_test, seed_offset: 381}
test: {scenes: 24, object_set: random_test, seed_offset: 382}
trials: {scenes: 40, object_set: random_train, seed_offset: 383}
training:
  config: configs/train_cpu.yaml
  epochs: 8
  init: shipped               # warm start from the package's rgbd weights
  set: ["lr=0.0005", "lr_steps=[0.7,0.9]"]
evaluation:
  seeds: [300, 301, 302, 303, 304]
  objects: 30
  object_sets: [random, random_test]
  pile5_seeds: [300, 301, 302, 303, 304, 305, 306, 307, 308, 309, 310, 311, 312, 313, 314, 315, 316, 317, 318, 319]
  diagnostics:
    reflex_off: ["robot.reflex.enabled=false"]   # the cell before issue 37's reflex: what the weights do alone
coverage_bar: 0.95
