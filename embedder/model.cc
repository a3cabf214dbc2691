#include "embedder/model.h"

#include <cmath>

#include "embedder/gaussian_kl.h"

namespace lane::embedder {

template <class T>
EmbedModel<T>::EmbedModel(const ModelSpec& spec, std::mt19937& rng)
    : spec_(spec),
      enc_(nn::make_mlp<T>("enc", spec.feature_dim, spec.hidden, 2 * spec.latent_dim, spec.activation)),
      trans_(spec.dynamics == Dynamics::kLocallyLinear
                 ? nn::make_mlp<T>("trans", spec.latent_dim, spec.hidden,
                                   spec.latent_dim * (3 + spec.action_dim), spec.activation)
                 : nn::make_mlp<T>("trans", spec.latent_dim + spec.action_dim, spec.hidden, spec.latent_dim, spec.activation)),
      dec_(spec.latent_dim, spec.feature_dim, spec.decoder_grid.views > 0 ? spec.broadcast_hidden : spec.hidden,
           spec.activation, spec.decoder_grid) {
  if (spec.feature_dim <= 0 || spec.latent_dim <= 0 || spec.action_dim < 0)
    throw nn::ShapeError("EmbedModel: feature_dim and latent_dim must be positive");
  enc_.init(rng);
  dec_.init(rng);
  trans_.init(rng);
  if (spec.dynamics == Dynamics::kLocallyLinear) {
    // Start near A = I, B = 0, c = 0 (small last layer), so the untrained dynamics is the identity.
    auto& last = dynamic_cast<nn::Linear<T>&>(trans_.layer(trans_.size() - 1));
    last.weight().value *= T(0.1);
    last.bias().value.setZero();
  }
}

template <class T>
nn::ParamList<T> EmbedModel<T>::params() {
  return nn::join(nn::join(enc_.params(), dec_.params()), trans_.params());
}

template <class T>
int EmbedModel<T>::transition_out() const {
  return static_cast<int>(trans_.out_size());
}

// log_sigma = lo + (hi - lo) (tanh(raw) + 1) / 2 keeps the variances in a safe range.
template <class T>
void EmbedModel<T>::split_encoder(const MatT& out, MatT& mu, MatT& log_std, MatT* dsquash) const {
  const Eigen::Index k = spec_.latent_dim;
  const T lo = T(spec_.log_std_min), hi = T(spec_.log_std_max);
  mu = out.topRows(k);
  MatT th = out.bottomRows(k).array().tanh().matrix();
  log_std = (lo + (hi - lo) * (th.array() + T(1)) * T(0.5)).matrix();
  if (dsquash) *dsquash = ((hi - lo) * T(0.5) * (T(1) - th.array().square())).matrix();
}

template <class T>
void EmbedModel<T>::encode(nn::CMap<T> w, MatT& mu, MatT& log_std, EncodeWorkspace& ws) const {
  if (w.rows() != spec_.feature_dim) throw nn::ShapeError("EmbedModel::encode: feature size mismatch");
  const MatT& out = enc_.forward(w, ws.ws);
  split_encoder(out, mu, log_std, nullptr);
}

template <class T>
void EmbedModel<T>::encode_mean(nn::CMap<T> w, MatT& mu, EncodeWorkspace& ws) const {
  if (w.rows() != spec_.feature_dim) throw nn::ShapeError("EmbedModel::encode_mean: feature size mismatch");
  mu = enc_.forward(w, ws.ws).topRows(spec_.latent_dim);
}

template <class T>
void EmbedModel<T>::decode(const MatT& z, MatT& w_hat) const {
  typename FeatureDecoder<T>::Workspace ws;
  w_hat = dec_.forward(z, ws);
}

template <class T>
void EmbedModel<T>::predict_mean(const MatT& z, const MatT& a, MatT& z_next, EncodeWorkspace& ws) const {
  const Eigen::Index k = spec_.latent_dim, na = spec_.action_dim, n = z.cols();
  if (z.rows() != k || a.rows() != na || a.cols() != n) throw nn::ShapeError("EmbedModel::predict_mean: shapes");
  const bool ll = spec_.dynamics == Dynamics::kLocallyLinear;
  MatT zin;
  if (!ll) nn::concat_features<T>(z, a, zin);
  const MatT& mout = trans_.forward(ll ? z : zin, ws.ws);
  z_next.resize(k, n);
  for (Eigen::Index b = 0; b < n; ++b) {
    if (!ll) {
      z_next.col(b) = z.col(b) + mout.col(b);
      continue;
    }
    // A z = z + u (v . z), without forming A.
    const auto u = mout.col(b).segment(0, k), v = mout.col(b).segment(k, k);
    const Eigen::Map<const KMat<T>> bm(mout.col(b).data() + 2 * k, k, na);
    z_next.col(b) = z.col(b) + u * v.dot(z.col(b)) + bm * a.col(b) + mout.col(b).segment(2 * k + k * na, k);
  }
}

namespace {

// Replaces each row of m (square) by its softmax; returns sum_i (logsumexp_j m_ij - m_ii), the
// cross-entropy of the diagonal.
template <class T>
double softmax_rows(nn::Mat<T>& m) {
  double total = 0;
  for (Eigen::Index i = 0; i < m.rows(); ++i) {
    const T top = m.row(i).maxCoeff(), diag = m(i, i);
    m.row(i) = (m.row(i).array() - top).exp().matrix();
    const T z = m.row(i).sum();
    m.row(i) /= z;
    total += double(top + std::log(z) - diag);
  }
  return total;
}

// Symmetric InfoNCE with logits L_ij = -||x_i - y_j||^2 / tau (x, y: (k, n), positives on the
// diagonal): loss = (1/2n) sum_i [logsumexp_j L_ij - L_ii] + (1/2n) sum_j [logsumexp_i L_ij - L_jj].
// With G = (P + Q - 2 I) / (2n), P the row softmax and Q the column softmax of L:
// dx = (-2/tau)(x diag(G 1) - y G^T), dy = (2/tau)(x G - y diag(G^T 1)).
template <class T>
double info_nce(const nn::Mat<T>& x, const nn::Mat<T>& y, T tau, nn::Mat<T>* dx, nn::Mat<T>* dy) {
  using MatT = nn::Mat<T>;
  const Eigen::Index n = x.cols();
  const auto xn = x.colwise().squaredNorm(), yn = y.colwise().squaredNorm();
  MatT l = (T(2) * (x.transpose() * y)).eval();
  l.colwise() -= xn.transpose();
  l.rowwise() -= yn;
  l /= tau;  // l(i, j) = -||x_i - y_j||^2 / tau
  MatT p = l, q = l.transpose();
  const double total = softmax_rows(p) + softmax_rows(q);  // which y is x_i's positive; which x is y_j's
  if (dx) {
    MatT g = p + q.transpose();
    g.diagonal().array() -= T(2);
    g /= T(2 * n);
    *dx = (T(-2) / tau) * (x * g.rowwise().sum().asDiagonal() - y * g.transpose());
    *dy = (T(2) / tau) * (x * g - y * g.colwise().sum().transpose().asDiagonal());
  }
  return total / double(2 * n);
}

}  // namespace

template <class T>
LossTerms EmbedModel<T>::loss(const MatT& w, const MatT& a, const MatT& w_next, const MatT& eps,
                              const LossWeights& lw, bool backward, const MatT* w_pos) {
  const Eigen::Index k = spec_.latent_dim, na = spec_.action_dim, n = w.cols();
  if (w.rows() != spec_.feature_dim || w_next.rows() != spec_.feature_dim || w_next.cols() != n ||
      a.rows() != na || a.cols() != n || eps.rows() != k || eps.cols() != n || n == 0)
    throw nn::ShapeError("EmbedModel::loss: inconsistent batch shapes");
  const bool nce = lw.contrastive != 0;
  if (nce && (w_pos == nullptr || w_pos->rows() != w.rows() || w_pos->cols() != n))
    throw nn::ShapeError("EmbedModel::loss: the contrastive term needs a second view of the batch");
  const bool ll = spec_.dynamics == Dynamics::kLocallyLinear;
  const T inv_n = T(1) / T(n);
  const T rc = T(1) / (T(2) * T(spec_.recon_std) * T(spec_.recon_std));  // 1 / (2 sigma^2)
  const T eta = T(spec_.transition_noise);

  // Eq. 3: q(z|w) = N(mu, Sigma), q(z'|w') = N(mu', Sigma').
  MatT mu, ls, dsq, mu2, ls2, dsq2;
  split_encoder(enc_.forward(w, ws_e_), mu, ls, &dsq);
  split_encoder(enc_.forward(w_next, ws_e2_), mu2, ls2, &dsq2);
  const MatT s = ls.array().exp().matrix();
  const MatT z = (mu.array() + s.array() * eps.array()).matrix();  // reparameterized sample

  // Eq. 4: z_hat' = A z + B a + c, (A, B, c) = M(z); Eq. 5: mu_hat' = A mu + B a + c.
  MatT zin;
  if (ll) {
    zin = z;
  } else {
    nn::concat_features<T>(z, a, zin);
  }
  const MatT& mout = trans_.forward(zin, ws_m_);
  MatT zhat(k, n), m1(k, n);
  std::vector<KMat<T>> amats(ll ? n : 0);
  for (Eigen::Index b = 0; b < n; ++b) {
    if (ll) {
      const KVec<T> u = mout.col(b).segment(0, k), v = mout.col(b).segment(k, k);
      const Eigen::Map<const KMat<T>> bm(mout.col(b).data() + 2 * k, k, na);
      const KVec<T> c = mout.col(b).segment(2 * k + k * na, k);
      amats[b] = low_rank_a<T>(u, v);
      const KVec<T> bac = bm * a.col(b) + c;
      zhat.col(b) = amats[b] * z.col(b) + bac;
      m1.col(b) = amats[b] * mu.col(b) + bac;
    } else {
      zhat.col(b) = z.col(b) + mout.col(b);  // non-linear ablation: z_hat' = z + f(z, a)
      m1.col(b) = zhat.col(b);
    }
  }

  // Eq. 7: reconstructions of w from z and w' from z_hat'.
  const MatT r1 = dec_.forward(z, ws_d_) - w;
  const MatT r2 = dec_.forward(zhat, ws_d2_) - w_next;
  LossTerms t;
  t.recon = double(rc * r1.squaredNorm() * inv_n);
  t.recon_next = double(rc * r2.squaredNorm() * inv_n);
  t.recon_mse = double(r1.squaredNorm() / T(r1.size()));
  // Eq. 7: KL(N(mu, diag s^2) || N(0, I)) = 0.5 sum(s^2 + mu^2 - 1 - 2 log s).
  t.kl_prior = double(T(0.5) * (s.array().square() + mu.array().square() - T(1) - T(2) * ls.array()).sum() * inv_n);

  // Eq. 8: KL(N(mu_hat', A Sigma A^T + eta I) || N(mu', Sigma')), closed form per sample.
  MatT dm1(k, n), dd(k, n), dmu2(k, n), dls2(k, n);
  std::vector<KMat<T>> da_kl(ll ? n : 0);
  const KMat<T> eye = KMat<T>::Identity(k, k);
  double dyn = 0;
  FullKlGrad<T> g;
  for (Eigen::Index b = 0; b < n; ++b) {
    const KVec<T> var = s.col(b).array().square().matrix();
    const T kl = full_kl<T>(m1.col(b), ll ? amats[b] : eye, var, eta, mu2.col(b), ls2.col(b), backward ? &g : nullptr);
    dyn += double(kl);
    if (backward) {
      dm1.col(b) = g.m1;
      dd.col(b) = g.d;
      dmu2.col(b) = g.m2;
      dls2.col(b) = g.log_s2;
      if (ll) da_kl[b] = g.a;
    }
  }
  t.dynamics = dyn / double(n);
  MatT mu3, dnce_x, dnce_y;
  if (nce) {
    mu3 = enc_.forward(*w_pos, ws_e3_).topRows(k);
    t.contrastive = info_nce<T>(mu, mu3, T(lw.contrastive_tau), backward ? &dnce_x : nullptr, backward ? &dnce_y : nullptr);
  }
  t.total = lw.recon * t.recon + lw.recon_next * t.recon_next + lw.kl_prior * t.kl_prior + lw.dynamics * t.dynamics +
            lw.contrastive * t.contrastive;
  if (!backward) return t;

  const T wr = T(lw.recon), wr2 = T(lw.recon_next), wkl = T(lw.kl_prior), wd = T(lw.dynamics);
  // Decoder gradients.
  MatT dz = dec_.backward((T(2) * rc * wr * inv_n) * r1, ws_d_);
  MatT dzhat = dec_.backward((T(2) * rc * wr2 * inv_n) * r2, ws_d2_);
  dm1 *= wd * inv_n;
  dd *= wd * inv_n;
  dmu2 *= wd * inv_n;
  dls2 *= wd * inv_n;

  MatT dmu = MatT::Zero(k, n), dls = MatT::Zero(k, n), dmout(mout.rows(), n);
  for (Eigen::Index b = 0; b < n; ++b) {
    if (ll) {
      const KVec<T> u = mout.col(b).segment(0, k), v = mout.col(b).segment(k, k);
      const KMat<T>& am = amats[b];
      // z_hat' = A z + B a + c and mu_hat' = A mu + B a + c.
      KMat<T> da = dzhat.col(b) * z.col(b).transpose() + dm1.col(b) * mu.col(b).transpose() + wd * inv_n * da_kl[b];
      dz.col(b) += am.transpose() * dzhat.col(b);
      dmu.col(b) += am.transpose() * dm1.col(b);
      const KVec<T> dbac = dzhat.col(b) + dm1.col(b);
      Eigen::Map<KMat<T>> dbm(dmout.col(b).data() + 2 * k, k, na);
      dbm = dbac * a.col(b).transpose();
      dmout.col(b).segment(2 * k + k * na, k) = dbac;
      // A = I + u v^T.
      dmout.col(b).segment(0, k) = da * v;
      dmout.col(b).segment(k, k) = da.transpose() * u;
    } else {
      dzhat.col(b) += dm1.col(b);
      dz.col(b) += dzhat.col(b);
      dmout.col(b) = dzhat.col(b);
    }
  }
  const MatT* dzin = trans_.backward(dmout, ws_m_, true);
  dz += dzin->topRows(k);
  // Sigma = diag(s^2): d/dlog s = 2 s^2 d/dSigma.
  dls += (T(2) * dd.array() * s.array().square()).matrix();
  // z = mu + s eps.
  dmu += dz;
  dls += (dz.array() * s.array() * eps.array()).matrix();
  if (nce) dmu += T(lw.contrastive) * dnce_x;
  // KL prior.
  dmu += (wkl * inv_n) * mu;
  dls += ((wkl * inv_n) * (s.array().square() - T(1))).matrix();
  MatT denc(2 * k, n);
  denc.topRows(k) = dmu;
  denc.bottomRows(k) = (dls.array() * dsq.array()).matrix();
  enc_.backward(denc, ws_e_, false);
  MatT denc2(2 * k, n);
  denc2.topRows(k) = dmu2;
  denc2.bottomRows(k) = (dls2.array() * dsq2.array()).matrix();
  enc_.backward(denc2, ws_e2_, false);
  if (nce) {
    MatT denc3 = MatT::Zero(2 * k, n);
    denc3.topRows(k) = T(lw.contrastive) * dnce_y;
    enc_.backward(denc3, ws_e3_, false);
  }
  return t;
}

template class EmbedModel<float>;
template class EmbedModel<double>;

}  // namespace lane::embedder
