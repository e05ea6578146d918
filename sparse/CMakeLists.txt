add_library(voxlens_sparse SHARED src/Volume.cpp src/Bricks.cpp src/VdbLayout.cpp src/Sandbox.cpp src/Selection.cpp src/Warnings.cpp)
target_include_directories(voxlens_sparse PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(voxlens_sparse PUBLIC OpenVDB::openvdb TBB::tbb PRIVATE voxlens_warnings)
# Fuzz builds parse untrusted files in-process: a crash the trial-parse child would contain is
# what the fuzzer is looking for, and libFuzzer sees neither coverage nor crashes in a child.
if(VOXLENS_FUZZ)
  target_compile_definitions(voxlens_sparse PRIVATE VOXLENS_TRIAL_PARSE_IN_PROCESS)
endif()
set_target_properties(voxlens_sparse PROPERTIES EXPORT_NAME sparse)
add_library(voxlens::sparse ALIAS voxlens_sparse)
