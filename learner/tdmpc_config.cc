#include "learner/tdmpc_config.h"

namespace lane::learner {

void register_tdmpc_config(Config& cfg, TdmpcConfig& c) {
  cfg.add("tdmpc.latent_dim", &c.spec.latent_dim, 1, 4096, "latent z of the TOLD model (MoDem 50)");
  cfg.add("tdmpc.enc_dim", &c.spec.enc_dim, 1, 16384, "hidden width of the state encoder and fuse MLP (MoDem 256)");
  cfg.add("tdmpc.mlp_dim", &c.spec.mlp_dim, 1, 16384, "hidden width of dynamics, reward, Q and pi (MoDem 512)");
  cfg.add("tdmpc.horizon", &c.horizon, 1, 64, "H: steps of each training sequence (MoDem 5)");
  cfg.add("tdmpc.lr", &c.lr, 0.0, 1.0, "Adam learning rate of model, pi and BC (MoDem 3e-4)");
  cfg.add("tdmpc.grad_clip", &c.grad_clip, 0.0, 1e6, "global gradient-norm clip of the model (TD-MPC 10; 0: off)");
  cfg.add("tdmpc.consistency_coef", &c.coefs.consistency, 0.0, 1e6, "latent consistency loss weight (MoDem 2)");
  cfg.add("tdmpc.reward_coef", &c.coefs.reward, 0.0, 1e6, "reward loss weight (MoDem 0.5)");
  cfg.add("tdmpc.value_coef", &c.coefs.value, 0.0, 1e6, "TD loss weight (MoDem 0.1)");
  cfg.add("tdmpc.rho", &c.coefs.rho, 0.0, 1.0, "temporal weight lambda of step t: rho^t (MoDem 0.5)");
  cfg.add("tdmpc.tau", &c.tau, 0.0, 1.0, "EMA rate of the target model (MoDem 0.01)");
  cfg.add("tdmpc.update_freq", &c.update_freq, 1, 1000, "EMA update period in updates (MoDem 2)");
  cfg.add("tdmpc.min_std", &c.min_std, 0.0, 2.0, "pi's noise in the TD target and the policy loss (MoDem 0.05)");
}

void finish_tdmpc_config(TdmpcConfig& c, const SacConfig& sac) {
  c.spec.obs = sac.spec;
  c.batch_size = sac.batch_size;
  c.gamma = sac.gamma;
  c.augment = sac.augment;
  c.aug_pad = sac.aug_pad;
  c.seed = sac.seed;
}

}  // namespace lane::learner
