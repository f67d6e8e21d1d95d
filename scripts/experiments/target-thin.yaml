# Our target on Thin-Shelf with in-domain experience: FIRE's database holds 500 generated Thin-Shelf
# problems (generator seed 1, like the other training sets), the encoder is still the one trained on
# Small-Shelf pairs only, as cage.yaml does for Cage (the paper, Sec. V-C: FIRE learns from new
# experiences without retraining). lambda = 0.7 as chosen in target-validation.yaml.
#   firewarp generate bookshelf_thin --count 500 --seed 1 --out data/thin_train && firewarp solve data/thin_train
#   firewarp mine data/thin_train --pair-problems 0 --out data/fire_thin500.npz
name: target-thin
description: >-
  FIRE with 500 Thin-Shelf problems in its database (Small-Shelf encoder) vs uniform with rrtc-tuned
  on the Thin-Shelf test sets.
paper_time_limit: 180
time_limit: 20.0          # as transfer.yaml
memory_limit: 8192
seeds: 1
seed: 1
backend: primitives
baseline: uniform
plot: {x: planner}
planners:
  - {name: rrtc-tuned, planner: rrtc, range: tuned}
samplers:
  - {name: uniform, kind: uniform}
  - {name: fire, kind: fire, db: data/fire_thin500.npz, model: data/fire_small200.pt}
  - {name: fire-l0.7, kind: fire, db: data/fire_thin500.npz, model: data/fire_small200.pt, mix: 0.7, method: "fire λ=0.7"}
sets:
  - {name: thin-gen, path: data/thin_test}
  - {name: thin-mbm, path: "${SHARED}/mbm/problems/bookshelf_thin"}
quick:
  time_limit: 1.0
  seeds: 1
  samplers: [uniform, fire-l0.7]
  sets:
    - {name: thin-mbm, path: "${SHARED}/mbm/problems/bookshelf_thin", count: 1}
  experience:
    path: "${SHARED}/mbm/problems/bookshelf_small"
    ids: "1-6"
    epochs: 3
