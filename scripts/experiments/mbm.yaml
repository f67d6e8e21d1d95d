# Sec. V-A / V-B of the paper on the shared MBM sets only (no generated test sets): the two sets the
# FIRE issue names, bookshelf_small (V-A, same distribution as training) and bookshelf_thin (V-B,
# transfer). The Small-Shelf files of small.yaml (FLAME: its own 1,000-problem body-grid database,
# `mine --flame`). 10 s limits, as the shared-set tables in the top README.
name: mbm
description: >-
  Paper Sec. V-A/V-B on the shared MBM bookshelf_small and bookshelf_thin sets (Small-Shelf models).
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
  - {name: small-mbm, path: "${SHARED}/mbm/problems/bookshelf_small"}
  - {name: thin-mbm, path: "${SHARED}/mbm/problems/bookshelf_thin"}
quick:
  time_limit: 1.0
  seeds: 1
  planners: [rrtc-tuned]
  sets:
    - {name: small-mbm, path: "${SHARED}/mbm/problems/bookshelf_small", ids: "10,12"}
  experience:
    path: "${SHARED}/mbm/problems/bookshelf_small"
    ids: "1-6"
    epochs: 3
