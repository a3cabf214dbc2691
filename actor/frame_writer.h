// Writes observations as images for people: PNG files (front | wrist side by side) or an MP4
// (OpenCV; 'mp4v'). Not thread-safe.
#pragma once

#include <memory>
#include <string>

#include "actor/env.h"

namespace lane {

class FrameWriter {
 public:
  // dir: PNG directory ("" = none); video: MP4 path ("" = none); scale: integer upscaling.
  FrameWriter(const std::string& dir, const std::string& video, double fps, int scale);
  ~FrameWriter();
  void write(const Observation& obs, const std::string& name);  // name: PNG file stem
 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace lane
