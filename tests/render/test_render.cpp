// The renderer: what the camera projects is what the picture shows, fitted cameras frame the
// whole sequence, pictures do not depend on the thread count, render.json round-trips.
#include <taut/taut.hpp>

#include "fp_traps.hpp"
#include "test_util.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>

namespace taut {
namespace {

// A horizontal 1 m cloth at y = 0.5 over a ground plane, a sphere collider beside it.
const char* kScene = R"({
  "name": "render_test", "frames": 0,
  "objects": [{"name": "cloth", "type": "cloth", "size": [1, 1], "resolution": [8, 8],
               "center": [0, 0.5, 0], "normal": [0, 1, 0], "material": {"density": 0.2}},
              {"name": "rope", "type": "rope", "start": [-0.5, 0.9, 0.3], "end": [0.5, 0.9, 0.3],
               "segments": 10, "material": {"density": 0.1, "radius": 0.02}}],
  "colliders": [{"type": "plane", "point": [0, 0, 0], "normal": [0, 1, 0]},
                {"type": "sphere", "center": [1.2, 0.3, 0], "radius": 0.3}],
  "camera": {"position": [0, 1.5, 3], "target": [0, 0.5, 0], "fov": 40}
})";

struct Rendered {
  SceneDesc scene;
  RenderSetup setup;
  RenderMesh mesh;
  Camera camera;
  Image image;
};

Rendered render_scene(const std::string& json, int width, int height, int threads = 0) {
  Rendered r;
  r.scene = test::scene_from_json(json);
  const Model model = build_model(r.scene);
  r.setup = render_setup(r.scene);
  r.mesh = render_mesh(model, initial_state(model));
  const Bounds bounds = frame_bounds(r.setup, {r.mesh});
  r.camera = make_camera(r.setup, bounds, width, height);
  r.image = Renderer(r.setup, r.camera, bounds, threads).render(r.mesh);
  return r;
}

std::array<int, 3> pixel_at(const Rendered& r, const Vec3& world) {
  const auto p = r.camera.project(world);
  EXPECT_TRUE(p.has_value());
  const int x = int(std::floor((*p)[0])), y = int(std::floor((*p)[1]));
  EXPECT_TRUE(x >= 0 && x < r.image.width && y >= 0 && y < r.image.height) << x << "," << y;
  const auto c = r.image.pixel(std::clamp(x, 0, r.image.width - 1), std::clamp(y, 0, r.image.height - 1));
  return {c[0], c[1], c[2]};
}

bool is_orange(const std::array<int, 3>& c) { return c[0] > c[1] + 30 && c[1] > c[2] + 15; }  // object 0
bool is_blue(const std::array<int, 3>& c) { return c[2] > c[0] + 40 && c[2] > c[1] + 20; }    // object 1
bool is_grey(const std::array<int, 3>& c) {
  return std::abs(c[0] - c[1]) < 20 && std::abs(c[1] - c[2]) < 20 && std::abs(c[0] - c[2]) < 25;
}

TEST(Render, ProjectedPointsShowTheirObject) {
  const taut_test::FpTrapsOff third_party_fp;  // Embree's SIMD ray traversal computes NaN lanes by design
  const Rendered r = render_scene(kScene, 320, 240);
  // The cloth's centre particle, a rope particle, a ground point in front of everything, the
  // sphere's nearest point to the camera.
  const Vec3 cloth_centre(0, 0.5, 0);
  EXPECT_TRUE(is_orange(pixel_at(r, cloth_centre)));
  const auto rope = pixel_at(r, Vec3(0, 0.9, 0.3));
  EXPECT_TRUE(is_blue(rope)) << rope[0] << " " << rope[1] << " " << rope[2];
  const auto ground = pixel_at(r, Vec3(0.2, 0, 0.9));
  EXPECT_TRUE(is_grey(ground)) << ground[0] << " " << ground[1] << " " << ground[2];
  const Vec3 sphere_front = Vec3(1.2, 0.3, 0) + 0.3 * (r.camera.position - Vec3(1.2, 0.3, 0)).normalized();
  const auto sphere = pixel_at(r, sphere_front);
  EXPECT_TRUE(is_grey(sphere) && !is_orange(sphere)) << sphere[0] << " " << sphere[1] << " " << sphere[2];
  // The top row looks above the horizon: sky, blue over red, and no object colour.
  const auto top = r.image.pixel(r.image.width / 2, 0);
  EXPECT_GT(int(top[2]), int(top[0]) + 15);
  EXPECT_FALSE(is_orange({top[0], top[1], top[2]}));
  // The same cloth point is not orange once the cloth is moved away.
  const Rendered moved = render_scene(std::string(kScene).replace(std::string(kScene).find("[0, 0.5, 0], \"normal\""), 11,
                                                                  "[0, 0.5, -9]"),
                                      320, 240);
  EXPECT_FALSE(is_orange(pixel_at(moved, cloth_centre)));
}

TEST(Render, CameraProjectionInvertsThePixelRays) {
  Camera cam;
  cam.position = Vec3(1, 2, 3);
  cam.target = Vec3(0, 0.5, 0);
  cam.fov = 30;
  cam.width = 200;
  cam.height = 100;
  Vec3 right, up, forward;
  cam.basis(right, up, forward);
  const double t = std::tan(cam.fov * M_PI / 360), aspect = 2.0;
  for (double px : {0.5, 37.25, 199.5})
    for (double py : {0.5, 50.0, 99.5}) {
      const Vec3 dir = forward + (2 * px / cam.width - 1) * t * aspect * right + (1 - 2 * py / cam.height) * t * up;
      const auto p = cam.project(cam.position + 2.5 * dir);
      ASSERT_TRUE(p);
      EXPECT_NEAR((*p)[0], px, 1e-9);
      EXPECT_NEAR((*p)[1], py, 1e-9);
    }
  EXPECT_FALSE(cam.project(cam.position - forward));  // behind the camera
  EXPECT_NEAR(right.dot(up), 0, 1e-15);
  EXPECT_NEAR(right.dot(Vec3::UnitY()), 0, 1e-15);  // no roll: right stays horizontal
}

TEST(Render, FittedCameraFramesEveryFrame) {
  // Two "frames" far apart: every corner of their joint bounds projects into the picture.
  RenderSetup setup;
  RenderMesh a, b;
  a.positions = {Vec3(0, 0, 0), Vec3(1, 0.2, 0), Vec3(0, 0.3, 1)};
  b.positions = {Vec3(3, -2, 1), Vec3(2.5, 1, -1), Vec3(3, 0, 0)};
  a.objects = b.objects = {RenderMesh::Object{"o", 0, 3, {{0, 1, 2}}, {}}};
  const Bounds bounds = frame_bounds(setup, {a, b});
  for (const auto& [w, h] : {std::pair{640, 480}, std::pair{200, 400}}) {
    const Camera cam = make_camera(setup, bounds, w, h);
    for (int k = 0; k < 8; ++k) {
      const Vec3 corner((k & 1) ? bounds.hi.x() : bounds.lo.x(), (k & 2) ? bounds.hi.y() : bounds.lo.y(),
                        (k & 4) ? bounds.hi.z() : bounds.lo.z());
      const auto p = cam.project(corner);
      ASSERT_TRUE(p);
      EXPECT_GE((*p)[0], 0);
      EXPECT_LE((*p)[0], w);
      EXPECT_GE((*p)[1], 0);
      EXPECT_LE((*p)[1], h);
    }
  }
}

TEST(Render, PicturesDoNotDependOnThreadsAndAreNotBlank) {
  const taut_test::FpTrapsOff third_party_fp;  // Embree's SIMD ray traversal computes NaN lanes by design
  const Rendered one = render_scene(kScene, 160, 120, 1);
  const Rendered two = render_scene(kScene, 160, 120, 2);
  ASSERT_EQ(one.image.rgb.size(), std::size_t(160 * 120 * 3));
  EXPECT_EQ(one.image.rgb, two.image.rgb);
  double mean = 0, var = 0;
  for (auto v : one.image.rgb) mean += v;
  mean /= double(one.image.rgb.size());
  for (auto v : one.image.rgb) var += (v - mean) * (v - mean);
  EXPECT_GT(std::sqrt(var / double(one.image.rgb.size())), 20.0);
}

TEST(Render, SetupJsonRoundTrips) {
  const SceneDesc scene = test::scene_from_json(kScene);
  const RenderSetup s = render_setup(scene);
  const RenderSetup t = parse_render_setup(render_setup_json(s), "render.json");
  EXPECT_EQ(render_setup_json(t), render_setup_json(s));
  ASSERT_TRUE(t.camera);
  EXPECT_EQ(t.camera->position, scene.camera->position);
  ASSERT_EQ(t.colliders.size(), 2u);
  EXPECT_EQ(t.colliders[1].radius, 0.3);
  EXPECT_EQ(t.up, Vec3(0, 1, 0));
  ASSERT_EQ(t.objects.size(), 2u);
  EXPECT_EQ(t.objects[1].type, ObjectType::rope);
  EXPECT_EQ(t.objects[1].radius, 0.02);
  try {
    parse_render_setup(R"({"format": "taut render setup 1", "scene": "x", "dt": 0.1, "frames": 2, "up": [0, 1]})",
                       "d/render.json");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_EQ(e.where(), "d/render.json:up");
  }
}

// Capsules, boxes and meshes are drawn, and a collider with a motion is drawn where its
// motion puts it at the frame's time (Renderer::render's `time`): a capsule that moves 2 m to
// the right over 1 s, a static box, the torus mesh (R = 0.3, r = 0.12, turned to face the
// camera), all against the sky (the camera looks up at them). render.json carries
// every key they need (the mesh by absolute path, the motion keys) and round-trips.
TEST(Render, CollidersOfEveryShapeAreDrawnWhereTheirMotionPutsThem) {
  const taut_test::FpTrapsOff third_party_fp;  // Embree's SIMD ray traversal computes NaN lanes by design
  const std::string torus = std::string(TAUT_SOURCE_DIR) + "/scenes/torus.obj";
  const SceneDesc scene = test::scene_from_json(R"({"name": "shapes", "frames": 60, "dt": 0.016666666666666666,
    "objects": [{"name": "cloth", "type": "cloth", "size": [0.2, 0.2], "resolution": [2, 2], "center": [0, 0.2, 0],
                 "normal": [0, 1, 0], "material": {"density": 0.2}}],
    "colliders": [{"type": "capsule", "a": [-1, 1.3, 0], "b": [-1, 1.7, 0], "radius": 0.15,
                   "motion": [{"time": 0}, {"time": 1, "translate": [2, 0, 0]}]},
                  {"type": "box", "center": [0, 2.3, 0], "size": [0.3, 0.3, 0.3], "rotate": [0, 45, 0]},
                  {"type": "mesh", "file": ")" + torus + R"(", "translate": [0, 1.5, 0],
                   "rotate": [90, 0, 0]}],
    "camera": {"position": [0, 1.2, 5], "target": [0, 1.7, 0], "fov": 45}})");
  const Model model = build_model(scene);
  const RenderSetup setup = parse_render_setup(render_setup_json(render_setup(scene)), "render.json");
  EXPECT_EQ(render_setup_json(setup), render_setup_json(render_setup(scene)));
  ASSERT_EQ(setup.colliders.size(), 3u);
  EXPECT_EQ(setup.colliders[0].motion.size(), 2u);
  EXPECT_TRUE(std::filesystem::path(setup.colliders[2].file).is_absolute());
  const RenderMesh mesh = render_mesh(model, initial_state(model));
  const Bounds bounds = frame_bounds(setup, {mesh});
  Rendered r;
  r.camera = make_camera(setup, bounds, 320, 240);
  const Renderer renderer(setup, r.camera, bounds, 1);
  // A collider is grey (a shaded side slightly blue from the sky's ambient light), the sky
  // bright and blue over red; print what was seen when it is neither.
  auto sky = [](const std::array<int, 3>& c) { return c[2] > c[0] + 15 && c[2] >= 200; };
  auto text = [](const std::array<int, 3>& c) {
    return std::to_string(c[0]) + " " + std::to_string(c[1]) + " " + std::to_string(c[2]);
  };
  auto collider = [&](const Vec3& p) {
    const auto c = pixel_at(r, p);
    EXPECT_TRUE(is_grey(c) && !sky(c)) << "(" << p.transpose() << "): " << text(c);
  };
  auto background = [&](const Vec3& p) {
    const auto c = pixel_at(r, p);
    EXPECT_TRUE(sky(c)) << "(" << p.transpose() << "): " << text(c);
  };
  const Vec3 left(-1, 1.5, 0.15), right(1, 1.5, 0.15), box(0, 2.3, 0.25), ring(0.3, 1.5, 0.12);
  r.image = renderer.render(mesh, 0);
  collider(left);  // the capsule at its start
  background(right);
  collider(box);
  collider(ring);                  // the torus
  background(Vec3(0, 1.5, 0));     // the torus's hole
  r.image = renderer.render(mesh, 1.0);
  background(left);
  collider(right);  // the capsule after its motion
}

// The shapes taut render and taut view draw: each on its collider's surface where the
// collider's motion puts it (checked against the pose worked out by hand: the keys' halfway
// point, 1 m along x and 45 degrees about y), every face outward, planes never drawn, spheres
// only when asked for. A sphere and a capsule keep their radius about the moved centre and
// axis (their vertices lie on the surface, so to round-off); the box, turned 45 degrees by its
// own `rotate` and 45 more by the motion, is axis-aligned with its x and z sizes swapped.
TEST(Render, ColliderShapesLieOnTheirCollidersWhereTheMotionPutsThem) {
  const std::string torus = std::string(TAUT_SOURCE_DIR) + "/scenes/torus.obj";
  const std::string motion = R"("motion": [{"time": 0}, {"time": 1, "translate": [2, 0, 0], "rotate": [0, 90, 0]}])";
  const SceneDesc scene = test::scene_from_json(R"({"name": "shapes", "frames": 1,
    "objects": [{"name": "cloth", "type": "cloth", "size": [0.2, 0.2], "resolution": [2, 2], "center": [0, 0.2, 0],
                 "normal": [0, 1, 0], "material": {"density": 0.2}}],
    "colliders": [{"type": "plane", "point": [0, 0, 0], "normal": [0, 1, 0]},
                  {"type": "sphere", "center": [0.5, 1, 0.2], "radius": 0.25, )" + motion + R"(},
                  {"type": "capsule", "a": [-1, 1.3, 0], "b": [-1, 1.7, 0], "radius": 0.15, )" + motion + R"(},
                  {"type": "box", "center": [0, 2.3, 0], "size": [0.3, 0.6, 0.9], "rotate": [0, 45, 0], )" + motion + R"(},
                  {"type": "mesh", "file": ")" + torus + R"(", "translate": [0, 1.5, 0], )" + motion + R"(}]})");
  const Model model = build_model(scene);
  const std::vector<ColliderShape> all = collider_shapes(model, true);
  ASSERT_EQ(all.size(), 4u);  // not the plane
  EXPECT_EQ(collider_shapes(model, false).size(), 3u);  // not the sphere either
  const Real t = 0.5;
  const Vec3 T(1, 0, 0);  // halfway along the translation
  const Real eps = 1e-12;
  std::vector<Vec3> x;
  for (const ColliderShape& shape : all) {
    const Collider& c = model.colliders[shape.collider];
    pose_collider_shape(model, shape, t, x);
    ASSERT_EQ(x.size(), shape.vertices.size());
    ASSERT_FALSE(shape.triangles.empty());
    // The nearest point of the shape's core (centre, axis, box centre) to p, posed by hand.
    auto core = [&](const Vec3& p) -> Vec3 {
      switch (c.type) {
        case ColliderType::sphere: return c.center + T;
        case ColliderType::capsule: {
          const Vec3 a = c.a + T, b = c.b + T;  // the axis is vertical: the turn about y keeps it
          const Real s = std::clamp((p - a).dot(b - a) / (b - a).squaredNorm(), Real(0), Real(1));
          return a + s * (b - a);
        }
        default: return c.center + T;
      }
    };
    switch (c.type) {
      case ColliderType::sphere:
      case ColliderType::capsule:
        EXPECT_TRUE(shape.smooth);
        for (const Vec3& p : x) EXPECT_NEAR((p - core(p)).norm(), c.radius, eps) << p.transpose();
        break;
      case ColliderType::box:
        for (const Vec3& p : x) {
          const Vec3 d = (p - (c.center + T)).cwiseAbs();
          EXPECT_NEAR(d.x(), 0.45, eps);
          EXPECT_NEAR(d.y(), 0.3, eps);
          EXPECT_NEAR(d.z(), 0.15, eps);
        }
        break;
      case ColliderType::mesh: {
        // The torus (R = 0.3 about its y axis) moved to (1, 1.5, 0) and turned about y: its
        // vertices' distances from the moved axis are those from the defined one (the shape's
        // vertices: the file's, placed).
        for (std::size_t i = 0; i < x.size(); ++i) {
          const Vec3 d = x[i] - Vec3(1, 1.5, 0), d0 = shape.vertices[i] - Vec3(0, 1.5, 0);
          EXPECT_NEAR(d.y(), d0.y(), eps);
          EXPECT_NEAR(std::hypot(d.x(), d.z()), std::hypot(d0.x(), d0.z()), eps);
        }
        continue;  // the mesh's faces are the file's
      }
      default: ADD_FAILURE() << "a plane was tessellated";
    }
    for (const auto& f : shape.triangles) {  // outward: away from the core
      const Vec3 n = (x[f[1]] - x[f[0]]).cross(x[f[2]] - x[f[0]]);
      const Vec3 centroid = (x[f[0]] + x[f[1]] + x[f[2]]) / 3;
      if (n.norm() < 1e-14) continue;  // a pole's sliver (the sphere's)
      EXPECT_GT(n.dot(centroid - core(centroid)), 0) << "collider " << shape.collider;
    }
  }
}

// A deforming mesh collider (a `sequence` of OBJ files, 2 per second) is drawn with its vertices
// interpolated between its files at the frame's time, then moved by its motion: a cube of half
// size 0.5 in the first file and 0.9 in the second, at t = 0.25 s (halfway: 0.7), translated
// 0.25 along x (a quarter of the way along its key).
TEST(Render, DeformingColliderIsDrawnBetweenItsFiles) {
  const std::string dir = ::testing::TempDir() + "/taut_render_seq";
  std::filesystem::create_directories(dir + "/anim");
  for (int k = 0; k < 2; ++k) {
    std::ofstream f(dir + "/anim/cube_" + std::to_string(k) + ".obj");
    const Real h = k == 0 ? 0.5 : 0.9;
    for (int v = 0; v < 8; ++v) f << "v " << ((v & 1) ? h : -h) << " " << ((v & 2) ? h : -h) << " " << ((v & 4) ? h : -h) << "\n";
    for (const char* q : {"1 3 4 2", "5 6 8 7", "1 2 6 5", "3 7 8 4", "2 4 8 6", "1 5 7 3"}) f << "f " << q << "\n";
  }
  const SceneDesc scene = parse_scene(R"({"name": "seq", "frames": 1,
    "objects": [{"type": "cloth", "size": [0.1, 0.1], "resolution": [2, 2], "center": [0, 3, 0], "normal": [0, 1, 0]}],
    "colliders": [{"type": "mesh", "sequence": "anim/cube_%d.obj", "fps": 2,
                   "motion": [{"time": 0}, {"time": 1, "translate": [1, 0, 0]}]}]})",
                                      "seq.json", dir);
  const Model model = build_model(scene);
  const std::vector<ColliderShape> shapes = collider_shapes(model, false);
  ASSERT_EQ(shapes.size(), 1u);
  std::vector<Vec3> x;
  pose_collider_shape(model, shapes[0], 0.25, x);
  ASSERT_EQ(x.size(), 8u);
  for (const Vec3& p : x) {
    EXPECT_NEAR(std::abs(p.x() - 0.25), 0.7, 1e-12) << p.transpose();
    EXPECT_NEAR(std::abs(p.y()), 0.7, 1e-12);
    EXPECT_NEAR(std::abs(p.z()), 0.7, 1e-12);
  }
  pose_collider_shape(model, shapes[0], 5, x);  // the last file held, the motion's last key too
  for (const Vec3& p : x) EXPECT_NEAR(std::abs(p.x() - 1), 0.9, 1e-12);
}

TEST(Render, SolidsShowTheirBoundary) {
  const taut_test::FpTrapsOff third_party_fp;  // Embree's SIMD ray traversal computes NaN lanes by design
  // A box solid: the OBJ frame's triangles are its boundary, and they are what is drawn.
  const char* box = R"({"name": "b", "frames": 0, "objects": [{"name": "jelly", "type": "box", "size": [0.4, 0.4, 0.4],
    "cells": [2, 2, 2], "center": [0, 0.3, 0], "material": {"model": "corotated", "young": 1e4, "poisson": 0.3, "density": 1000}}]})";
  const Rendered r = render_scene(box, 160, 120);
  EXPECT_FALSE(r.mesh.objects[0].triangles.empty());
  EXPECT_TRUE(is_orange(pixel_at(r, Vec3(0, 0.3, 0.2))));  // centre of the front face
}

}  // namespace
}  // namespace taut
