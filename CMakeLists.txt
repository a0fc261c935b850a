cmake_minimum_required(VERSION 3.25)
project(stiffscope VERSION 0.1.0 LANGUAGES CXX)

# stiffscope: measure, model and explain the compliance of the HIPHAD haptic device.
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
# ccache where it is installed (a developer's machine keeps its cache between builds); a machine without it builds
# the same without it. STIFFSCOPE_CCACHE=OFF, or CCACHE_DISABLE=1 in the environment, turns it off.
option(STIFFSCOPE_CCACHE "Compile through ccache when it is installed" ON)
find_program(STIFFSCOPE_CCACHE_PROGRAM ccache)
if(STIFFSCOPE_CCACHE AND STIFFSCOPE_CCACHE_PROGRAM AND NOT CMAKE_CXX_COMPILER_LAUNCHER)
  set(CMAKE_CXX_COMPILER_LAUNCHER ${STIFFSCOPE_CCACHE_PROGRAM})
  set(CMAKE_C_COMPILER_LAUNCHER ${STIFFSCOPE_CCACHE_PROGRAM})
endif()
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
set(CMAKE_ARCHIVE_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib)
add_compile_options(-Wall -Wextra -Wno-deprecated-declarations)
# Built for this machine's CPU (the per-node stiffness models are a 1 kHz hot path, see BM_VjmNode). Eigen objects
# keep the 16-byte alignment that Debian's Ceres was built with, so that its types have one layout everywhere.
option(STIFFSCOPE_NATIVE "Build for this machine's CPU (-march=native)" ON)
if(STIFFSCOPE_NATIVE)
  add_compile_options(-march=native)
  add_compile_definitions(EIGEN_MAX_ALIGN_BYTES=16 EIGEN_MAX_STATIC_ALIGN_BYTES=16)
  # On a CPU with AVX-512, GCC 12's own avx512fintrin.h initialises its undefined vectors from themselves
  # (`__m512d __Y = __Y;`), and -Wmaybe-uninitialized reports that, some 500 times a build, wherever Eigen's AVX-512
  # product kernels are inlined; GCC 13's header no longer does it.
  if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU" AND CMAKE_CXX_COMPILER_VERSION VERSION_LESS 13)
    add_compile_options(-Wno-maybe-uninitialized)
  endif()
endif()

# All dependencies are Debian 12 packages (see scripts/install-deps.sh); nothing is downloaded.
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(Ceres REQUIRED)
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs features2d calib3d)
find_package(yaml-cpp REQUIRED)
find_package(nlohmann_json 3.10 REQUIRED)
find_package(CLI11 REQUIRED)
find_package(GTest REQUIRED)
find_package(benchmark REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(ARAVIS REQUIRED IMPORTED_TARGET aravis-0.8)
pkg_check_modules(HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib)  # the capture's live view

# A precompiled header for the commands (apps/): CLI11 is header-only and takes 9 s to parse in each of their files.
# Only there: in the libraries and tests a precompiled header gained under 5 % (their time is Eigen and Ceres
# templates, which it cannot save), and with one GCC 12 warns about the SIMD intrinsics of Eigen's AVX-512 kernels
# (avx512fintrin.h, -Wmaybe-uninitialized) in files that use them. Off: every file parses CLI11 itself.
option(STIFFSCOPE_PCH "Precompile CLI11 and nlohmann-json for the commands" ON)
# The tests and the command layer are compiled at -O1: their time is spent in the libraries (always -O3 in Release),
# and -O1 compiles them 6-35 % faster (the build is most of the CI budget). Off: -O3 everywhere.
option(STIFFSCOPE_LIGHT_OPT_CALLERS "Compile tests and apps/ at -O1 in Release builds" ON)
function(stiffscope_light_opt target)
  if(STIFFSCOPE_LIGHT_OPT_CALLERS AND CMAKE_BUILD_TYPE STREQUAL "Release")
    target_compile_options(${target} PRIVATE -O1)
  endif()
endfunction()

set(STIFFSCOPE_SOURCE_DIR ${CMAKE_CURRENT_SOURCE_DIR})
set(STIFFSCOPE_SHARED_DIR ${CMAKE_CURRENT_SOURCE_DIR}/../shared CACHE PATH "shared/ data folder (real images, thesis tables)")

# Modules, in dependency order (each depends only on modules above it):
# core -> recordings, analysis, vision -> calibration -> processing -> acquisition -> twin -> report, compensation -> apps.
add_subdirectory(core)         # none of ours
add_subdirectory(recordings)   # core
add_subdirectory(analysis)     # core
add_subdirectory(vision)       # core
add_subdirectory(calibration)  # vision, analysis
add_subdirectory(processing)   # recordings, vision, calibration, analysis
add_subdirectory(acquisition)  # recordings, vision, calibration, analysis (the lab's cameras, encoders and capture)
add_subdirectory(twin)         # acquisition and all above (the simulated bench, cameras and sessions)
add_subdirectory(report)       # analysis, recordings
add_subdirectory(compensation) # analysis
add_subdirectory(pipeline)     # report, compensation, twin and all above (the demo's chain)
add_subdirectory(apps)         # all
add_subdirectory(bench)

enable_testing()
add_subdirectory(tests)
