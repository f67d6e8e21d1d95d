# mbm-cage-seeds.yaml's Sec. V-C claim in sensed workspaces (the paper's setting): each Cage problem
# planned and validated against its depth cameras' point cloud with the voxel backend (small-sensed.yaml's
# rules); the same planners, samplers, databases and encoder (mined on geometric scenes).
name: mbm-cage-seeds-sensed
description: >-
  Paper Sec. V-C on the shared MBM cage set, 3 seeds: databases of 500 Cage and 0 or 1,000 Small-Shelf
  problems; STATIC, FIRE (GMM and CONNECT), MPNet-SMP; plain and dynamic-domain RRT-Connect; sensed workspaces.
paper_time_limit: 60
time_limit: 6.0
memory_limit: 8192
seeds: 3
seed: 1
backend: primitives       # the quick experience; the sensed sets use voxels
baseline: uniform
plot: {x: group, xlabel: "experiences in the database: Cage / Small-Shelf problems"}
planners:
  - {name: rrtc-tuned, planner: rrtc, range: tuned}
  - {name: rrtc-dd, planner: rrtc, range: tuned, dynamic_domain: true}
# (CONNECT samplers pin sigma2: 0.2, the value these results were recorded with; CONNECT's default is now 0.4.)
samplers:
  - {name: uniform, kind: uniform, group: uniform}
  - {name: static-500/0, kind: static, method: static, group: 500/0, db: data/cage500_small0.npz}
  - {name: fire-500/0, kind: fire, method: fire, group: 500/0, db: data/cage500_small0.npz, model: data/fire_small1000.pt}
  - {name: fire-connect-500/0, kind: fire, method: "fire, connect", group: 500/0, db: data/cage500_small0.npz,
     model: data/fire_small1000.pt, experience: connect, sigma2: 0.2}
  - {name: static-500/1000, kind: static, method: static, group: 500/1000, db: data/cage500_small1000.npz}
  - {name: fire-500/1000, kind: fire, method: fire, group: 500/1000, db: data/cage500_small1000.npz,
     model: data/fire_small1000.pt}
  - {name: fire-connect-500/1000, kind: fire, method: "fire, connect", group: 500/1000,
     db: data/cage500_small1000.npz, model: data/fire_small1000.pt, experience: connect, sigma2: 0.2}
  - {name: mpnet, kind: mpnet, group: mpnet, model: data/mpnet_small1000.pt}   # MPNet-SMP: Small-Shelf paths only (the paper's)
sets:
  - {name: cage-mbm, path: "${SHARED}/mbm/problems/cage", sensed: true}
quick:
  time_limit: 1.0
  seeds: 1
  planners: [rrtc-dd]
  samplers: [uniform, static-500/0, fire-500/0]
  sets:
    - {name: cage-mbm, path: "${SHARED}/mbm/problems/cage", count: 2, sensed: true}
  experience:
    path: "${SHARED}/mbm/problems/cage"
    ids: "1-6"
    epochs: 3
