# The Python module `voxlens` (pybind11 and numpy): the library's jobs for scripts and notebooks,
# importable from the build tree as build/python/voxlens (PYTHONPATH=build/python).
# Debian's python3-numpy, python3-pybind11 and python3-pytest are installed for the system
# interpreter, which PATH may hide behind another one (pyenv's): that one is the default here.
if(NOT DEFINED Python3_EXECUTABLE AND EXISTS /usr/bin/python3)
  set(Python3_EXECUTABLE /usr/bin/python3)
endif()
find_package(Python3 REQUIRED COMPONENTS Interpreter Development.Module NumPy)
find_package(pybind11 2.10 CONFIG REQUIRED)

set(VOXLENS_PYTHON_PACKAGE ${CMAKE_BINARY_DIR}/python/voxlens)
pybind11_add_module(_voxlens Module.cpp VolumeBindings.cpp RenderBindings.cpp)
target_compile_definitions(_voxlens PRIVATE VOXLENS_VERSION="${PROJECT_VERSION}")
target_link_libraries(_voxlens PRIVATE voxlens_render voxlens_ingest voxlens_sparse voxlens_warnings)
set_target_properties(_voxlens PROPERTIES LIBRARY_OUTPUT_DIRECTORY ${VOXLENS_PYTHON_PACKAGE})
configure_file(voxlens/__init__.py ${VOXLENS_PYTHON_PACKAGE}/__init__.py COPYONLY)
set(VOXLENS_PYTHON_EXECUTABLE ${Python3_EXECUTABLE} CACHE INTERNAL "the interpreter the module is built for (its tests run under it)")

# `cmake --install` puts the package where the interpreter looks under the prefix: Debian's
# python3 reads PREFIX/lib/python3.X/dist-packages for /usr/local (and -DVOXLENS_PYTHON_INSTALL_DIR
# takes any other place), and the module finds the libraries in PREFIX/lib... from there.
set(VOXLENS_PYTHON_INSTALL_DIR lib/python${Python3_VERSION_MAJOR}.${Python3_VERSION_MINOR}/dist-packages CACHE STRING
  "where cmake --install puts the voxlens Python package, under the prefix")
file(RELATIVE_PATH VOXLENS_LIBS_FROM_MODULE /${VOXLENS_PYTHON_INSTALL_DIR}/voxlens /${CMAKE_INSTALL_LIBDIR})
set_target_properties(_voxlens PROPERTIES INSTALL_RPATH "$ORIGIN/${VOXLENS_LIBS_FROM_MODULE}")
install(TARGETS _voxlens LIBRARY DESTINATION ${VOXLENS_PYTHON_INSTALL_DIR}/voxlens)
install(FILES voxlens/__init__.py DESTINATION ${VOXLENS_PYTHON_INSTALL_DIR}/voxlens)
