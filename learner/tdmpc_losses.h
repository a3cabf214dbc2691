// TD-MPC's losses (MoDem Eq. 1, 6-8; the published code's update() and update_pi()) on a batch of
// B sequences of H steps, templated on the scalar so the double instantiation can be checked
// against finite differences. Per sequence b, with rho^t the temporal weights:
//   C_b = sum_t rho^t mean_j (z_{t+1} - zbar_{t+1})_j^2           latent consistency (c_cons)
//   R_b = sum_t rho^t (R(z_t, a_t) - r_t)^2                        reward             (c_rew)
//   V_b = sum_t rho^t sum_i (Q_i(z_t, a_t) - y_t)^2                value, twin Q      (c_val)
//   total_b = c_cons min(C_b, clamp) + c_rew min(R_b, clamp) + c_val min(V_b, clamp)
//   L = mean_b w_b total_b,  and the gradient applied is dL/dtheta / H (the code's 1/H hook)
// where z_0 = h(s_0), z_{t+1} = d(z_t, a_t), zbar_{t+1} = hbar(s_{t+1}) (EMA encoder) and
// y_t = r_t + gamma (1 - terminal_t) min_i Qbar_i(z'_t, pi(z'_t, min_std)), z'_t = h(s_{t+1}),
// both without gradient. PER priority_b = min(sum_t rho^t sum_i |Q_i - y_t|, clamp).
// Policy (Eq. 8): L_pi = -sum_{t=0..H} rho^t mean_b min_i Q_i(z_t, pi(z_t, min_std)) on the
// detached latents of the rollout, a gradient for pi only.
// Functions are stateless apart from the caller's workspaces; not thread-safe on one model.
#pragma once

#include <vector>

#include "core/policy/tdmpc_model.h"

namespace lane::learner {

// rho^t for t = 0..n-1.
std::vector<double> temporal_weights(double rho, int n);

template <class T>
struct TdmpcCoefs {
  T consistency = T(2), reward = T(0.5), value = T(0.1);
  T rho = T(0.5);
  T clamp = T(1e4);
};

// Per step t = 0..H-1 (each (1, B) unless said): q1, q2, r_hat (the predictions at z_t),
// z_pred = z_{t+1} (latent, B); targets y, r, z_target = zbar_{t+1} (latent, B).
template <class T>
struct SeqTerms {
  std::vector<nn::Mat<T>> q1, q2, r_hat, z_pred;
  std::vector<nn::Mat<T>> y, r, z_target;
};

template <class T>
struct SeqLoss {
  T loss = 0;                                   // L = mean_b w_b total_b
  T consistency = 0, reward = 0, value = 0;     // batch means of C_b, R_b, V_b (before clamp)
  nn::Mat<T> priority;                          // (1, B)
  // Gradients of L / H w.r.t. each prediction (same shapes as the SeqTerms entries).
  std::vector<nn::Mat<T>> dq1, dq2, dr_hat, dz_pred;
};

// The loss above from given predictions and targets, weights w (1, B). Pure.
template <class T>
SeqLoss<T> sequence_loss(const SeqTerms<T>& s, const nn::Mat<T>& w, const TdmpcCoefs<T>& c);

// Inputs of one model update: the first observation's scaled pixels (H W C, B; ignored from
// state) and proprio (P, B), and the actions a_t (A, B) of steps t = 0..H-1.
template <class T>
struct SeqInputs {
  nn::Mat<T> pixels0, proprio0;
  std::vector<nn::Mat<T>> action;
  int horizon() const { return int(action.size()); }
};

// Workspaces of one model update (reused between updates).
template <class T>
struct SeqWorkspace {
  typename TdmpcModel<T>::EncodeWs enc;
  std::vector<typename nn::Sequential<T>::Workspace> d, r, q1, q2;
  std::vector<nn::Mat<T>> za, z;  // za[t] = [z_t; a_t]; z[t] = z_t (t = 0..H)
  SeqTerms<T> terms;
  nn::Mat<T> g, dza;
};

// Forward through h, then d, R, Q1, Q2 along the sequence; sequence_loss with the given targets
// (terms.y, terms.r, terms.z_target filled by the caller); backward through time into every
// parameter's gradient (accumulated; the caller zeroes and steps). ws.z holds the latents.
template <class T>
SeqLoss<T> model_loss(TdmpcModel<T>& m, const SeqInputs<T>& in, const nn::Mat<T>& w, const TdmpcCoefs<T>& c,
                      SeqWorkspace<T>& ws);

// L_pi on latents zs (t = 0..H) with policy noise eps[t] (A, B) at std; accumulates gradients
// into pi's parameters only (Q's gradients are zero afterwards). Returns L_pi.
template <class T>
T policy_loss(TdmpcModel<T>& m, const std::vector<nn::Mat<T>>& zs, const std::vector<nn::Mat<T>>& eps, T std,
              T rho);

}  // namespace lane::learner
