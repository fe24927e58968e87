#pragma once
// Pictures of frames (docs/rendering.md): CPU ray casting with Embree 3, PNG with libpng, video
// with the ffmpeg command. The data flow is one way: the renderer reads frames (OBJ files or a
// Model and its States) and what the scene says about colliders and the camera; it never touches
// a solver.
#include <taut/scene.hpp>
#include <taut/types.hpp>

#include <array>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace taut {

struct Model;
struct State;
struct ObjFrame;

/// What rendering needs from a scene besides the frames; `taut run` writes it as DIR/render.json.
struct RenderSetup {
  std::string scene_name;
  Real dt = 0;  // frame time step, s (0: unknown); the default video rate is 1/dt
  int frames = -1;  // frames simulated (frame 0 .. frames are written); -1: unknown
  Vec3 up = Vec3::UnitY();  // against gravity
  std::vector<ColliderDesc> colliders;
  std::optional<CameraDesc> camera;
  struct Object {
    std::string name;
    ObjectType type = ObjectType::cloth;
    Real radius = 0;  // rope cross-section, m (0: not given)
  };
  std::vector<Object> objects;
};

RenderSetup render_setup(const SceneDesc& scene);
/// DIR/render.json text (numbers round-trip exactly) and its reader; reader errors name
/// `path:json.path` (InputError).
std::string render_setup_json(const RenderSetup& setup);
RenderSetup parse_render_setup(const std::string& text, const std::string& where);

/// One frame's geometry: positions plus, per object, triangles and polylines (global indices).
struct RenderMesh {
  struct Object {
    std::string name;
    Index first_vertex = 0, vertex_count = 0;
    std::vector<std::array<Index, 3>> triangles;
    std::vector<std::vector<Index>> polylines;
  };
  std::vector<Vec3> positions;
  std::vector<Object> objects;
};
/// Cloth/mesh triangles, solids' boundary triangles and rope polylines of a model at a state.
RenderMesh render_mesh(const Model& model, const State& state);
RenderMesh render_mesh(ObjFrame frame);

/// A pinhole camera. Pixel (0, 0) is the top-left pixel, x to the right, y down; pixel (i, j)
/// covers [i, i+1) x [j, j+1).
struct Camera {
  Vec3 position = Vec3(0, 0, 3), target = Vec3::Zero(), up = Vec3::UnitY();
  Real fov = 40;  // vertical, degrees
  int width = 640, height = 480;
  /// Orthonormal frame: right, true up, forward (towards the target).
  void basis(Vec3& right, Vec3& true_up, Vec3& forward) const;
  /// Continuous pixel coordinates of a world point; nullopt behind the camera.
  std::optional<std::array<Real, 2>> project(const Vec3& world) const;
};

/// Axis-aligned bounds of every vertex of every frame (and of sphere colliders).
struct Bounds {
  Vec3 lo = Vec3::Constant(1e300), hi = Vec3::Constant(-1e300);
  void add(const Vec3& p) { lo = lo.cwiseMin(p); hi = hi.cwiseMax(p); }
  bool empty() const { return lo.x() > hi.x(); }
};
Bounds frame_bounds(const RenderSetup& setup, const std::vector<RenderMesh>& frames);

/// The scene's camera, or one fitted to `bounds` (the whole sequence, so it does not move): it
/// looks at the box centre from the front-right and above, just far enough for every box corner
/// to fit both fields of view (5 % margin).
Camera make_camera(const RenderSetup& setup, const Bounds& bounds, int width, int height);

struct Image {
  int width = 0, height = 0;
  std::vector<std::uint8_t> rgb;  // row-major, top row first, 3 bytes per pixel (sRGB)
  std::array<std::uint8_t, 3> pixel(int x, int y) const {
    const std::size_t i = 3 * (std::size_t(y) * std::size_t(width) + std::size_t(x));
    return {rgb[i], rgb[i + 1], rgb[i + 2]};
  }
};

/// Base colour (linear RGB in [0, 1]) of object `index`; the ground and sky are grey and blue.
std::array<float, 3> object_color(std::size_t index);

/// What a picture shows besides the frames, shared by Renderer and `taut view`: the ground
/// (the setup's plane colliders, or a plane normal to `up` 4 % of the scene radius below
/// `bounds`), the directions towards the key and fill lights, and the scene's size, which sets
/// the checker square and the fog distance.
struct Stage {
  struct Plane {
    Vec3 point, normal, u, v;  // u, v: the checker's axes in the plane
  };
  std::vector<Plane> planes;
  Vec3 key = Vec3::UnitY(), fill = Vec3::UnitY();  // unit, towards the lights
  Real scene_radius = 1, checker = 0.1, fog_distance = 10;
};
Stage make_stage(const RenderSetup& setup, const Camera& camera, const Bounds& bounds);

/// The renderer's fixed colours (linear RGB): sky gradient, checker squares, colliders.
struct Palette {
  static constexpr std::array<double, 3> sky_zenith{0.30, 0.50, 0.85}, sky_horizon{0.78, 0.85, 0.93};
  static constexpr std::array<double, 3> ground_light{0.62, 0.62, 0.60}, ground_dark{0.38, 0.38, 0.37};
  static constexpr std::array<double, 3> collider{0.55, 0.57, 0.60};
};

/// A collider as triangles for drawing (taut render, taut view), in its defined pose:
/// pose_collider_shape places it at a time. `smooth`: a curved shape (capsule, sphere), drawn
/// with vertex normals; else each face's own.
struct ColliderShape {
  std::size_t collider = 0;  // index into Model::colliders
  std::vector<Vec3> vertices;
  std::vector<std::array<unsigned, 3>> triangles;
  bool smooth = false;
};
/// Every capsule, box and mesh collider of `model` (every sphere too with `spheres`; planes
/// never: they are the ground), tessellated once, faces outward.
std::vector<ColliderShape> collider_shapes(const Model& model, bool spheres);
/// The shape's vertices at `time`, as the collide stage poses its collider: world = reference +
/// R (x - reference) + T of the collider's motion, a deforming mesh's vertices interpolated
/// between its animation frames first.
void pose_collider_shape(const Model& model, const ColliderShape& shape, Real time, std::vector<Vec3>& world);

/// Ray casts frames with one camera and one ground: the setup's plane colliders, or, when there
/// are none, a ground plane normal to `up` just below `bounds`. Shaded with a key light (with
/// shadows), a fill light and a sky/ground ambient; one sample per pixel, 2x2 stratified where
/// neighbouring samples differ. The image depends only on the inputs, never on `threads` (0: all
/// cores).
class Renderer {
 public:
  Renderer(const RenderSetup& setup, const Camera& camera, const Bounds& bounds, int threads = 0);
  ~Renderer();
  Renderer(const Renderer&) = delete;
  Renderer& operator=(const Renderer&) = delete;
  /// `time`: the frame's time (s), at which moving and deforming colliders are posed.
  Image render(const RenderMesh& frame, Real time = 0) const;
  const Camera& camera() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// Whether the pictures depend on the bounds of all frames: true for a fitted camera, or when no
/// plane collider exists (the ground goes below the lowest point). When false, frames can be
/// drawn as the simulation makes them (`taut run --render` does).
bool needs_all_frames(const RenderSetup& setup);

/// Writes an 8-bit RGB PNG (to `path.tmp`, then renamed). Errors are InputError naming the file.
void write_png(const std::string& path, const Image& image);

enum class VideoKind { none, mp4, gif, both };
/// "mp4" | "gif" | "both" | "none"; anything else is InputError at `--video`.
VideoKind parse_video_kind(const std::string& name);
/// Throws InputError at `--video` when the ffmpeg command is not on PATH.
void require_ffmpeg();
/// Encodes `DIR/frame_%04d.png` (frames 0..count-1) with ffmpeg: MP4 (libx264, yuv420p, sizes
/// padded to even) or GIF (palettegen + paletteuse). Throws std::runtime_error when ffmpeg fails.
void encode_video(const std::string& png_dir, int count, double fps, bool gif, const std::string& out_path);

struct RenderDirOptions {
  int width = 640, height = 480;
  int threads = 0;
  VideoKind video = VideoKind::none;
  std::optional<double> fps;  // default: 1/dt of the run, else 30
  std::function<void(int done, int total)> progress;
};
/// InputError for a size outside [16, 16384], threads < 0, fps outside (0, 1000], or a video
/// without the ffmpeg command.
void check_render_options(const RenderDirOptions& options);

struct RenderDirResult {
  std::vector<std::string> pngs, videos;
  Camera camera;
  double render_s = 0;  // ray casting and PNG writing, all frames
  double png_s = 0;     // of which PNG writing
  double video_s = 0;   // ffmpeg, all videos
};

/// Frames to DIR/render/frame_NNNN.png one at a time (frame i = the i-th add()), then the videos
/// in finish(). `bounds` are frame_bounds() of the whole sequence; when needs_all_frames(setup)
/// is false they are not used and may be empty, so frames can be added as they are simulated.
class SequenceRenderer {
 public:
  /// Checks the options (check_render_options) and creates DIR/render/.
  SequenceRenderer(const RenderSetup& setup, const Bounds& bounds, const std::string& dir,
                   const RenderDirOptions& options);
  void add(const RenderMesh& frame);
  /// Encodes the videos the options ask for; the result lists every file written.
  RenderDirResult finish();

 private:
  RenderSetup setup_;
  std::string dir_;
  RenderDirOptions options_;
  RenderDirResult result_;
  std::unique_ptr<Renderer> renderer_;
};

/// Renders the frames of a `taut run` output directory (DIR/frame_NNNN.obj, DIR/render.json when
/// present) to DIR/render/frame_NNNN.png, plus DIR/<scene>.mp4/.gif. Checks everything
/// (directory, frames, ffmpeg) before writing anything.
RenderDirResult render_directory(const std::string& dir, const RenderDirOptions& options);

/// Renders in-memory frames (frame i = frames[i]) the same way into `dir`/render/; `taut run
/// --render` uses it, so its pictures equal `taut render DIR`'s.
RenderDirResult render_frames(const RenderSetup& setup, const std::vector<RenderMesh>& frames,
                              const std::string& dir, const RenderDirOptions& options);

}  // namespace taut
