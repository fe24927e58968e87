target_sources(taut PRIVATE
  scene/scene_parse.cpp
  scene/json_override.cpp
  model/build_model.cpp
  model/mesh_topology.cpp
  collision/contacts.cpp
  solvers/registry.cpp
  solvers/pbd/position_based_solver.cpp
  io/frame_writer.cpp
  io/obj.cpp
  io/ply.cpp
  io/pc2.cpp
  io/vtu.cpp
  io/stats.cpp
  diagnostics.cpp
  simulation.cpp
  bench/bench_suite.cpp
)
