target_sources(taut PRIVATE
  scene/scene_parse.cpp
  scene/json_override.cpp
  model/build_model.cpp
  model/mesh_topology.cpp
  collision/contacts.cpp
  solvers/registry.cpp
  solvers/step.cpp
  solvers/pbd/position_based_solver.cpp
  solvers/newton/newton_solver.cpp
  solvers/hard_constraints.cpp
  solvers/fast_projection/fast_projection_solver.cpp
  solvers/projective/projective_system.cpp
  solvers/projective/projective_solver.cpp
  solvers/quasi_newton/quasi_newton_solver.cpp
  solvers/vbd/vbd_solver.cpp
  solvers/stable_constrained/stable_constrained_solver.cpp
  io/frame_writer.cpp
  io/obj.cpp
  io/ply.cpp
  io/pc2.cpp
  io/vtu.cpp
  io/stats.cpp
  diagnostics.cpp
  simulation.cpp
  potential.cpp
  bench/bench_suite.cpp
)

# Tetrahedral meshes: TetGen/Gmsh readers and writers, and tetrahedralisation of closed
# surfaces with Gmsh's C++ API (Debian libgmsh-dev, docs/meshes.md).
find_library(GMSH_LIB gmsh REQUIRED)
find_path(GMSH_INCLUDE_DIR gmsh.h REQUIRED)
target_sources(taut PRIVATE io/tet_mesh.cpp io/tetrahedralize.cpp)
set_source_files_properties(io/tetrahedralize.cpp PROPERTIES INCLUDE_DIRECTORIES ${GMSH_INCLUDE_DIR})
target_link_libraries(taut PRIVATE ${GMSH_LIB})

# taut compare: every solver against the reference, step by step (include/taut/compare.hpp).
target_sources(taut PRIVATE compare/compare.cpp)

# Pictures (docs/rendering.md): Embree 3 ray casting on the CPU (Debian libembree-dev), PNG with
# libpng; videos through the ffmpeg command at run time.
find_package(embree 3 REQUIRED)
find_package(PNG REQUIRED)
target_sources(taut PRIVATE render/render_setup.cpp render/renderer.cpp render/image_io.cpp render/render_dir.cpp)
target_link_libraries(taut PRIVATE embree PNG::PNG)
