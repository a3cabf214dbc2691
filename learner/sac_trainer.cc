// The SAC agent (learner/sac_agent.h) as the service's Trainer: single tuples, |TD| priorities.
#include <string>

#include "learner/sac_agent.h"
#include "learner/trainer.h"
#include "learner/train_batch.h"

namespace lane::learner {

namespace {

class SacTrainer final : public Trainer {
 public:
  explicit SacTrainer(const SacConfig& c) : agent_(c) {}
  int batch_size() const override { return agent_.config().batch_size; }
  int seq_len() const override { return 1; }
  int64_t updates() const override { return agent_.updates(); }
  int64_t bc_updates() const override { return agent_.bc_updates(); }
  std::vector<std::string> metric_names() const override {
    return {"critic_loss", "actor_loss", "alpha_loss", "q1_mean",    "q2_mean",
            "target_mean", "clipped_fraction", "entropy", "temperature", "bc_loss"};
  }

  bool bc_update(const Batch& b, MetricWindow& m, TrainStep& out, std::string* why) override {
    if (!take(b, out, why)) return false;
    if (tb_.demos > 0) m.add("bc_loss", agent_.bc_update(tb_));
    return true;
  }

  bool update(const Batch& b, MetricWindow& m, TrainStep& out, std::string* why) override {
    if (!take(b, out, why)) return false;
    UpdateInfo info = agent_.update(tb_);
    out.ids = tb_.ids;
    out.priority = std::move(info.td_error);
    m.add("critic_loss", info.critic_loss);
    m.add("q1_mean", info.q1_mean);
    m.add("q2_mean", info.q2_mean);
    m.add("target_mean", info.target_mean);
    m.add("clipped_fraction", info.clipped_fraction);
    m.add("temperature", agent_.temperature());
    if (info.actor_updated) {
      m.add("actor_loss", info.actor_loss);
      m.add("alpha_loss", info.alpha_loss);
      m.add("entropy", info.entropy);
    }
    return true;
  }

  std::vector<uint8_t> policy_bytes() override { return agent_.policy_bytes(); }
  std::vector<uint8_t> save_state() override { return agent_.save_state(); }
  void load_state(const std::vector<uint8_t>& bytes) override { agent_.load_state(bytes); }
  std::string describe() const override {
    const SacConfig& c = agent_.config();
    return "SAC, hidden " + std::to_string(c.spec.hidden) + ", batch " + std::to_string(c.batch_size);
  }

 private:
  bool take(const Batch& b, TrainStep& out, std::string* why) {
    if (b.seq_len != 1) {
      if (why) *why = "a batch of windows (seq_len " + std::to_string(b.seq_len) + ") where SAC takes single tuples";
      return false;
    }
    if (!from_batch(b, agent_.config().spec, tb_, why)) return false;
    out.size = tb_.size;
    out.demos = tb_.demos;
    return true;
  }

  SacAgent agent_;
  TrainBatch tb_;
};

}  // namespace

std::unique_ptr<Trainer> make_sac_trainer(const SacConfig& c) { return std::make_unique<SacTrainer>(c); }

}  // namespace lane::learner
