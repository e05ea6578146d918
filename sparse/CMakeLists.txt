add_library(voxlens_sparse src/Volume.cpp src/Sandbox.cpp src/Selection.cpp src/Warnings.cpp)
target_include_directories(voxlens_sparse PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(voxlens_sparse PUBLIC OpenVDB::openvdb TBB::tbb PRIVATE voxlens_warnings)
# Fuzz builds parse untrusted files in-process: a crash the trial-parse child would contain is
# what the fuzzer is looking for, and libFuzzer sees neither coverage nor crashes in a child.
if(VOXLENS_FUZZ)
  target_compile_definitions(voxlens_sparse PRIVATE VOXLENS_TRIAL_PARSE_IN_PROCESS)
endif()
