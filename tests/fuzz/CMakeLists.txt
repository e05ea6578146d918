# libFuzzer targets, one per reader (tests/fuzz/fuzz_reader.cpp), built with clang in a build of
# their own: CC=clang CXX=clang++ cmake -DVOXLENS_FUZZ=ON (tools/test.sh does it). The ctest
# label "fuzz" runs each for VOXLENS_FUZZ_RUNS executions from its seeds: the project's own small
# files, real files from ../shared/data, and regressions/READER-*: every input that once found
# something. A crash, a leak, a hang past 10 s or an exception other than voxlens::Error fails
# the test.
set(VOXLENS_FUZZ_RUNS 10000 CACHE STRING "executions per fuzz target in the fuzz label")
set(seeds ${CMAKE_CURRENT_SOURCE_DIR}/seeds)
set(shared ${VOXLENS_SHARED_DATA})

# The viewer's event scripts, without the rest of the viewer (a window, ImGui).
add_library(voxlens_fuzz_events OBJECT ${CMAKE_SOURCE_DIR}/apps/viewer/ViewerEvents.cpp)
target_include_directories(voxlens_fuzz_events PUBLIC ${CMAKE_SOURCE_DIR}/apps/viewer)
target_link_libraries(voxlens_fuzz_events PUBLIC voxlens_render nlohmann_json::nlohmann_json)

# Every fuzz target, to build them alone: cmake --build build-fuzz --target fuzz-targets.
add_custom_target(fuzz-targets)

# voxlens_fuzz(READER SEED...): the target fuzz-READER and its test Fuzz.READER.
function(voxlens_fuzz reader)
  add_executable(fuzz-${reader} fuzz_reader.cpp)
  target_compile_definitions(fuzz-${reader} PRIVATE VOXLENS_FUZZ_READER="${reader}")
  target_link_libraries(fuzz-${reader} PRIVATE voxlens_fuzz_events voxlens_render voxlens_ingest voxlens_sparse voxlens_warnings)
  target_link_options(fuzz-${reader} PRIVATE -fsanitize=fuzzer)
  add_dependencies(fuzz-targets fuzz-${reader})
  # The inputs that once found a crash in this reader run first, every time.
  file(GLOB regressions ${CMAKE_CURRENT_SOURCE_DIR}/regressions/${reader}-*)
  add_test(NAME Fuzz.${reader}
           COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/run-fuzz.sh $<TARGET_FILE:fuzz-${reader}> ${VOXLENS_FUZZ_RUNS}
                   ${CMAKE_CURRENT_BINARY_DIR}/corpus/${reader} ${regressions} ${ARGN}
           WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
  set_tests_properties(Fuzz.${reader} PROPERTIES LABELS fuzz ENVIRONMENT "ASAN_OPTIONS=detect_leaks=1;UBSAN_OPTIONS=halt_on_error=1:print_stacktrace=1")
endfunction()

voxlens_fuzz(metaimage ${seeds}/small.mha ${shared}/volumes/HeadMRVolume.mhd ${shared}/volumes/frogtissue.mhd)
voxlens_fuzz(nrrd ${seeds}/small.nrrd ${shared}/volumes/FLAIR.nrrd)
voxlens_fuzz(vtk-image ${shared}/volumes/ironProt.vtk)
voxlens_fuzz(vti ${shared}/volumes/hydrogen.vti)
voxlens_fuzz(slc ${shared}/volumes/neghip.slc)
voxlens_fuzz(vtk-polylines ${shared}/streamlines/tract.FAT_R.vtk ${shared}/streamlines/office.binary.vtk)
voxlens_fuzz(trackvis ${shared}/streamlines/tract.IFOF_R.trk)
voxlens_fuzz(tck ${shared}/streamlines/tract.SLF1_R.tck)
voxlens_fuzz(csv-trajectories ${seeds}/flight.csv)
voxlens_fuzz(json-trajectories ${shared}/trajectories/trace_full_ac671b.json)
voxlens_fuzz(transfer-function ${seeds}/tf.json)
voxlens_fuzz(camera ${seeds}/camera.json)
voxlens_fuzz(brush ${seeds}/stroke.json)
voxlens_fuzz(events ${seeds}/events.json)
