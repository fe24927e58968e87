// taut view's Session without a window (apps/viewer/session.hpp): it steps as the run loop does,
// a drag is exact and leaves the model as it found it, stiffness edits scale from the scene's
// values and undo exactly, a solver change keeps the State, a recording starts at frame 0.
#include "picking.hpp"
#include "session.hpp"
#include "test_util.hpp"

#include <gtest/gtest.h>

#include <filesystem>

namespace {

using taut::Vec3;
using taut_view::Session;

taut::SceneDesc small_cloth(const std::vector<std::string>& extra = {}) {
  std::vector<std::string> o = {"objects.0.resolution=[10,10]", "frames=8"};
  o.insert(o.end(), extra.begin(), extra.end());
  return taut::load_scene("hanging_cloth", o);
}

// Frame by frame the same bits as the run loop's stepping (tests/test_util.hpp simulate), so a
// frame in the window is that frame of taut run.
TEST(ViewerSession, StepsAsTheRunLoop) {
  const taut::SceneDesc scene = small_cloth();
  Session s(scene, 1);
  const taut::Model model = taut::build_model(scene, &taut::tetrahedralize);
  auto solver = taut::make_solver(scene.solver, model);
  taut::State ref = taut::initial_state(model);
  taut::StepOptions options = taut::step_options(scene, 1);
  for (int f = 1; f <= scene.frames; ++f) {
    s.step();
    solver->step(model, ref, options);
    ASSERT_EQ(s.state().position, ref.position) << "frame " << f;
    EXPECT_EQ(s.state().frame, f);
    EXPECT_DOUBLE_EQ(s.state().time, f * scene.dt);
  }
  EXPECT_EQ(s.residual_history().size(), std::size_t(scene.frames));
}

TEST(ViewerSession, DragIsExactAndReleaseRestoresTheModel) {
  Session s(small_cloth(), 1);
  const taut::Model before = s.model();
  const taut::Index p = 55;  // a free particle near the middle of the 10 x 10 grid
  ASSERT_NE(before.inverse_mass[std::size_t(p)], 0);
  s.grab(p);
  ASSERT_TRUE(s.grabbed());
  EXPECT_EQ(s.model().inverse_mass[std::size_t(p)], 0);
  EXPECT_NE(s.model().revision, before.revision);  // mark_changed: the solver re-prepares
  const Vec3 target(0.1, 1.3, 0.2);
  s.move_grab(target);
  for (int f = 0; f < 3; ++f) s.step();
  // The last substep puts it at start + 1 * (target - start): the target within round-off of
  // |x| ~ 1 m (a few 1e-16 m).
  EXPECT_LT((s.state().position[std::size_t(p)] - target).norm(), 1e-12);
  const Vec3 v = s.state().velocity[std::size_t(p)];
  s.release();
  EXPECT_FALSE(s.grabbed());
  EXPECT_EQ(s.model().inverse_mass, before.inverse_mass);
  EXPECT_EQ(s.model().kinematic, before.kinematic);
  EXPECT_EQ(s.model().kinematic_motion, before.kinematic_motion);
  EXPECT_EQ(s.state().controls.kinematic_target.size(), before.kinematic.size());
  EXPECT_EQ(s.state().velocity[std::size_t(p)], v);  // it leaves with the drag's velocity
  s.step();  // and falls freely again: steps on a consistent model and state
  EXPECT_TRUE(s.state().position[std::size_t(p)].allFinite());
}

TEST(ViewerSession, DraggingAPinnedParticleMovesThePin) {
  Session s(small_cloth(), 1);
  ASSERT_FALSE(s.model().kinematic.empty());
  const taut::Index pin = s.model().kinematic.front();
  const std::size_t kinematic = s.model().kinematic.size();
  s.grab(pin);
  const Vec3 target = s.state().position[std::size_t(pin)] + Vec3(-0.2, 0, 0);
  s.move_grab(target);
  s.step();
  s.release();
  EXPECT_EQ(s.model().kinematic.size(), kinematic);  // still pinned, where it was let go
  s.step();
  EXPECT_LT((s.state().position[std::size_t(pin)] - target).norm(), 1e-12);
}

TEST(ViewerSession, GrabOutOfRangeIsInputError) {
  Session s(small_cloth(), 1);
  EXPECT_THROW(s.grab(taut::Index(s.model().particle_count())), taut::InputError);
  EXPECT_THROW(s.grab(-1), taut::InputError);
}

TEST(ViewerSession, StiffnessScalesFromTheSceneAndUndoesExactly) {
  Session s(small_cloth(), 1);
  const taut::Model m0 = s.model();
  ASSERT_FALSE(m0.distance.compliance.empty());
  s.set_stiffness_scale(10, 0.5);
  for (std::size_t i = 0; i < m0.distance.size(); ++i)
    EXPECT_DOUBLE_EQ(s.model().distance.compliance[i], m0.distance.compliance[i] / 10);
  for (std::size_t i = 0; i < m0.bending.size(); ++i)
    EXPECT_DOUBLE_EQ(s.model().bending.compliance[i], m0.bending.compliance[i] / 0.5);
  // k applied s times: 1 - (1 - k)^s; s = 1 is k itself.
  for (std::size_t i = 0; i < m0.distance.size(); ++i)
    EXPECT_DOUBLE_EQ(s.model().distance.pbd_stiffness[i], 1 - std::pow(1 - m0.distance.pbd_stiffness[i], 10.0));
  s.set_stiffness_scale(1, 1);
  EXPECT_EQ(s.model().distance.compliance, m0.distance.compliance);
  EXPECT_EQ(s.model().bending.compliance, m0.bending.compliance);
  EXPECT_EQ(s.model().distance.pbd_stiffness, m0.distance.pbd_stiffness);
  // A stiffer cloth stretches less under the same load (mean edge strain after the same frames).
  Session soft(small_cloth(), 1), stiff(small_cloth(), 1);
  stiff.set_stiffness_scale(100, 1);
  for (int f = 0; f < 8; ++f) { soft.step(); stiff.step(); }
  EXPECT_LT(stiff.diagnostics().mean_edge_strain, soft.diagnostics().mean_edge_strain);
  // Damping: the velocity decay of the prediction takes energy out.
  Session damped(small_cloth(), 1);
  damped.set_damping(5);
  for (int f = 0; f < 8; ++f) damped.step();
  EXPECT_LT(damped.diagnostics().kinetic_energy, soft.diagnostics().kinetic_energy);
}

TEST(ViewerSession, SolverChangeKeepsTheState) {
  Session s(small_cloth(), 1);
  for (int f = 0; f < 3; ++f) s.step();
  const taut::State kept = s.state();
  EXPECT_EQ(s.set_solver("vbd", s.scene().solver.scheme), "");
  EXPECT_EQ(s.solver().name(), "vbd");
  EXPECT_EQ(s.state().position, kept.position);
  EXPECT_EQ(s.state().velocity, kept.velocity);
  s.step();
  EXPECT_EQ(s.state().frame, 4);
  const std::string refused = s.set_solver("no_such_solver", s.scene().solver.scheme);
  EXPECT_NE(refused.find("solver.name"), std::string::npos) << refused;
  EXPECT_EQ(s.solver().name(), "vbd");  // the old one stays
}

TEST(ViewerSession, RecordingStartsAtFrameZero) {
  const auto dir = std::filesystem::temp_directory_path() / "taut_viewer_record_test";
  std::filesystem::remove_all(dir);
  Session s(small_cloth(), 1);
  for (int f = 0; f < 3; ++f) s.step();  // the take starts at frame 3
  s.start_recording(dir.string());
  s.step();
  s.step();
  s.stop_recording();
  EXPECT_TRUE(std::filesystem::exists(dir / "render.json"));
  EXPECT_TRUE(std::filesystem::exists(dir / "frame_0000.obj"));
  EXPECT_TRUE(std::filesystem::exists(dir / "frame_0002.obj"));
  EXPECT_FALSE(std::filesystem::exists(dir / "frame_0003.obj"));
  EXPECT_EQ(s.state().frame, 5);  // the state's own frame count is untouched
  // The recorded frame 2 is the state's frame 5.
  const taut::ObjFrame back = taut::read_obj_frame((dir / "frame_0002.obj").string());
  ASSERT_EQ(back.vertices.size(), s.state().position.size());
  for (std::size_t i = 0; i < back.vertices.size(); ++i) EXPECT_EQ(back.vertices[i], s.state().position[i]);
  std::filesystem::remove_all(dir);
}

}  // namespace

// The mouse path of a drag, without a window (apps/viewer/picking.hpp): the pixel where a
// particle projects (taut::Camera::project, the renderer's own projection) picks that particle,
// and a drag there puts the target at the particle; a drag elsewhere stays in the plane facing
// the camera and lands under the mouse.
TEST(ViewerPicking, PickAndDragInvertTheCameraProjection) {
  Session s(small_cloth(), 1);
  const taut::RenderSetup setup = taut::render_setup(s.scene());
  const taut::Bounds bounds = taut::frame_bounds(setup, {taut::render_mesh(s.model(), s.state())});
  const taut::Camera cam = taut::make_camera(setup, bounds, 960, 540);
  const auto& x = s.state().position;
  ASSERT_EQ(x.size(), 100u);  // resolution [10, 10]: 10 x 10 particles
  for (const taut::Index i : {0, 5, 55, 90, 99}) {
    const auto px = cam.project(x[std::size_t(i)]);
    ASSERT_TRUE(px);
    EXPECT_EQ(taut_view::pick_particle(cam, x, (*px)[0], (*px)[1]), i);
    const auto back = taut_view::drag_target(cam, x[std::size_t(i)], (*px)[0], (*px)[1]);
    ASSERT_TRUE(back);
    // Projection and its inverse in double: round-off of |x| ~ 1 m amplified by the camera
    // distance (a few m) stays far below 1e-9 m.
    EXPECT_LT((*back - x[std::size_t(i)]).norm(), 1e-9) << "particle " << i;
    const auto moved = taut_view::drag_target(cam, x[std::size_t(i)], (*px)[0] + 40, (*px)[1] - 25);
    ASSERT_TRUE(moved);
    taut::Vec3 right, true_up, forward;
    cam.basis(right, true_up, forward);
    EXPECT_NEAR((*moved - x[std::size_t(i)]).dot(forward), 0, 1e-9);
    const auto under = cam.project(*moved);
    ASSERT_TRUE(under);
    EXPECT_NEAR((*under)[0], (*px)[0] + 40, 1e-6);
    EXPECT_NEAR((*under)[1], (*px)[1] - 25, 1e-6);
  }
  EXPECT_EQ(taut_view::pick_particle(cam, x, 1, 1), -1);  // the corner of the window: nothing there
}
