// Offscreen OpenGL renderer through EGL (surfaceless Mesa here, any EGL GPU driver elsewhere):
// one process-wide EGL context made current on the thread that first renders, an FBO of the
// image size, tiny primitive meshes, Lambert shading with two lights. Output is HWC uint8 RGB,
// top row first. Not thread-safe: create and use every Renderer on one thread.
#pragma once

#include <cstdint>
#include <memory>
#include <stdexcept>
#include <vector>

#include "actor/drawable.h"

namespace lane {

struct RenderError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

class Renderer {
 public:
  // Throws RenderError when EGL or OpenGL 3.3 is unavailable.
  Renderer(int width, int height);
  ~Renderer();
  Renderer(const Renderer&) = delete;
  Renderer& operator=(const Renderer&) = delete;

  // Renders `scene` from `cam` and appends width*height*3 bytes to `out`.
  void render(const Scene& scene, const Camera& cam, std::vector<uint8_t>* out);
  int width() const { return w_; }
  int height() const { return h_; }
  static std::string gl_renderer_name();  // e.g. "llvmpipe (LLVM 15.0.6, 256 bits)"

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  int w_, h_;
};

}  // namespace lane
