# Sec. V-B of the paper (transfer) on the other shared MBM sets: bookshelf_tall and table_under_pick,
# with the Small-Shelf models of mbm.yaml (no retraining); FLAME reads its own 1,000-problem database.
# 10 s limits, as mbm.yaml.
name: mbm-transfer
description: >-
  Paper Sec. V-B on the shared MBM bookshelf_tall and table_under_pick sets (Small-Shelf models).
paper_time_limit: 180
time_limit: 10.0
memory_limit: 8192
seeds: 1
seed: 1
backend: primitives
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
sets:
  - {name: tall-mbm, path: "${SHARED}/mbm/problems/bookshelf_tall"}
  - {name: table-mbm, path: "${SHARED}/mbm/problems/table_under_pick"}
quick:
  time_limit: 1.0
  seeds: 1
  planners: [rrtc-tuned]
  sets:
    - {name: tall-mbm, path: "${SHARED}/mbm/problems/bookshelf_tall", ids: "1,2"}
  experience:
    path: "${SHARED}/mbm/problems/bookshelf_small"
    ids: "1-6"
    epochs: 3
