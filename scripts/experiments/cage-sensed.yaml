# Paper Sec. V-C (Fig. 6) in sensed workspaces, as the paper plans: cage.yaml's planners, samplers and
# test sets, each problem planned and validated against its depth cameras' point cloud with the
# voxel collision backend (small-sensed.yaml's rules: a problem's scene_sensedNNNN.npy, else rendered
# by the set's dataset's cameras). The experience files are cage.yaml's (mined on geometric scenes).
name: cage-sensed
description: >-
  Paper Sec. V-C: Cage test problems, rrtc-tuned, databases with 500 Cage and 0-4500 Small-Shelf experiences. In sensed workspaces (voxel backend).
paper_time_limit: 60
time_limit: 6.0           # the paper's 60 s scaled like the others' 180 s -> 20 s (README.md here)
memory_limit: 8192
seeds: 1
seed: 1
backend: primitives       # sets without sensed: true and the quick experience; sensed sets use voxels
baseline: uniform
plot: {x: group, xlabel: "experiences in the database: Cage / Small-Shelf problems"}  # boxes: static vs fire
planners:
  - {name: rrtc-tuned, planner: rrtc, range: tuned}
samplers:
  - {name: uniform, kind: uniform, group: uniform}
  - {name: static-500/0, kind: static, method: static, group: 500/0, db: data/cage500_small0.npz}
  - {name: fire-500/0, kind: fire, method: fire, group: 500/0, db: data/cage500_small0.npz, model: data/fire_small200.pt}
  - {name: static-500/500, kind: static, method: static, group: 500/500, db: data/cage500_small500.npz}
  - {name: fire-500/500, kind: fire, method: fire, group: 500/500, db: data/cage500_small500.npz, model: data/fire_small200.pt}
  - {name: static-500/1500, kind: static, method: static, group: 500/1500, db: data/cage500_small1500.npz}
  - {name: fire-500/1500, kind: fire, method: fire, group: 500/1500, db: data/cage500_small1500.npz, model: data/fire_small200.pt}
  - {name: static-500/4500, kind: static, method: static, group: 500/4500, db: data/cage500_small4500.npz}
  - {name: fire-500/4500, kind: fire, method: fire, group: 500/4500, db: data/cage500_small4500.npz, model: data/fire_small200.pt}
  - {name: mpnet, kind: mpnet, method: mpnet, group: mpnet, model: data/mpnet_small.pt}   # MPNet-SMP, Small-Shelf paths only
sets:
  - {name: cage-gen, path: data/cage_test, sensed: true, dataset: cage}
  - {name: cage-mbm, path: "${SHARED}/mbm/problems/cage", sensed: true}
quick:
  time_limit: 1.0
  seeds: 1
  samplers: [uniform, static-500/0, fire-500/0, static-500/4500, fire-500/4500, mpnet]
  sets:
    - {name: cage-mbm, path: "${SHARED}/mbm/problems/cage", count: 2, sensed: true}
  experience:
    path: "${SHARED}/mbm/problems/cage"
    ids: "1-6"
    epochs: 3
