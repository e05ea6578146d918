add_library(voxlens_render SHARED src/Raycaster.cpp src/FrameTracer.cpp src/Footprint.cpp src/RayKernel.cpp src/RayPackets.cpp src/SkipMap.cpp src/ViewMasks.cpp src/SimdTarget.cpp src/Editing.cpp src/Lens.cpp src/AutoLens.cpp src/Mesh.cpp src/MeshIO.cpp src/Surface.cpp src/TransferFunction.cpp src/Camera.cpp src/Image.cpp src/Slice.cpp src/RenderJob.cpp)
target_include_directories(voxlens_render PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>
  PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})  # Highway's foreach_target re-includes "src/RayKernel.cpp"
target_link_libraries(voxlens_render PUBLIC voxlens_sparse PRIVATE voxlens_warnings hwy::hwy PNG::PNG nlohmann_json::nlohmann_json embree
  VTK::CommonCore VTK::CommonDataModel VTK::IOXML)
# The packet kernel without contraction into fused multiply-adds: its targets with FMA (AVX2,
# AVX-512) would contract differently from those without, and every target must composite the
# same bits as the one-lane baseline. The skip map's file decodes values as the kernel does
# (ValueCode::decode), so that its cells' visibility is that of the values the kernel samples.
set_source_files_properties(src/RayKernel.cpp src/SkipMap.cpp PROPERTIES COMPILE_OPTIONS -ffp-contract=off)
# The packet kernel's targets: Highway's attainable ones but SSSE3 (processors without SSE4.1
# are from before 2008; the portable baseline serves them).
set_source_files_properties(src/RayKernel.cpp PROPERTIES COMPILE_DEFINITIONS HWY_DISABLED_TARGETS=HWY_SSSE3)
set_target_properties(voxlens_render PROPERTIES EXPORT_NAME render)
add_library(voxlens::render ALIAS voxlens_render)
