add_executable(voxlens voxlens.cpp)
target_link_libraries(voxlens PRIVATE voxlens_render voxlens_ingest voxlens_sparse CLI11::CLI11 nlohmann_json::nlohmann_json voxlens_warnings)
