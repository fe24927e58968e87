add_executable(taut_bench_solvers bench_solvers.cpp)
target_link_libraries(taut_bench_solvers PRIVATE taut::taut benchmark::benchmark OpenMP::OpenMP_CXX taut_warnings)
# The benchmarks compile kernels inline (lane benchmarks): with the library's -march.
target_compile_options(taut_bench_solvers PRIVATE -fno-math-errno ${TAUT_MARCH_FLAG})
target_include_directories(taut_bench_solvers PRIVATE ${PROJECT_SOURCE_DIR}/src)

# Contact between bodies: a 100 x 100 cloth folding onto itself, one draping a torus, a 50 x 50 one
# on a 35k-triangle body and four stacked 100 x 100 ones, with and without the contact.
add_executable(taut_bench_contact bench_contact.cpp)
target_link_libraries(taut_bench_contact PRIVATE taut::taut benchmark::benchmark taut_warnings)
