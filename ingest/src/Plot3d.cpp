// PLOT3D flow solutions (an XYZ grid file and a Q solution file) through VTK's
// vtkMultiBlockPLOT3DReader, which detects the layout (byte order, Fortran record marks,
// precision, 2D/3D, multi-grid, IBLANK) from the file sizes; the velocity (momentum / density)
// is traced like any other flow field.
#include "Streamlines.h"
#include "VtkErrors.h"

#include <voxlens/sparse/Sandbox.h>

#include <vtkMultiBlockDataSet.h>
#include <vtkMultiBlockPLOT3DReader.h>
#include <vtkNew.h>
#include <vtkPointData.h>
#include <vtkStructuredGrid.h>

#include <fstream>

namespace voxlens {

namespace fs = std::filesystem;
using namespace ingest_internal;

namespace {

constexpr int kVelocity = 200;  // PLOT3D's vector function number for momentum / density

/// The reader's layout guess for a grid file, without reading any data.
bool looksLikePlot3dGrid(const fs::path& path) {
  vtkObject::GlobalWarningDisplayOff();
  vtkNew<vtkMultiBlockPLOT3DReader> reader;
  reader->SetXYZFileName(path.c_str());
  reader->AutoDetectFormatOn();
  VtkErrorCatcher quiet(reader);
  return reader->CanReadBinaryFile(path.c_str()) == 1;
}

}  // namespace

bool isPlot3dGrid(const fs::path& path) {
  std::error_code ec;
  if (!fs::is_regular_file(path, ec)) return false;
  const std::string ext = lower(path.extension().string());
  // .bin and .dat are raw volumes too: only a file whose size fits a PLOT3D grid layout counts.
  if (ext != ".xyz" && ext != ".x" && ext != ".g" && ext != ".p3d" && ext != ".bin" && ext != ".dat") return false;
  bool grid = false;
  try {
    trialParseInChild(path.string(), [&] { looksLikePlot3dGrid(path); });
    grid = looksLikePlot3dGrid(path);
  } catch (const Error&) {
  }
  return grid;
}

PolylineSet readPlot3dFlow(const fs::path& grid, const fs::path& solution, const StreamlineSeeding& seeding) {
  const std::string file = grid.string();
  std::error_code ec;
  for (const fs::path& p : {grid, solution})
    if (!fs::is_regular_file(p, ec)) throw errorAbout(p.string(), "no such file");
  if (!isPlot3dGrid(grid)) throw errorAbout(file, "not a PLOT3D grid (XYZ) file VTK can read");
  vtkObject::GlobalWarningDisplayOff();
  const auto read = [&](vtkMultiBlockPLOT3DReader* reader) {
    reader->SetXYZFileName(grid.c_str());
    reader->SetQFileName(solution.c_str());
    reader->AutoDetectFormatOn();
    reader->SetVectorFunctionNumber(kVelocity);
    updateOrThrow(solution.string(), "VTK cannot read it as the PLOT3D solution of " + file, reader);
  };
  // VTK trusts the sizes the files state (a short Q file aborts it): the grid was trial-read by
  // isPlot3dGrid, and the pair is read first in a child process.
  trialParseInChild(solution.string() + " (the PLOT3D solution of " + file + ")", [&] {
    vtkNew<vtkMultiBlockPLOT3DReader> reader;
    read(reader);
  });
  vtkNew<vtkMultiBlockPLOT3DReader> reader;
  read(reader);
  vtkMultiBlockDataSet* blocks = reader->GetOutput();
  auto* field = blocks && blocks->GetNumberOfBlocks() > 0 ? vtkStructuredGrid::SafeDownCast(blocks->GetBlock(0)) : nullptr;
  if (!field || field->GetNumberOfPoints() == 0) throw errorAbout(file, "the PLOT3D files hold no grid");
  if (!field->GetPointData()->GetVectors())
    throw errorAbout(solution.string(), "holds no momentum for the grid " + file + " (not a PLOT3D Q file?)");
  PolylineSet set = traceStreamlines(field, file, seeding);
  set.source = file + " + " + solution.string();
  int dims[3];
  field->GetDimensions(dims);
  set.attributes["plot3d"] = "grid " + std::to_string(dims[0]) + "x" + std::to_string(dims[1]) + "x" + std::to_string(dims[2]) +
                             (blocks->GetNumberOfBlocks() > 1 ? " (the first of " + std::to_string(blocks->GetNumberOfBlocks()) + " grids)" : "") +
                             ", velocity = momentum / density from the Q file";
  return set;
}

}  // namespace voxlens
