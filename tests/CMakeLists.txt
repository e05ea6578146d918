find_package(GTest REQUIRED)
include(GoogleTest)

# The real scans that nobody here made live beside the repository (see ../shared/data/MANIFEST.md).
set(VOXLENS_SHARED_DATA "${CMAKE_SOURCE_DIR}/../shared/data" CACHE PATH "shared real test data")

# voxlens_test(NAME LABEL [RUN_SERIAL] source...): one GoogleTest binary, its tests registered
# with ctest; RUN_SERIAL keeps them from running beside other tests (ones that time a server).
function(voxlens_test name label)
  cmake_parse_arguments(test "RUN_SERIAL" "" "" ${ARGN})
  add_executable(${name} ${test_UNPARSED_ARGUMENTS})
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_link_libraries(${name} PRIVATE voxlens_ingest voxlens_sparse GTest::gtest_main voxlens_warnings)
  target_compile_definitions(${name} PRIVATE
    VOXLENS_SHARED_DATA="${VOXLENS_SHARED_DATA}" VOXLENS_BIN="$<TARGET_FILE:voxlens>" VOXLENS_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
  if(test_RUN_SERIAL)
    gtest_discover_tests(${name} PROPERTIES LABELS ${label} RUN_SERIAL TRUE DISCOVERY_TIMEOUT 60)
  else()
    gtest_discover_tests(${name} PROPERTIES LABELS ${label} DISCOVERY_TIMEOUT 60)
  endif()
endfunction()

voxlens_test(test_sparse sparse sparse/test_volume.cpp sparse/test_selection.cpp)
voxlens_test(test_ingest ingest ingest/test_raw.cpp ingest/test_formats.cpp ingest/test_dicom.cpp ingest/test_nifti.cpp
  ingest/test_polylines.cpp ingest/test_density.cpp)
target_link_libraries(test_ingest PRIVATE voxlens_zip gdcmMSFF VTK::IOImage VTK::IOXML VTK::CommonDataModel ZLIB::ZLIB)
voxlens_test(test_robustness robustness ingest/test_robustness.cpp)
target_link_libraries(test_robustness PRIVATE voxlens_zip)  # TRX test files are written with libzip
voxlens_test(test_cli apps apps/test_cli.cpp)
add_dependencies(test_cli voxlens)
voxlens_test(test_render render render/ReferenceRenderer.cpp render/test_raycaster.cpp render/test_skipmap.cpp render/test_lens.cpp render/test_selection.cpp render/test_mesh.cpp render/test_surface.cpp render/test_slice.cpp render/test_render_job.cpp render/test_bricks.cpp)
target_link_libraries(test_render PRIVATE voxlens_render hwy::hwy
  VTK::FiltersCore VTK::IOPLY VTK::IOGeometry VTK::IOXML VTK::CommonDataModel)
# The lens' use-cases on synthetic and real data with ground-truth labels.
voxlens_test(test_lens_cases render render/test_lens_cases.cpp)
target_link_libraries(test_lens_cases PRIVATE voxlens_render)
# test_skipmap.cpp reads the raycaster's skip structure directly.
target_include_directories(test_render PRIVATE ${CMAKE_SOURCE_DIR}/render/src)
# The viewer: its session model, and its window under Xvfb (xvfb-run from tools/setup-debian.sh).
voxlens_test(test_viewer apps apps/test_viewer.cpp apps/test_viewer_measure.cpp)
target_link_libraries(test_viewer PRIVATE voxlens_viewer VTK::IOImage VTK::CommonDataModel)
add_dependencies(test_viewer voxlens)

# voxlens render on MPI ranks (mpirun over loopback), against one process.
voxlens_test(test_mpi mpi apps/test_mpi.cpp)
target_link_libraries(test_mpi PRIVATE voxlens_render PNG::PNG)
target_compile_definitions(test_mpi PRIVATE VOXLENS_MPIEXEC="${MPIEXEC_EXECUTABLE}")
add_dependencies(test_mpi voxlens)

# voxlens serve over loopback: a WebSocket client in C++ (protocol), and Chromium headless
# driven over the DevTools protocol (the page). Serial: the eight-client test times the gaps
# between frames, which another test's renders beside it stretched past its bound under ASan.
voxlens_test(test_serve serve RUN_SERIAL apps/test_serve.cpp)
target_link_libraries(test_serve PRIVATE voxlens_serve)
add_dependencies(test_serve voxlens)
if(VOXLENS_BUILD_PYTHON)  # the interpreter Debian's python3-websocket is installed for
  add_test(NAME Serve.browser COMMAND ${VOXLENS_PYTHON_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/serve/browser_test.py ${CMAKE_CURRENT_BINARY_DIR}/serve)
  set_tests_properties(Serve.browser PROPERTIES LABELS serve TIMEOUT 300 ENVIRONMENT "VOXLENS_BIN=$<TARGET_FILE:voxlens>")
endif()

# The Python module: pytest, against the CLI for the same arguments.
if(VOXLENS_BUILD_PYTHON)
  add_test(NAME Python.module COMMAND ${VOXLENS_PYTHON_EXECUTABLE} -m pytest -q -p no:cacheprovider ${CMAKE_CURRENT_SOURCE_DIR}/python)
  set_tests_properties(Python.module PROPERTIES LABELS python TIMEOUT 600 ENVIRONMENT
    "PYTHONPATH=${CMAKE_BINARY_DIR}/python;VOXLENS_BIN=$<TARGET_FILE:voxlens>;VOXLENS_SHARED_DATA=${VOXLENS_SHARED_DATA}")
endif()

# The fuzz label's judge of which crashes voxlens contains (tests/fuzz/contained.py), on real
# sanitizer reports: it runs here, where no fuzz build is needed.
if(VOXLENS_BUILD_PYTHON)
  add_test(NAME Fuzz.containedJudge COMMAND ${VOXLENS_PYTHON_EXECUTABLE} -m pytest -q -p no:cacheprovider ${CMAKE_CURRENT_SOURCE_DIR}/fuzz/test_contained.py)
endif()

# The installed package: a consumer's CMake project finds it and builds and runs against it.
# The installed CLI runs, and the installed Python module (where built) renders its frame.
if(VOXLENS_BUILD_PYTHON)
  set(VOXLENS_INSTALLED_PYTHON ${VOXLENS_PYTHON_EXECUTABLE} ${VOXLENS_PYTHON_INSTALL_DIR})
endif()
add_test(NAME Install.AConsumerBuildsAndRunsAgainstTheInstalledPackage
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/install/run.sh ${CMAKE_BINARY_DIR} ${CMAKE_SOURCE_DIR} ${VOXLENS_INSTALLED_PYTHON})
set_tests_properties(Install.AConsumerBuildsAndRunsAgainstTheInstalledPackage PROPERTIES LABELS install TIMEOUT 600)
