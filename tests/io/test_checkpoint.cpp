// Checkpoint files (include/taut/checkpoint.hpp): every field survives the bytes bit for bit;
// every corrupted byte, every truncation, another version and another scene are refused with an
// InputError; the run loop resumes from one to the bits of an uninterrupted run and stops on
// request. The command line's side (exit codes, signals, every solver): tests/cli/test_checkpoint.sh.
#include "test_util.hpp"

#include <gtest/gtest.h>

#include <bit>
#include <csignal>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <initializer_list>
#include <iterator>
#include <utility>

#include <unistd.h>

namespace taut {
namespace {

namespace fs = std::filesystem;

struct TempDir {
  fs::path path = fs::temp_directory_path() / ("taut_checkpoint_" + std::to_string(::getpid()) + "_" +
                                               ::testing::UnitTest::GetInstance()->current_test_info()->name());
  TempDir() { fs::remove_all(path); }
  ~TempDir() { fs::remove_all(path); }
};

std::string slurp(const fs::path& p) {
  std::ifstream f(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(f), {}};
}

// Bitwise equality: -0.0 differs from 0.0 here, as it would in the next step's arithmetic.
bool same_bits(double a, double b) { return std::bit_cast<std::uint64_t>(a) == std::bit_cast<std::uint64_t>(b); }
bool same_bits(const Vec3& a, const Vec3& b) {
  return same_bits(a[0], b[0]) && same_bits(a[1], b[1]) && same_bits(a[2], b[2]);
}
bool same_bits(const std::vector<Vec3>& a, const std::vector<Vec3>& b) {
  if (a.size() != b.size()) return false;
  for (std::size_t i = 0; i < a.size(); ++i)
    if (!same_bits(a[i], b[i])) return false;
  return true;
}

// A checkpoint with every field set to something a lossy or misordered encoding would change:
// distinct values per field, a negative zero, a subnormal, the largest finite double.
Checkpoint full_checkpoint() {
  Checkpoint c;
  c.scene_hash = 0x0123456789abcdefull;
  State& s = c.state;
  s.frame = 2;
  s.time = 2.0 / 3.0;
  for (int i = 0; i < 3; ++i) {
    s.position.push_back(Vec3(i + 0.1, -0.0, 1e-310));
    s.velocity.push_back(Vec3(-i - 0.2, 1.7976931348623157e308, 3.0 / 7.0));
    s.controls.external_force.push_back(Vec3(0.5 * i, 0.25, -1.0 / 3.0));
    s.memory.previous_velocity.push_back(Vec3(1.0 / (i + 3), -2.5, 0.0));
  }
  s.controls.kinematic_target = {Vec3(9, 8, 7)};
  s.controls.pin_target = {Vec3(6, 5, 4), Vec3(-1e-5, 1e5, 0.1)};
  s.memory.spectral_radius = 0.987654321;
  for (int f = 1; f <= 2; ++f) {
    FrameDiagnostics d;
    d.frame = f;
    d.time = f / 3.0;
    d.wall_ms = 0.125 * f;
    d.kinetic_energy = 1.5 + f;
    d.potential_energy = -2.25 - f;
    d.elastic_energy = 0.0625 * f;
    d.max_violation = 1e-9 * f;
    d.residual = 3e-7 / f;
    d.constraint_residual = 4e-8 / f;
    d.mean_edge_strain = 5e-4 * f;
    d.center_of_mass = Vec3(0.1 * f, 0.2, 0.3);
    d.bbox_min = Vec3(-1, -2, -3 * f);
    d.bbox_max = Vec3(1, 2, 3 * f);
    c.frames.push_back(d);
  }
  c.simulate_wall_s = 0.0042;
  c.total_wall_s = 0.0123;
  return c;
}

void expect_same(const Checkpoint& a, const Checkpoint& b) {
  EXPECT_EQ(a.scene_hash, b.scene_hash);
  EXPECT_EQ(a.state.frame, b.state.frame);
  EXPECT_TRUE(same_bits(a.state.time, b.state.time));
  EXPECT_TRUE(same_bits(a.state.position, b.state.position));
  EXPECT_TRUE(same_bits(a.state.velocity, b.state.velocity));
  EXPECT_TRUE(same_bits(a.state.controls.kinematic_target, b.state.controls.kinematic_target));
  EXPECT_TRUE(same_bits(a.state.controls.pin_target, b.state.controls.pin_target));
  EXPECT_TRUE(same_bits(a.state.controls.external_force, b.state.controls.external_force));
  EXPECT_TRUE(same_bits(a.state.memory.previous_velocity, b.state.memory.previous_velocity));
  ASSERT_EQ(a.state.memory.spectral_radius.has_value(), b.state.memory.spectral_radius.has_value());
  if (a.state.memory.spectral_radius) {
    EXPECT_TRUE(same_bits(*a.state.memory.spectral_radius, *b.state.memory.spectral_radius));
  }
  EXPECT_TRUE(same_bits(a.simulate_wall_s, b.simulate_wall_s));
  EXPECT_TRUE(same_bits(a.total_wall_s, b.total_wall_s));
  ASSERT_EQ(a.frames.size(), b.frames.size());
  for (std::size_t i = 0; i < a.frames.size(); ++i) {
    const FrameDiagnostics &x = a.frames[i], &y = b.frames[i];
    EXPECT_EQ(x.frame, y.frame);
    const std::initializer_list<std::pair<double, double>> fields = {
        {x.time, y.time}, {x.wall_ms, y.wall_ms}, {x.kinetic_energy, y.kinetic_energy},
        {x.potential_energy, y.potential_energy}, {x.elastic_energy, y.elastic_energy},
        {x.max_violation, y.max_violation}, {x.residual, y.residual},
        {x.constraint_residual, y.constraint_residual}, {x.mean_edge_strain, y.mean_edge_strain}};
    for (auto [u, v] : fields)
      EXPECT_TRUE(same_bits(u, v)) << "frame " << x.frame << ": " << u << " vs " << v;
    EXPECT_TRUE(same_bits(x.center_of_mass, y.center_of_mass));
    EXPECT_TRUE(same_bits(x.bbox_min, y.bbox_min));
    EXPECT_TRUE(same_bits(x.bbox_max, y.bbox_max));
  }
}

std::string error_of(std::string_view bytes) {
  try {
    decode_checkpoint(bytes, "ck.taut");
  } catch (const InputError& e) {
    EXPECT_EQ(e.where(), "ck.taut");
    return e.message();
  }
  return "";
}

TEST(Checkpoint, EveryFieldRoundTripsBitForBit) {
  const Checkpoint c = full_checkpoint();
  expect_same(c, decode_checkpoint(encode_checkpoint(c), "t"));
  // Without the optional parts too (no external force, no solver memory).
  Checkpoint bare = c;
  bare.state.controls.external_force.clear();
  bare.state.memory = {};
  expect_same(bare, decode_checkpoint(encode_checkpoint(bare), "t"));
}

TEST(Checkpoint, LayoutIsTheDocumentedOne) {
  const std::string bytes = encode_checkpoint(full_checkpoint());
  ASSERT_GT(bytes.size(), 28u);
  EXPECT_EQ(bytes.substr(0, 8), "TAUTCKPT");
  std::uint32_t version = 0;
  std::uint64_t size = 0, sum = 0;
  std::memcpy(&version, bytes.data() + 8, 4);  // little-endian host (x86-64, AArch64)
  std::memcpy(&size, bytes.data() + 12, 8);
  std::memcpy(&sum, bytes.data() + 20, 8);
  EXPECT_EQ(version, checkpoint_format_version);
  EXPECT_EQ(size, bytes.size() - 28);
  EXPECT_EQ(sum, fnv1a64(std::string_view(bytes).substr(28)));
  // FNV-1a 64 reference values (Fowler-Noll-Vo test vectors).
  EXPECT_EQ(fnv1a64(""), 0xcbf29ce484222325ull);
  EXPECT_EQ(fnv1a64("a"), 0xaf63dc4c8601ec8cull);
  EXPECT_EQ(fnv1a64("foobar"), 0x85944171f73967e8ull);
}

// FNV-1a maps the running hash through (h ^ byte) * odd prime, a bijection of h for each byte,
// so two inputs that differ in exactly one byte always hash differently: every single-byte
// corruption of the payload is caught by the checksum, and of the header by its own checks.
TEST(Checkpoint, EveryCorruptedByteIsRefused) {
  const std::string good = encode_checkpoint(full_checkpoint());
  for (std::size_t i = 0; i < good.size(); ++i) {
    std::string bad = good;
    bad[i] = char(bad[i] ^ 0x10);
    const std::string e = error_of(bad);
    ASSERT_FALSE(e.empty()) << "byte " << i << " flipped was accepted";
    if (i >= 28) {
      EXPECT_NE(e.find("checksum"), std::string::npos) << "byte " << i << ": " << e;
    }
  }
}

TEST(Checkpoint, EveryTruncationIsRefused) {
  const std::string good = encode_checkpoint(full_checkpoint());
  for (std::size_t n = 0; n < good.size(); ++n) {
    const std::string e = error_of(std::string_view(good).substr(0, n));
    EXPECT_NE(e.find("truncated"), std::string::npos) << n << " bytes: '" << e << "'";
  }
  EXPECT_NE(error_of(good + "x").find("corrupt"), std::string::npos);
}

TEST(Checkpoint, OtherVersionAndOtherFilesAreRefused) {
  std::string bytes = encode_checkpoint(full_checkpoint());
  bytes[8] = char(checkpoint_format_version + 1);
  EXPECT_NE(error_of(bytes).find("format version " + std::to_string(checkpoint_format_version + 1)), std::string::npos)
      << error_of(bytes);
  EXPECT_NE(error_of("{\"scene\": \"not a checkpoint at all\"}").find("not a taut checkpoint"), std::string::npos);
  // A count that the bytes cannot hold is refused before anything is allocated, even with a
  // checksum forged to match.
  Checkpoint c = full_checkpoint();
  std::string forged = encode_checkpoint(c);
  const std::size_t count_at = 28 + 8 + 8 + 4 + 8;  // u64 count of the positions
  const std::uint64_t huge = std::uint64_t(1) << 60;
  std::memcpy(forged.data() + count_at, &huge, 8);
  const std::uint64_t sum = fnv1a64(std::string_view(forged).substr(28));
  std::memcpy(forged.data() + 20, &sum, 8);
  EXPECT_NE(error_of(forged).find("truncated inside the positions"), std::string::npos) << error_of(forged);
}

const char* cloth_scene = R"({"name": "c", "dt": 0.02, "frames": 8,
  "solver": {"name": "xpbd", "iterations": 30, "chebyshev": "auto"},
  "objects": [{"name": "cloth", "type": "cloth", "size": [0.4, 0.4], "resolution": [6, 6],
    "center": [0, 1, 0], "normal": [0, 0, 1],
    "material": {"density": 0.2, "young": 1e5, "thickness": 0.001},
    "pin": [{"box_min": [-1, 1.19, -1], "box_max": [1, 1.21, 1],
             "motion": [{"time": 0}, {"time": 1, "translate": [0.2, 0, 0]}]},
            {"indices": [0], "compliance": 1e-4, "offset": [0, 0.01, 0]}]}]})";

TEST(Checkpoint, SceneHashIgnoresFramesOnly) {
  const SceneDesc a = test::scene_from_json(cloth_scene);
  const Model model = build_model(a);
  const std::uint64_t h = scene_hash(a, model);
  EXPECT_EQ(h, scene_hash(test::scene_from_json(cloth_scene, {"frames=100"}), model));
  for (const char* o : {"dt=0.01", "solver.iterations=31", "solver.scheme=\"jacobi\"", "objects.0.material.young=2e5",
                        "gravity=[0,-9.8,0]"})
    EXPECT_NE(h, scene_hash(test::scene_from_json(cloth_scene, {o}), model)) << o;
  // The same JSON with another model (a mesh file that changed): another scene.
  const SceneDesc finer = test::scene_from_json(cloth_scene, {"objects.0.resolution=[7,6]"});
  EXPECT_NE(scene_hash(a, build_model(finer)), h);

  Checkpoint c;
  c.scene_hash = h;
  c.state = initial_state(model);
  EXPECT_NO_THROW(check_checkpoint(c, h, model, "ck"));
  try {
    check_checkpoint(c, h + 1, model, "ck");
    ADD_FAILURE() << "another scene's hash was accepted";
  } catch (const InputError& e) {
    EXPECT_NE(e.message().find("another scene"), std::string::npos) << e.message();
  }
  c.state.position.pop_back();
  EXPECT_THROW(check_checkpoint(c, h, model, "ck"), InputError);
}

TEST(Checkpoint, WriteReplacesAtomicallyAndLeavesNoTemporary) {
  TempDir dir;
  fs::create_directories(dir.path);
  const std::string path = checkpoint_path(dir.path.string());
  EXPECT_EQ(path, dir.path.string() + "/checkpoint.taut");
  Checkpoint c = full_checkpoint();
  write_checkpoint(path, c);
  c.state.frame = 7;
  write_checkpoint(path, c);
  expect_same(c, read_checkpoint(path));
  EXPECT_FALSE(fs::exists(path + ".tmp"));
  EXPECT_EQ(std::distance(fs::directory_iterator(dir.path), fs::directory_iterator()), 1);
  EXPECT_THROW(read_checkpoint((dir.path / "none.taut").string()), InputError);
}

// The run loop: 8 frames straight against 3 frames with checkpoints, then a resume to 8. The
// frames (OBJ text, the state itself) and every statistic but the wall-clock times are the same
// bits; the scene has a moving pin (controls) and an estimated Chebyshev radius (solver memory).
TEST(Checkpoint, RunResumesToTheBitsOfAnUninterruptedRun) {
  TempDir dir;
  const SceneDesc scene = test::scene_from_json(cloth_scene);
  RunOptions straight_options;
  straight_options.out_dir = (dir.path / "straight").string();
  straight_options.threads = 1;
  RunInfo straight;
  run_simulation(scene, straight_options, straight);

  RunOptions first = straight_options;
  first.out_dir = (dir.path / "resumed").string();
  first.checkpoint_every = 2;
  RunInfo part;
  run_simulation(test::scene_from_json(cloth_scene, {"frames=3"}), first, part);
  EXPECT_EQ(read_checkpoint(checkpoint_path(first.out_dir)).state.frame, 3);  // the last frame's
  ASSERT_TRUE(read_checkpoint(checkpoint_path(first.out_dir)).state.memory.spectral_radius.has_value());
  RunOptions second = first;
  second.checkpoint_every = 0;
  second.resume = true;
  RunInfo resumed;
  run_simulation(scene, second, resumed);

  for (int f = 0; f <= scene.frames; ++f) {
    const std::string a = slurp(frame_path(straight_options.out_dir, f, "obj"));
    ASSERT_FALSE(a.empty());
    EXPECT_EQ(a, slurp(frame_path(second.out_dir, f, "obj"))) << "frame " << f;
  }
  ASSERT_EQ(resumed.frames.size(), straight.frames.size());
  auto without_wall = [](RunInfo r) {
    for (auto& f : r.frames) f.wall_ms = f.collide_ms = 0;  // timings
    r.total_wall_s = r.simulate_wall_s = 0;
    return stats_json(r);
  };
  EXPECT_EQ(without_wall(resumed), without_wall(straight));
  // And the run moved: equal files of a cloth at rest would test nothing.
  EXPECT_NE(slurp(frame_path(straight_options.out_dir, 0, "obj")), slurp(frame_path(straight_options.out_dir, 8, "obj")));

  // Past the checkpoint: --frames 2 cannot continue from frame 3.
  try {
    run_simulation(test::scene_from_json(cloth_scene, {"frames=2"}), second, resumed);
    ADD_FAILURE() << "a checkpoint past the last frame was accepted";
  } catch (const InputError& e) {
    EXPECT_EQ(e.where(), "test.json:frames");
  }
  // Another scene.
  EXPECT_THROW(run_simulation(test::scene_from_json(cloth_scene, {"dt=0.01"}), second, resumed), InputError);
}

// With contact between bodies: the collide stage carries its pair list from step to step
// (body_contact.hpp: the list of a substep is a function of its x_n and y alone), so a run
// resumed from a checkpoint, which starts with a fresh detection, continues to the bits of the
// uninterrupted run, which did not detect there. A cloth falling edge first into folds on
// itself (cloth_fold, 14 x 14), the checkpoint at frame 18 when its folds touch.
TEST(Checkpoint, SelfContactRunResumesToTheBitsOfAnUninterruptedRun) {
  TempDir dir;
  const std::vector<std::string> set = {"objects.0.resolution=[14,14]", "frames=26"};
  const SceneDesc scene = load_scene("cloth_fold", set);
  RunOptions straight_options;
  straight_options.out_dir = (dir.path / "straight").string();
  straight_options.threads = 1;
  RunInfo straight;
  run_simulation(scene, straight_options, straight);
  RunOptions first = straight_options;
  first.out_dir = (dir.path / "resumed").string();
  first.checkpoint_every = 18;
  RunInfo part;
  run_simulation(load_scene("cloth_fold", {"objects.0.resolution=[14,14]", "frames=18"}), first, part);
  RunOptions second = first;
  second.checkpoint_every = 0;
  second.resume = true;
  RunInfo resumed;
  run_simulation(scene, second, resumed);
  std::size_t pairs = 0;
  ASSERT_EQ(straight.frames.size(), std::size_t(scene.frames));
  for (int f = 18; f <= scene.frames; ++f) {
    EXPECT_EQ(slurp(frame_path(straight_options.out_dir, f, "obj")), slurp(frame_path(second.out_dir, f, "obj")))
        << "frame " << f;
    if (f > 18)  // frames[f - 1]: the step that made frame f
      pairs += straight.frames[std::size_t(f - 1)].vertex_triangle_contacts +
               straight.frames[std::size_t(f - 1)].edge_edge_contacts;
  }
  EXPECT_GT(pairs, 0u) << "the folds must touch after the checkpoint";
}

TEST(Checkpoint, StopRequestEndsTheRunWithACheckpoint) {
  TempDir dir;
  RunOptions options;
  options.out_dir = dir.path.string();
  options.threads = 1;
  options.checkpoint_every = 100;
  volatile std::sig_atomic_t stop = 0;
  options.stop = &stop;
  options.on_frame = [&](const State& s, const FrameDiagnostics&) {
    if (s.frame == 2) stop = SIGTERM;  // as a signal handler would, during frame 2's output
  };
  RunInfo info;
  run_simulation(test::scene_from_json(cloth_scene), options, info);
  EXPECT_TRUE(info.stopped);
  EXPECT_EQ(info.frames.size(), 2u);
  EXPECT_TRUE(fs::exists(frame_path(options.out_dir, 2, "obj")));
  EXPECT_FALSE(fs::exists(frame_path(options.out_dir, 3, "obj")));
  EXPECT_EQ(read_checkpoint(checkpoint_path(options.out_dir)).state.frame, 2);
  for (const auto& e : fs::directory_iterator(dir.path)) EXPECT_NE(e.path().extension(), ".tmp") << e.path();
}

}  // namespace
}  // namespace taut
