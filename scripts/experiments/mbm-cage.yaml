# Sec. V-C of the paper (robustness to irrelevant experiences) on the shared MBM cage set: rrtc-tuned,
# databases of 500 generated Cage problems alone and with the 499 solved Small-Shelf problems of
# data/small_train appended (the paper also had 1,500 and 4,500); FIRE's encoder is the Small-Shelf
# one. 6 s limits, as cage.yaml. Data: cage500_small0 = mine cage_train_a, append cage_train_b
# (generator seed 1, ids 1-500); cage500_small499 = that, append small_train.
name: mbm-cage
description: >-
  Paper Sec. V-C on the shared MBM cage set: rrtc-tuned, databases of 500 Cage and 0 or 499 Small-Shelf problems.
paper_time_limit: 60
time_limit: 6.0
memory_limit: 8192
seeds: 1
seed: 1
backend: primitives
baseline: uniform
plot: {x: group, xlabel: "experiences in the database: Cage / Small-Shelf problems"}
planners:
  - {name: rrtc-tuned, planner: rrtc, range: tuned}
samplers:
  - {name: uniform, kind: uniform, group: uniform}
  - {name: static-500/0, kind: static, method: static, group: 500/0, db: data/cage500_small0.npz}
  - {name: fire-500/0, kind: fire, method: fire, group: 500/0, db: data/cage500_small0.npz, model: data/fire_small200.pt}
  - {name: static-500/499, kind: static, method: static, group: 500/499, db: data/cage500_small499.npz}
  - {name: fire-500/499, kind: fire, method: fire, group: 500/499, db: data/cage500_small499.npz, model: data/fire_small200.pt}
sets:
  - {name: cage-mbm, path: "${SHARED}/mbm/problems/cage"}
quick:
  time_limit: 1.0
  seeds: 1
  samplers: [uniform, static-500/0, fire-500/0]
  sets:
    - {name: cage-mbm, path: "${SHARED}/mbm/problems/cage", count: 2}
  experience:
    path: "${SHARED}/mbm/problems/cage"
    ids: "1-6"
    epochs: 3
