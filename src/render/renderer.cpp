// Ray casting with Embree 3 (docs/rendering.md): one primary ray per pixel, 2x2 stratified ones
// at edges, one shadow ray per sample towards the key light, Lambert + Blinn-Phong, two-sided.
// Each pixel depends only on the inputs, so the image is the same for any thread count.
#include <taut/error.hpp>
#include <taut/model.hpp>
#include <taut/render.hpp>

#include "collision/contacts.hpp"
#include "collision/mesh_collider.hpp"

#include <embree3/rtcore.h>
#include <omp.h>

#include <cmath>
#include <limits>
#include <numbers>
#include <stdexcept>

namespace taut {

namespace {

using Rgb = std::array<double, 3>;

Rgb operator*(double s, const Rgb& c) { return {s * c[0], s * c[1], s * c[2]}; }
Rgb operator+(const Rgb& a, const Rgb& b) { return {a[0] + b[0], a[1] + b[1], a[2] + b[2]}; }
Rgb operator*(const Rgb& a, const Rgb& b) { return {a[0] * b[0], a[1] * b[1], a[2] * b[2]}; }
Rgb mix(const Rgb& a, const Rgb& b, double t) { return (1 - t) * a + t * b; }

constexpr Rgb sky_zenith = Palette::sky_zenith, sky_horizon = Palette::sky_horizon;
constexpr Rgb ground_light = Palette::ground_light, ground_dark = Palette::ground_dark;
constexpr Rgb collider_color = Palette::collider;

// What a geometry ID is.
struct GeomInfo {
  enum Kind { surface, tube, sphere, collider } kind = surface;
  std::size_t object = 0;  // object index (surface, tube); shape index (collider)
};

// A capsule: a cylinder between two hemispheres, `around` segments and `rings` per hemisphere.
ColliderShape capsule_shape(const Vec3& a, const Vec3& b, Real radius) {
  constexpr int around = 48, rings = 12;
  ColliderShape s;
  s.smooth = true;
  const Vec3 axis = b - a;
  const Vec3 w = axis.norm() > 0 ? Vec3(axis.normalized()) : Vec3::UnitY();
  const Vec3 u = w.cross(std::abs(w.x()) < 0.9 ? Vec3::UnitX() : Vec3::UnitZ()).normalized(), v = w.cross(u);
  // 2 (rings + 1) circles from the pole below a to the pole above b (the two equators make the
  // cylinder).
  for (int half = 0; half < 2; ++half)
    for (int i = 0; i <= rings; ++i) {
      const double phi = (double(i) / rings - 1 + half) * std::numbers::pi / 2;  // -pi/2 .. 0, then 0 .. pi/2
      const Vec3& c = half == 0 ? a : b;
      for (int k = 0; k < around; ++k) {
        const double theta = 2 * std::numbers::pi * k / around;
        s.vertices.push_back(c + radius * (std::cos(phi) * (std::cos(theta) * u + std::sin(theta) * v) + std::sin(phi) * w));
      }
    }
  const unsigned circles = 2 * (rings + 1);
  for (unsigned r = 0; r + 1 < circles; ++r)
    for (unsigned k = 0; k < unsigned(around); ++k) {
      const unsigned k1 = (k + 1) % unsigned(around);
      const unsigned p = r * around + k, q = r * around + k1, p2 = (r + 1) * around + k, q2 = (r + 1) * around + k1;
      s.triangles.push_back({p, q, q2});
      s.triangles.push_back({p, q2, p2});
    }
  return s;
}

// A box: its 12 triangles, outward.
ColliderShape box_shape(const Vec3& center, const Vec3& half, const Mat3& rotation) {
  ColliderShape s;
  for (int k = 0; k < 8; ++k)
    s.vertices.push_back(center + rotation * Vec3((k & 1) ? half.x() : -half.x(), (k & 2) ? half.y() : -half.y(),
                                                  (k & 4) ? half.z() : -half.z()));
  s.triangles = {{0, 2, 3}, {0, 3, 1}, {4, 5, 7}, {4, 7, 6}, {0, 1, 5}, {0, 5, 4},
                 {2, 6, 7}, {2, 7, 3}, {0, 4, 6}, {0, 6, 2}, {1, 3, 7}, {1, 7, 5}};
  return s;
}

// A sphere: `rings` circles of latitude between the poles, `around` segments each.
ColliderShape sphere_shape(const Vec3& center, Real radius) {
  constexpr int around = 48, rings = 24;
  ColliderShape s;
  s.smooth = true;
  for (int i = 0; i <= rings; ++i) {
    const double theta = std::numbers::pi * i / rings;
    for (int k = 0; k < around; ++k) {
      const double phi = 2 * std::numbers::pi * k / around;
      s.vertices.push_back(center + radius * Vec3(std::sin(theta) * std::cos(phi), std::cos(theta),
                                                  std::sin(theta) * std::sin(phi)));
    }
  }
  for (unsigned r = 0; r < unsigned(rings); ++r)
    for (unsigned k = 0; k < unsigned(around); ++k) {
      const unsigned k1 = (k + 1) % unsigned(around);
      const unsigned p = r * around + k, q = r * around + k1, p2 = (r + 1) * around + k, q2 = (r + 1) * around + k1;
      s.triangles.push_back({p, q, q2});  // outward: (q - p) x (p2 - p) points away from the centre
      s.triangles.push_back({p, q2, p2});
    }
  return s;
}

using Plane = Stage::Plane;

// "Nice" checker size: 1, 2 or 5 times a power of ten, about a fifth of the scene's size.
double checker_size(double scene_radius) {
  const double target = scene_radius / 2.5;
  const double p = std::pow(10.0, std::floor(std::log10(target)));
  for (double m : {1.0, 2.0, 5.0})
    if (m * p >= target / 1.6) return m * p;
  return 10 * p;
}

struct EmbreeScene {
  RTCScene scene = nullptr;
  ~EmbreeScene() { if (scene) rtcReleaseScene(scene); }
};

}  // namespace

std::vector<ColliderShape> collider_shapes(const Model& model, bool spheres) {
  std::vector<ColliderShape> shapes;
  for (std::size_t i = 0; i < model.colliders.size(); ++i) {
    const Collider& c = model.colliders[i];
    ColliderShape s;
    switch (c.type) {
      case ColliderType::plane: continue;  // the ground
      case ColliderType::sphere:
        if (!spheres) continue;
        s = sphere_shape(c.center, c.radius);
        break;
      case ColliderType::capsule: s = capsule_shape(c.a, c.b, c.radius); break;
      case ColliderType::box: s = box_shape(c.center, c.half_size, c.rotation); break;
      case ColliderType::mesh:
        s.vertices = c.mesh->vertices;
        for (const auto& t : c.mesh->triangles) s.triangles.push_back({unsigned(t[0]), unsigned(t[1]), unsigned(t[2])});
        break;
    }
    s.collider = i;
    shapes.push_back(std::move(s));
  }
  return shapes;
}

void pose_collider_shape(const Model& model, const ColliderShape& shape, Real time, std::vector<Vec3>& world) {
  const Collider& c = model.colliders[shape.collider];
  Mat3 R;
  Vec3 T;
  collision::pose_at(model, c, time, R, T);
  if (c.mesh_frames) collision::mesh_vertices_at(c, time, world);
  else world = shape.vertices;
  for (auto& x : world) x = c.reference + R * (x - c.reference) + T;
}

bool needs_all_frames(const RenderSetup& setup) {
  if (!setup.camera) return true;  // the camera is fitted to the whole sequence
  for (const auto& c : setup.colliders)
    if (c.type == ColliderType::plane) return false;
  return true;  // the ground goes below the lowest point of all frames
}

std::array<float, 3> object_color(std::size_t index) {
  static const std::array<float, 3> palette[] = {
      {0.85f, 0.33f, 0.10f},  // orange
      {0.12f, 0.35f, 0.80f},  // blue
      {0.20f, 0.62f, 0.28f},  // green
      {0.60f, 0.22f, 0.62f},  // purple
      {0.85f, 0.70f, 0.12f},  // yellow
      {0.10f, 0.62f, 0.65f},  // teal
  };
  return palette[index % std::size(palette)];
}

Stage make_stage(const RenderSetup& setup, const Camera& camera, const Bounds& bounds) {
  Stage st;
  const Vec3 lo = bounds.empty() ? Vec3::Zero() : bounds.lo, hi = bounds.empty() ? Vec3::Zero() : bounds.hi;
  // The scene's size sets the checker, the fog and the ray offsets: the half-height of the view
  // at the target for a scene camera (then frames can be drawn before the sequence is known),
  // else half the diagonal of all frames' bounds.
  st.scene_radius = std::max(setup.camera ? (camera.target - camera.position).norm() * std::tan(camera.fov * std::numbers::pi / 360)
                                          : (hi - lo).norm() / 2,
                             1e-3);
  st.checker = checker_size(st.scene_radius);
  st.fog_distance = 12 * st.scene_radius;
  const Vec3 up = setup.up.normalized();
  auto add_plane = [&](const Vec3& point, const Vec3& normal) {
    Plane p{point, normal.normalized(), {}, {}};
    p.u = p.normal.cross(std::abs(p.normal.x()) < 0.9 ? Vec3::UnitX() : Vec3::UnitZ()).normalized();
    p.v = p.normal.cross(p.u);
    st.planes.push_back(p);
  };
  for (const auto& c : setup.colliders)
    if (c.type == ColliderType::plane) add_plane(c.point, c.normal);
  if (st.planes.empty() && !bounds.empty()) {  // a ground just below everything (needs_all_frames)
    double lowest = std::numeric_limits<double>::max();
    for (int k = 0; k < 8; ++k) {
      const Vec3 corner((k & 1) ? hi.x() : lo.x(), (k & 2) ? hi.y() : lo.y(), (k & 4) ? hi.z() : lo.z());
      lowest = std::min(lowest, corner.dot(up));
    }
    add_plane((lowest - 0.04 * st.scene_radius) * up, up);
  }
  Vec3 right, true_up, forward;
  camera.basis(right, true_up, forward);
  // Key light from above, over the camera's right shoulder; fill from the left.
  st.key = (1.0 * up + 0.45 * right - 0.35 * forward).normalized();
  st.fill = (0.35 * up - 0.8 * right - 0.3 * forward).normalized();
  return st;
}

struct Renderer::Impl {
  RenderSetup setup;
  Model colliders;  // the setup's colliders as the collide stage poses them (build_model)
  std::vector<ColliderShape> shapes;
  Camera camera;
  int threads = 0;
  RTCDevice device = nullptr;
  std::vector<Plane> planes;
  double scene_radius = 1, eps = 1e-4, checker = 0.1, fog_distance = 10, tube_radius = 0.01;
  Vec3 key, fill;  // directions towards the lights
  ~Impl() { if (device) rtcReleaseDevice(device); }
};

Renderer::Renderer(const RenderSetup& setup, const Camera& camera, const Bounds& bounds, int threads)
    : impl_(std::make_unique<Impl>()) {
  Impl& m = *impl_;
  m.setup = setup;
  m.camera = camera;
  m.threads = threads;
  // The colliders through build_model: their motions, and their meshes read and placed as the
  // simulation placed them (a missing mesh file is an InputError naming it).
  SceneDesc colliders;
  colliders.colliders = setup.colliders;
  m.colliders = build_model(colliders);
  m.shapes = collider_shapes(m.colliders, false);  // spheres: Embree's own
  // One build thread: the BVH (and with it every hit) is the same on every run.
  m.device = rtcNewDevice("threads=1,set_affinity=0");
  if (!m.device) throw std::runtime_error("Embree: cannot create a device (error " + std::to_string(rtcGetDeviceError(nullptr)) + ")");
  const Stage stage = make_stage(setup, camera, bounds);
  m.planes = stage.planes;
  m.scene_radius = stage.scene_radius;
  m.eps = 1e-4 * m.scene_radius;
  m.checker = stage.checker;
  m.fog_distance = stage.fog_distance;
  m.key = stage.key;
  m.fill = stage.fill;
  // Ropes as tubes at least ~1.5 pixels wide at the target's distance.
  const double pixel = 2 * (camera.target - camera.position).norm() * std::tan(camera.fov * std::numbers::pi / 360) /
                       camera.height;
  m.tube_radius = 1.5 * pixel;
}

Renderer::~Renderer() = default;

const Camera& Renderer::camera() const { return impl_->camera; }

Image Renderer::render(const RenderMesh& frame, Real time) const {
  const Impl& m = *impl_;
  EmbreeScene es;
  es.scene = rtcNewScene(m.device);
  rtcSetSceneFlags(es.scene, RTC_SCENE_FLAG_ROBUST);
  std::vector<GeomInfo> geoms;
  std::vector<std::vector<Vec3>> normals;  // per surface geometry, per object vertex
  auto attach = [&](RTCGeometry g, GeomInfo info) {
    rtcCommitGeometry(g);
    const unsigned id = rtcAttachGeometry(es.scene, g);
    rtcReleaseGeometry(g);
    if (geoms.size() <= id) geoms.resize(id + 1);
    geoms[id] = info;
    return id;
  };
  std::vector<std::size_t> normal_slot;  // geometry id -> index into normals
  for (std::size_t oi = 0; oi < frame.objects.size(); ++oi) {
    const auto& o = frame.objects[oi];
    if (!o.triangles.empty()) {
      // Per-vertex normals: area-weighted sums of the face normals (object-local vertices).
      std::vector<Vec3> n(o.vertex_count, Vec3::Zero());
      RTCGeometry g = rtcNewGeometry(m.device, RTC_GEOMETRY_TYPE_TRIANGLE);
      auto* vb = static_cast<float*>(rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3,
                                                             3 * sizeof(float), std::size_t(o.vertex_count)));
      auto* ib = static_cast<unsigned*>(rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3,
                                                                3 * sizeof(unsigned), o.triangles.size()));
      for (Index i = 0; i < o.vertex_count; ++i)
        for (int k = 0; k < 3; ++k) vb[3 * i + k] = static_cast<float>(frame.positions[o.first_vertex + i][k]);
      for (std::size_t t = 0; t < o.triangles.size(); ++t) {
        const auto& tri = o.triangles[t];
        const Vec3 face = (frame.positions[tri[1]] - frame.positions[tri[0]])
                              .cross(frame.positions[tri[2]] - frame.positions[tri[0]]);
        for (int k = 0; k < 3; ++k) {
          ib[3 * t + k] = static_cast<unsigned>(tri[k] - o.first_vertex);
          n[tri[k] - o.first_vertex] += face;
        }
      }
      for (auto& v : n) if (v.norm() > 0) v.normalize();
      const unsigned id = attach(g, {GeomInfo::surface, oi});
      if (normal_slot.size() <= id) normal_slot.resize(id + 1);
      normal_slot[id] = normals.size();
      normals.push_back(std::move(n));
    }
    for (const auto& line : o.polylines) {
      if (line.size() < 2) continue;
      double radius = m.tube_radius;
      for (const auto& so : m.setup.objects)
        if (so.name == o.name && so.radius > radius) radius = so.radius;
      RTCGeometry g = rtcNewGeometry(m.device, RTC_GEOMETRY_TYPE_ROUND_LINEAR_CURVE);
      auto* vb = static_cast<float*>(rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT4,
                                                             4 * sizeof(float), line.size()));
      auto* ib = static_cast<unsigned*>(rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT,
                                                                sizeof(unsigned), line.size() - 1));
      for (std::size_t i = 0; i < line.size(); ++i) {
        for (int k = 0; k < 3; ++k) vb[4 * i + k] = static_cast<float>(frame.positions[line[i]][k]);
        vb[4 * i + 3] = static_cast<float>(radius);
      }
      for (std::size_t i = 0; i + 1 < line.size(); ++i) ib[i] = static_cast<unsigned>(i);
      attach(g, {GeomInfo::tube, oi});
    }
  }
  // Spheres at their centres at `time` (a sphere's motion turns it about its centre).
  struct Ball {
    Vec3 center;
    Real radius;
  };
  std::vector<Ball> spheres;
  for (const Collider& c : m.colliders.colliders)
    if (c.type == ColliderType::sphere) {
      Mat3 R;
      Vec3 T;
      collision::pose_at(m.colliders, c, time, R, T);
      spheres.push_back({c.center + T, c.radius});
    }
  if (!spheres.empty()) {
    RTCGeometry g = rtcNewGeometry(m.device, RTC_GEOMETRY_TYPE_SPHERE_POINT);
    auto* vb = static_cast<float*>(rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT4,
                                                           4 * sizeof(float), spheres.size()));
    for (std::size_t i = 0; i < spheres.size(); ++i) {
      for (int k = 0; k < 3; ++k) vb[4 * i + k] = static_cast<float>(spheres[i].center[k]);
      vb[4 * i + 3] = static_cast<float>(spheres[i].radius);
    }
    attach(g, {GeomInfo::sphere, 0});
  }
  // Capsules, boxes and meshes posed at `time` (a deforming mesh's vertices interpolated as the
  // collide stage does): world = reference + R (x - reference) + T.
  std::vector<std::vector<Vec3>> shape_normals(m.shapes.size());
  std::vector<Vec3> defined;
  for (std::size_t si = 0; si < m.shapes.size(); ++si) {
    const ColliderShape& s = m.shapes[si];
    pose_collider_shape(m.colliders, s, time, defined);
    RTCGeometry g = rtcNewGeometry(m.device, RTC_GEOMETRY_TYPE_TRIANGLE);
    auto* vb = static_cast<float*>(rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3,
                                                           3 * sizeof(float), defined.size()));
    auto* ib = static_cast<unsigned*>(rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3,
                                                              3 * sizeof(unsigned), s.triangles.size()));
    for (std::size_t i = 0; i < defined.size(); ++i)
      for (int k = 0; k < 3; ++k) vb[3 * i + k] = static_cast<float>(defined[i][k]);
    if (s.smooth) shape_normals[si].assign(defined.size(), Vec3::Zero());
    for (std::size_t t = 0; t < s.triangles.size(); ++t) {
      const auto& tri = s.triangles[t];
      for (int k = 0; k < 3; ++k) ib[3 * t + k] = tri[k];
      if (s.smooth) {
        const Vec3 face = (defined[tri[1]] - defined[tri[0]]).cross(defined[tri[2]] - defined[tri[0]]);
        for (int k = 0; k < 3; ++k) shape_normals[si][tri[k]] += face;
      }
    }
    for (auto& n : shape_normals[si]) if (n.norm() > 0) n.normalize();
    attach(g, {GeomInfo::collider, si});
  }
  rtcCommitScene(es.scene);

  const Camera& cam = m.camera;
  Vec3 right, true_up, forward;
  cam.basis(right, true_up, forward);
  const double tan_half = std::tan(cam.fov * std::numbers::pi / 360);
  const double aspect = double(cam.width) / double(cam.height);
  const Vec3 up = m.setup.up.normalized();

  auto occluded = [&](const Vec3& from, const Vec3& dir) {
    RTCIntersectContext ctx;
    rtcInitIntersectContext(&ctx);
    RTCRay ray;
    ray.org_x = float(from.x()), ray.org_y = float(from.y()), ray.org_z = float(from.z());
    ray.dir_x = float(dir.x()), ray.dir_y = float(dir.y()), ray.dir_z = float(dir.z());
    ray.tnear = 0, ray.tfar = std::numeric_limits<float>::infinity();
    ray.mask = 0xffffffffu, ray.flags = 0, ray.time = 0, ray.id = 0;
    rtcOccluded1(es.scene, &ctx, &ray);
    return ray.tfar < 0;
  };
  auto sky = [&](const Vec3& dir) {
    const double h = std::clamp(dir.dot(up), 0.0, 1.0);
    return mix(sky_horizon, sky_zenith, std::sqrt(h));
  };
  // Lambert (key with shadow, fill) + hemisphere ambient + Blinn-Phong highlight; `n` faces
  // the viewer.
  auto shade = [&](const Vec3& p, const Vec3& n, const Vec3& view, const Rgb& albedo, double shininess,
                   double specular) {
    const double up_amount = 0.5 + 0.5 * n.dot(up);
    const Rgb ambient = 0.32 * mix(ground_dark, sky_zenith + Rgb{0.3, 0.3, 0.3}, up_amount);
    Rgb light = ambient;
    const double nk = n.dot(m.key);
    double spec = 0;
    if (nk > 0 && !occluded(p + m.eps * n, m.key)) {
      light = light + (0.95 * nk) * Rgb{1.0, 0.97, 0.92};
      const Vec3 h = (m.key - view).normalized();
      spec = specular * std::pow(std::max(0.0, n.dot(h)), shininess);
    }
    const double nf = n.dot(m.fill);
    if (nf > 0) light = light + (0.30 * nf) * Rgb{0.85, 0.9, 1.0};
    return albedo * light + Rgb{spec, spec, spec};
  };

  // The colour seen along `dir`; `id` says what was hit (-1 sky, -2 - k plane k, else geometry).
  auto trace = [&](const Vec3& dir, int& id) -> Rgb {
    RTCIntersectContext ctx;
    rtcInitIntersectContext(&ctx);
    RTCRayHit rh;
    rh.ray.org_x = float(cam.position.x()), rh.ray.org_y = float(cam.position.y()), rh.ray.org_z = float(cam.position.z());
    rh.ray.dir_x = float(dir.x()), rh.ray.dir_y = float(dir.y()), rh.ray.dir_z = float(dir.z());
    rh.ray.tnear = 0, rh.ray.tfar = std::numeric_limits<float>::infinity();
    rh.ray.mask = 0xffffffffu, rh.ray.flags = 0, rh.ray.time = 0, rh.ray.id = 0;
    rh.hit.geomID = RTC_INVALID_GEOMETRY_ID, rh.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
    rtcIntersect1(es.scene, &ctx, &rh);
    double t_hit = rh.hit.geomID != RTC_INVALID_GEOMETRY_ID ? double(rh.ray.tfar) : std::numeric_limits<double>::infinity();
    // The nearest plane in front of the camera.
    const Plane* plane = nullptr;
    double t_plane = std::numeric_limits<double>::infinity();
    for (const auto& pl : m.planes) {
      const double denom = dir.dot(pl.normal);
      if (std::abs(denom) < 1e-12) continue;
      const double t = (pl.point - cam.position).dot(pl.normal) / denom;
      if (t > 0 && t < t_plane) { t_plane = t; plane = &pl; }
    }
    if (plane && t_plane < t_hit) {
      id = -2 - int(plane - m.planes.data());
      const Vec3 p = cam.position + t_plane * dir;
      Vec3 n = plane->normal;
      if (n.dot(dir) > 0) n = -n;
      const Vec3 d = p - plane->point;
      const long long cu = static_cast<long long>(std::floor(d.dot(plane->u) / m.checker));
      const long long cv = static_cast<long long>(std::floor(d.dot(plane->v) / m.checker));
      const Rgb albedo = ((cu + cv) & 1) ? ground_dark : ground_light;
      const Rgb c = shade(p, n, dir, albedo, 16, 0.0);
      const double fog = 1 - std::exp(-t_plane / m.fog_distance);
      return mix(c, sky_horizon, fog * fog);
    }
    id = rh.hit.geomID == RTC_INVALID_GEOMETRY_ID ? -1 : int(rh.hit.geomID);
    if (id == -1) return sky(dir);
    const Vec3 p = cam.position + t_hit * dir;
    const GeomInfo& g = geoms[rh.hit.geomID];
    Vec3 ng(rh.hit.Ng_x, rh.hit.Ng_y, rh.hit.Ng_z);
    Vec3 n;
    Rgb albedo;
    if (g.kind == GeomInfo::sphere) {
      n = (p - spheres[rh.hit.primID].center).normalized();
      ng = n;
      albedo = collider_color;
    } else if (g.kind == GeomInfo::collider) {
      const ColliderShape& s = m.shapes[g.object];
      const auto& nv = shape_normals[g.object];
      albedo = collider_color;
      n = ng;
      if (s.smooth) {
        const auto& tri = s.triangles[rh.hit.primID];
        const double u = rh.hit.u, v = rh.hit.v;
        const Vec3 ns = (1 - u - v) * nv[tri[0]] + u * nv[tri[1]] + v * nv[tri[2]];
        if (ns.norm() > 0) n = ns;
      }
    } else {
      const auto base = object_color(g.object);
      albedo = {base[0], base[1], base[2]};
      if (g.kind == GeomInfo::surface) {
        const auto& tri = frame.objects[g.object].triangles[rh.hit.primID];
        const auto& nv = normals[normal_slot[rh.hit.geomID]];
        const Index first = frame.objects[g.object].first_vertex;
        const double u = rh.hit.u, v = rh.hit.v;
        n = (1 - u - v) * nv[tri[0] - first] + u * nv[tri[1] - first] + v * nv[tri[2] - first];
        if (!(n.norm() > 0)) n = ng;
      } else {
        n = ng;
      }
    }
    if (ng.norm() > 0) ng.normalize();
    if (n.norm() > 0) n.normalize();
    // Two-sided: the face the ray sees. Back faces of cloth are a little darker.
    if (ng.dot(dir) > 0) {
      ng = -ng;
      if (g.kind == GeomInfo::surface) albedo = 0.72 * albedo;
    }
    if (n.dot(ng) < 0) n = -n;
    const bool solid = g.kind == GeomInfo::sphere || g.kind == GeomInfo::collider;
    return shade(p + m.eps * ng, n, dir, albedo, 40, solid ? 0.15 : 0.08);
  };

  // Adaptive anti-aliasing: one ray through each pixel centre; where a pixel's centre sample
  // differs from a neighbour's (another object, or a colour step of more than 1/64), the pixel
  // is the mean of 2x2 stratified samples instead. Both passes read only the first pass's
  // results, so the image is the same for every thread count and schedule.
  const int W = cam.width, H = cam.height;
  auto ray = [&](double px, double py) {
    const double sx = (2 * px / W - 1) * tan_half * aspect;
    const double sy = (1 - 2 * py / H) * tan_half;
    return (forward + sx * right + sy * true_up).normalized();
  };
  std::vector<Rgb> centre(std::size_t(W) * std::size_t(H));
  std::vector<int> centre_id(centre.size());
  const int nthreads = m.threads > 0 ? m.threads : omp_get_max_threads();
#pragma omp parallel for schedule(dynamic, 4) num_threads(nthreads)
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      const std::size_t i = std::size_t(y) * std::size_t(W) + std::size_t(x);
      centre[i] = trace(ray(x + 0.5, y + 0.5), centre_id[i]);
    }
  Image img;
  img.width = W;
  img.height = H;
  img.rgb.assign(std::size_t(W) * std::size_t(H) * 3, 0);
  static constexpr double offsets[4][2] = {{0.25, 0.25}, {0.75, 0.25}, {0.25, 0.75}, {0.75, 0.75}};
#pragma omp parallel for schedule(dynamic, 4) num_threads(nthreads)
  for (int y = 0; y < H; ++y) {
    for (int x = 0; x < W; ++x) {
      const std::size_t i = std::size_t(y) * std::size_t(W) + std::size_t(x);
      bool edge = false;
      for (const auto& [dx, dy] : {std::pair{-1, 0}, std::pair{1, 0}, std::pair{0, -1}, std::pair{0, 1}}) {
        const int nx = x + dx, ny = y + dy;
        if (nx < 0 || nx >= W || ny < 0 || ny >= H) continue;
        const std::size_t j = std::size_t(ny) * std::size_t(W) + std::size_t(nx);
        if (centre_id[j] != centre_id[i] || std::abs(centre[j][0] - centre[i][0]) > 1.0 / 64 ||
            std::abs(centre[j][1] - centre[i][1]) > 1.0 / 64 || std::abs(centre[j][2] - centre[i][2]) > 1.0 / 64)
          edge = true;
      }
      Rgb c = centre[i];
      if (edge) {
        c = {0, 0, 0};
        int id = 0;
        for (const auto& o : offsets) c = c + 0.25 * trace(ray(x + o[0], y + o[1]), id);
      }
      for (int k = 0; k < 3; ++k) {
        const double linear = std::clamp(c[k], 0.0, 1.0);
        img.rgb[3 * i + k] = static_cast<std::uint8_t>(std::lround(255 * std::pow(linear, 1 / 2.2)));
      }
    }
  }
  return img;
}

}  // namespace taut
