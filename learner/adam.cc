#include "learner/adam.h"

#include <cmath>

#include "core/nn/serialize.h"

namespace lane::learner {

Adam::Adam(nn::ParamList<float> params, Options o) : params_(std::move(params)), o_(o) {
  for (auto* p : params_) {
    m_.push_back(nn::Matf::Zero(p->value.rows(), p->value.cols()));
    v_.push_back(nn::Matf::Zero(p->value.rows(), p->value.cols()));
  }
}

void Adam::step() {
  ++t_;
  const float c1 = 1.f - std::pow(o_.beta1, float(t_));
  const float c2 = 1.f - std::pow(o_.beta2, float(t_));
  const float step = o_.lr / c1;
  const float inv_sqrt_c2 = 1.f / std::sqrt(c2);
  for (size_t i = 0; i < params_.size(); ++i) {
    auto g = params_[i]->grad.array();
    auto m = m_[i].array();
    auto v = v_[i].array();
    m = o_.beta1 * m + (1.f - o_.beta1) * g;
    v = o_.beta2 * v + (1.f - o_.beta2) * g.square();
    params_[i]->value.array() -= step * m / (v.sqrt() * inv_sqrt_c2 + o_.eps);
    params_[i]->grad.setZero();
  }
}

namespace {
// Temporary named tensors describing the optimizer state, for the nn serializer.
std::vector<nn::Param<float>> state_tensors(const nn::ParamList<float>& ps) {
  std::vector<nn::Param<float>> out;
  for (auto* p : ps) {
    out.emplace_back(p->name + ".m", p->value.rows(), p->value.cols());
    out.emplace_back(p->name + ".v", p->value.rows(), p->value.cols());
  }
  out.emplace_back("t", 1, 2);  // step count as two float halves (exact up to 2^48)
  return out;
}
nn::ParamList<float> ptrs(std::vector<nn::Param<float>>& ts) {
  nn::ParamList<float> out;
  for (auto& t : ts) out.push_back(&t);
  return out;
}
}  // namespace

std::vector<uint8_t> Adam::save() const {
  auto ts = state_tensors(params_);
  for (size_t i = 0; i < params_.size(); ++i) {
    ts[2 * i].value = m_[i];
    ts[2 * i + 1].value = v_[i];
  }
  ts.back().value(0, 0) = float(t_ >> 24);
  ts.back().value(0, 1) = float(t_ & 0xffffff);
  return nn::serialize_params(ptrs(ts));
}

void Adam::load(const std::vector<uint8_t>& bytes) {
  auto ts = state_tensors(params_);
  nn::deserialize_params(bytes, ptrs(ts));
  for (size_t i = 0; i < params_.size(); ++i) {
    m_[i] = ts[2 * i].value;
    v_[i] = ts[2 * i + 1].value;
  }
  t_ = (int64_t(ts.back().value(0, 0)) << 24) + int64_t(ts.back().value(0, 1));
}

}  // namespace lane::learner
