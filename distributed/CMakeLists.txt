# Sort-last rendering on MPI ranks, composited by IceT (include/voxlens/distributed/Distributed.h).
add_library(voxlens_distributed SHARED src/Ranks.cpp src/DistributedRender.cpp src/DistributedDensity.cpp)
target_include_directories(voxlens_distributed PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(voxlens_distributed PUBLIC voxlens_render voxlens_ingest voxlens_sparse PRIVATE voxlens_warnings IceT::MPI MPI::MPI_C)
add_library(voxlens::distributed ALIAS voxlens_distributed)
# MPI's C interface only: Open MPI's mpi.h pulls its deprecated C++ bindings into C++ otherwise.
target_compile_definitions(voxlens_distributed PRIVATE OMPI_SKIP_MPICXX MPICH_SKIP_MPICXX)
# Installed beside the other libraries for the CLI; not part of the CMake package (its users
# would need MPI and IceT found too).
install(TARGETS voxlens_distributed LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
