cmake_minimum_required(VERSION 3.16)
project(reflpose VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_POSITION_INDEPENDENT_CODE ON)

option(REFLPOSE_BUILD_TESTS "Build the GoogleTest suites" ON)
option(REFLPOSE_BUILD_BENCH "Build the Google Benchmark binaries" ON)
option(REFLPOSE_WITH_RENDER "Build the render module" ON)

# Warnings on for every project target (not for third-party headers).
add_library(reflpose_warnings INTERFACE)
target_compile_options(reflpose_warnings INTERFACE -Wall -Wextra -Wpedantic -Wno-unused-parameter)

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(Ceres REQUIRED)
find_package(nlohmann_json REQUIRED)
find_package(CLI11 REQUIRED)
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs features2d)
find_package(OpenEXR 3 REQUIRED)  # io/image_io (render module)
find_package(embree 3 REQUIRED)   # render
find_package(assimp REQUIRED)     # render
find_package(TBB REQUIRED)        # render
find_package(Torch REQUIRED)      # nn (LibTorch, CPU)

if(REFLPOSE_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  include(GoogleTest)
endif()

include(cmake/reflpose_helpers.cmake)

add_subdirectory(src/reflpose/core)
add_subdirectory(src/reflpose/solver)
add_subdirectory(src/reflpose/io)
if(REFLPOSE_WITH_RENDER AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/src/reflpose/render/CMakeLists.txt)
  add_subdirectory(src/reflpose/render)
endif()
add_subdirectory(src/reflpose/rmap)
add_subdirectory(src/reflpose/match)
add_subdirectory(src/reflpose/nn)
add_subdirectory(src/reflpose/shape)
add_subdirectory(src/reflpose/pipeline)
add_subdirectory(apps/reflpose)
if(REFLPOSE_BUILD_BENCH)
  find_package(benchmark REQUIRED)
  add_subdirectory(bench)
endif()
