#include "actor/policies.h"

#include <stdexcept>

namespace lane {
namespace {

class ZeroPolicy : public EnvPolicy {
 public:
  void reset(uint64_t) override {}
  Action act(const Env&, const Observation&) override { return Action{}; }
};

class RandomPolicy : public EnvPolicy {
 public:
  void reset(uint64_t seed) override { rng_.seed(seed ^ 0x9e3779b97f4a7c15ull); }
  Action act(const Env&, const Observation&) override {
    std::uniform_real_distribution<float> u(-1.f, 1.f);
    Action a;
    for (float& x : a) x = u(rng_);
    return a;
  }
 private:
  std::mt19937_64 rng_;
};

class ScriptedPolicy : public EnvPolicy {
 public:
  explicit ScriptedPolicy(const std::string& task) : demo_(make_demonstrator(task)) {}
  void reset(uint64_t) override { demo_->reset(); }
  Action act(const Env& env, const Observation&) override { return scripted_act(*demo_, env); }
 private:
  std::unique_ptr<Demonstrator> demo_;
};

}  // namespace

Action scripted_act(Demonstrator& demo, const Env& env) { return demo.act(env.true_state()); }

std::unique_ptr<EnvPolicy> make_env_policy(const std::string& name, const std::string& task) {
  if (name == "zero") return std::make_unique<ZeroPolicy>();
  if (name == "random") return std::make_unique<RandomPolicy>();
  if (name == "scripted") return std::make_unique<ScriptedPolicy>(task);
  throw std::invalid_argument("unknown policy '" + name + "' (zero, random, scripted)");
}

}  // namespace lane
