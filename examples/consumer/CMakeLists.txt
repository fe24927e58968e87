# A program that uses an installed taut as a package, linking the simulation core alone (no
# Gmsh, Embree or libpng): cmake -S examples/consumer -B build-consumer -DCMAKE_PREFIX_PATH=PREFIX
cmake_minimum_required(VERSION 3.25)
project(taut_consumer LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
find_package(taut 0.1 REQUIRED)
add_executable(taut_consumer main.cpp)
target_link_libraries(taut_consumer PRIVATE taut::core)
