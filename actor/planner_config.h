// The planner.* config keys: MPPI's settings at whatever plans with a TD-MPC model (lane-actor
// owns the section; lane-env, and so `lane watch`, borrows it to replay a run's model as the
// run's actors planned with it). Not thread-safe (like Config).
#pragma once

#include "core/config.h"
#include "core/policy/tdmpc_policy.h"

namespace lane {

// Binds planner.* to p and o (defaults = their current values); borrowed when owner is false.
void register_planner_config(Config& cfg, MppiOptions* p, PlanOptions* o, bool owner);

}  // namespace lane
