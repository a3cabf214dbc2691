# Lift from pixels with 5 demonstrations, as the LaNE authors run robosuite's Lift: 10 Hz, the cube
# at the table's centre (0.56 m ahead), robosuite's success rule (actor/tasks.cc; configs/lift20.yaml is
# the 20 Hz lift of the RESULTS blocks before issue 50). Values not listed take the
# defaults every binary prints with --print-config; the paper's settings are noted where we differ.
run:
  seed: 0
env:
  task: lift
  image_size: 64          # paper 128 -> crop 112 on a GPU; 64 on 2 CPU cores
  render: true
  policy_hz: 10           # the authors' control rate for every task (envs/robosuite.py); 40 steps = 4 s
actor:
  eval_every: 1000        # env steps per actor between evaluation rounds: 2 actors, a round every 2,000 (the authors')
  eval_episodes: 10       # x 2 actors = 20 evaluation episodes per round (the authors')
  max_lead_steps: 50
replay:
  capacity: 100000
  demo_fraction: 0.15     # p_d (paper: 0.15; 0.2 for pick-place)
learner:
  utd: 1                  # paper: one update per env step
  learning_starts: 100
  hidden: 256             # paper 1024 (learner.hidden=1024 restores it; 4x slower here)
  critic_layernorm: true  # LayerNorm in the critics (RLPD): LaNE 80% at 4,709 vs 5,358 steps (RESULTS.md)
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
  decoder: broadcast      # paper: MLP. Train success 0.64 vs 0.62 (MLP), 0.58 without the bonus (docs/DECISIONS.md)
  objective: adm          # paper Eq. 9; adm_contrastive (+ InfoNCE) reached more states offline, train success 0.64 vs 0.56, p = 0.11: not adopted (RESULTS lift_lane_nce)
