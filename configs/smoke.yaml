# Tiny system for scripts/smoke: every process on 2 cores for a few minutes.
run:
  seed: 0
env:
  task: reach
  image_size: 32
actor:
  eval_every: 150
  eval_episodes: 1
  max_lead_steps: 30
replay:
  capacity: 5000
learner:
  utd: 1
  learning_starts: 50
  hidden: 32
  batch_size: 32
  publish_every: 20
  checkpoint_every: 50
embedder:
  embed_every: 100
  serve_lag: 1
  embed_iters: 50
  hidden: 32
  batch: 32
  pixel_size: 8
