cmake_minimum_required(VERSION 3.18...4.5)
project(lvox_core LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "" FORCE)
endif()

option(LVOX_BUILD_TESTS "Build the GoogleTest suite of the C++ core" OFF)
# CI only: AddressSanitizer + UndefinedBehaviorSanitizer on the core library and its tests. OFF by
# default, and refused in the scikit-build path, so `pip install .` never builds a sanitized module
# (an instrumented _core.so would need the ASan runtime preloaded into Python).
option(LVOX_SANITIZE "Build lvox_core and its GoogleTest suite with ASan + UBSan (CI, not for wheels)" OFF)
if(LVOX_SANITIZE)
  if(SKBUILD)
    message(FATAL_ERROR "LVOX_SANITIZE is for the GoogleTest build only, not the Python module")
  endif()
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang")
    message(FATAL_ERROR "LVOX_SANITIZE needs GCC or Clang (got ${CMAKE_CXX_COMPILER_ID})")
  endif()
endif()
set(LVOX_SANITIZE_FLAGS -fsanitize=address,undefined -fno-sanitize-recover=all)
# Added after the targets' own options, so this -O1 wins over the Release -O3 on the command line.
function(lvox_sanitize target)
  if(NOT LVOX_SANITIZE)
    return()
  endif()
  target_compile_options(${target} PRIVATE ${LVOX_SANITIZE_FLAGS} -fno-omit-frame-pointer -g -O1)
  get_target_property(type ${target} TYPE)
  if(type STREQUAL "STATIC_LIBRARY")
    # A static archive is not linked itself: whatever links it needs the sanitizer runtimes.
    target_link_options(${target} INTERFACE ${LVOX_SANITIZE_FLAGS})
  else()
    target_link_options(${target} PRIVATE ${LVOX_SANITIZE_FLAGS})
  endif()
endfunction()

find_package(Threads REQUIRED)

# The renderer proper: no Python in here (bindings/ is the only place that knows pybind11).
add_library(lvox_core STATIC
  src/bvh.cpp
  src/camera.cpp
  src/environment_light.cpp
  src/lights.cpp
  src/majorant_grid.cpp
  src/medium.cpp
  src/integrator_registry.cpp
  src/render.cpp
  src/settings.cpp
  src/scene.cpp
  src/transfer_function.cpp
  src/vecmath.cpp
  src/voxel_grid.cpp
  src/integrators/direct.cpp
  src/integrators/path.cpp
  src/integrators/pcb.cpp
  src/pointcloud/gather_cache.cpp
  src/pointcloud/lvoxel_sampler.cpp
  src/pointcloud/octree.cpp
  src/pointcloud/surfel_sampler.cpp
  src/volume_tracking.cpp
)
target_include_directories(lvox_core PUBLIC include)
target_link_libraries(lvox_core PUBLIC Threads::Threads)
set_target_properties(lvox_core PROPERTIES POSITION_INDEPENDENT_CODE ON)
# Portable release flags: -O3 for the baseline x86-64 ISA; no -march=native, so wheels run anywhere.
target_compile_options(lvox_core PRIVATE
  $<$<CXX_COMPILER_ID:GNU,Clang>:-Wall -Wextra -Wno-unused-parameter>
  $<$<AND:$<CONFIG:Release>,$<CXX_COMPILER_ID:GNU,Clang>>:-O3>)
lvox_sanitize(lvox_core)

if(SKBUILD)
  set(PYBIND11_FINDPYTHON ON)
  find_package(Python REQUIRED COMPONENTS Interpreter Development.Module)
  find_package(pybind11 CONFIG REQUIRED)
  pybind11_add_module(_core
    bindings/module.cpp
    bindings/bind_geometry.cpp
    bindings/bind_scene.cpp
    bindings/bind_render.cpp
    bindings/bind_pointcloud.cpp
    bindings/bind_march.cpp
  )
  target_link_libraries(_core PRIVATE lvox_core)
  target_compile_options(_core PRIVATE $<$<AND:$<CONFIG:Release>,$<CXX_COMPILER_ID:GNU,Clang>>:-O3>)
  install(TARGETS _core LIBRARY DESTINATION lvox)
endif()

if(LVOX_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  add_executable(lvox_core_tests
    tests/albedo_grid_test.cpp
    tests/clip_test.cpp
    tests/dda_test.cpp
    tests/environment_light_test.cpp
    tests/geometry_test.cpp
    tests/lvoxel_footprint_test.cpp
    tests/medium_reuse_test.cpp
    tests/octree_test.cpp
    tests/rng_test.cpp
    tests/settings_test.cpp
    tests/transfer_function_test.cpp
  )
  target_link_libraries(lvox_core_tests PRIVATE lvox_core GTest::gtest GTest::gtest_main)
  lvox_sanitize(lvox_core_tests)
  include(GoogleTest)
  gtest_discover_tests(lvox_core_tests)
endif()
