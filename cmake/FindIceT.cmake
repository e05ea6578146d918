# IceT, the sort-last compositing engine, as Debian 12 ships it inside ParaView 5.11
# (paraview-dev): headers under paraview-5.11/vtkicet/src/include, libraries vtkIceTCore-pv5.11
# and vtkIceTMPI-pv5.11. IceT has no CMake package there. Gives the target IceT::MPI.
find_path(IceT_INCLUDE_DIR IceTMPI.h PATH_SUFFIXES paraview-5.11/vtkicet/src/include)
find_path(IceT_CONFIG_DIR IceTConfig.h PATH_SUFFIXES paraview-5.11/vtkicet/src/include paraview-5.11/vtkicet)
find_library(IceT_CORE_LIBRARY NAMES vtkIceTCore-pv5.11 IceTCore)
find_library(IceT_MPI_LIBRARY NAMES vtkIceTMPI-pv5.11 IceTMPI)
include(FindPackageHandleStandardArgs)
find_package_handle_standard_args(IceT
  REQUIRED_VARS IceT_INCLUDE_DIR IceT_CONFIG_DIR IceT_CORE_LIBRARY IceT_MPI_LIBRARY
  FAIL_MESSAGE "IceT not found: install Debian's paraview-dev (bash tools/setup-debian.sh), which holds IceT.h, IceTMPI.h and libvtkIceTMPI-pv5.11")
if(IceT_FOUND AND NOT TARGET IceT::MPI)
  add_library(IceT::MPI INTERFACE IMPORTED)
  target_include_directories(IceT::MPI SYSTEM INTERFACE ${IceT_INCLUDE_DIR} ${IceT_CONFIG_DIR})
  target_link_libraries(IceT::MPI INTERFACE ${IceT_MPI_LIBRARY} ${IceT_CORE_LIBRARY} MPI::MPI_C)
endif()
