# Reach from pixels with 1 demonstration (the README's first run). Values not listed take the
# defaults every binary prints with --print-config; the paper's settings are noted where we differ.
run:
  seed: 0
env:
  task: reach
  image_size: 64          # paper 128 -> crop 112 on a GPU; 64 on 2 CPU cores
  render: true
  policy_hz: 5            # the tool settles within a step (lane-env response; paper's real robot ~2 Hz)
  max_rotation: 0.1       # rad per step at |a| = 1 (default 0.5 is for 20 Hz; DECISIONS.md)
actor:
  eval_every: 100         # env steps per actor between evaluation rounds
  eval_episodes: 5        # x 2 actors = 10 evaluation episodes per round
  max_lead_steps: 50
replay:
  capacity: 100000
  demo_fraction: 0.15     # p_d (paper: 0.15; 0.2 for pick-place)
learner:
  utd: 1                  # paper: one update per env step
  learning_starts: 100
  hidden: 256             # paper 1024 (learner.hidden=1024 restores it; 4x slower here)
  critic_layernorm: true  # LayerNorm in the critics (RLPD): steadier reach (RESULTS.md)
  alpha_lr: 1.0e-3        # temperature lr (DrQ's 1e-4 barely moves it in 2,000 updates; RESULTS.md)
  publish_every: 50
  checkpoint_every: 250
  bf16: true              # bfloat16 conv and wide Linear kernels (AVX-512 BF16 hosts; fp32 elsewhere): a lift run 1.11x faster, train success 0.59 vs 0.57 in fp32 (5 seeds, the same check, RESULTS lift_lane_paced; the Linear kernel: lift_lane_bf16_lin)
embedder:
  embed_every: 300        # the authors' code; the paper says every 5,000 env steps (DECISIONS)
  serve_lag: 1            # each model serves one round after its round starts, the actors waiting for a late one: bonus timing independent of speed (DECISIONS)
  bf16: true              # as learner.bf16 (checked together)
  embed_iters: 1000
  alpha: 0.98
  r_e: 1.0                # |r_e| <= |r_live|
tdmpc:                    # only read by learner.algorithm: tdmpc (variants modem, tdmpc)
  horizon: 3              # MoDem 5: reach's scripted demo is 4 steps, and windows never cross an episode's end
planner:
  horizon: 3              # plan as far as the model was trained to roll out
