# Paper Sec. V-B (Fig. 5) in sensed workspaces, as the paper plans: transfer.yaml's planners, samplers and
# test sets, each problem planned and validated against its depth cameras' point cloud with the
# voxel collision backend (small-sensed.yaml's rules: a problem's scene_sensedNNNN.npy, else rendered
# by the set's dataset's cameras). The experience files are transfer.yaml's (mined on geometric scenes).
name: transfer-sensed
description: >-
  Paper Sec. V-B: the Small-Shelf models (no retraining) on Tall-Shelf, Thin-Shelf and Table. In sensed workspaces (voxel backend).
paper_time_limit: 180
time_limit: 20.0
memory_limit: 8192
seeds: 1
seed: 1
backend: primitives       # sets without sensed: true and the quick experience; sensed sets use voxels
baseline: uniform
plot: {x: planner}
planners:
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
  - {name: tall-gen, path: data/tall_test, sensed: true, dataset: bookshelf_tall}
  - {name: tall-mbm, path: "${SHARED}/mbm/problems/bookshelf_tall", sensed: true}
  - {name: thin-gen, path: data/thin_test, sensed: true, dataset: bookshelf_thin}
  - {name: thin-mbm, path: "${SHARED}/mbm/problems/bookshelf_thin", sensed: true}
  - {name: table-gen, path: data/table_test, sensed: true, dataset: table_under_pick}
  - {name: table-mbm, path: "${SHARED}/mbm/problems/table_under_pick", sensed: true}
quick:
  time_limit: 1.0
  seeds: 1
  planners: [rrtc-tuned]
  count: 1
  sets:
    - {name: tall-mbm, path: "${SHARED}/mbm/problems/bookshelf_tall", count: 1, sensed: true}
    - {name: thin-mbm, path: "${SHARED}/mbm/problems/bookshelf_thin", count: 1, sensed: true}
    - {name: table-mbm, path: "${SHARED}/mbm/problems/table_under_pick", count: 1, sensed: true}
  experience:
    path: "${SHARED}/mbm/problems/bookshelf_small"
    ids: "1-6"
    epochs: 3
