// The TD-MPC learner (MoDem section 2 and appendix B; the published code's TDMPC.update and
// init_bc) without any transport: the TOLD model and its EMA copy, one Adam on every model
// parameter (global-norm clipped), one on pi, DrQ random shifts drawn afresh for every time step
// of every sequence, the losses of learner/tdmpc_losses.h, and MoDem's phase-1 BC on h and pi.
// Owns its model, optimizers and RNG; single-threaded (kernels may use nn::set_num_threads).
// A non-finite loss throws DivergedError before any parameter changes.
#pragma once

#include <cstdint>
#include <memory>
#include <random>
#include <vector>

#include "core/policy/tdmpc_model.h"
#include "learner/adam.h"
#include "learner/diverged.h"
#include "learner/tdmpc_config.h"
#include "learner/tdmpc_losses.h"

namespace lane::learner {


// B sequences of H steps (window-major from the replay). obs: H + 1 arrays (t = 0..H) of
// B x image_bytes (cameras stacked HWC; empty from state); proprio: H + 1 of (P, B); action,
// reward, not_done: H of (A, B), (1, B), (1, B) (not_done = 1 - terminal of step t);
// weight (1, B): PER importance weights; ids: the replay's tuple ids, window-major (H per window;
// empty when not from the replay); demos: demo windows.
struct SeqBatch {
  int size = 0;
  std::vector<std::vector<uint8_t>> obs;
  std::vector<nn::Matf> proprio, action, reward, not_done;
  nn::Matf weight;
  std::vector<int64_t> ids;
  int demos = 0;
  int horizon() const { return int(action.size()); }
};

struct TdmpcUpdateInfo {
  float loss = 0, consistency = 0, reward = 0, value = 0, pi_loss = 0;
  float grad_norm = 0;          // model gradient norm before clipping
  std::vector<float> priority;  // per sequence (PER, on the window's first tuple)
};

class TdmpcAgent {
 public:
  explicit TdmpcAgent(const TdmpcConfig& c);

  // One model update and one policy update; EMA every update_freq updates.
  TdmpcUpdateInfo update(const SeqBatch& b);
  // MoDem phase 1: mean squared error of pi(h(aug(s_0))) against a_0, on h and pi. Returns the
  // loss before the step.
  float bc_update(const SeqBatch& b);

  // z = h(s) of one observation (images camera-major as transition_t; ignored from state).
  void encode(const uint8_t* images, const float* proprio, nn::Matf& z);
  TdmpcModel<float>& model() { return m_; }
  const TdmpcConfig& config() const { return c_; }
  int64_t updates() const { return updates_; }
  int64_t bc_updates() const { return bc_updates_; }

  std::vector<uint8_t> save_state();
  // Throws nn::FormatError when the bytes are not a state of an agent with this config.
  void load_state(const std::vector<uint8_t>& bytes);
  nn::ParamList<float> all_params() { return nn::join(m_.params(), target_.params()); }

 private:
  void augment_to_pixels(const std::vector<uint8_t>& in, int n, nn::Matf& pixels);
  void fill_normal(nn::Matf& m, Eigen::Index rows, Eigen::Index cols);

  TdmpcConfig c_;
  std::mt19937 rng_;
  TdmpcModel<float> m_, target_;
  std::unique_ptr<Adam> opt_, pi_opt_, bc_opt_;
  int64_t updates_ = 0, bc_updates_ = 0;
  // scratch
  std::vector<uint8_t> aug_, stacked_;
  nn::Matf px_next_, pr_next_, za_, a_next_, eps_, q_, y_;
  SeqInputs<float> in_;
  SeqWorkspace<float> ws_;
  TdmpcModel<float>::EncodeWs enc_ws_, enc_t_ws_, act_ws_;
  nn::Sequential<float>::Workspace ws_pi_, ws_q1_, ws_q2_;
  std::vector<nn::Matf> zs_, pi_eps_;
};

}  // namespace lane::learner
