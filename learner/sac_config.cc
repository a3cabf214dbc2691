#include "learner/sac_config.h"

namespace lane::learner {

void register_sac_config(Config& cfg, SacConfig& c, int64_t* seed, bool* render) {
  PolicySpec& s = c.spec;
  cfg.add("learner.proprio_dim", &s.proprio_dim, 0, 4096, "proprio features appended to the image feature");
  cfg.add("learner.action_dim", &s.action_dim, 1, 64, "action dimensions |A|");
  cfg.add("learner.filters", &s.filters, 1, 1024, "conv channels of the encoder (paper 32)");
  cfg.add("learner.feature_dim", &s.feature_dim, 1, 4096, "encoder output (LayerNorm) width (paper 32)");
  cfg.add("learner.hidden", &s.hidden, 1, 16384, "MLP width of actor and critics (paper 1024; default 256 for 2 CPU cores)");
  cfg.add("learner.hidden_layers", &s.hidden_layers, 0, 16, "hidden layers of actor and critics (paper 2)");
  cfg.add("learner.batch_size", &c.batch_size, 1, 65536, "tuples per update (paper 128)");
  cfg.add("learner.gamma", &c.gamma, 0.0, 0.9999, "discount");
  cfg.add("learner.critic_tau", &c.critic_tau, 0.0, 1.0, "Polyak rate of the target critics");
  cfg.add("learner.encoder_tau", &c.encoder_tau, 0.0, 1.0, "Polyak rate of the target encoder");
  cfg.add("learner.target_encoder", &c.target_encoder,
          "the target critics read o' through a Polyak-averaged target encoder (RAD, the paper); false: "
          "through the online encoder's detached features, as the actor does (DrQ-v2): one conv forward fewer an update");
  cfg.add("learner.actor_every", &c.actor_every, 1, 1000, "actor and temperature update period (updates)");
  cfg.add("learner.target_every", &c.target_every, 1, 1000, "target network update period (updates)");
  cfg.add("learner.critic_lr", &c.critic_lr, 0.0, 1.0, "critic + encoder Adam learning rate");
  cfg.add("learner.actor_lr", &c.actor_lr, 0.0, 1.0, "actor Adam learning rate");
  cfg.add("learner.alpha_lr", &c.alpha_lr, 0.0, 1.0, "temperature Adam learning rate");
  cfg.add("learner.alpha_beta1", &c.alpha_beta1, 0.0, 0.9999, "temperature Adam beta1 (DrQ 0.5)");
  cfg.add("learner.init_temperature", &c.init_temperature, 1e-8, 100.0, "initial SAC temperature");
  cfg.add("learner.target_entropy", &c.target_entropy, -1000.0, 1000.0, "target entropy (0: -|A|)");
  cfg.add("learner.critic_layernorm", &c.critic_layernorm, "LayerNorm before each critic hidden activation (RLPD)");
  cfg.add("learner.value_clip", &c.value_clip, "clip TD targets to [r_live/(1-gamma), r_done]");
  cfg.add("learner.augment", &c.augment, "random-shift augmentation of o and o' (DrQ)");
  cfg.add("learner.aug_pad", &c.aug_pad, 0, 64, "random-shift padding (pixels)");
  cfg.add("learner.bc_lr", &c.bc_lr, 0.0, 1.0, "BC pretraining learning rate (MoDem)");
  // Facts of the run owned by other sections: one value for every service.
  cfg.set_borrowing(true);
  cfg.add("env.image_size", &s.height, 8, 1024, "camera image side (pixels)");
  cfg.add("env.render", render, "observations carry the two camera images (false: learn from proprio)");
  cfg.add("env.r_live", &c.r_live, -1e6, 0.0, "per-step reward r_live (< 0), lower value bound");
  cfg.add("env.r_done", &c.r_done, 0.0, 1e6, "success reward r_done, upper value bound");
  cfg.set_borrowing(false);
  // Owned here: every service reads run.*, the learner checks the section for typos.
  cfg.add("run.seed", seed, 0, INT64_MAX, "seed of initialization, augmentation and sampling");
}

void finish_sac_config(SacConfig& c, bool render) {
  c.spec.width = c.spec.height;
  c.spec.n_cameras = render ? 2 : 0;
}

}  // namespace lane::learner
