add_library(voxlens_render src/Raycaster.cpp src/Editing.cpp src/Lens.cpp src/Mesh.cpp src/MeshIO.cpp src/Surface.cpp src/TransferFunction.cpp src/Camera.cpp src/Image.cpp src/Slice.cpp)
target_include_directories(voxlens_render PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(voxlens_render PUBLIC voxlens_sparse PRIVATE voxlens_warnings PNG::PNG nlohmann_json::nlohmann_json embree
  VTK::CommonCore VTK::CommonDataModel VTK::IOXML)
# Without contraction into fused multiply-adds: a ray marched in a packet (RayPackets) must round
# as one marched alone, and the compiler contracts the two differently.
set_source_files_properties(src/Raycaster.cpp PROPERTIES COMPILE_OPTIONS -ffp-contract=off)
