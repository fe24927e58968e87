# libFuzzer harnesses of the readers (docs/reliability.md, "Fuzzing"), -DTAUT_FUZZ=ON with clang.
# Only what a harness is about gets libFuzzer's coverage instrumentation and ASan + UBSan: the
# reader sources below and the harnesses. The rest of taut::core is linked in because the scene
# parser checks solver and scheme names against the registry, which references every solver;
# the harnesses never step a solver, so that code is built with the build type's flags
# (`make test-fuzz`: -O0), uninstrumented, and is no noise in the coverage feedback.
# `make test-fuzz` replays fuzz/corpus/<harness>/ and fuzz/regressions/<harness>/ through each
# (ctest label fuzz).
set(TAUT_FUZZ_FLAGS -O1 -g -fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer)
set(TAUT_FUZZ_READERS scene/scene_parse.cpp scene/json_override.cpp io/obj.cpp io/tet_mesh.cpp io/file_util.cpp)
list(TRANSFORM TAUT_FUZZ_READERS PREPEND ${PROJECT_SOURCE_DIR}/src/)
# (Their flags differ from the target's, so they cannot use its precompiled header.)
set_source_files_properties(${TAUT_FUZZ_READERS} TARGET_DIRECTORY taut_core PROPERTIES COMPILE_OPTIONS "${TAUT_FUZZ_FLAGS}"
  SKIP_PRECOMPILE_HEADERS ON)

set(TAUT_FUZZ_HARNESSES fuzz_scene fuzz_obj fuzz_gmsh fuzz_tetgen)
foreach(h IN LISTS TAUT_FUZZ_HARNESSES)
  add_executable(${h} ${h}.cpp)
  target_link_libraries(${h} PRIVATE taut::core taut_warnings)
  target_compile_options(${h} PRIVATE ${TAUT_FUZZ_FLAGS})
  target_link_options(${h} PRIVATE -fsanitize=fuzzer,address,undefined)
  target_compile_definitions(${h} PRIVATE TAUT_SCENE_DIR="${PROJECT_SOURCE_DIR}/scenes")
  # Replay: -runs=0 runs every file of the corpus once and exits non-zero on a finding. The
  # corpus is minimised by fuzz/run.sh (files named by their hash); regressions/<harness>/ keeps
  # each input that once crashed, under a name that says what it was.
  set(dirs ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${h})
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/regressions/${h})
    list(APPEND dirs ${CMAKE_CURRENT_SOURCE_DIR}/regressions/${h})
  endif()
  add_test(NAME ${h}_corpus COMMAND ${h} -runs=0 ${dirs})
  set_tests_properties(${h}_corpus PROPERTIES LABELS fuzz TIMEOUT 300
    ENVIRONMENT "ASAN_OPTIONS=detect_leaks=1:abort_on_error=1;UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1")
endforeach()
add_custom_target(taut_fuzzers DEPENDS ${TAUT_FUZZ_HARNESSES})
