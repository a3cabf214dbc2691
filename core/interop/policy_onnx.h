// The actor policy as a portable ONNX model (the deterministic action tanh(mean), encoder and
// actor head) plus a JSON sidecar saying how to feed it, for running a trained policy outside
// LaNE (OpenCV DNN, onnxruntime, ...). Built only from ops OpenCV 4.6's importer supports
// (Conv, Mul, Sqrt, Div, Relu, Flatten, Gemm, Concat, Tanh; LayerNorm spelled out in them).
// Pure functions; thread-safe.
//
// Graph (opset 13, ir_version 7):
//   input  "images"  float32 (1, 3 n_cameras, H, W) NCHW, raw pixel values 0..255 (a camera's
//          uint8 HWC image transposed to CHW; cameras stacked along channels in spec order,
//          e.g. front RGB then wrist RGB). pixel_scale/pixel_offset are applied inside (folded
//          into the first conv). Absent when the spec has no cameras.
//   input  "proprio" float32 (1, proprio_dim), as the env's observation. Absent when 0.
//   output "action"  float32 (1, action_dim) = tanh(mean) in [-1, 1], what Policy::act returns
//          with deterministic = true.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "core/interop/names.h"
#include "core/policy/policy.h"

namespace lane {

constexpr int64_t kPolicyOnnxOpset = 13;

// ModelProto bytes of the policy with these parameters (encoder then actor, as encode_policy
// takes them; matched by name). Throws nn::FormatError when a parameter is missing or has the
// wrong shape, nn::ShapeError when the spec's nets cannot be built.
std::string policy_to_onnx(const PolicySpec& spec, const nn::ParamList<float>& encoder_and_actor);
inline std::string policy_to_onnx(Policy& p) { return policy_to_onnx(p.spec(), p.params()); }

// A named run of entries of the proprio vector (e.g. robot0_eef_pos, 3).
struct ProprioField {
  std::string name;
  int size = 0;
  std::string note;  // e.g. a quaternion's order (optional)
};

// What the sidecar says beyond the spec; everything optional.
struct PolicySidecarInfo {
  std::string model_file;                              // e.g. "policy.onnx"
  std::vector<std::string> cameras{kCameraNames[0], kCameraNames[1]};  // the first n_cameras are used
  // The proprio layout in order; its sizes must add up to proprio_dim (empty: one field "proprio").
  std::vector<ProprioField> proprio;
  std::string action_meaning_json;                  // a JSON value describing the action (empty: null)
  double control_hz = 0;                            // policy steps per second (0: unknown, null)
  std::string task;                                 // "" : unknown (null)
  std::string config_text;                          // the run's configuration, verbatim
  int64_t policy_version = -1, updates = -1, env_steps = -1;
};

// robomimic's observation key of a LaNE camera: front -> agentview_image, wrist ->
// robot0_eye_in_hand_image, otherwise <name>_image.
std::string robomimic_camera_key(const std::string& camera);

// The sidecar JSON (one object, "format": "lane-policy-onnx", version 1) for the model of `spec`.
// Throws std::invalid_argument when info.proprio does not add up to spec.proprio_dim.
std::string policy_onnx_sidecar(const PolicySpec& spec, const PolicySidecarInfo& info);

}  // namespace lane
