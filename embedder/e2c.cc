#include "embedder/e2c.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <stdexcept>
#include <string>

#include "core/policy/byte_io.h"
#include "core/config.h"
#include "core/nn/serialize.h"
#include "embedder/embedder_config.h"

namespace lane::embedder {

namespace {

constexpr char kMagic[4] = {'L', 'N', 'E', '2'};
constexpr uint32_t kFormat = 1;

// What a received spec may ask for: the ranges the embedder's config accepts, and at most 2^26
// weights in any one layer (256 MB), so a hostile payload cannot make an actor allocate more.
void check_bounds(const ModelSpec& m, const FeatureSpec& f) {
  auto bad = [](const std::string& what) { throw nn::FormatError("e2c model: " + what + " out of range"); };
  if (m.feature_dim < 1 || m.feature_dim > (1 << 20)) bad("feature_dim");
  if (m.latent_dim < 1 || m.latent_dim > 256) bad("latent_dim");
  if (m.action_dim < 1 || m.action_dim > 64) bad("action_dim");
  if (m.hidden.empty() || m.hidden.size() > 8) bad("hidden layers");
  for (int h : m.hidden)
    if (h < 1 || h > 4096 || int64_t(h) * m.feature_dim > (int64_t(1) << 26)) bad("hidden width");
  if (m.broadcast_hidden.size() > 8) bad("broadcast layers");
  for (int h : m.broadcast_hidden)
    if (h < 1 || h > 1024) bad("broadcast width");
  const PixelGrid& g = m.decoder_grid;
  if (g.views < 0 || g.views > 8 || g.height < 0 || g.height > 256 || g.width < 0 || g.width > 256 || g.channels < 0 ||
      g.channels > 4)
    bad("decoder grid");
  if (f.kind != "pixels" && f.kind != "onnx" && f.kind != "state") bad("feature kind");
  if (f.cameras < 0 || f.cameras > 8 || f.camera < -1 || f.camera >= std::max(1, f.cameras)) bad("cameras");
  if (f.pixel_size < 2 || f.pixel_size > 256 || f.aug_pad < 0 || f.aug_pad > 32) bad("pixel size");
  if (f.onnx_input < 1 || f.onnx_input > 1024 || f.state_dim < 0 || f.state_dim > 4096) bad("feature sizes");
  if (!std::isfinite(m.transition_noise) || !std::isfinite(m.recon_std) || !std::isfinite(m.log_std_min) ||
      !std::isfinite(m.log_std_max) || m.log_std_min > m.log_std_max)
    bad("model constants");
}

}  // namespace

E2cPlanningModel::E2cPlanningModel(const EmbedModel<float>& m, const nn::Matf& goal) : m_(m), goal_(goal) {
  if (goal.rows() != m.spec().latent_dim || goal.cols() != 1)
    throw nn::ShapeError("E2cPlanningModel: the goal must be one latent column");
}

void E2cPlanningModel::step(const nn::Matf& z, const nn::Matf& a, nn::Matf& z_next, nn::Matf& reward) {
  m_.predict_mean(z, a, z_next, ws_);
  reward = -(z_next.colwise() - goal_.col(0)).colwise().squaredNorm();
}

nn::Matf demo_goal_latent(const DemoLatents& d) {
  if (d.size() == 0) throw std::invalid_argument("e2c: no demonstration to take the goal latent from");
  // The last column of each demo: its largest t.
  std::vector<int> last(d.length.size() + 1, -1);
  int n_demos = 0;
  for (size_t j = 0; j < d.size(); ++j) {
    const int i = d.demo[j];
    if (i < 0) continue;
    if (size_t(i) >= last.size()) last.resize(size_t(i) + 1, -1);
    if (last[size_t(i)] < 0) ++n_demos;
    if (last[size_t(i)] < 0 || d.t[j] > d.t[size_t(last[size_t(i)])]) last[size_t(i)] = int(j);
  }
  nn::Matf goal = nn::Matf::Zero(d.z.rows(), 1);
  for (int j : last)
    if (j >= 0) goal += d.z.col(j);
  return goal / float(n_demos);
}

bool is_e2c_model(const std::vector<uint8_t>& b) { return b.size() >= 4 && std::memcmp(b.data(), kMagic, 4) == 0; }

std::vector<uint8_t> encode_e2c_model(EmbedModel<float>& m, const FeatureSpec& f, const nn::Matf& goal) {
  if (goal.rows() != m.spec().latent_dim || goal.cols() != 1)
    throw nn::ShapeError("encode_e2c_model: the goal must be one latent column");
  const std::string specs = encode_specs(m.spec(), f);
  const std::vector<uint8_t> params = nn::serialize_params(m.params());
  std::vector<uint8_t> out(kMagic, kMagic + 4);
  put_pod(out, kFormat);
  put_pod(out, uint32_t(specs.size()));
  out.insert(out.end(), specs.begin(), specs.end());
  put_pod(out, uint64_t(params.size()));
  out.insert(out.end(), params.begin(), params.end());
  put_pod(out, uint32_t(goal.rows()));
  for (Eigen::Index i = 0; i < goal.rows(); ++i) put_pod(out, goal(i, 0));
  return out;
}

E2cPolicy E2cPolicy::from_bytes(const std::vector<uint8_t>& b, const MppiOptions& planner,
                                const std::string& onnx_model) {
  ByteReader r{b.data(), b.size(), "e2c model"};
  if (!is_e2c_model(b)) throw nn::FormatError("e2c model: not an LNE2 payload");
  r.at = 4;
  if (const uint32_t v = r.get<uint32_t>(); v != kFormat)
    throw nn::FormatError("e2c model: format version " + std::to_string(v) + ", this build reads " +
                          std::to_string(kFormat));
  const uint32_t spec_len = r.get<uint32_t>();
  if (spec_len > b.size() - r.at) throw nn::FormatError("e2c model: truncated specs");
  const std::string specs(reinterpret_cast<const char*>(b.data() + r.at), spec_len);
  r.at += spec_len;
  ModelSpec ms;
  FeatureSpec fs;
  try {
    decode_specs(specs, ms, fs);
  } catch (const ConfigError& e) {
    throw nn::FormatError(std::string("e2c model: ") + e.what());
  }
  check_bounds(ms, fs);
  if (fs.kind == "onnx" && fs.onnx_path != onnx_model)
    throw nn::FormatError("e2c model: its onnx features name '" + fs.onnx_path +
                          "', not this host's embedder.onnx_model '" + onnx_model + "'");
  const uint64_t params_len = r.get<uint64_t>();
  if (params_len > b.size() - r.at) throw nn::FormatError("e2c model: truncated parameters");
  std::mt19937 rng(1);  // every weight is overwritten below
  auto model = std::make_unique<EmbedModel<float>>(ms, rng);
  nn::deserialize_params(b.data() + r.at, size_t(params_len), model->params());
  r.at += size_t(params_len);
  const uint32_t k = r.get<uint32_t>();
  if (int(k) != ms.latent_dim) throw nn::FormatError("e2c model: goal of " + std::to_string(k) + " dims");
  nn::Matf goal(k, 1);
  for (uint32_t i = 0; i < k; ++i) {
    goal(i, 0) = r.get<float>();
    if (!std::isfinite(goal(i, 0))) throw nn::FormatError("e2c model: non-finite goal latent");
  }
  if (r.at != b.size()) throw nn::FormatError("e2c model: " + std::to_string(b.size() - r.at) + " trailing bytes");
  return E2cPolicy(std::move(model), fs, goal, planner);
}

E2cPolicy::E2cPolicy(std::unique_ptr<EmbedModel<float>> model, const FeatureSpec& f, const nn::Matf& goal,
                     const MppiOptions& planner)
    : model_(std::move(model)),
      features_(f),
      extractor_(make_feature_extractor(f)),
      goal_(goal),
      planning_(std::make_unique<E2cPlanningModel>(*model_, goal_)),
      planner_(model_->spec().action_dim, planner) {
  if (extractor_->dim() != model_->spec().feature_dim)
    throw nn::FormatError("e2c model: its features give " + std::to_string(extractor_->dim()) + " dims, the model " +
                          std::to_string(model_->spec().feature_dim));
  w_.resize(size_t(extractor_->dim()));
}

void E2cPolicy::act(const ObservationView& obs, const PlanOptions& o, bool first_step, std::mt19937& rng,
                    float* action) {
  extractor_->extract(obs, nullptr, w_.data());  // no augmentation when acting
  model_->encode_mean(nn::CMap<float>(w_.data(), Eigen::Index(w_.size()), 1), z_, ws_);
  planner_.plan(*planning_, z_, o.horizon, o.min_std, o.explore, first_step, rng, action);
  for (int i = 0; i < model_->spec().action_dim; ++i)
    if (!std::isfinite(action[i])) action[i] = 0.f;
}

}  // namespace lane::embedder
