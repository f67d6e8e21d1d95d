# Paper Sec. V-A (Fig. 4): generalizing in similar problems.
# Trained on generated Small-Shelf problems: 500 in FIRE's database, the first 200 of them mined for
# pairs and used to train the encoder; FLAME's database holds 1,000 Small-Shelf problems; STATIC
# uses FIRE's 500; MPNet-SMP is trained on the paths of 1,000 (data/small_train + data/small_extra;
# the paper: 5,000). Tested on 100 generated Small-Shelf problems (generator seed 2, disjoint from the
# training seed 1) and on the shared MBM bookshelf_small set. How to build data/: README.md here.
name: small
description: >-
  Paper Sec. V-A: train on Small-Shelf, test on Small-Shelf (100 generated + the shared MBM set).
paper_time_limit: 180
time_limit: 20.0          # s per run, retrieval included; why 20 s: README.md here
memory_limit: 8192        # MB per run
seeds: 1                  # runs per (problem, planner, sampler)
seed: 1
backend: primitives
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
sets:
  - {name: small-gen, path: data/small_test}
  - {name: small-mbm, path: "${SHARED}/mbm/problems/bookshelf_small"}
quick:                    # the test suite's variant (tests/test_bench.py)
  time_limit: 1.0
  seeds: 1
  planners: [rrtc-tuned, biest-tuned]
  sets:
    - {name: small-mbm, path: "${SHARED}/mbm/problems/bookshelf_small", ids: "10,12"}
  experience:             # used only when the files above are missing
    path: "${SHARED}/mbm/problems/bookshelf_small"
    ids: "1-6"
    epochs: 3
