add_library(voxlens_ingest SHARED
  src/Scan.cpp src/MetaImage.cpp src/Nrrd.cpp src/VtkImage.cpp src/Dicom.cpp src/SynthBaggage.cpp src/SynthChest.cpp
  src/TextFile.cpp src/VtkLegacyLayout.cpp src/SlcLayout.cpp src/DicomLayout.cpp src/JpegHeader.cpp src/J2kHeader.cpp src/DicomStack.cpp src/StderrCapture.cpp src/Nifti.cpp src/Trx.cpp src/Polylines.cpp src/Streamlines.cpp src/Plot3d.cpp src/Trajectories.cpp src/Density.cpp src/SynthPolylines.cpp)
target_include_directories(voxlens_ingest PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(voxlens_ingest
  PUBLIC voxlens_sparse
  PRIVATE voxlens_warnings ZLIB::ZLIB voxlens_nifti voxlens_zip gdcmMSFF nlohmann_json::nlohmann_json
          VTK::CommonCore VTK::CommonDataModel VTK::IOLegacy VTK::IOXML VTK::IOImage VTK::IOParallel VTK::FiltersFlowPaths)
set_target_properties(voxlens_ingest PROPERTIES EXPORT_NAME ingest)
add_library(voxlens::ingest ALIAS voxlens_ingest)
