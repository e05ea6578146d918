add_library(voxlens_sparse src/Volume.cpp src/Sandbox.cpp src/Selection.cpp)
target_include_directories(voxlens_sparse PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(voxlens_sparse PUBLIC OpenVDB::openvdb TBB::tbb PRIVATE voxlens_warnings)
