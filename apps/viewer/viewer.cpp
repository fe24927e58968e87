// `taut view`: the window, the GL drawing and the ImGui panel around a Session
// (docs/viewer.md). Shading follows taut render (docs/rendering.md): the same ground planes,
// key and fill light directions and colours (taut::make_stage, taut::Palette,
// taut::object_color), Lambert with a hemisphere ambient, the key light's shadow from a shadow
// map instead of a shadow ray, gamma 2.2.
#include "viewer.hpp"

#include "picking.hpp"
#include "session.hpp"

#define GL_GLEXT_PROTOTYPES 1
#include <GL/gl.h>
#include <GL/glext.h>
#include <GLFW/glfw3.h>

#include <imgui.h>
#include <imgui_impl_glfw.h>
#include <imgui_impl_opengl3.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <numbers>

namespace taut_view {
namespace {

using taut::Index;
using taut::Real;
using taut::Vec3;
using Mat4 = Eigen::Matrix4f;

constexpr int shadow_size = 2048;
constexpr float panel_width = 310;

const char* lit_vs = R"(#version 330 core
layout(location = 0) in vec3 a_position;
layout(location = 1) in vec3 a_normal;
uniform mat4 u_view_proj, u_light_view_proj;
out vec3 v_position, v_normal;
out vec4 v_light;
void main() {
  v_position = a_position;
  v_normal = a_normal;
  v_light = u_light_view_proj * vec4(a_position, 1.0);
  gl_Position = u_view_proj * vec4(a_position, 1.0);
  gl_PointSize = 9.0;  // the held particle
})";

// As taut render's shade(): 0.32 x hemisphere ambient, 0.95 x key (shadowed), 0.30 x fill;
// two-sided with back faces at 0.72; planes as a checker fading into the horizon colour.
const char* lit_fs = R"(#version 330 core
in vec3 v_position, v_normal;
in vec4 v_light;
uniform vec3 u_color, u_key, u_fill, u_up, u_eye, u_sky_zenith, u_sky_horizon, u_ground_dark, u_ground_light;
uniform int u_mode;  // 0 surface, 1 checker plane, 2 unlit (points), 3 rope (no back faces)
uniform vec3 u_plane_u, u_plane_v;
uniform float u_checker, u_fog_distance;
uniform sampler2DShadow u_shadow;
out vec4 frag;
void main() {
  vec3 albedo = u_color;
  if (u_mode == 2) { frag = vec4(pow(albedo, vec3(1.0 / 2.2)), 1.0); return; }
  vec3 view = normalize(v_position - u_eye);
  vec3 n = normalize(v_normal);
  if (dot(n, view) > 0.0) { n = -n; if (u_mode == 0) albedo *= 0.72; }
  if (u_mode == 1) {
    int cu = int(floor(dot(v_position, u_plane_u) / u_checker)), cv = int(floor(dot(v_position, u_plane_v) / u_checker));
    albedo = ((cu + cv) & 1) != 0 ? u_ground_dark : u_ground_light;
  }
  float up_amount = 0.5 + 0.5 * dot(n, u_up);
  vec3 light = 0.32 * mix(u_ground_dark, u_sky_zenith + vec3(0.3), up_amount);
  float nk = dot(n, u_key);
  if (nk > 0.0) {
    vec3 p = v_light.xyz / v_light.w * 0.5 + 0.5;
    float lit = 1.0;
    if (all(greaterThan(p, vec3(0.0))) && all(lessThan(p, vec3(1.0)))) {
      // 3x3 percentage-closer filter
      lit = 0.0;
      vec2 texel = 1.0 / vec2(textureSize(u_shadow, 0));
      for (int i = -1; i <= 1; ++i)
        for (int j = -1; j <= 1; ++j) lit += texture(u_shadow, vec3(p.xy + vec2(i, j) * texel, p.z - 0.002));
      lit /= 9.0;
    }
    light += lit * 0.95 * nk * vec3(1.0, 0.97, 0.92);
  }
  float nf = dot(n, u_fill);
  if (nf > 0.0) light += 0.30 * nf * vec3(0.85, 0.9, 1.0);
  vec3 c = albedo * light;
  if (u_mode == 1) {
    float fog = min(length(v_position - u_eye) / u_fog_distance, 1.0);
    c = mix(c, u_sky_horizon, fog * fog);
  }
  frag = vec4(pow(max(c, vec3(0.0)), vec3(1.0 / 2.2)), 1.0);
})";

const char* depth_vs = R"(#version 330 core
layout(location = 0) in vec3 a_position;
uniform mat4 u_light_view_proj;
void main() { gl_Position = u_light_view_proj * vec4(a_position, 1.0); })";
const char* depth_fs = R"(#version 330 core
void main() {})";

// The sky: a full-screen triangle, the gradient of taut render's sky() along each pixel's ray.
const char* sky_vs = R"(#version 330 core
out vec2 v_ndc;
void main() {
  vec2 p = vec2((gl_VertexID == 1) ? 3.0 : -1.0, (gl_VertexID == 2) ? 3.0 : -1.0);
  v_ndc = p;
  gl_Position = vec4(p, 0.999, 1.0);
})";
const char* sky_fs = R"(#version 330 core
in vec2 v_ndc;
uniform vec3 u_right, u_true_up, u_forward, u_up, u_sky_zenith, u_sky_horizon;
uniform vec2 u_tan;  // tan of the half fields of view
out vec4 frag;
void main() {
  vec3 dir = normalize(u_forward + v_ndc.x * u_tan.x * u_right + v_ndc.y * u_tan.y * u_true_up);
  float h = clamp(dot(dir, u_up), 0.0, 1.0);
  frag = vec4(pow(mix(u_sky_horizon, u_sky_zenith, sqrt(h)), vec3(1.0 / 2.2)), 1.0);
})";

GLuint compile(GLenum kind, const char* source) {
  const GLuint s = glCreateShader(kind);
  glShaderSource(s, 1, &source, nullptr);
  glCompileShader(s);
  GLint ok = 0;
  glGetShaderiv(s, GL_COMPILE_STATUS, &ok);
  if (!ok) {
    char log[2048];
    glGetShaderInfoLog(s, sizeof log, nullptr, log);
    throw std::runtime_error(std::string("taut view: shader: ") + log);
  }
  return s;
}

GLuint program(const char* vs, const char* fs) {
  const GLuint p = glCreateProgram();
  const GLuint v = compile(GL_VERTEX_SHADER, vs), f = compile(GL_FRAGMENT_SHADER, fs);
  glAttachShader(p, v);
  glAttachShader(p, f);
  glLinkProgram(p);
  glDeleteShader(v);
  glDeleteShader(f);
  GLint ok = 0;
  glGetProgramiv(p, GL_LINK_STATUS, &ok);
  if (!ok) throw std::runtime_error("taut view: shader program does not link");
  return p;
}

Mat4 look_at(const Vec3& eye, const Vec3& target, const Vec3& up) {
  const Eigen::Vector3f f = (target - eye).normalized().cast<float>();
  const Eigen::Vector3f r = f.cross(up.cast<float>()).normalized();
  const Eigen::Vector3f u = r.cross(f);
  Mat4 m = Mat4::Identity();
  m.row(0).head<3>() = r;
  m.row(1).head<3>() = u;
  m.row(2).head<3>() = -f;
  m(0, 3) = -r.dot(eye.cast<float>());
  m(1, 3) = -u.dot(eye.cast<float>());
  m(2, 3) = f.dot(eye.cast<float>());
  return m;
}

Mat4 perspective(double fov_deg, double aspect, double near, double far) {
  const double t = 1 / std::tan(fov_deg * std::numbers::pi / 360);
  Mat4 m = Mat4::Zero();
  m(0, 0) = float(t / aspect);
  m(1, 1) = float(t);
  m(2, 2) = float((far + near) / (near - far));
  m(2, 3) = float(2 * far * near / (near - far));
  m(3, 2) = -1;
  return m;
}

Mat4 orthographic(double half, double near, double far) {
  Mat4 m = Mat4::Identity();
  m(0, 0) = float(1 / half);
  m(1, 1) = float(1 / half);
  m(2, 2) = float(-2 / (far - near));
  m(2, 3) = float(-(far + near) / (far - near));
  return m;
}

// A vertex buffer of (position, normal) pairs, refilled each frame.
struct Mesh {
  GLuint vao = 0, vbo = 0;
  GLsizei count = 0;
  void create() {
    glGenVertexArrays(1, &vao);
    glGenBuffers(1, &vbo);
    glBindVertexArray(vao);
    glBindBuffer(GL_ARRAY_BUFFER, vbo);
    glEnableVertexAttribArray(0);
    glVertexAttribPointer(0, 3, GL_FLOAT, GL_FALSE, 6 * sizeof(float), nullptr);
    glEnableVertexAttribArray(1);
    glVertexAttribPointer(1, 3, GL_FLOAT, GL_FALSE, 6 * sizeof(float), reinterpret_cast<void*>(3 * sizeof(float)));
  }
  void upload(const std::vector<float>& data) {
    glBindBuffer(GL_ARRAY_BUFFER, vbo);
    glBufferData(GL_ARRAY_BUFFER, GLsizeiptr(data.size() * sizeof(float)), data.data(), GL_DYNAMIC_DRAW);
    count = GLsizei(data.size() / 6);
  }
  void draw(GLenum mode) const {
    glBindVertexArray(vao);
    glDrawArrays(mode, 0, count);
  }
};

void push(std::vector<float>& out, const Vec3& p, const Vec3& n) {
  for (int k = 0; k < 3; ++k) out.push_back(float(p[k]));
  for (int k = 0; k < 3; ++k) out.push_back(float(n[k]));
}

struct OrbitCamera {
  Vec3 target = Vec3::Zero(), up = Vec3::UnitY();
  double distance = 3, yaw = 0, pitch = 0, fov = 40;  // yaw, pitch: radians about `up`
  Vec3 eye() const {
    Vec3 side = std::abs(up.x()) < 0.9 ? Vec3::UnitX() : Vec3::UnitZ();
    side = (side - side.dot(up) * up).normalized();
    const Vec3 third = up.cross(side);
    const Vec3 dir = std::cos(pitch) * (std::cos(yaw) * third + std::sin(yaw) * side) + std::sin(pitch) * up;
    return target + distance * dir;
  }
  void set_from(const taut::Camera& c) {
    target = c.target;
    up = c.up.normalized();
    fov = c.fov;
    const Vec3 d = c.position - c.target;
    distance = d.norm();
    Vec3 side = std::abs(up.x()) < 0.9 ? Vec3::UnitX() : Vec3::UnitZ();
    side = (side - side.dot(up) * up).normalized();
    const Vec3 third = up.cross(side);
    pitch = std::asin(std::clamp(d.normalized().dot(up), -1.0, 1.0));
    yaw = std::atan2(d.dot(side), d.dot(third));
  }
  taut::Camera camera(int width, int height) const {
    taut::Camera c;
    c.position = eye();
    c.target = target;
    c.up = up;
    c.fov = fov;
    c.width = width;
    c.height = height;
    return c;
  }
};

void write_screenshot(const std::string& path, int width, int height) {
  taut::Image image;
  image.width = width;
  image.height = height;
  image.rgb.resize(std::size_t(width) * std::size_t(height) * 3);
  std::vector<std::uint8_t> rows(image.rgb.size());
  glPixelStorei(GL_PACK_ALIGNMENT, 1);
  glReadBuffer(GL_BACK);
  glReadPixels(0, 0, width, height, GL_RGB, GL_UNSIGNED_BYTE, rows.data());
  const std::size_t stride = std::size_t(width) * 3;
  for (int y = 0; y < height; ++y)  // GL's first row is the bottom one
    std::copy_n(rows.data() + std::size_t(height - 1 - y) * stride, stride, image.rgb.data() + std::size_t(y) * stride);
  taut::write_png(path, image);
}

struct Glfw {
  GLFWwindow* window = nullptr;
  bool imgui = false;
  ~Glfw() {
    if (imgui) {
      ImGui_ImplOpenGL3_Shutdown();
      ImGui_ImplGlfw_Shutdown();
      ImGui::DestroyContext();
    }
    if (window) glfwDestroyWindow(window);
    glfwTerminate();
  }
};

}  // namespace

int run_viewer(const ViewerOptions& o) {
  if (o.width < 64 || o.height < 64 || o.width > 16384 || o.height > 16384)
    throw taut::InputError("--width/--height", "must be in [64, 16384] pixels");
  if (o.screenshot && !o.frames) throw taut::InputError("--screenshot", "needs --frames N (the picture after N frames)");
  if (o.frames && *o.frames < 0) throw taut::InputError("--frames", "must be >= 0");
  // The simulation first: a bad scene or drag is exit 2 whether or not a display exists.
  Session session(o.scene, o.threads);
  if (o.drag) session.grab(o.drag->particle);

  if (!std::getenv("DISPLAY") && !std::getenv("WAYLAND_DISPLAY"))
    throw NoDisplay("no display (DISPLAY and WAYLAND_DISPLAY are unset)");
  Glfw glfw;
  if (!glfwInit()) throw NoDisplay("cannot open a window (glfwInit failed)");
  glfwWindowHint(GLFW_CONTEXT_VERSION_MAJOR, 3);
  glfwWindowHint(GLFW_CONTEXT_VERSION_MINOR, 3);
  glfwWindowHint(GLFW_OPENGL_PROFILE, GLFW_OPENGL_CORE_PROFILE);
  glfwWindowHint(GLFW_OPENGL_FORWARD_COMPAT, GLFW_TRUE);
  glfwWindowHint(GLFW_RESIZABLE, o.frames ? GLFW_FALSE : GLFW_TRUE);
  const std::string title = "taut view: " + o.scene.name;
  glfw.window = glfwCreateWindow(o.width, o.height, title.c_str(), nullptr, nullptr);
  if (!glfw.window) throw NoDisplay("cannot create an OpenGL 3.3 core window");
  glfwMakeContextCurrent(glfw.window);
  glfwSwapInterval(o.frames ? 0 : 1);

  IMGUI_CHECKVERSION();
  ImGui::CreateContext();
  ImGui::GetIO().IniFilename = nullptr;  // no imgui.ini left in the working directory
  ImGui::StyleColorsDark();
  ImGui_ImplGlfw_InitForOpenGL(glfw.window, true);
  ImGui_ImplOpenGL3_Init("#version 330 core");
  glfw.imgui = true;

  const GLuint lit = program(lit_vs, lit_fs), depth = program(depth_vs, depth_fs), sky = program(sky_vs, sky_fs);
  GLuint empty_vao = 0;
  glGenVertexArrays(1, &empty_vao);
  Mesh surfaces, lines, points, planes, colliders;  // lines: the ropes' ribbons
  surfaces.create();
  lines.create();
  points.create();
  planes.create();
  colliders.create();
  GLuint shadow_tex = 0, shadow_fbo = 0;
  glGenTextures(1, &shadow_tex);
  glBindTexture(GL_TEXTURE_2D, shadow_tex);
  glTexImage2D(GL_TEXTURE_2D, 0, GL_DEPTH_COMPONENT24, shadow_size, shadow_size, 0, GL_DEPTH_COMPONENT, GL_FLOAT, nullptr);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, GL_LINEAR);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, GL_LINEAR);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_S, GL_CLAMP_TO_EDGE);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_T, GL_CLAMP_TO_EDGE);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_COMPARE_MODE, GL_COMPARE_REF_TO_TEXTURE);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_COMPARE_FUNC, GL_LEQUAL);
  glGenFramebuffers(1, &shadow_fbo);
  glBindFramebuffer(GL_FRAMEBUFFER, shadow_fbo);
  glFramebufferTexture2D(GL_FRAMEBUFFER, GL_DEPTH_ATTACHMENT, GL_TEXTURE_2D, shadow_tex, 0);
  glDrawBuffer(GL_NONE);
  glReadBuffer(GL_NONE);
  glBindFramebuffer(GL_FRAMEBUFFER, 0);

  // Camera and ground as taut render frames frame 0 (a scene camera, or one fitted to it).
  const taut::RenderSetup setup = taut::render_setup(session.scene());
  taut::Bounds bounds0;
  {
    const taut::RenderMesh m0 = taut::render_mesh(session.model(), session.state());
    bounds0 = taut::frame_bounds(setup, {m0});
  }
  OrbitCamera orbit;
  orbit.set_from(taut::make_camera(setup, bounds0, o.width, o.height));
  // Without a plane collider, taut render puts the ground below the lowest point of all frames;
  // live, it goes below the lowest point seen so far (so it only ever moves down), which is the
  // same plane for the frames played.
  taut::Bounds seen = bounds0;
  taut::Stage stage0 = taut::make_stage(setup, orbit.camera(o.width, o.height), seen);
  // Every collider but the planes (the ground) as triangles, tessellated once and posed at each
  // frame's time as the collide stage poses it (the shapes taut render draws).
  const std::vector<taut::ColliderShape> collider_shapes = taut::collider_shapes(session.model(), true);
  std::vector<Vec3> posed, shape_normals;

  // Panel state.
  bool playing = !o.frames.has_value() || *o.frames > 0, step_once = false;
  std::vector<std::string> solver_names, scheme_names;
  for (const auto& s : taut::solver_list()) solver_names.push_back(s.name);
  scheme_names = taut::scheme_list();
  auto index_of = [](const std::vector<std::string>& v, const std::string& x) {
    return int(std::find(v.begin(), v.end(), x) - v.begin());
  };
  int solver_index = index_of(solver_names, session.scene().solver.name);
  int scheme_index = index_of(scheme_names, session.scene().solver.scheme);
  int iterations = session.step_options().iterations, substeps = session.step_options().substeps;
  float stretch_scale = 1, bending_scale = 1, damping = float(session.model().damping);
  std::string solver_error, sim_error;
  char record_dir[512];
  std::snprintf(record_dir, sizeof record_dir, "%s", o.record ? o.record->c_str() : ("out/" + o.scene.name + "/view").c_str());
  if (o.record) session.start_recording(*o.record);
  bool dragging_camera = false, dragging_particle = false;
  double last_mx = 0, last_my = 0;
  Vec3 drag_plane_point = Vec3::Zero();
  int frames_played = 0;
  bool auto_fit = !setup.camera;

  while (!glfwWindowShouldClose(glfw.window)) {
    glfwPollEvents();
    int fb_w = 0, fb_h = 0, win_w = 0, win_h = 0;
    glfwGetFramebufferSize(glfw.window, &fb_w, &fb_h);
    glfwGetWindowSize(glfw.window, &win_w, &win_h);
    if (fb_w <= 0 || fb_h <= 0) continue;
    // A fitted camera (no scene camera) follows taut render's framing of the frames seen so
    // far, so a falling or swinging body stays in view, until the mouse moves the camera.
    if (auto_fit) orbit.set_from(taut::make_camera(setup, seen, win_w, win_h));
    const taut::Camera cam = orbit.camera(win_w, win_h);

    // Simulation.
    const bool advance = o.frames ? frames_played < *o.frames : (playing || step_once);
    if (advance && sim_error.empty()) {
      if (o.drag && frames_played == 0) session.move_grab(o.drag->target);
      try {
        session.step();
      } catch (const taut::SimulationError& e) {
        sim_error = e.what();
        playing = false;
        if (o.frames) throw;
      }
      ++frames_played;
      step_once = false;
    }

    // Mouse: left drag on a particle grabs it (a kinematic control target in the plane through
    // it facing the camera); left drag elsewhere or right drag orbits; the wheel zooms.
    ImGuiIO& io = ImGui::GetIO();
    double mx = 0, my = 0;
    glfwGetCursorPos(glfw.window, &mx, &my);
    if (!o.frames && !io.WantCaptureMouse) {
      const bool left = glfwGetMouseButton(glfw.window, GLFW_MOUSE_BUTTON_LEFT) == GLFW_PRESS;
      const bool right = glfwGetMouseButton(glfw.window, GLFW_MOUSE_BUTTON_RIGHT) == GLFW_PRESS;
      if (left && !dragging_particle && !dragging_camera) {
        const Index p = pick_particle(cam, session.state().position, mx, my);
        if (p >= 0) {
          session.grab(p);
          dragging_particle = session.grabbed().has_value();
          dragging_camera = !dragging_particle;  // on a scene motion path: not grabbed
          drag_plane_point = session.state().position[std::size_t(p)];
        } else {
          dragging_camera = true;
        }
      }
      if (right && !dragging_particle) dragging_camera = true;
      if (dragging_particle) {
        if (const auto target = drag_target(cam, drag_plane_point, mx, my)) session.move_grab(*target);
      }
      if (dragging_camera || io.MouseWheel != 0) auto_fit = false;
      if (dragging_camera) {
        orbit.yaw -= 0.01 * (mx - last_mx);
        orbit.pitch = std::clamp(orbit.pitch + 0.01 * (my - last_my), -1.5, 1.5);
      }
      if (!left && dragging_particle) {
        session.release();
        dragging_particle = false;
      }
      if (!left && !right) dragging_camera = false;
      if (io.MouseWheel != 0) orbit.distance *= std::pow(0.9, double(io.MouseWheel));
    }
    last_mx = mx;
    last_my = my;

    // Geometry of this frame: render_mesh gives taut render's triangles and polylines.
    const taut::RenderMesh mesh = taut::render_mesh(session.model(), session.state());
    std::vector<float> tri, seg, pts, gnd;
    const double pixel_size = 2 * (cam.target - cam.position).norm() * std::tan(cam.fov * std::numbers::pi / 360) / cam.height;
    std::vector<std::pair<GLint, GLint>> object_tris, object_lines;  // (first, count) per object
    taut::Bounds now;
    for (const auto& x : mesh.positions) now.add(x);
    seen.add(now.lo);
    seen.add(now.hi);
    stage0 = taut::make_stage(setup, cam, seen);
    const std::vector<taut::Stage::Plane>& ground = stage0.planes;
    for (const auto& ob : mesh.objects) {
      std::vector<Vec3> n(mesh.positions.size(), Vec3::Zero());
      for (const auto& t : ob.triangles) {  // area-weighted vertex normals, as taut render
        const Vec3 fn = (mesh.positions[t[1]] - mesh.positions[t[0]]).cross(mesh.positions[t[2]] - mesh.positions[t[0]]);
        for (Index v : t) n[std::size_t(v)] += fn;
      }
      const GLint first = GLint(tri.size() / 6);
      for (const auto& t : ob.triangles)
        for (Index v : t) push(tri, mesh.positions[std::size_t(v)], n[std::size_t(v)].normalized());
      object_tris.emplace_back(first, GLint(tri.size() / 6) - first);
      // Ropes as camera-facing ribbons shaded like tubes (normals from the edge, through the
      // viewer at the centre line, to the other edge), with taut render's tube radius: the
      // material radius, at least 1.5 pixels at the target's distance.
      const std::size_t oi = std::size_t(&ob - mesh.objects.data());
      const double material_radius = oi < setup.objects.size() ? setup.objects[oi].radius : 0;
      const double tube = std::max(material_radius, 1.5 * pixel_size);
      const GLint lfirst = GLint(seg.size() / 6);
      for (const auto& line : ob.polylines)
        for (std::size_t k = 0; k + 1 < line.size(); ++k) {
          const Vec3 a = mesh.positions[std::size_t(line[k])], b = mesh.positions[std::size_t(line[k + 1])];
          const Vec3 to_eye = (cam.position - (a + b) / 2).normalized();
          Vec3 side = (b - a).cross(to_eye);
          if (side.norm() < 1e-12) continue;
          side.normalize();
          const Vec3 offset = tube * side;
          for (const double sgn : {-1.0, 1.0}) {
            const Vec3 n_edge = sgn * side;
            const Vec3 ea = a + sgn * offset, eb = b + sgn * offset;
            for (const auto& [vp, vn] : {std::pair{ea, n_edge}, std::pair{eb, n_edge}, std::pair{b, to_eye},
                                         std::pair{ea, n_edge}, std::pair{b, to_eye}, std::pair{a, to_eye}})
              push(seg, vp, vn);
          }
        }
      object_lines.emplace_back(lfirst, GLint(seg.size() / 6) - lfirst);
    }
    if (auto g = session.grabbed()) push(pts, session.state().position[std::size_t(*g)], Vec3::UnitY());
    const Vec3 eye = cam.position;
    const double far_plane = std::max(3 * stage0.fog_distance, 4 * orbit.distance);
    for (const auto& pl : ground) {  // a square of the fog distance around the view's foot point
      const Vec3 c = eye - (eye - pl.point).dot(pl.normal) * pl.normal;
      const double s = stage0.fog_distance * 1.5;
      const Vec3 a = c - s * pl.u - s * pl.v, b = c + s * pl.u - s * pl.v, cc = c + s * pl.u + s * pl.v, d = c - s * pl.u + s * pl.v;
      for (const Vec3& p : {a, b, cc, a, cc, d}) push(gnd, p, pl.normal);
    }
    std::vector<float> col;
    for (const taut::ColliderShape& shape : collider_shapes) {
      taut::pose_collider_shape(session.model(), shape, session.state().time, posed);
      if (shape.smooth) {  // area-weighted vertex normals, as taut render
        shape_normals.assign(posed.size(), Vec3::Zero());
        for (const auto& t : shape.triangles) {
          const Vec3 fn = (posed[t[1]] - posed[t[0]]).cross(posed[t[2]] - posed[t[0]]);
          for (unsigned v : t) shape_normals[v] += fn;
        }
      }
      for (const auto& t : shape.triangles) {
        const Vec3 face = (posed[t[1]] - posed[t[0]]).cross(posed[t[2]] - posed[t[0]]).normalized();
        for (unsigned v : t) push(col, posed[v], shape.smooth ? Vec3(shape_normals[v].normalized()) : face);
      }
    }
    colliders.upload(col);
    surfaces.upload(tri);
    lines.upload(seg);
    points.upload(pts);
    planes.upload(gnd);

    // Shadow map: an orthographic box around the objects (their current bounds), from the key light.
    const Vec3 centre = now.empty() ? orbit.target : Vec3((now.lo + now.hi) / 2);
    const double radius = std::max(now.empty() ? 1.0 : (now.hi - now.lo).norm() / 2, 1e-3) * 1.1;
    const Vec3 light_up = std::abs(stage0.key.dot(orbit.up)) > 0.99 ? Vec3::UnitX() : orbit.up;
    const Mat4 light_vp = orthographic(radius, 0.0, 4 * radius) * look_at(centre + 2 * radius * stage0.key, centre, light_up);
    glBindFramebuffer(GL_FRAMEBUFFER, shadow_fbo);
    glViewport(0, 0, shadow_size, shadow_size);
    glEnable(GL_DEPTH_TEST);
    glClear(GL_DEPTH_BUFFER_BIT);
    glUseProgram(depth);
    glUniformMatrix4fv(glGetUniformLocation(depth, "u_light_view_proj"), 1, GL_FALSE, light_vp.data());
    surfaces.draw(GL_TRIANGLES);
    lines.draw(GL_TRIANGLES);
    colliders.draw(GL_TRIANGLES);
    glBindFramebuffer(GL_FRAMEBUFFER, 0);

    // The picture.
    glViewport(0, 0, fb_w, fb_h);
    glClear(GL_COLOR_BUFFER_BIT | GL_DEPTH_BUFFER_BIT);
    Vec3 right, true_up, forward;
    cam.basis(right, true_up, forward);
    auto set3 = [](GLuint p, const char* name, const auto& v) {
      glUniform3f(glGetUniformLocation(p, name), float(v[0]), float(v[1]), float(v[2]));
    };
    glDisable(GL_DEPTH_TEST);
    glUseProgram(sky);
    set3(sky, "u_right", right);
    set3(sky, "u_true_up", true_up);
    set3(sky, "u_forward", forward);
    set3(sky, "u_up", orbit.up);
    set3(sky, "u_sky_zenith", taut::Palette::sky_zenith);
    set3(sky, "u_sky_horizon", taut::Palette::sky_horizon);
    const double tan_v = std::tan(cam.fov * std::numbers::pi / 360);
    glUniform2f(glGetUniformLocation(sky, "u_tan"), float(tan_v * win_w / win_h), float(tan_v));
    glBindVertexArray(empty_vao);
    glDrawArrays(GL_TRIANGLES, 0, 3);
    glEnable(GL_DEPTH_TEST);

    const Mat4 view_proj = perspective(cam.fov, double(win_w) / win_h, std::max(1e-3 * orbit.distance, 1e-4), far_plane) *
                           look_at(eye, orbit.target, orbit.up);
    glUseProgram(lit);
    glUniformMatrix4fv(glGetUniformLocation(lit, "u_view_proj"), 1, GL_FALSE, view_proj.data());
    glUniformMatrix4fv(glGetUniformLocation(lit, "u_light_view_proj"), 1, GL_FALSE, light_vp.data());
    set3(lit, "u_key", stage0.key);
    set3(lit, "u_fill", stage0.fill);
    set3(lit, "u_up", orbit.up);
    set3(lit, "u_eye", eye);
    set3(lit, "u_sky_zenith", taut::Palette::sky_zenith);
    set3(lit, "u_sky_horizon", taut::Palette::sky_horizon);
    set3(lit, "u_ground_dark", taut::Palette::ground_dark);
    set3(lit, "u_ground_light", taut::Palette::ground_light);
    glUniform1f(glGetUniformLocation(lit, "u_checker"), float(stage0.checker));
    glUniform1f(glGetUniformLocation(lit, "u_fog_distance"), float(stage0.fog_distance));
    glActiveTexture(GL_TEXTURE0);
    glBindTexture(GL_TEXTURE_2D, shadow_tex);
    glUniform1i(glGetUniformLocation(lit, "u_shadow"), 0);
    const GLint mode = glGetUniformLocation(lit, "u_mode"), color = glGetUniformLocation(lit, "u_color");
    glUniform1i(mode, 1);
    for (std::size_t k = 0; k < ground.size(); ++k) {
      set3(lit, "u_plane_u", ground[k].u);
      set3(lit, "u_plane_v", ground[k].v);
      glBindVertexArray(planes.vao);
      glDrawArrays(GL_TRIANGLES, GLint(6 * k), 6);
    }
    glUniform1i(mode, 0);
    set3(lit, "u_color", taut::Palette::collider);
    colliders.draw(GL_TRIANGLES);
    for (std::size_t k = 0; k < object_tris.size(); ++k) {
      const auto c = taut::object_color(k);
      glUniform3f(color, c[0], c[1], c[2]);
      glBindVertexArray(surfaces.vao);
      if (object_tris[k].second > 0) glDrawArrays(GL_TRIANGLES, object_tris[k].first, object_tris[k].second);
    }
    glUniform1i(mode, 3);
    for (std::size_t k = 0; k < object_lines.size(); ++k) {
      const auto c = taut::object_color(k);
      glUniform3f(color, c[0], c[1], c[2]);
      glBindVertexArray(lines.vao);
      if (object_lines[k].second > 0) glDrawArrays(GL_TRIANGLES, object_lines[k].first, object_lines[k].second);
    }
    glUniform1i(mode, 2);
    glUniform3f(color, 1.0f, 1.0f, 0.2f);
    glEnable(GL_PROGRAM_POINT_SIZE);
    glDisable(GL_DEPTH_TEST);
    points.draw(GL_POINTS);

    // The panel.
    ImGui_ImplOpenGL3_NewFrame();
    ImGui_ImplGlfw_NewFrame();
    ImGui::NewFrame();
    ImGui::SetNextWindowPos(ImVec2(8, 8), ImGuiCond_Once);
    ImGui::SetNextWindowSize(ImVec2(panel_width, 0), ImGuiCond_Once);
    ImGui::Begin("taut view");
    ImGui::Text("%s: frame %d, t = %.3f s", o.scene.name.c_str(), session.state().frame, session.state().time);
    if (ImGui::Button(playing ? "pause" : "play")) playing = !playing;
    ImGui::SameLine();
    if (ImGui::Button("step")) step_once = true;
    ImGui::SameLine();
    if (ImGui::Button("reset")) { session.reset(); sim_error.clear(); }
    auto combo = [](const char* label, int& index, const std::vector<std::string>& names) {
      bool changed = false;
      const char* shown = index < int(names.size()) ? names[std::size_t(index)].c_str() : "";
      if (ImGui::BeginCombo(label, shown)) {
        for (std::size_t k = 0; k < names.size(); ++k)
          if (ImGui::Selectable(names[k].c_str(), int(k) == index)) { index = int(k); changed = true; }
        ImGui::EndCombo();
      }
      return changed;
    };
    const bool solver_changed = combo("solver", solver_index, solver_names);
    const bool scheme_changed = combo("scheme", scheme_index, scheme_names);
    if (solver_changed || scheme_changed) {
      solver_error = session.set_solver(solver_names[std::size_t(solver_index)], scheme_names[std::size_t(scheme_index)]);
      if (!solver_error.empty()) {  // back to what runs
        solver_index = index_of(solver_names, session.scene().solver.name);
        scheme_index = index_of(scheme_names, session.scene().solver.scheme);
      }
    }
    if (!solver_error.empty()) ImGui::TextWrapped("refused: %s", solver_error.c_str());
    if (ImGui::SliderInt("iterations", &iterations, 1, 200)) session.set_iterations(iterations);
    if (ImGui::SliderInt("substeps", &substeps, 1, 64)) session.set_substeps(substeps);
    bool stiffness_changed = ImGui::SliderFloat("stretch x", &stretch_scale, 0.01f, 100.0f, "%.3g", ImGuiSliderFlags_Logarithmic);
    stiffness_changed |= ImGui::SliderFloat("bending x", &bending_scale, 0.01f, 100.0f, "%.3g", ImGuiSliderFlags_Logarithmic);
    if (stiffness_changed) session.set_stiffness_scale(stretch_scale, bending_scale);
    if (ImGui::SliderFloat("damping 1/s", &damping, 0.0f, 20.0f, "%.3g")) session.set_damping(damping);
    ImGui::Separator();
    const auto& d = session.diagnostics();
    const auto& r = session.report();
    ImGui::Text("%.3f ms/step (%s)", session.step_ms(), session.solver().name().c_str());
    if (session.step_options().max_substeps > session.step_options().substeps)  // adaptive: what the step took
      ImGui::Text("substeps %d (adaptive, up to %d)%s", r.substeps, session.step_options().max_substeps,
                  (r.warnings & taut::warning_substep_limit) ? " at the limit" : "");
    ImGui::Text("residual %.3e  (%s)", double(r.primal_residual), session.solver().residual_name().c_str());
    ImGui::Text("constraint residual %.3e", double(r.constraint_residual));
    ImGui::Text("kinetic %.4g J  potential %.4g J", double(d.kinetic_energy), double(d.potential_energy));
    ImGui::Text("elastic %.4g J  contacts %zu", double(d.elastic_energy), r.contacts);
    ImGui::Text("max violation %.3e  edge strain %.3e", double(d.max_violation), double(d.mean_edge_strain));
    const auto& h = session.residual_history();
    std::vector<float> plot(h.begin(), h.end());
    ImGui::PlotLines("log10 residual", plot.data(), int(plot.size()), 0, nullptr, FLT_MAX, FLT_MAX, ImVec2(0, 80));
    if (auto g = session.grabbed()) ImGui::Text("holding particle %d", int(*g));
    else ImGui::TextDisabled("left-drag a particle to grab it; drag elsewhere to orbit");
    ImGui::Separator();
    ImGui::InputText("folder", record_dir, sizeof record_dir);
    if (!session.recording()) {
      if (ImGui::Button("record")) {
        try {
          session.start_recording(record_dir);
        } catch (const std::exception& e) {
          sim_error = e.what();
        }
      }
    } else {
      if (ImGui::Button("stop recording")) session.stop_recording();
      ImGui::SameLine();
      ImGui::Text("%d frames -> taut render %s", session.recorded_frames(), session.record_dir().c_str());
    }
    if (!sim_error.empty()) ImGui::TextWrapped("%s", sim_error.c_str());
    ImGui::End();
    ImGui::Render();
    ImGui_ImplOpenGL3_RenderDrawData(ImGui::GetDrawData());

    if (o.frames && frames_played >= *o.frames) {
      glFinish();
      if (o.screenshot) write_screenshot(*o.screenshot, fb_w, fb_h);
      break;
    }
    glfwSwapBuffers(glfw.window);
  }
  if (o.drag) {
    const Vec3 x = session.state().position[std::size_t(o.drag->particle)];
    std::printf("taut: view: particle %d at %.17g %.17g %.17g\n", int(o.drag->particle), x.x(), x.y(), x.z());
  }
  session.stop_recording();
  if (o.screenshot) std::printf("taut: view: %d frames -> %s\n", frames_played, o.screenshot->c_str());
  return 0;
}

}  // namespace taut_view
