# OpenVDB ships a find module, not a package config: Debian installs it beside the library, under
# lib/<multiarch>/cmake/OpenVDB. Used by voxlens' own build and by its installed package.
find_path(VOXLENS_OPENVDB_MODULE_DIR FindOpenVDB.cmake
  PATH_SUFFIXES lib/${CMAKE_LIBRARY_ARCHITECTURE}/cmake/OpenVDB lib/cmake/OpenVDB lib64/cmake/OpenVDB
  DOC "the folder of OpenVDB's FindOpenVDB.cmake")
if(NOT VOXLENS_OPENVDB_MODULE_DIR)
  message(FATAL_ERROR "FindOpenVDB.cmake not found: install libopenvdb-dev, or set VOXLENS_OPENVDB_MODULE_DIR to its folder")
endif()
list(APPEND CMAKE_MODULE_PATH ${VOXLENS_OPENVDB_MODULE_DIR})
