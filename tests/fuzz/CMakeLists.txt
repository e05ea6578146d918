# libFuzzer targets, one per reader (tests/fuzz/fuzz_reader.cpp), built with clang in a build of
# their own: CC=clang CXX=clang++ cmake -DVOXLENS_FUZZ=ON (tools/test.sh does it). The ctest
# label "fuzz" runs each for VOXLENS_FUZZ_RUNS executions from its seeds: the project's own small
# files, real files from ../shared/data, and regressions/READER-*: every input that once found
# something. A crash, a leak, a hang past 10 s or an exception other than voxlens::Error fails
# the test, but for one crash: inside a library, in what a reader's trial-parse child runs first
# for users (sparse/Sandbox.h), is what the child contains (run-fuzz.sh, contained.py). An allocation too big for the machine throws std::bad_alloc, as it does for users
# (allocator_may_return_null); lsan-suppressions.txt names the leaks left to dependencies.
set(VOXLENS_FUZZ_RUNS 10000 CACHE STRING "executions per fuzz target in the fuzz label")
set(seeds ${CMAKE_CURRENT_SOURCE_DIR}/seeds)
set(shared ${VOXLENS_SHARED_DATA})

# Every fuzz target, to build them alone: cmake --build build-fuzz --target fuzz-targets.
add_custom_target(fuzz-targets)

# voxlens_fuzz(READER [FULL_LEAK_STACKS] [TRIALS FUNCTIONS] SEED...): the target fuzz-READER and
# its test Fuzz.READER. FULL_LEAK_STACKS unwinds every allocation's whole stack (slower), for a
# target whose leaks in a dependency are suppressed by a function the fast unwinder does not reach.
# TRIALS: the reader's functions whose library calls a trial-parse child makes first for users
# (their names' beginnings, comma-separated, for run-fuzz.sh).
function(voxlens_fuzz reader)
  cmake_parse_arguments(fuzz "FULL_LEAK_STACKS" "TRIALS" "" ${ARGN})
  # handle_abort: an assertion leaves a report with its stack, for contained.py to judge.
  set(asan detect_leaks=1:allocator_may_return_null=1:handle_abort=1)
  if(fuzz_FULL_LEAK_STACKS)
    string(APPEND asan :fast_unwind_on_malloc=0)
  endif()
  add_executable(fuzz-${reader} fuzz_reader.cpp)
  target_compile_definitions(fuzz-${reader} PRIVATE VOXLENS_FUZZ_READER="${reader}")
  target_link_libraries(fuzz-${reader} PRIVATE voxlens_viewer_session voxlens_render voxlens_ingest voxlens_sparse voxlens_warnings)
  target_link_options(fuzz-${reader} PRIVATE -fsanitize=fuzzer)
  add_dependencies(fuzz-targets fuzz-${reader})
  # The inputs that once found a crash in this reader run first, every time.
  file(GLOB regressions ${CMAKE_CURRENT_SOURCE_DIR}/regressions/${reader}-*)
  add_test(NAME Fuzz.${reader}
           COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/run-fuzz.sh $<TARGET_FILE:fuzz-${reader}> ${VOXLENS_FUZZ_RUNS}
                   ${CMAKE_CURRENT_BINARY_DIR}/corpus/${reader} ${regressions} ${fuzz_UNPARSED_ARGUMENTS}
           WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
  set_tests_properties(Fuzz.${reader} PROPERTIES LABELS fuzz ENVIRONMENT "ASAN_OPTIONS=${asan};LSAN_OPTIONS=suppressions=${CMAKE_CURRENT_SOURCE_DIR}/lsan-suppressions.txt;UBSAN_OPTIONS=halt_on_error=1:print_stacktrace=1;VOXLENS_FUZZ_TRIALS=${fuzz_TRIALS}")
endfunction()

set(dicom ${shared}/dicom/single_pydicom)
set(dicom_trials "voxlens::findDicomSeries(,voxlens::(anonymous namespace)::readSlice(")
set(vdb_trials "voxlens::(anonymous namespace)::readAllGrids(")
voxlens_fuzz(dicom TRIALS ${dicom_trials} ${shared}/dicom/ct_head_64x64x93/CTHead1.dcm ${dicom}/CT_small.dcm ${dicom}/MR_small_RLE.dcm
             ${dicom}/MR_small_bigendian.dcm ${dicom}/MR_small_implicit.dcm ${dicom}/MR_small_jp2klossless.dcm
             ${dicom}/MR_small_jpeg_ls_lossless.dcm ${dicom}/JPEG-lossy.dcm ${dicom}/image_dfl.dcm ${dicom}/no_meta.dcm
             ${dicom}/rtdose.dcm)
voxlens_fuzz(vdb TRIALS ${vdb_trials} ${seeds}/small.vdb ${seeds}/masks.vdb)
# OpenVDB allocates what a damaged Blosc size asks for; users get std::bad_alloc, ASan aborts.
target_sources(fuzz-vdb PRIVATE ThrowingNew.cpp)
# Most of their findings lay inside GDCM, its codecs and OpenVDB. voxlens refuses those it can tell
# from a DICOM file's layout (ingest/src/DicomLayout.cpp: lengths, VRs, tag order, stray bytes,
# deflated data sets) and from its JPEG headers (ingest/src/JpegHeader.cpp, J2kHeader.cpp), and
# walks every .vdb file before OpenVDB reads it (sparse/src/VdbLayout.cpp: lengths, counts, raw
# chunk sizes); leaks on the libraries' failing paths are named in lsan-suppressions.txt. For users
# the libraries' other crashes happen in the trial child, and each test's log names those it met.
# Series stacking (slice order, positions, spacing, orientation): three slices of the real CT head
# in one input, in order and out of it, each file followed by a separator (fuzz_reader.cpp).
voxlens_fuzz(dicom-series TRIALS ${dicom_trials} ${seeds}/ct-head-3-slices.dcmseries ${seeds}/ct-head-slices-out-of-order.dcmseries)
voxlens_fuzz(metaimage ${seeds}/small.mha ${shared}/volumes/HeadMRVolume.mhd ${shared}/volumes/frogtissue.mhd)
voxlens_fuzz(nrrd ${seeds}/small.nrrd ${shared}/volumes/FLAIR.nrrd)
voxlens_fuzz(nifti TRIALS "voxlens::(anonymous namespace)::readHeader(" ${shared}/volumes/nifti/anatomical.nii ${shared}/volumes/nifti/example_nifti2.nii.gz)
voxlens_fuzz(vtk-image ${shared}/volumes/ironProt.vtk)
voxlens_fuzz(vti ${shared}/volumes/hydrogen.vti)
voxlens_fuzz(slc ${shared}/volumes/neghip.slc)
# A flow field small enough for -max_len (office.binary.vtk is 235 KB), so that tracing is fuzzed.
voxlens_fuzz(vtk-polylines FULL_LEAK_STACKS ${shared}/streamlines/tract.FAT_R.vtk ${seeds}/vortex.vtk)
voxlens_fuzz(trackvis ${shared}/streamlines/tract.IFOF_R.trk)
voxlens_fuzz(tck ${shared}/streamlines/tract.SLF1_R.tck)
voxlens_fuzz(trx ${seeds}/small.trx)
voxlens_fuzz(csv-trajectories ${seeds}/flight.csv)
voxlens_fuzz(json-trajectories ${shared}/trajectories/trace_full_ac671b.json)
voxlens_fuzz(transfer-function ${seeds}/tf.json)
voxlens_fuzz(camera ${seeds}/camera.json)
voxlens_fuzz(brush ${seeds}/stroke.json)
voxlens_fuzz(events ${seeds}/events.json)
voxlens_fuzz(session TRIALS ${vdb_trials} ${seeds}/session.json)
