# Our target beyond the paper (the benchmark issue's acceptance 3): with rrtc-tuned, FIRE's median
# time (retrieval included) <= 0.5x uniform's on Thin-Shelf, Table and Cage, success >= uniform's.
# Thin-Shelf and Table here (transfer.yaml's models, databases and test sets), Cage in
# target-cage.yaml; only these samplers and the one planner, so that both rerun in minutes.
name: target
description: >-
  FIRE (the paper's lambda = 0.5; 0.7 and, with an encoder trained on all 500 problems' pairs, 0.9,
  as chosen on validation problems; both also with concurrent retrieval) vs uniform with
  rrtc-tuned on Thin-Shelf and Table (transfer.yaml's files).
paper_time_limit: 180
time_limit: 20.0          # as transfer.yaml
memory_limit: 8192
seeds: 2                  # per (problem, planner, sampler): one seed's medians moved by up to ~0.1x between runs
seed: 1
backend: primitives
baseline: uniform
plot: {x: planner}
planners:
  - {name: rrtc-tuned, planner: rrtc, range: tuned}
samplers:
  - {name: uniform, kind: uniform}
  - {name: fire, kind: fire, db: data/fire_small500.npz, model: data/fire_small200.pt}
  # lambda = 0.7: the largest of 0.5 / 0.7 / 0.9 with success >= uniform's on every validation set
  # (target-validation.yaml, target-cage-validation.yaml: generator seed 3, not these test sets)
  - {name: fire-l0.7, kind: fire, db: data/fire_small500.npz, model: data/fire_small200.pt, mix: 0.7, method: "fire λ=0.7"}
  # Per family, the best validation configuration with success >= uniform's there (the encoder of
  # all 500 problems' pairs, lambda 0.9: Thin-Shelf and Cage; see scripts/experiments/README.md)
  - {name: fire-p500-l0.9, kind: fire, db: data/fire_small500_pairs500.npz, model: data/fire_small500p.pt, mix: 0.9, method: "fire (500 for pairs) λ=0.9"}
  # The same two configurations with the retrieval on a second thread while rrtc starts with
  # uniform samples (firewarp's `concurrent` option, not the paper's protocol; settings not re-chosen)
  - {name: fire-l0.7-c, kind: fire, db: data/fire_small500.npz, model: data/fire_small200.pt, mix: 0.7, concurrent: true, method: "fire λ=0.7, concurrent"}
  - {name: fire-p500-l0.9-c, kind: fire, db: data/fire_small500_pairs500.npz, model: data/fire_small500p.pt, mix: 0.9, concurrent: true, method: "fire (500 for pairs) λ=0.9, concurrent"}
sets:
  - {name: thin-gen, path: data/thin_test}
  - {name: thin-mbm, path: "${SHARED}/mbm/problems/bookshelf_thin"}
  - {name: table-gen, path: data/table_test}
  - {name: table-mbm, path: "${SHARED}/mbm/problems/table_under_pick"}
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
