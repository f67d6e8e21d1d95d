# The paper's Sec. V-C claim (irrelevant experiences do not hurt FIRE, where they hurt the baselines
# that use every experience) on the shared MBM cage set with three seeds: databases of 500 generated
# Cage problems alone and with the README pipeline's 1,000 Small-Shelf problems appended; FIRE's
# encoder is the Small-Shelf one (the pipeline's). The paper's plain RRT-Connect (rrtc-tuned) and the
# `firewarp plan` default (rrtc-dd); CONNECT samplers are firewarp's. 6 s limits, as cage.yaml.
# Data (docs/results/README.md): generate + solve data/cage500; mine it (--pair-problems 0) into
# cage500_small0.npz; copy, and append data/small1000 into cage500_small1000.npz.
name: mbm-cage-seeds
description: >-
  Paper Sec. V-C on the shared MBM cage set, 3 seeds: databases of 500 Cage and 0 or 1,000 Small-Shelf
  problems; STATIC, FIRE (GMM and CONNECT), MPNet-SMP; plain and dynamic-domain RRT-Connect.
paper_time_limit: 60
time_limit: 6.0
memory_limit: 8192
seeds: 3
seed: 1
backend: primitives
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
  - {name: cage-mbm, path: "${SHARED}/mbm/problems/cage"}
quick:
  time_limit: 1.0
  seeds: 1
  planners: [rrtc-dd]
  samplers: [uniform, static-500/0, fire-500/0]
  sets:
    - {name: cage-mbm, path: "${SHARED}/mbm/problems/cage", count: 2}
  experience:
    path: "${SHARED}/mbm/problems/cage"
    ids: "1-6"
    epochs: 3
