# The paper's Sec. V-A / V-B claims on the shared MBM sets (Small; Thin, Tall, Table) with three seeds, the faithful FLAME
# (`mine --flame`: every occupied local grid the robot's body touches, 1,000 problems), MPNet-SMP, and
# the FIRE of the FIRE-pays issue (the README pipeline's database of 1,000 Small-Shelf problems and its
# encoder), beside the planner a user runs: rrtc-tuned is the paper's plain RRT-Connect (tuned range),
# rrtc-dd the `firewarp plan` default (tuned range, dynamic domain). CONNECT samplers are firewarp's
# (`plan --experience connect`: the goal tree's mixture over the 200 critical samples nearest the goal;
# FIRE's query primitives of the goal alone). The README's commands make the files (docs/results/README.md).
name: mbm-seeds
description: >-
  Paper Sec. V-A/V-B claims on the shared MBM bookshelf_small, bookshelf_thin, bookshelf_tall and table_under_pick sets, 3 seeds: uniform,
  faithful FLAME, STATIC, FIRE (GMM and CONNECT), MPNet-SMP; plain and dynamic-domain RRT-Connect.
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
  - {name: biest-tuned, planner: biest, range: tuned}   # the paper's second planner (CONNECT is rrtc's alone)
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
  - {name: small-mbm, path: "${SHARED}/mbm/problems/bookshelf_small"}
  - {name: thin-mbm, path: "${SHARED}/mbm/problems/bookshelf_thin"}
  - {name: tall-mbm, path: "${SHARED}/mbm/problems/bookshelf_tall"}
  - {name: table-mbm, path: "${SHARED}/mbm/problems/table_under_pick"}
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
