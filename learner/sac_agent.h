// The SAC agent of LaNE (DESIGN.md section 2), from pixels or from state, without any transport:
// encoder + twin critics with target copies, tanh-Gaussian actor on the critic encoder's detached
// features, learned temperature, clipped TD targets, DrQ random-shift augmentation, and MoDem BC
// pretraining. Owns all networks, optimizers and its RNG; single-threaded (numeric kernels may use
// the threads set with nn::set_num_threads). A non-finite critic loss or policy log-prob throws
// DivergedError before any parameter changes; a non-finite actor loss (the policy's actions
// scored by the critics this update just stepped) throws after that critic step, before the
// actor, temperature and targets change. The losses themselves: learner/sac_losses.h.
#pragma once

#include <cstdint>
#include <memory>
#include <random>
#include <stdexcept>
#include <vector>

#include "core/nn/losses.h"
#include "core/nn/sequential.h"
#include "learner/adam.h"
#include "learner/diverged.h"
#include "learner/sac_config.h"
#include "learner/train_batch.h"

namespace lane::learner {


struct UpdateInfo {
  float critic_loss = 0, actor_loss = 0, alpha_loss = 0;
  float q1_mean = 0, q2_mean = 0, target_mean = 0;
  float clipped_fraction = 0;  // fraction of TD targets the value clip changed
  float entropy = 0;           // -mean log pi of the actor's sample (on actor steps)
  float temperature = 0;
  bool actor_updated = false;
  std::vector<float> td_error;  // |y - Q| averaged over both critics, per tuple (PER)
};

class SacAgent {
 public:
  explicit SacAgent(const SacConfig& c);

  // One SAC update (critic every call; actor, temperature and targets every actor_every /
  // target_every calls). Throws DivergedError on a non-finite loss (see above for what changed).
  UpdateInfo update(const TrainBatch& b);
  // MoDem BC step on encoder + actor: minimizes mean ||tanh(mu(o)) - a||^2 over the batch.
  // Returns the loss before the step. Throws DivergedError on a non-finite loss.
  float bc_update(const TrainBatch& b);
  // Mean squared error of the deterministic action against the batch actions (no update).
  float action_error(const TrainBatch& b);

  // Action for one observation (images: cameras camera-major as in Batch; may be null from state).
  void act(const uint8_t* images, const float* proprio, bool deterministic, float* action);
  // LANE_POLICY payload (core/policy/policy.h): critic encoder + actor head.
  std::vector<uint8_t> policy_bytes();

  // Whole training state: all nets, targets, optimizer moments, temperature, counters, RNG.
  std::vector<uint8_t> save_state();
  // Throws nn::FormatError when the bytes are not a state of an agent with this config.
  void load_state(const std::vector<uint8_t>& bytes);

  int64_t updates() const { return updates_; }
  int64_t bc_updates() const { return bc_updates_; }
  float temperature() const;
  const SacConfig& config() const { return c_; }
  nn::ParamList<float> all_params();  // every network tensor incl. targets and log temperature

 private:
  // Encodes (augmented) images + proprio into head inputs. enc_ws keeps the pass for backward.
  void encode(const nn::Sequential<float>& enc, const std::vector<uint8_t>& images, const nn::Matf& proprio,
              int n, nn::Matf& pixels, nn::Sequential<float>::Workspace& ws, nn::Matf& head_in);
  void augment(const std::vector<uint8_t>& in, int n, std::vector<uint8_t>& out);

  SacConfig c_;
  std::mt19937 rng_;
  nn::Sequential<float> enc_, enc_t_, q1_, q2_, q1_t_, q2_t_, actor_;
  nn::Param<float> log_alpha_;
  nn::TanhGaussian<float> head_;
  std::unique_ptr<Adam> critic_opt_, actor_opt_, alpha_opt_, bc_opt_;
  int64_t updates_ = 0, bc_updates_ = 0;

  // Scratch (reused between updates).
  std::vector<uint8_t> aug_o_, aug_o2_;
  nn::Matf px_o_, px_o2_, h_, h2_, h2t_, qin_, qin_t_, qin_pi_, y_, dq_, dh_;
  nn::Matf pi_out2_, a2_, logp2_, pi_out_, a_, logp_, dout_, da_, dlogp_;
  nn::Sequential<float>::Workspace ws_enc_, ws_enc2_, ws_enc2t_, ws_q1_, ws_q2_, ws_q1t_, ws_q2t_, ws_pi2_,
      ws_pi_, ws_q1pi_, ws_q2pi_, ws_act_enc_, ws_act_;
  nn::TanhGaussian<float>::Cache tg2_, tg_;
  std::vector<uint8_t> act_stacked_;
  nn::Matf act_px_, act_in_;
};

}  // namespace lane::learner
