# Paper Sec. V-A (Fig. 4) in sensed workspaces, as the paper plans: small.yaml's planners, samplers
# and test sets, each problem planned and validated against its depth cameras' point cloud with the
# voxel collision backend. A problem's cloud is its scene_sensedNNNN.npy (firewarp generate
# --sensed), else it is rendered from the geometric scene by the Small-Shelf cameras
# (assets/scenes/bookshelf_small/sensors.yaml) before the runs; see README.md here.
# The experience files are small.yaml's (mined on the geometric training scenes).
name: small-sensed
description: >-
  Paper Sec. V-A in sensed workspaces: train on Small-Shelf, test on Small-Shelf (100 generated + the
  shared MBM set), planning against the depth cameras' clouds (voxel backend).
paper_time_limit: 180
time_limit: 20.0          # s per run, retrieval included; why 20 s: README.md here
memory_limit: 8192        # MB per run
seeds: 1                  # runs per (problem, planner, sampler)
seed: 1
backend: primitives       # sets without sensed: true and the quick experience; sensed sets use voxels
baseline: uniform
plot: {x: planner}
planners:                 # range: null = OMPL's default rule (0.2 x joint-box diagonal), tuned = assets/planners/tuned_ranges.yaml
  - {name: rrtc-default, planner: rrtc, range: null}
  - {name: rrtc-tuned, planner: rrtc, range: tuned}
  - {name: biest-default, planner: biest, range: null}
  - {name: biest-tuned, planner: biest, range: tuned}
samplers:
  - {name: uniform, kind: uniform}
  - {name: flame, kind: flame, db: data/flame_small1000.npz}
  - {name: static, kind: static, db: data/fire_small500.npz}
  - {name: fire, kind: fire, db: data/fire_small500.npz, model: data/fire_small200.pt}
  - {name: mpnet, kind: mpnet, model: data/mpnet_small.pt}   # MPNet-SMP, trained on Small-Shelf paths
sets:                     # dataset: whose cameras render a missing cloud (default: the folder's name)
  - {name: small-gen, path: data/small_test, sensed: true, dataset: bookshelf_small}
  - {name: small-mbm, path: "${SHARED}/mbm/problems/bookshelf_small", sensed: true}
quick:                    # the test suite's variant (tests/test_bench.py)
  time_limit: 1.0
  seeds: 1
  planners: [rrtc-tuned, biest-tuned]
  sets:
    - {name: small-mbm, path: "${SHARED}/mbm/problems/bookshelf_small", ids: "10,12", sensed: true}
  experience:             # used only when the files above are missing (built on geometric scenes)
    path: "${SHARED}/mbm/problems/bookshelf_small"
    ids: "1-6"
    epochs: 3
