# mbm-seeds.yaml on generated test sets (the paper's protocol: test problems drawn from the MBM generator,
# not the shared 50): problems 1-50 of the documented test sets (scripts/experiments/README.md, generator
# seed 2; the experience was generated with seed 1), Small-Shelf (V-A) and the transfer sets Thin, Tall and
# Table (V-B). The paper's plain RRT-Connect and the default dynamic-domain one, tuned range, 3 seeds.
name: gen-seeds
description: >-
  Paper Sec. V-A/V-B claims on generated Small-Shelf, Thin-Shelf, Tall-Shelf and Table test problems (1-50 each), 3 seeds:
  uniform, faithful FLAME, STATIC, FIRE (GMM and CONNECT), MPNet-SMP; plain and dynamic-domain RRT-Connect.
paper_time_limit: 180
time_limit: 10.0          # s per run, retrieval included (as mbm.yaml)
memory_limit: 8192
seeds: 3                  # runs per (problem, planner, sampler): the intervals rest on them
seed: 1
backend: primitives
baseline: uniform
plot: {x: planner}
planners:
  - {name: rrtc-tuned, planner: rrtc, range: tuned}
  - {name: rrtc-dd, planner: rrtc, range: tuned, dynamic_domain: true}
# (CONNECT samplers pin sigma2: 0.2, the value these results were recorded with; CONNECT's default is now 0.4.)
samplers:
  - {name: uniform, kind: uniform}
  - {name: flame, kind: flame, db: data/flame_small1000.npz}
  - {name: static, kind: static, db: data/fire_small1000.npz}
  - {name: fire, kind: fire, db: data/fire_small1000.npz, model: data/fire_small1000.pt}
  - {name: static-connect, kind: static, db: data/fire_small1000.npz, experience: connect, sigma2: 0.2, method: "static, connect"}
  - {name: fire-connect, kind: fire, db: data/fire_small1000.npz, model: data/fire_small1000.pt, experience: connect, sigma2: 0.2,
     method: "fire, connect"}
  - {name: mpnet, kind: mpnet, model: data/mpnet_small1000.pt}
sets:
  - {name: small-gen, path: data/small_test, ids: "1-50"}
  - {name: thin-gen, path: data/thin_test, ids: "1-50"}
  - {name: tall-gen, path: data/tall_test, ids: "1-50"}
  - {name: table-gen, path: data/table_test, ids: "1-50"}
quick:
  time_limit: 1.0
  seeds: 1
  planners: [rrtc-dd]
  sets:
    - {name: small-mbm, path: "${SHARED}/mbm/problems/bookshelf_small", ids: "10,12"}
  experience:
    path: "${SHARED}/mbm/problems/bookshelf_small"
    ids: "1-6"
    epochs: 3
