# Paper Sec. V-B (Fig. 5): generalizing in increasingly different problems. The models of
# small.yaml, no retraining, tested on Tall-Shelf, Thin-Shelf and Table (table_under_pick: the start
# is under the table, not the tuck), 100 generated problems each (seed 2) + the shared MBM sets.
name: transfer
description: >-
  Paper Sec. V-B: the Small-Shelf models (no retraining) on Tall-Shelf, Thin-Shelf and Table.
paper_time_limit: 180
time_limit: 20.0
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
  - {name: mpnet, kind: mpnet, model: data/mpnet_small.pt}   # MPNet-SMP, trained on Small-Shelf paths
sets:
  - {name: tall-gen, path: data/tall_test}
  - {name: tall-mbm, path: "${SHARED}/mbm/problems/bookshelf_tall"}
  - {name: thin-gen, path: data/thin_test}
  - {name: thin-mbm, path: "${SHARED}/mbm/problems/bookshelf_thin"}
  - {name: table-gen, path: data/table_test}
  - {name: table-mbm, path: "${SHARED}/mbm/problems/table_under_pick"}
quick:
  time_limit: 1.0
  seeds: 1
  planners: [rrtc-tuned]
  count: 1
  sets:
    - {name: tall-mbm, path: "${SHARED}/mbm/problems/bookshelf_tall", count: 1}
    - {name: thin-mbm, path: "${SHARED}/mbm/problems/bookshelf_thin", count: 1}
    - {name: table-mbm, path: "${SHARED}/mbm/problems/table_under_pick", count: 1}
  experience:
    path: "${SHARED}/mbm/problems/bookshelf_small"
    ids: "1-6"
    epochs: 3
