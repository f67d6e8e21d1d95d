# mbm-seeds.yaml's claims in sensed workspaces (the paper's setting) on its four sets: each problem
# planned and validated against its depth cameras' point cloud with the voxel backend (small-sensed.yaml's
# rules); the same planners, samplers and experience files (mined on geometric scenes).
name: mbm-seeds-sensed
description: >-
  Paper Sec. V-A/V-B claims in sensed workspaces on the shared MBM bookshelf_small, bookshelf_thin, bookshelf_tall and table_under_pick sets, 3 seeds: uniform,
  faithful FLAME, STATIC, FIRE (GMM and CONNECT), MPNet-SMP; plain and dynamic-domain RRT-Connect.
paper_time_limit: 180
time_limit: 10.0          # s per run, retrieval included (as mbm.yaml)
memory_limit: 8192
seeds: 3                  # runs per (problem, planner, sampler): the intervals rest on them
seed: 1
backend: primitives       # the quick experience; the sensed sets use voxels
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
  - {name: small-mbm, path: "${SHARED}/mbm/problems/bookshelf_small", sensed: true}
  - {name: thin-mbm, path: "${SHARED}/mbm/problems/bookshelf_thin", sensed: true}
  - {name: tall-mbm, path: "${SHARED}/mbm/problems/bookshelf_tall", sensed: true}
  - {name: table-mbm, path: "${SHARED}/mbm/problems/table_under_pick", sensed: true}
quick:
  time_limit: 1.0
  seeds: 1
  planners: [rrtc-dd]
  sets:
    - {name: small-mbm, path: "${SHARED}/mbm/problems/bookshelf_small", ids: "10,12", sensed: true}
  experience:
    path: "${SHARED}/mbm/problems/bookshelf_small"
    ids: "1-6"
    epochs: 3
