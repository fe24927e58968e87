add_executable(taut_bench_solvers bench_solvers.cpp)
target_link_libraries(taut_bench_solvers PRIVATE taut::taut benchmark::benchmark OpenMP::OpenMP_CXX taut_warnings)
# The benchmarks compile kernels inline (lane benchmarks): with the library's -march.
target_compile_options(taut_bench_solvers PRIVATE -fno-math-errno ${TAUT_MARCH_FLAG})
target_include_directories(taut_bench_solvers PRIVATE ${PROJECT_SOURCE_DIR}/src)
