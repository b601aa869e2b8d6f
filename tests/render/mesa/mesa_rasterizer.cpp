// OSMesa/llvmpipe face-id renderer (see mesa_rasterizer.hpp).
#define GL_GLEXT_PROTOTYPES 1
#include <GL/osmesa.h>
#include <GL/gl.h>
#include <GL/glext.h>

#include "mesa_rasterizer.hpp"

#include <cmath>
#include <limits>
#include <string>

#include "dinemo/core/error.hpp"

namespace dinemo::test {

namespace {
const char* kVertexShader = R"(#version 330 core
layout(location = 0) in vec3 p_obj;
uniform mat4 clip_from_obj;
void main() { gl_Position = clip_from_obj * vec4(p_obj, 1.0); }
)";
const char* kFragmentShader = R"(#version 330 core
out uint face;
void main() { face = uint(gl_PrimitiveID + 1); }
)";

GLuint Compile(GLenum type, const char* src) {
  const GLuint s = glCreateShader(type);
  glShaderSource(s, 1, &src, nullptr);
  glCompileShader(s);
  GLint ok = 0;
  glGetShaderiv(s, GL_COMPILE_STATUS, &ok);
  if (!ok) {
    char log[2048];
    glGetShaderInfoLog(s, sizeof log, nullptr, log);
    Fail("MesaRasterizer: shader compile failed: ", log);
  }
  return s;
}
}  // namespace

struct MesaRasterizer::Impl {
  OSMesaContext ctx = nullptr;
  std::vector<unsigned char> dummy = std::vector<unsigned char>(4 * 16 * 16);
  GLuint program = 0, vao = 0, vbo = 0, ebo = 0, fbo = 0, color = 0, depth = 0;
  GLint loc_matrix = -1;
  GLsizei num_indices = 0;
  int width = 0, height = 0;
  std::vector<GLuint> ids;

  void Resize(int w, int h) {
    if (w == width && h == height) return;
    width = w;
    height = h;
    glBindRenderbuffer(GL_RENDERBUFFER, color);
    glRenderbufferStorage(GL_RENDERBUFFER, GL_R32UI, w, h);
    glBindRenderbuffer(GL_RENDERBUFFER, depth);
    glRenderbufferStorage(GL_RENDERBUFFER, GL_DEPTH_COMPONENT32F, w, h);
    glBindFramebuffer(GL_FRAMEBUFFER, fbo);
    glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_RENDERBUFFER, color);
    glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_DEPTH_ATTACHMENT, GL_RENDERBUFFER, depth);
    DINEMO_CHECK(glCheckFramebufferStatus(GL_FRAMEBUFFER) == GL_FRAMEBUFFER_COMPLETE,
                 "MesaRasterizer: framebuffer incomplete");
  }
};

MesaRasterizer::MesaRasterizer() : impl_(std::make_unique<Impl>()) {
  const int attribs[] = {OSMESA_FORMAT, OSMESA_RGBA, OSMESA_DEPTH_BITS, 0, OSMESA_PROFILE,
                         OSMESA_CORE_PROFILE, OSMESA_CONTEXT_MAJOR_VERSION, 3,
                         OSMESA_CONTEXT_MINOR_VERSION, 3, 0};
  impl_->ctx = OSMesaCreateContextAttribs(attribs, nullptr);
  DINEMO_CHECK(impl_->ctx != nullptr, "MesaRasterizer: OSMesaCreateContextAttribs failed");
  DINEMO_CHECK(OSMesaMakeCurrent(impl_->ctx, impl_->dummy.data(), GL_UNSIGNED_BYTE, 16, 16),
               "MesaRasterizer: OSMesaMakeCurrent failed");
  const GLuint vs = Compile(GL_VERTEX_SHADER, kVertexShader);
  const GLuint fs = Compile(GL_FRAGMENT_SHADER, kFragmentShader);
  impl_->program = glCreateProgram();
  glAttachShader(impl_->program, vs);
  glAttachShader(impl_->program, fs);
  glLinkProgram(impl_->program);
  GLint ok = 0;
  glGetProgramiv(impl_->program, GL_LINK_STATUS, &ok);
  DINEMO_CHECK(ok, "MesaRasterizer: program link failed");
  glDeleteShader(vs);
  glDeleteShader(fs);
  impl_->loc_matrix = glGetUniformLocation(impl_->program, "clip_from_obj");
  glGenVertexArrays(1, &impl_->vao);
  glGenBuffers(1, &impl_->vbo);
  glGenBuffers(1, &impl_->ebo);
  glGenFramebuffers(1, &impl_->fbo);
  glGenRenderbuffers(1, &impl_->color);
  glGenRenderbuffers(1, &impl_->depth);
}

MesaRasterizer::~MesaRasterizer() {
  if (impl_->ctx) OSMesaDestroyContext(impl_->ctx);
}

const char* MesaRasterizer::Renderer() const {
  return reinterpret_cast<const char*>(glGetString(GL_RENDERER));
}

void MesaRasterizer::SetMesh(const TriangleMesh<double>& mesh) {
  std::vector<float> v(static_cast<std::size_t>(mesh.vertices.size()));
  for (Eigen::Index i = 0; i < mesh.vertices.size(); ++i)
    v[static_cast<std::size_t>(i)] = static_cast<float>(mesh.vertices.data()[i]);
  glBindVertexArray(impl_->vao);
  glBindBuffer(GL_ARRAY_BUFFER, impl_->vbo);
  glBufferData(GL_ARRAY_BUFFER, static_cast<GLsizeiptr>(v.size() * sizeof(float)), v.data(),
               GL_STATIC_DRAW);
  glVertexAttribPointer(0, 3, GL_FLOAT, GL_FALSE, 3 * sizeof(float), nullptr);
  glEnableVertexAttribArray(0);
  glBindBuffer(GL_ELEMENT_ARRAY_BUFFER, impl_->ebo);
  glBufferData(GL_ELEMENT_ARRAY_BUFFER,
               static_cast<GLsizeiptr>(mesh.faces.size() * sizeof(std::int32_t)), mesh.faces.data(),
               GL_STATIC_DRAW);
  impl_->num_indices = static_cast<GLsizei>(mesh.faces.size());
}

void MesaRasterizer::Render(const Rigid3d& T_cam_obj, const PinholeCamerad& cam, double n,
                            double f, std::vector<std::int32_t>& face_id,
                            std::vector<float>* depth) {
  const int W = cam.width, H = cam.height;
  impl_->Resize(W, H);
  // clip = P T p: x_c = (2 fx / W) x + (2 cx / W − 1) z, y_c likewise without a flip, w_c = z,
  // z_c = A z + B mapping [n, f] to [−1, 1].
  Eigen::Matrix4d P = Eigen::Matrix4d::Zero();
  P(0, 0) = 2.0 * cam.fx / W;
  P(0, 2) = 2.0 * cam.cx / W - 1.0;
  P(1, 1) = 2.0 * cam.fy / H;
  P(1, 2) = 2.0 * cam.cy / H - 1.0;
  const double A = (f + n) / (f - n), B = -2.0 * f * n / (f - n);
  P(2, 2) = A;
  P(2, 3) = B;
  P(3, 2) = 1.0;
  const Eigen::Matrix4f M = (P * T_cam_obj.Matrix()).cast<float>();  // column-major, as GL wants
  glBindFramebuffer(GL_FRAMEBUFFER, impl_->fbo);
  glViewport(0, 0, W, H);
  const GLuint zero[4] = {0, 0, 0, 0};
  glClearBufferuiv(GL_COLOR, 0, zero);
  const GLfloat one = 1.0f;
  glClearBufferfv(GL_DEPTH, 0, &one);
  glEnable(GL_DEPTH_TEST);
  glDepthFunc(GL_LESS);
  glDisable(GL_CULL_FACE);
  glUseProgram(impl_->program);
  glUniformMatrix4fv(impl_->loc_matrix, 1, GL_FALSE, M.data());
  glBindVertexArray(impl_->vao);
  glDrawElements(GL_TRIANGLES, impl_->num_indices, GL_UNSIGNED_INT, nullptr);
  const std::size_t np = static_cast<std::size_t>(W) * static_cast<std::size_t>(H);
  impl_->ids.resize(np);
  glPixelStorei(GL_PACK_ALIGNMENT, 1);
  glReadPixels(0, 0, W, H, GL_RED_INTEGER, GL_UNSIGNED_INT, impl_->ids.data());
  face_id.resize(np);
  for (std::size_t p = 0; p < np; ++p) face_id[p] = static_cast<std::int32_t>(impl_->ids[p]) - 1;
  if (depth) {
    depth->resize(np);
    glReadPixels(0, 0, W, H, GL_DEPTH_COMPONENT, GL_FLOAT, depth->data());
    for (std::size_t p = 0; p < np; ++p) {
      const double d = (*depth)[p];
      (*depth)[p] = face_id[p] < 0 ? std::numeric_limits<float>::infinity()
                                   : static_cast<float>(B / (2.0 * d - 1.0 - A));
    }
  }
  const GLenum err = glGetError();
  DINEMO_CHECK(err == GL_NO_ERROR, "MesaRasterizer: GL error ", err);
}

}  // namespace dinemo::test

// Mesa/LLVM keep process-lifetime allocations (JIT, driver screen) that LeakSanitizer would report
// in the ASan build; they are not dinemo's. (Only read when the binary runs under LSan.)
extern "C" const char* __lsan_default_suppressions() {
  return "leak:libLLVM\nleak:libgallium\nleak:libOSMesa\nleak:libglapi\nleak:swrast_dri\nleak:libLLVM-15\n";
}
