# mbm-cage-seeds.yaml at OMPL's default range (0.2 x the joint box diagonal, ~2.65 for the Fetch): the
# issue-22 "both ranges" run of Sec. V-C. Same databases, encoder, samplers, seeds and 6 s limit;
# plain RRT-Connect and RRT-Connect with dynamic domain (what `firewarp plan` runs without --range).
name: mbm-cage-seeds-default
description: >-
  Paper Sec. V-C on the shared MBM cage set, 3 seeds: databases of 500 Cage and 0 or 1,000 Small-Shelf
  problems; STATIC, FIRE (GMM and CONNECT), MPNet-SMP; plain and dynamic-domain RRT-Connect at OMPL's default range.
paper_time_limit: 60
time_limit: 6.0
memory_limit: 8192
seeds: 3
seed: 1
backend: primitives
baseline: uniform
plot: {x: group, xlabel: "experiences in the database: Cage / Small-Shelf problems"}
planners:
  - {name: rrtc-default, planner: rrtc}                       # range: none given = OMPL's rule
  - {name: rrtc-dd-default, planner: rrtc, dynamic_domain: true}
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
  planners: [rrtc-dd-default]
  samplers: [uniform, static-500/0, fire-500/0]
  sets:
    - {name: cage-mbm, path: "${SHARED}/mbm/problems/cage", count: 2}
  experience:
    path: "${SHARED}/mbm/problems/cage"
    ids: "1-6"
    epochs: 3
