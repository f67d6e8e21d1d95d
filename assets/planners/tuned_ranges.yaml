source: scripts/tune_range.py over bookshelf_small, bookshelf_tall, bookshelf_thin,
  table_under_pick, cage ids 44-50, time limit 3 s, 1 seed(s)
rrtc:
  range: 1.0
  median_s: 0.3348
  solved: 28
  runs: 33
biest:
  range: 1.5
  median_s: 0.8237
  solved: 29
  runs: 33
