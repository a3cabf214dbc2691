#include "learner/tdmpc_losses.h"

#include <cmath>
#include <stdexcept>

namespace lane::learner {

std::vector<double> temporal_weights(double rho, int n) {
  std::vector<double> w(size_t(std::max(n, 0)));
  double p = 1;
  for (auto& x : w) x = p, p *= rho;
  return w;
}

template <class T>
SeqLoss<T> sequence_loss(const SeqTerms<T>& s, const nn::Mat<T>& w, const TdmpcCoefs<T>& c) {
  const int H = int(s.q1.size());
  if (H < 1 || s.q2.size() != size_t(H) || s.r_hat.size() != size_t(H) || s.z_pred.size() != size_t(H) ||
      s.y.size() != size_t(H) || s.r.size() != size_t(H) || s.z_target.size() != size_t(H))
    throw nn::ShapeError("tdmpc sequence_loss: every term needs H >= 1 steps");
  const Eigen::Index B = w.cols();
  const Eigen::Index latent = s.z_pred[0].rows();
  nn::Mat<T> C = nn::Mat<T>::Zero(1, B), R = C, V = C;
  SeqLoss<T> out;
  out.priority = nn::Mat<T>::Zero(1, B);
  T rho_t = 1;
  for (int t = 0; t < H; ++t, rho_t *= c.rho) {
    C += rho_t * ((s.z_pred[t] - s.z_target[t]).array().square().colwise().sum() / T(latent)).matrix();
    R += rho_t * (s.r_hat[t] - s.r[t]).array().square().matrix();
    V += rho_t * ((s.q1[t] - s.y[t]).array().square() + (s.q2[t] - s.y[t]).array().square()).matrix();
    out.priority += rho_t * ((s.q1[t] - s.y[t]).array().abs() + (s.q2[t] - s.y[t]).array().abs()).matrix();
  }
  out.priority = out.priority.cwiseMin(c.clamp);
  // Clamped terms pass no gradient (torch.clamp's gradient is 0 above max).
  auto live = [&](const nn::Mat<T>& x) { return (x.array() < c.clamp).template cast<T>().matrix(); };
  const nn::Mat<T> total = c.consistency * C.cwiseMin(c.clamp) + c.reward * R.cwiseMin(c.clamp) + c.value * V.cwiseMin(c.clamp);
  out.loss = (total.array() * w.array()).sum() / T(B);
  out.consistency = C.mean();
  out.reward = R.mean();
  out.value = V.mean();
  // dL/dtotal_b = w_b / B; times 1/H.
  const nn::Mat<T> g = (w.array() / T(B * H)).matrix();
  const nn::Mat<T> gc = c.consistency * g.cwiseProduct(live(C)), gr = c.reward * g.cwiseProduct(live(R)),
                   gv = c.value * g.cwiseProduct(live(V));
  out.dq1.resize(H), out.dq2.resize(H), out.dr_hat.resize(H), out.dz_pred.resize(H);
  rho_t = 1;
  for (int t = 0; t < H; ++t, rho_t *= c.rho) {
    out.dq1[t] = (T(2) * rho_t * gv.array() * (s.q1[t] - s.y[t]).array()).matrix();
    out.dq2[t] = (T(2) * rho_t * gv.array() * (s.q2[t] - s.y[t]).array()).matrix();
    out.dr_hat[t] = (T(2) * rho_t * gr.array() * (s.r_hat[t] - s.r[t]).array()).matrix();
    out.dz_pred[t] = ((s.z_pred[t] - s.z_target[t]).array().rowwise() * (T(2) * rho_t / T(latent) * gc.array()).row(0))
                         .matrix();
  }
  return out;
}

template <class T>
SeqLoss<T> model_loss(TdmpcModel<T>& m, const SeqInputs<T>& in, const nn::Mat<T>& w, const TdmpcCoefs<T>& c,
                      SeqWorkspace<T>& ws) {
  const int H = in.horizon();
  if (H < 1) throw nn::ShapeError("tdmpc model_loss: needs H >= 1 actions");
  const Eigen::Index L = m.spec().latent_dim;
  ws.d.resize(H), ws.r.resize(H), ws.q1.resize(H), ws.q2.resize(H), ws.za.resize(H), ws.z.resize(H + 1);
  SeqTerms<T>& s = ws.terms;
  s.q1.resize(H), s.q2.resize(H), s.r_hat.resize(H), s.z_pred.resize(H);
  ws.z[0] = m.encode(in.pixels0, in.proprio0, ws.enc);
  for (int t = 0; t < H; ++t) {
    nn::concat_features<T>(ws.z[t], in.action[t], ws.za[t]);
    s.q1[t] = m.q1().forward(ws.za[t], ws.q1[t]);
    s.q2[t] = m.q2().forward(ws.za[t], ws.q2[t]);
    s.r_hat[t] = m.reward().forward(ws.za[t], ws.r[t]);
    ws.z[t + 1] = m.dynamics().forward(ws.za[t], ws.d[t]);
    s.z_pred[t] = ws.z[t + 1];
  }
  SeqLoss<T> out = sequence_loss(s, w, c);
  // Backward through time: g = dL/dz_{t+1} from the steps after t, plus its consistency term.
  ws.g = nn::Mat<T>::Zero(L, w.cols());
  for (int t = H - 1; t >= 0; --t) {
    ws.g += out.dz_pred[t];
    ws.dza = *m.dynamics().backward(ws.g, ws.d[t], true);
    ws.dza += *m.reward().backward(out.dr_hat[t], ws.r[t], true);
    ws.dza += *m.q1().backward(out.dq1[t], ws.q1[t], true);
    ws.dza += *m.q2().backward(out.dq2[t], ws.q2[t], true);
    ws.g = ws.dza.topRows(L);
  }
  m.encode_backward(ws.g, ws.enc);
  return out;
}

template <class T>
T policy_loss(TdmpcModel<T>& m, const std::vector<nn::Mat<T>>& zs, const std::vector<nn::Mat<T>>& eps, T std,
              T rho) {
  if (zs.empty() || eps.size() != zs.size()) throw nn::ShapeError("tdmpc policy_loss: one eps per latent");
  typename nn::Sequential<T>::Workspace ws_pi, ws_q1, ws_q2;
  nn::Mat<T> a, za, dq, da, dout;
  T loss = 0, rho_t = 1;
  for (size_t t = 0; t < zs.size(); ++t, rho_t *= rho) {
    const Eigen::Index B = zs[t].cols();
    const nn::Mat<T> out = m.pi().forward(zs[t], ws_pi);
    pi_action<T>(out, std, eps[t], a);
    nn::concat_features<T>(zs[t], a, za);
    const nn::Mat<T> q1 = m.q1().forward(za, ws_q1), q2 = m.q2().forward(za, ws_q2);
    const nn::Mat<T> qmin = q1.cwiseMin(q2);
    loss -= rho_t * qmin.mean();
    // d(-rho mean min)/dQ_i = -rho / B where Q_i is the smaller one (Q1 on ties, as torch.min).
    const nn::Mat<T> pick1 = (q1.array() <= q2.array()).template cast<T>().matrix();
    dq = (-rho_t / T(B)) * pick1;
    da = m.q1().backward(dq, ws_q1, true)->bottomRows(a.rows());
    dq = (-rho_t / T(B)) * (nn::Mat<T>::Ones(1, B) - pick1);
    da += m.q2().backward(dq, ws_q2, true)->bottomRows(a.rows());
    pi_action_backward<T>(out, da, dout);
    m.pi().backward(dout, ws_pi, false);
  }
  nn::zero_grad(m.q_params());
  return loss;
}

template SeqLoss<float> sequence_loss<float>(const SeqTerms<float>&, const nn::Matf&, const TdmpcCoefs<float>&);
template SeqLoss<double> sequence_loss<double>(const SeqTerms<double>&, const nn::Matd&, const TdmpcCoefs<double>&);
template SeqLoss<float> model_loss<float>(TdmpcModel<float>&, const SeqInputs<float>&, const nn::Matf&,
                                          const TdmpcCoefs<float>&, SeqWorkspace<float>&);
template SeqLoss<double> model_loss<double>(TdmpcModel<double>&, const SeqInputs<double>&, const nn::Matd&,
                                            const TdmpcCoefs<double>&, SeqWorkspace<double>&);
template float policy_loss<float>(TdmpcModel<float>&, const std::vector<nn::Matf>&, const std::vector<nn::Matf>&,
                                  float, float);
template double policy_loss<double>(TdmpcModel<double>&, const std::vector<nn::Matd>&, const std::vector<nn::Matd>&,
                                    double, double);

}  // namespace lane::learner
