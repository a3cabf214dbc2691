#include "actor/egl_renderer.h"

#define GL_GLEXT_PROTOTYPES 1
#include <EGL/egl.h>
#include <EGL/eglext.h>
#include <GL/gl.h>
#include <GL/glext.h>

#include <cmath>
#include <cstdlib>
#include <cstring>
#include <mutex>
#include <string>

namespace lane {
namespace {

struct EglContext {
  EGLDisplay display = EGL_NO_DISPLAY;
  EGLContext context = EGL_NO_CONTEXT;
  std::string error;
};

// The one context of the process (created on first use, never destroyed).
EglContext& egl() {
  static EglContext ctx;
  static std::once_flag once;
  std::call_once(once, [] {
    // llvmpipe: rasterise in the calling thread. For 64x64 images the hand-off to worker
    // threads costs more than it saves (measured 5x), and an actor should use one core.
    // An LP_NUM_THREADS already set by the user wins.
    setenv("LP_NUM_THREADS", "0", 0);
    auto get_display = reinterpret_cast<PFNEGLGETPLATFORMDISPLAYEXTPROC>(
        eglGetProcAddress("eglGetPlatformDisplayEXT"));
    if (!get_display) { ctx.error = "EGL: no eglGetPlatformDisplayEXT"; return; }
    EGLDisplay d = get_display(EGL_PLATFORM_SURFACELESS_MESA, EGL_DEFAULT_DISPLAY, nullptr);
    if (d == EGL_NO_DISPLAY) d = eglGetDisplay(EGL_DEFAULT_DISPLAY);
    EGLint major = 0, minor = 0;
    if (d == EGL_NO_DISPLAY || !eglInitialize(d, &major, &minor)) {
      ctx.error = "EGL: cannot initialise a display";
      return;
    }
    const EGLint cfg_attr[] = {EGL_SURFACE_TYPE, EGL_PBUFFER_BIT, EGL_RED_SIZE, 8,
                               EGL_GREEN_SIZE, 8, EGL_BLUE_SIZE, 8, EGL_DEPTH_SIZE, 24,
                               EGL_RENDERABLE_TYPE, EGL_OPENGL_BIT, EGL_NONE};
    EGLConfig cfg;
    EGLint n = 0;
    if (!eglChooseConfig(d, cfg_attr, &cfg, 1, &n) || n < 1) {
      ctx.error = "EGL: no pbuffer-capable OpenGL config";
      return;
    }
    if (!eglBindAPI(EGL_OPENGL_API)) { ctx.error = "EGL: cannot bind OpenGL"; return; }
    const EGLint ctx_attr[] = {EGL_CONTEXT_MAJOR_VERSION, 3, EGL_CONTEXT_MINOR_VERSION, 3,
                               EGL_CONTEXT_OPENGL_PROFILE_MASK,
                               EGL_CONTEXT_OPENGL_CORE_PROFILE_BIT, EGL_NONE};
    EGLContext c = eglCreateContext(d, cfg, EGL_NO_CONTEXT, ctx_attr);
    if (c == EGL_NO_CONTEXT) { ctx.error = "EGL: cannot create an OpenGL 3.3 context"; return; }
    ctx.display = d;
    ctx.context = c;
  });
  if (!ctx.error.empty()) throw RenderError(ctx.error);
  if (eglGetCurrentContext() != ctx.context &&
      !eglMakeCurrent(ctx.display, EGL_NO_SURFACE, EGL_NO_SURFACE, ctx.context))
    throw RenderError("EGL: cannot make the context current (surfaceless)");
  return ctx;
}

const char* kVertex = R"(#version 330 core
layout(location = 0) in vec3 pos;
layout(location = 1) in vec3 nrm;
uniform mat4 mvp;
uniform mat4 model;
uniform vec3 scale;
out vec3 n_world;
void main() {
  n_world = mat3(model) * normalize(nrm / scale);
  gl_Position = mvp * vec4(pos * scale, 1.0);
})";

const char* kFragment = R"(#version 330 core
in vec3 n_world;
uniform vec4 color;
out vec4 frag;
void main() {
  vec3 n = normalize(n_world);
  float key = max(dot(n, normalize(vec3(0.4, 0.3, 0.85))), 0.0);
  float fill = max(dot(n, normalize(vec3(-0.6, -0.5, 0.4))), 0.0);
  frag = vec4(color.rgb * (0.32 + 0.58 * key + 0.22 * fill), 1.0);
})";

GLuint compile(GLenum type, const char* src) {
  GLuint s = glCreateShader(type);
  glShaderSource(s, 1, &src, nullptr);
  glCompileShader(s);
  GLint ok = 0;
  glGetShaderiv(s, GL_COMPILE_STATUS, &ok);
  if (!ok) {
    char log[1024];
    glGetShaderInfoLog(s, sizeof log, nullptr, log);
    throw RenderError(std::string("GL shader: ") + log);
  }
  return s;
}

struct Mesh {
  GLuint vao = 0, vbo = 0, ebo = 0;
  GLsizei count = 0;
};

// Interleaved pos(3) nrm(3); unit shapes: box [-0.5,0.5]^3, cylinder r=1 z in [-0.5,0.5], sphere r=1.
Mesh upload(const std::vector<float>& v, const std::vector<uint32_t>& idx) {
  Mesh m;
  glGenVertexArrays(1, &m.vao);
  glBindVertexArray(m.vao);
  glGenBuffers(1, &m.vbo);
  glBindBuffer(GL_ARRAY_BUFFER, m.vbo);
  glBufferData(GL_ARRAY_BUFFER, v.size() * sizeof(float), v.data(), GL_STATIC_DRAW);
  glGenBuffers(1, &m.ebo);
  glBindBuffer(GL_ELEMENT_ARRAY_BUFFER, m.ebo);
  glBufferData(GL_ELEMENT_ARRAY_BUFFER, idx.size() * 4, idx.data(), GL_STATIC_DRAW);
  glEnableVertexAttribArray(0);
  glVertexAttribPointer(0, 3, GL_FLOAT, GL_FALSE, 24, nullptr);
  glEnableVertexAttribArray(1);
  glVertexAttribPointer(1, 3, GL_FLOAT, GL_FALSE, 24, reinterpret_cast<void*>(12));
  m.count = static_cast<GLsizei>(idx.size());
  glBindVertexArray(0);
  return m;
}

void push(std::vector<float>* v, const Eigen::Vector3f& p, const Eigen::Vector3f& n) {
  v->insert(v->end(), {p.x(), p.y(), p.z(), n.x(), n.y(), n.z()});
}

Mesh box_mesh() {
  std::vector<float> v;
  std::vector<uint32_t> idx;
  for (int axis = 0; axis < 3; ++axis)
    for (int sgn = -1; sgn <= 1; sgn += 2) {
      Eigen::Vector3f n = Eigen::Vector3f::Zero();
      n[axis] = static_cast<float>(sgn);
      const Eigen::Vector3f u = Eigen::Vector3f::Unit((axis + 1) % 3);
      const Eigen::Vector3f w = Eigen::Vector3f::Unit((axis + 2) % 3);
      const uint32_t base = static_cast<uint32_t>(v.size() / 6);
      for (int k = 0; k < 4; ++k) {
        const float a = (k & 1) ? 0.5f : -0.5f, b = (k & 2) ? 0.5f : -0.5f;
        push(&v, 0.5f * n + a * u + b * w, n);
      }
      idx.insert(idx.end(), {base, base + 1, base + 3, base, base + 3, base + 2});
    }
  return upload(v, idx);
}

Mesh cylinder_mesh(int seg = 14) {
  std::vector<float> v;
  std::vector<uint32_t> idx;
  for (int i = 0; i <= seg; ++i) {
    const float t = 6.2831853f * i / seg;
    const Eigen::Vector3f n(std::cos(t), std::sin(t), 0);
    push(&v, n + Eigen::Vector3f(0, 0, -0.5f), n);
    push(&v, n + Eigen::Vector3f(0, 0, 0.5f), n);
  }
  for (uint32_t i = 0; i < static_cast<uint32_t>(seg); ++i) {
    const uint32_t a = 2 * i;
    idx.insert(idx.end(), {a, a + 2, a + 1, a + 1, a + 2, a + 3});
  }
  for (int sgn = -1; sgn <= 1; sgn += 2) {
    const Eigen::Vector3f n(0, 0, static_cast<float>(sgn));
    const uint32_t c = static_cast<uint32_t>(v.size() / 6);
    push(&v, 0.5f * n, n);
    for (int i = 0; i <= seg; ++i) {
      const float t = 6.2831853f * i / seg;
      push(&v, Eigen::Vector3f(std::cos(t), std::sin(t), 0.5f * sgn), n);
    }
    for (uint32_t i = 0; i < static_cast<uint32_t>(seg); ++i) {
      if (sgn > 0) idx.insert(idx.end(), {c, c + 1 + i, c + 2 + i});
      else idx.insert(idx.end(), {c, c + 2 + i, c + 1 + i});
    }
  }
  return upload(v, idx);
}

Mesh sphere_mesh(int rings = 8, int seg = 12) {
  std::vector<float> v;
  std::vector<uint32_t> idx;
  for (int r = 0; r <= rings; ++r) {
    const float phi = 3.14159265f * r / rings;
    for (int s = 0; s <= seg; ++s) {
      const float t = 6.2831853f * s / seg;
      const Eigen::Vector3f n(std::sin(phi) * std::cos(t), std::sin(phi) * std::sin(t),
                              std::cos(phi));
      push(&v, n, n);
    }
  }
  for (int r = 0; r < rings; ++r)
    for (int s = 0; s < seg; ++s) {
      const uint32_t a = r * (seg + 1) + s, b = a + seg + 1;
      idx.insert(idx.end(), {a, b, a + 1, a + 1, b, b + 1});
    }
  return upload(v, idx);
}

Eigen::Matrix4f look_at(const Camera& c) {
  const Eigen::Vector3f eye = c.eye.cast<float>(), f = (c.target - c.eye).normalized().cast<float>();
  const Eigen::Vector3f s = f.cross(c.up.cast<float>()).normalized();
  const Eigen::Vector3f u = s.cross(f);
  Eigen::Matrix4f m = Eigen::Matrix4f::Identity();
  m.block<1, 3>(0, 0) = s.transpose();
  m.block<1, 3>(1, 0) = u.transpose();
  m.block<1, 3>(2, 0) = -f.transpose();
  m(0, 3) = -s.dot(eye);
  m(1, 3) = -u.dot(eye);
  m(2, 3) = f.dot(eye);
  return m;
}

Eigen::Matrix4f perspective(const Camera& c, float aspect) {
  const float t = 1.0f / std::tan(static_cast<float>(c.fovy_deg) * 3.14159265f / 360.f);
  const float n = static_cast<float>(c.z_near), f = static_cast<float>(c.z_far);
  Eigen::Matrix4f p = Eigen::Matrix4f::Zero();
  p(0, 0) = t / aspect;
  p(1, 1) = t;
  p(2, 2) = (f + n) / (n - f);
  p(2, 3) = 2 * f * n / (n - f);
  p(3, 2) = -1;
  return p;
}

}  // namespace

struct Renderer::Impl {
  GLuint fbo = 0, color_rb = 0, depth_rb = 0, program = 0;
  GLint u_mvp = -1, u_model = -1, u_scale = -1, u_color = -1;
  Mesh meshes[3];
  std::vector<uint8_t> rgba;
};

Renderer::Renderer(int width, int height) : impl_(new Impl), w_(width), h_(height) {
  if (width < 8 || height < 8 || width > 2048 || height > 2048)
    throw RenderError("render size out of range [8, 2048]");
  egl();
  Impl& m = *impl_;
  glGenFramebuffers(1, &m.fbo);
  glBindFramebuffer(GL_FRAMEBUFFER, m.fbo);
  glGenRenderbuffers(1, &m.color_rb);
  glBindRenderbuffer(GL_RENDERBUFFER, m.color_rb);
  glRenderbufferStorage(GL_RENDERBUFFER, GL_RGBA8, w_, h_);
  glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_RENDERBUFFER, m.color_rb);
  glGenRenderbuffers(1, &m.depth_rb);
  glBindRenderbuffer(GL_RENDERBUFFER, m.depth_rb);
  glRenderbufferStorage(GL_RENDERBUFFER, GL_DEPTH_COMPONENT24, w_, h_);
  glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_DEPTH_ATTACHMENT, GL_RENDERBUFFER, m.depth_rb);
  if (glCheckFramebufferStatus(GL_FRAMEBUFFER) != GL_FRAMEBUFFER_COMPLETE)
    throw RenderError("GL: framebuffer incomplete");
  m.program = glCreateProgram();
  GLuint vs = compile(GL_VERTEX_SHADER, kVertex), fs = compile(GL_FRAGMENT_SHADER, kFragment);
  glAttachShader(m.program, vs);
  glAttachShader(m.program, fs);
  glLinkProgram(m.program);
  GLint ok = 0;
  glGetProgramiv(m.program, GL_LINK_STATUS, &ok);
  if (!ok) throw RenderError("GL: program does not link");
  glDeleteShader(vs);
  glDeleteShader(fs);
  m.u_mvp = glGetUniformLocation(m.program, "mvp");
  m.u_model = glGetUniformLocation(m.program, "model");
  m.u_scale = glGetUniformLocation(m.program, "scale");
  m.u_color = glGetUniformLocation(m.program, "color");
  m.meshes[Primitive::kBox] = box_mesh();
  m.meshes[Primitive::kCylinder] = cylinder_mesh();
  m.meshes[Primitive::kSphere] = sphere_mesh();
  m.rgba.resize(static_cast<size_t>(w_) * h_ * 4);
}

Renderer::~Renderer() {
  try {
    egl();
  } catch (...) {
    return;
  }
  Impl& m = *impl_;
  for (auto& mesh : m.meshes) {
    glDeleteBuffers(1, &mesh.vbo);
    glDeleteBuffers(1, &mesh.ebo);
    glDeleteVertexArrays(1, &mesh.vao);
  }
  glDeleteProgram(m.program);
  glDeleteRenderbuffers(1, &m.color_rb);
  glDeleteRenderbuffers(1, &m.depth_rb);
  glDeleteFramebuffers(1, &m.fbo);
}

std::string Renderer::gl_renderer_name() {
  egl();
  const GLubyte* s = glGetString(GL_RENDERER);
  return s ? reinterpret_cast<const char*>(s) : "";
}

void Renderer::render(const Scene& scene, const Camera& cam, std::vector<uint8_t>* out) {
  egl();
  Impl& m = *impl_;
  glBindFramebuffer(GL_FRAMEBUFFER, m.fbo);
  glViewport(0, 0, w_, h_);
  glEnable(GL_DEPTH_TEST);
  glDisable(GL_CULL_FACE);  // meshes are not consistently wound; cheap at these sizes
  glClearColor(0.62f, 0.70f, 0.80f, 1.f);
  glClear(GL_COLOR_BUFFER_BIT | GL_DEPTH_BUFFER_BIT);
  glUseProgram(m.program);
  const Eigen::Matrix4f vp = perspective(cam, static_cast<float>(w_) / h_) * look_at(cam);
  for (const auto& d : scene) {
    const Primitive& p = d.shape;
    Eigen::Vector3f scale;
    switch (p.kind) {
      case Primitive::kBox: scale = p.size.cast<float>(); break;
      case Primitive::kCylinder:
        scale = Eigen::Vector3f(p.size.x(), p.size.x(), p.size.z());
        break;
      default: scale = Eigen::Vector3f::Constant(static_cast<float>(p.size.x()));
    }
    const Eigen::Matrix4f model = p.origin.matrix().cast<float>();
    const Eigen::Matrix4f mvp = vp * model;
    glUniformMatrix4fv(m.u_mvp, 1, GL_FALSE, mvp.data());
    glUniformMatrix4fv(m.u_model, 1, GL_FALSE, model.data());
    glUniform3f(m.u_scale, scale.x(), scale.y(), scale.z());
    glUniform4f(m.u_color, p.rgba[0], p.rgba[1], p.rgba[2], p.rgba[3]);
    const Mesh& mesh = m.meshes[p.kind];
    glBindVertexArray(mesh.vao);
    glDrawElements(GL_TRIANGLES, mesh.count, GL_UNSIGNED_INT, nullptr);
  }
  glBindVertexArray(0);
  glPixelStorei(GL_PACK_ALIGNMENT, 1);
  glReadPixels(0, 0, w_, h_, GL_RGBA, GL_UNSIGNED_BYTE, m.rgba.data());
  const size_t start = out->size();
  out->resize(start + static_cast<size_t>(w_) * h_ * 3);
  uint8_t* dst = out->data() + start;
  for (int y = 0; y < h_; ++y) {
    const uint8_t* src = m.rgba.data() + static_cast<size_t>(h_ - 1 - y) * w_ * 4;
    for (int x = 0; x < w_; ++x, dst += 3, src += 4) {
      dst[0] = src[0];
      dst[1] = src[1];
      dst[2] = src[2];
    }
  }
}

}  // namespace lane
