# Choosing FIRE's lambda (and encoder) for target.yaml / target-cage.yaml on validation problems (generator
# seed 3: disjoint from the training problems, seed 1, and the test sets, seed 2), so that the
# target experiments' test sets play no part in the choice. The paper's lambda = 0.5 against 0.7
# and 0.9 (lambda < 1 keeps uniform samples, hence probabilistic completeness), rrtc-tuned.
#   firewarp generate bookshelf_thin   --count 40 --seed 3 --out data/val/thin
#   firewarp generate table_under_pick --count 30 --seed 3 --out data/val/table
#   firewarp generate cage             --count 40 --seed 3 --out data/val/cage   (target-cage-validation.yaml)
name: target-validation
description: >-
  FIRE's lambda (0.5, 0.7, 0.9; the paper's encoder and one trained on all 500 problems' pairs)
  against uniform on validation Thin-Shelf and Table problems
  (generator seed 3), with target.yaml's database and encoder.
paper_time_limit: 180
time_limit: 20.0
memory_limit: 8192
seeds: 2
seed: 3
backend: primitives
baseline: uniform
plot: {x: planner}
planners:
  - {name: rrtc-tuned, planner: rrtc, range: tuned}
samplers:
  - {name: uniform, kind: uniform}
  - {name: fire, kind: fire, db: data/fire_small500.npz, model: data/fire_small200.pt}
  - {name: fire-l0.7, kind: fire, db: data/fire_small500.npz, model: data/fire_small200.pt, mix: 0.7, method: "fire λ=0.7"}
  - {name: fire-l0.9, kind: fire, db: data/fire_small500.npz, model: data/fire_small200.pt, mix: 0.9, method: "fire λ=0.9"}
  # The encoder trained on the pairs of all 500 Small-Shelf problems (the paper: 200 of them)
  - {name: fire-p500, kind: fire, db: data/fire_small500_pairs500.npz, model: data/fire_small500p.pt, method: "fire (500 for pairs)"}
  - {name: fire-p500-l0.7, kind: fire, db: data/fire_small500_pairs500.npz, model: data/fire_small500p.pt, mix: 0.7, method: "fire (500 for pairs) λ=0.7"}
  - {name: fire-p500-l0.9, kind: fire, db: data/fire_small500_pairs500.npz, model: data/fire_small500p.pt, mix: 0.9, method: "fire (500 for pairs) λ=0.9"}
sets:
  - {name: thin-val, path: data/val/thin}
  - {name: table-val, path: data/val/table}
quick:
  time_limit: 1.0
  seeds: 1
  samplers: [uniform, fire-l0.9]
  sets:
    - {name: thin-mbm, path: "${SHARED}/mbm/problems/bookshelf_thin", count: 1}
  experience:
    path: "${SHARED}/mbm/problems/bookshelf_small"
    ids: "1-6"
    epochs: 3
