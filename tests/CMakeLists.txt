find_package(GTest REQUIRED)
include(GoogleTest)

set(taut_test_sources
  elements/test_element_table.cpp
  elements/test_gradients.cpp
  elements/test_lanes.cpp
  elements/test_tet.cpp
  elements/test_membrane.cpp
  solvers/test_projection.cpp
  solvers/test_physics.cpp
  solvers/test_schemes.cpp
  solvers/test_solids.cpp
  solvers/test_membrane_cloth.cpp
  solvers/test_projective.cpp
  solvers/test_constrained.cpp
  solvers/test_contact.cpp
  solvers/test_vbd.cpp
  solvers/test_stable_constrained.cpp
  solvers/test_pipeline.cpp
  solvers/test_adaptive_substeps.cpp
  solvers/test_tethers.cpp
  solvers/test_rest.cpp
  collision/test_barrier.cpp
  solvers/test_bending_plate.cpp
  solvers/test_static.cpp
  solvers/test_refusals.cpp
  collision/test_body_contact.cpp
  collision/test_distance_hessians.cpp
  collision/test_body_barrier.cpp
  collision/test_colliders.cpp
  scene/test_scene.cpp
  io/test_obj.cpp
  io/test_frame_writers.cpp
  io/test_tet_mesh.cpp
  io/test_checkpoint.cpp
  compare/test_compare.cpp
  render/test_render.cpp
)
# TAUT_TEST_SOURCES builds taut_tests from some of these only (a ;-list, paths as above; empty:
# all): CI's sanitizer tier (`make test-sanitize-ci`, docs/reliability.md) fits its time budget so.
set(TAUT_TEST_SOURCES "" CACHE STRING "build taut_tests from these test sources only (;-list relative to tests/; empty: all)")
if(TAUT_TEST_SOURCES)
  foreach(f IN LISTS TAUT_TEST_SOURCES)
    if(NOT f IN_LIST taut_test_sources)
      message(FATAL_ERROR "TAUT_TEST_SOURCES: ${f} is not a source of taut_tests (tests/CMakeLists.txt)")
    endif()
  endforeach()
  set(taut_test_sources ${TAUT_TEST_SOURCES})
endif()
add_executable(taut_tests ${taut_test_sources}
  test_main.cpp  # floating-point traps on (fp_traps.hpp)
)
# Tests reach internals (kernels, solver classes) through src/, on purpose and only here.
target_include_directories(taut_tests PRIVATE ${PROJECT_SOURCE_DIR}/src ${PROJECT_SOURCE_DIR}/tests)
target_link_libraries(taut_tests PRIVATE taut::taut GTest::gtest OpenMP::OpenMP_CXX taut_warnings
  taut::gmsh)  # io/test_tet_mesh.cpp reads taut's .msh with Gmsh itself
# The tests reach the kernels inline (lane math, sweeps): compiled as the library is.
target_compile_options(taut_tests PRIVATE -fno-math-errno ${TAUT_MARCH_FLAG})
# Only where it is read (as TAUT_SCENE_DIR in src/: ccache then shares the other objects
# between checkouts).
set_property(SOURCE collision/test_colliders.cpp solvers/test_bending_plate.cpp solvers/test_adaptive_substeps.cpp render/test_render.cpp APPEND PROPERTY COMPILE_DEFINITIONS
             TAUT_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
taut_precompile(taut_tests <gtest/gtest.h>)
# taut view's Session (no window needed), when the viewer is built.
if(TARGET taut_viewer AND NOT TAUT_TEST_SOURCES)
  target_sources(taut_tests PRIVATE viewer/test_session.cpp)
  target_link_libraries(taut_tests PRIVATE taut_viewer)
endif()
# OMP_WAIT_POLICY=PASSIVE for every test (below too): an OpenMP thread waiting at a barrier sleeps
# instead of spinning. On a shared, oversubscribed machine (CI, two cores and several builds) the
# spinning default made the 2-thread tests crawl: Schemes.BitIdenticalForAnyThreadCount took over
# 14 min where it takes 2 min passive under the same load (17 December 2026, load 14). The
# results are the same bits either way; benchmarks keep the default.
gtest_discover_tests(taut_tests DISCOVERY_TIMEOUT 60 PROPERTIES ENVIRONMENT OMP_WAIT_POLICY=PASSIVE)

# The command line through the contract of INTERFACE.md (exit codes, messages, files).
add_test(NAME cli_contract
  COMMAND ${CMAKE_COMMAND} -E env TAUT=$<TARGET_FILE:taut_cli> SRC=${PROJECT_SOURCE_DIR}
          bash ${PROJECT_SOURCE_DIR}/tests/cli/test_cli.sh)

# Checkpoint, resume and signals (docs/reliability.md): every solver and scheme resumed to the bits
# of an uninterrupted run, bad checkpoints refused with exit 2, SIGINT/SIGTERM exit 130/143.
add_test(NAME cli_checkpoint
  COMMAND ${CMAKE_COMMAND} -E env TAUT=$<TARGET_FILE:taut_cli> SRC=${PROJECT_SOURCE_DIR}
          bash ${PROJECT_SOURCE_DIR}/tests/cli/test_checkpoint.sh)
set_tests_properties(cli_checkpoint PROPERTIES TIMEOUT 300)

# newton's static solve from the command line (--set solver.static=true), its stats, its refusals.
add_test(NAME cli_static
  COMMAND ${CMAKE_COMMAND} -E env TAUT=$<TARGET_FILE:taut_cli>
          bash ${PROJECT_SOURCE_DIR}/tests/cli/test_static.sh)

# taut compare: files, plots, agreement with separate `taut run` calls, bad options.
add_test(NAME cli_compare
  COMMAND ${CMAKE_COMMAND} -E env TAUT=$<TARGET_FILE:taut_cli> SRC=${PROJECT_SOURCE_DIR}
          bash ${PROJECT_SOURCE_DIR}/tests/cli/test_compare.sh)
set_tests_properties(cli_compare PROPERTIES TIMEOUT 300)

add_executable(taut_no_allocation_test solvers/test_no_allocation.cpp)
target_link_libraries(taut_no_allocation_test PRIVATE taut::taut taut_warnings)
add_test(NAME no_allocation_in_step COMMAND taut_no_allocation_test)

# Exchange formats (ply, vtu + pvd, pc2) read back by VTK and Blender (docs/formats.md).
# Exit 77 (skipped) only when a reader is not installed; scripts/install-deps.sh installs both.
add_test(NAME io_formats_readers
  COMMAND ${CMAKE_COMMAND} -E env TAUT=$<TARGET_FILE:taut_cli> SRC=${PROJECT_SOURCE_DIR}
          bash ${PROJECT_SOURCE_DIR}/tests/io/test_formats.sh)
set_tests_properties(io_formats_readers PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 120)

# taut render and taut run --render: PNGs read back (python3 zlib), bit-identical repeats, run
# --render equal to render afterwards, videos checked with ffprobe, bad usage (docs/rendering.md).
add_test(NAME cli_render
  COMMAND ${CMAKE_COMMAND} -E env TAUT=$<TARGET_FILE:taut_cli> SRC=${PROJECT_SOURCE_DIR}
          bash ${PROJECT_SOURCE_DIR}/tests/render/test_render.sh)
set_tests_properties(cli_render PROPERTIES TIMEOUT 300)

# taut view headless under xvfb-run with Mesa (docs/viewer.md): no display, bad usage, the
# screenshot against taut render's picture, scripted drags, recording; without the viewer built,
# its one-line refusal.
add_test(NAME cli_view
  COMMAND ${CMAKE_COMMAND} -E env TAUT=$<TARGET_FILE:taut_cli> SRC=${PROJECT_SOURCE_DIR}
          bash ${PROJECT_SOURCE_DIR}/tests/viewer/test_view.sh)
set_tests_properties(cli_view PROPERTIES TIMEOUT 300)

# The corners of the robustness map (scripts/robustness.sh, docs/robustness.md): the softest and
# stiffest material at the longest and shortest frame step, a few solvers, 0.05 s of simulated
# time (100 frames at 1/2000 s); each run must end
# finite and bounded, or with exit 1 naming the frame and particle, or be refused (exit 2).
add_test(NAME robustness_corners
  COMMAND ${CMAKE_COMMAND} -E env "YOUNG=1e2 1e10" "DTS=24 2000" "SOLVERS=xpbd newton vbd projective" "OBJECTS=rope tets" DURATION=0.05
          bash ${PROJECT_SOURCE_DIR}/scripts/robustness.sh ${CMAKE_CURRENT_BINARY_DIR}/robustness_corners $<TARGET_FILE:taut_cli>)
set_tests_properties(robustness_corners PROPERTIES TIMEOUT 600 LABELS shell)

# The shell tests run the taut binary many times; `make test-sanitize` leaves them out by label.
set_tests_properties(cli_contract cli_checkpoint cli_static cli_compare io_formats_readers cli_render cli_view
                     PROPERTIES LABELS shell)

# An installed taut consumed as a package: install this build to a prefix, move the prefix (the
# package must be relocatable), then configure, build and run examples/consumer, which links
# taut::core alone; when the Python module is built, import and step it from the moved prefix.
add_test(NAME install_consumer
  COMMAND ${CMAKE_COMMAND} -E env BUILD=${PROJECT_BINARY_DIR} SRC=${PROJECT_SOURCE_DIR}
          CXX=${CMAKE_CXX_COMPILER} "PYTHON_SITE=$<$<BOOL:${TAUT_PYTHON_BUILT}>:${TAUT_PYTHON_INSTALL_DIR}>"
          PYTHON=${TAUT_PYTHON} bash ${PROJECT_SOURCE_DIR}/tests/install/test_install.sh)
set_tests_properties(install_consumer PROPERTIES TIMEOUT 600 LABELS shell)

# Hidden visibility holds: no Eigen symbol exported from the executables and the Python module.
add_test(NAME exported_symbols
  COMMAND bash ${PROJECT_SOURCE_DIR}/tests/install/test_exports.sh $<TARGET_FILE:taut_tests> $<TARGET_FILE:taut_cli>
          $<$<BOOL:${TAUT_PYTHON_BUILT}>:$<TARGET_FILE:taut_python>>)
set_tests_properties(exported_symbols PROPERTIES LABELS shell)

# The Python module (docs/python.md) with pytest against build/python: the same bits as the
# taut executable, numpy views, pin controls, errors, no leak, the example headless. Skipped
# (exit 77) only when pybind11 alone is missing; a module missing anything else, or pytest,
# fails the test (scripts/install-deps.sh installs them all).
if(NOT TAUT_BUILD_PYTHON)
  # -DTAUT_BUILD_PYTHON=OFF: asked for no module, so no test of it
elseif(TAUT_PYTHON_BUILT)
  add_test(NAME python
    COMMAND ${CMAKE_COMMAND} -E env PYTHONPATH=${PROJECT_BINARY_DIR}/python TAUT=$<TARGET_FILE:taut_cli>
            SRC=${PROJECT_SOURCE_DIR} MPLBACKEND=Agg PYTHONDONTWRITEBYTECODE=1
            ${TAUT_PYTHON} -m pytest -q -p no:cacheprovider ${PROJECT_SOURCE_DIR}/tests/python
            --ignore=${PROJECT_SOURCE_DIR}/tests/python/test_sweep.py)
  set_tests_properties(python PROPERTIES TIMEOUT 600)
  # taut sweep / taut.sweep on Dask (python3-distributed): a local cluster of 2 workers on 127.0.0.1.
  add_test(NAME python_sweep
    COMMAND ${CMAKE_COMMAND} -E env PYTHONPATH=${PROJECT_BINARY_DIR}/python TAUT=$<TARGET_FILE:taut_cli>
            SRC=${PROJECT_SOURCE_DIR} PYTHONDONTWRITEBYTECODE=1
            ${TAUT_PYTHON} -m pytest -q -p no:cacheprovider ${PROJECT_SOURCE_DIR}/tests/python/test_sweep.py)
  set_tests_properties(python_sweep PROPERTIES TIMEOUT 300 LABELS shell)
elseif(TAUT_PYTHON_MISSING STREQUAL " pybind11 (pybind11-dev);")
  add_test(NAME python COMMAND bash -c "echo 'python: skipped: the module was not built, pybind11 (pybind11-dev) is missing'; exit 77")
  set_tests_properties(python PROPERTIES SKIP_RETURN_CODE 77)
else()
  add_test(NAME python COMMAND bash -c "echo 'python: the module was not built, missing:${TAUT_PYTHON_MISSING}'; exit 1")
endif()
if(TAUT_BUILD_PYTHON)
  # It loads the Release library into /usr/bin/python3: `make test-sanitize` leaves it out by label.
  set_tests_properties(python PROPERTIES LABELS shell)
endif()

# Every test added above with add_test: OpenMP waits passively (see gtest_discover_tests above).
get_property(taut_added_tests DIRECTORY PROPERTY TESTS)
set_property(TEST ${taut_added_tests} APPEND PROPERTY ENVIRONMENT OMP_WAIT_POLICY=PASSIVE)
