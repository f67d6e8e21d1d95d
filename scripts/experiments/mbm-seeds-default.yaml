# mbm-seeds.yaml's samplers and data at OMPL's default range (0.2 x the joint box diagonal, ~2.65 for the
# Fetch), the issue-22 "both ranges" run: the paper's plain RRT-Connect and BiEST, and RRT-Connect with
# dynamic domain (what `firewarp plan` runs without --range). Small-Shelf first (V-A), then Tall-Shelf
# (the transfer set where the paper found FLAME helps), Thin-Shelf and Table-Under-Pick (as mbm-seeds); 10 s limit as mbm-seeds. Plain RRT-Connect at
# this range times out often, so this run takes hours on 2 cores (docs/results/README.md).
name: mbm-seeds-default
description: >-
  The paper's V-A/V-B claims on the shared MBM bookshelf_small, bookshelf_tall, bookshelf_thin and table_under_pick sets at OMPL's default range, 3 seeds:
  uniform, faithful FLAME, STATIC, FIRE (GMM and CONNECT), MPNet-SMP; plain and dynamic-domain RRT-Connect, BiEST.
paper_time_limit: 180
time_limit: 10.0          # s per run, retrieval included (as mbm.yaml)
memory_limit: 8192
seeds: 3                  # runs per (problem, planner, sampler): the intervals rest on them
seed: 1
backend: primitives
baseline: uniform
plot: {x: planner}
planners:
  - {name: rrtc-default, planner: rrtc}                       # range: none given = OMPL's rule
  - {name: rrtc-dd-default, planner: rrtc, dynamic_domain: true}
  - {name: biest-default, planner: biest}                     # (CONNECT is rrtc's alone)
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
  - {name: tall-mbm, path: "${SHARED}/mbm/problems/bookshelf_tall"}
  - {name: thin-mbm, path: "${SHARED}/mbm/problems/bookshelf_thin"}
  - {name: table-mbm, path: "${SHARED}/mbm/problems/table_under_pick"}
quick:
  time_limit: 1.0
  seeds: 1
  planners: [rrtc-dd-default]
  sets:
    - {name: small-mbm, path: "${SHARED}/mbm/problems/bookshelf_small", ids: "10,12"}
  experience:
    path: "${SHARED}/mbm/problems/bookshelf_small"
    ids: "1-6"
    epochs: 3
