# The lens viewer: a window-free session model and its GLFW + Dear ImGui window.
find_package(glfw3 REQUIRED)
find_package(OpenGL REQUIRED)
find_library(IMGUI_LIBRARY imgui REQUIRED)  # Debian's libimgui.a, with the GLFW and OpenGL3 backends
find_path(IMGUI_INCLUDE_DIR imgui.h PATH_SUFFIXES imgui REQUIRED)
find_library(STB_LIBRARY stb REQUIRED)      # its font rasteriser and rectangle packer

# The session model without a window (ImGui, GLFW): what the tests and the fuzz targets drive.
add_library(voxlens_viewer_session STATIC viewer/ViewerSession.cpp viewer/ViewerEvents.cpp viewer/ViewerSessionFiles.cpp viewer/ViewerKeys.cpp viewer/ViewerMeasure.cpp viewer/FrameRenderer.cpp viewer/ViewPanels.cpp)
target_include_directories(voxlens_viewer_session PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/viewer)
target_link_libraries(voxlens_viewer_session PUBLIC voxlens_render voxlens_ingest nlohmann_json::nlohmann_json PRIVATE voxlens_warnings)

add_library(voxlens_viewer STATIC viewer/ViewerWidgets.cpp viewer/ViewerWindow.cpp)
target_include_directories(voxlens_viewer PUBLIC ${IMGUI_INCLUDE_DIR})
target_link_libraries(voxlens_viewer
  PUBLIC voxlens_viewer_session
  PRIVATE ${IMGUI_LIBRARY} ${STB_LIBRARY} glfw OpenGL::GL ${CMAKE_DL_LIBS} voxlens_warnings)

# voxlens serve: the viewer in a web browser (Boost.Beast for HTTP and WebSocket, libjpeg-turbo
# for moving frames), its page built into the binary.
find_package(Boost 1.74 REQUIRED)
find_package(Threads REQUIRED)
find_library(TURBOJPEG_LIBRARY turbojpeg REQUIRED)  # Debian's libturbojpeg0-dev
find_path(TURBOJPEG_INCLUDE_DIR turbojpeg.h REQUIRED)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS serve/page/index.html)
file(READ serve/page/index.html VOXLENS_SERVE_PAGE)
configure_file(serve/ServePage.cpp.in ${CMAKE_CURRENT_BINARY_DIR}/ServePage.cpp @ONLY)
add_library(voxlens_serve STATIC serve/Server.cpp serve/ClientSession.cpp serve/ServeClient.cpp serve/FrameCodec.cpp ${CMAKE_CURRENT_BINARY_DIR}/ServePage.cpp)
target_include_directories(voxlens_serve PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/serve PRIVATE ${TURBOJPEG_INCLUDE_DIR})
target_link_libraries(voxlens_serve PUBLIC voxlens_viewer_session PRIVATE Boost::headers Threads::Threads ${TURBOJPEG_LIBRARY} voxlens_warnings)

add_executable(voxlens voxlens.cpp cli/CliSupport.cpp cli/IngestCommand.cpp cli/InfoCommand.cpp cli/SynthCommand.cpp
  cli/ViewCommand.cpp cli/RenderCommand.cpp cli/SliceCommand.cpp cli/MeshCommand.cpp cli/SelectCommand.cpp cli/ServeCommand.cpp)
target_compile_definitions(voxlens PRIVATE VOXLENS_VERSION="${PROJECT_VERSION}")
target_link_libraries(voxlens PRIVATE voxlens_viewer voxlens_serve voxlens_distributed voxlens_render voxlens_ingest voxlens_sparse CLI11::CLI11 nlohmann_json::nlohmann_json voxlens_warnings)
# Installed as PREFIX/bin/voxlens, finding its libraries in PREFIX/lib... wherever the prefix is.
file(RELATIVE_PATH VOXLENS_LIBS_FROM_BIN /${CMAKE_INSTALL_BINDIR} /${CMAKE_INSTALL_LIBDIR})
set_target_properties(voxlens PROPERTIES INSTALL_RPATH "$ORIGIN/${VOXLENS_LIBS_FROM_BIN}")
install(TARGETS voxlens RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})

if(VOXLENS_BUILD_PYTHON)
  add_subdirectory(python)
endif()
