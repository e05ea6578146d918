cmake_minimum_required(VERSION 3.18)
project(voxlens VERSION 0.1.0 LANGUAGES C CXX)

# Release unless told otherwise: benchmarks and the demo need optimised code.
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM)
  set(CMAKE_CXX_COMPILER_LAUNCHER ${CCACHE_PROGRAM})
endif()

option(VOXLENS_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(VOXLENS_BUILD_TESTS "Build the GoogleTest suite" ON)
option(VOXLENS_BUILD_BENCH "Build the benchmarks under bench/" ON)

# Portable by default: the raycast kernel is compiled for every SIMD target (Highway's
# foreach_target) and picks the processor's best at run time. -march=native is an opt-in for
# binaries that only ever run where they were built.
option(VOXLENS_NATIVE "Optimise everything for this machine's processor (-march=native)" OFF)
if(VOXLENS_NATIVE)
  add_compile_options(-march=native)
  # On processors with AVX-512's later extensions (Ice Lake, Zen 4) the native baseline is
  # Highway's AVX3_DL, which Highway 1.0.3 compiles only when asked to (without it, every file
  # that includes Highway stops at "best baseline should be included in dynamic targets").
  add_compile_definitions(HWY_WANT_AVX3_DL)
endif()

# Warnings as an interface target that every voxlens target links.
add_library(voxlens_warnings INTERFACE)
target_compile_options(voxlens_warnings INTERFACE -Wall -Wextra)

# The fuzzing build (tests/fuzz): clang's libFuzzer, with every library instrumented for its
# coverage and checked by AddressSanitizer and UndefinedBehaviorSanitizer.
option(VOXLENS_FUZZ "Build the libFuzzer targets and their fuzz label (clang only)" OFF)
if(VOXLENS_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "VOXLENS_FUZZ needs clang's libFuzzer: configure with CC=clang CXX=clang++")
  endif()
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined
                      -fsanitize-ignorelist=${CMAKE_SOURCE_DIR}/tests/fuzz/ubsan-ignorelist.txt)
  add_link_options(-fsanitize=address,undefined)
endif()

# The Python module (apps/python). Sanitized and fuzzing builds leave it out: a module loaded
# into an uninstrumented interpreter cannot carry their runtimes.
if(VOXLENS_SANITIZE OR VOXLENS_FUZZ)
  set(python_default OFF)
else()
  set(python_default ON)
endif()
option(VOXLENS_BUILD_PYTHON "Build the Python module voxlens (pybind11, numpy)" ${python_default})

if(VOXLENS_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()

# Dependencies: Debian 12 packages, installed by tools/setup-debian.sh.
# TBB's own config first: VTK needs all its targets, and OpenVDB's FindTBB then reuses them.
find_package(TBB CONFIG REQUIRED)
# VTK: readers for ingest; its CPU ray caster is the peer in bench/render.
find_package(VTK REQUIRED COMPONENTS CommonCore CommonDataModel IOLegacy IOXML IOImage IOParallel IOPLY IOGeometry
  FiltersCore FiltersFlowPaths RenderingVolume RenderingVolumeOpenGL2 RenderingOpenGL2 InteractionStyle)
find_package(embree 3 REQUIRED CONFIG)
include(cmake/voxlensOpenVDB.cmake)
find_package(OpenVDB REQUIRED)
find_package(GDCM REQUIRED)
# NIfTI-1/2 (nifti2_io and znzlib). Debian 12's NIFTIConfig.cmake names /usr/lib/libznz.so.3.0.0,
# which the package installs under the multiarch folder, so the library is found by hand.
find_path(NIFTI_INCLUDE_DIR nifti2_io.h PATH_SUFFIXES nifti REQUIRED)
find_library(NIFTI2_LIBRARY nifti2 REQUIRED)
find_library(ZNZ_LIBRARY znz REQUIRED)
add_library(voxlens_nifti INTERFACE)
target_include_directories(voxlens_nifti SYSTEM INTERFACE ${NIFTI_INCLUDE_DIR})
target_link_libraries(voxlens_nifti INTERFACE ${NIFTI2_LIBRARY} ${ZNZ_LIBRARY} ZLIB::ZLIB m)
find_package(PkgConfig REQUIRED)
pkg_check_modules(LIBZIP REQUIRED IMPORTED_TARGET libzip)  # TRX tractograms are zips
add_library(voxlens_zip ALIAS PkgConfig::LIBZIP)
find_package(PNG REQUIRED)
find_package(ZLIB REQUIRED)
find_package(nlohmann_json REQUIRED)
find_package(CLI11 REQUIRED)
find_package(hwy CONFIG REQUIRED)  # Google Highway: the raycast kernel's SIMD, dispatched at run time
# Distributed rendering: Open MPI, and IceT from ParaView's packages (cmake/FindIceT.cmake).
find_package(MPI REQUIRED COMPONENTS C)
list(APPEND CMAKE_MODULE_PATH ${CMAKE_SOURCE_DIR}/cmake)
find_package(IceT REQUIRED)

include(GNUInstallDirs)
add_subdirectory(sparse)
add_subdirectory(ingest)
add_subdirectory(render)
add_subdirectory(distributed)
add_subdirectory(apps)

# The libraries as a CMake package: find_package(voxlens) gives voxlens::sparse, voxlens::ingest
# and voxlens::render (the same names as the aliases inside this build), with their headers.
include(CMakePackageConfigHelpers)
install(TARGETS voxlens_sparse voxlens_ingest voxlens_render EXPORT voxlensTargets
  LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR} ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR} RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(DIRECTORY sparse/include/ ingest/include/ render/include/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
set(VOXLENS_CMAKE_DIR ${CMAKE_INSTALL_LIBDIR}/cmake/voxlens)
install(EXPORT voxlensTargets NAMESPACE voxlens:: DESTINATION ${VOXLENS_CMAKE_DIR})
configure_package_config_file(cmake/voxlensConfig.cmake.in ${CMAKE_CURRENT_BINARY_DIR}/voxlensConfig.cmake INSTALL_DESTINATION ${VOXLENS_CMAKE_DIR})
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/voxlensConfigVersion.cmake COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/voxlensConfig.cmake ${CMAKE_CURRENT_BINARY_DIR}/voxlensConfigVersion.cmake
  cmake/voxlensOpenVDB.cmake DESTINATION ${VOXLENS_CMAKE_DIR})

if(VOXLENS_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
  if(VOXLENS_FUZZ)
    add_subdirectory(tests/fuzz)
  endif()
endif()
if(VOXLENS_BUILD_BENCH)
  add_subdirectory(bench)
endif()
