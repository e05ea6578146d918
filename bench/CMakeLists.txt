add_executable(voxlens_bench_ingest ingest_bench.cpp)
target_link_libraries(voxlens_bench_ingest PRIVATE voxlens_ingest voxlens_warnings)

add_executable(voxlens_bench_render render_bench.cpp)
target_link_libraries(voxlens_bench_render PRIVATE voxlens_render voxlens_ingest voxlens_warnings
  VTK::RenderingVolume VTK::RenderingVolumeOpenGL2 VTK::RenderingOpenGL2 VTK::IOImage VTK::InteractionStyle)
target_compile_definitions(voxlens_bench_render PRIVATE VOXLENS_SHARED_DATA="${CMAKE_SOURCE_DIR}/../shared/data")
vtk_module_autoinit(TARGETS voxlens_bench_render MODULES VTK::RenderingVolumeOpenGL2 VTK::RenderingOpenGL2 VTK::InteractionStyle)

add_executable(voxlens_bench_lens lens_bench.cpp)
target_link_libraries(voxlens_bench_lens PRIVATE voxlens_render voxlens_ingest voxlens_warnings)
target_compile_definitions(voxlens_bench_lens PRIVATE VOXLENS_SHARED_DATA="${CMAKE_SOURCE_DIR}/../shared/data")

add_executable(voxlens_bench_mesh mesh_bench.cpp)
target_link_libraries(voxlens_bench_mesh PRIVATE voxlens_render voxlens_ingest voxlens_warnings VTK::FiltersCore VTK::CommonDataModel)
target_compile_definitions(voxlens_bench_mesh PRIVATE VOXLENS_SHARED_DATA="${CMAKE_SOURCE_DIR}/../shared/data")

add_executable(voxlens_bench_selection selection_bench.cpp)
target_link_libraries(voxlens_bench_selection PRIVATE voxlens_render voxlens_ingest voxlens_warnings)

add_executable(voxlens_bench_kde kde_bench.cpp)
target_link_libraries(voxlens_bench_kde PRIVATE voxlens_ingest voxlens_warnings)

add_executable(voxlens_bench_viewer viewer_bench.cpp)
target_link_libraries(voxlens_bench_viewer PRIVATE voxlens_viewer voxlens_ingest voxlens_warnings)

add_executable(voxlens_bench_render_call render_call_bench.cpp)
target_link_libraries(voxlens_bench_render_call PRIVATE voxlens_render voxlens_warnings)

add_executable(voxlens_bench_serve serve_bench.cpp)
target_link_libraries(voxlens_bench_serve PRIVATE voxlens_serve voxlens_viewer_session voxlens_ingest voxlens_warnings)
