// One libFuzzer target per reader: VOXLENS_FUZZ_READER (a compile definition) names the reader
// this executable feeds, so every target shares this one table of what each reader is called
// through, as ingest, render and the viewer call it.
#include "FuzzInput.h"

#include "ViewerSession.h"

#include <voxlens/ingest/Ingest.h>
#include <voxlens/ingest/Polylines.h>
#include <voxlens/render/Camera.h>
#include <voxlens/render/Editing.h>
#include <voxlens/render/TransferFunction.h>

#include <cstdlib>
#include <string_view>

namespace voxlens::fuzz {
namespace {

constexpr std::string_view kReader = VOXLENS_FUZZ_READER;

void read(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  const auto file = [&](const char* extension) { return asFile(data, size, extension); };
  if (kReader == "metaimage") ingest(readMetaImage(file(".mha")));
  else if (kReader == "nrrd") ingest(readNrrd(file(".nrrd")));
  else if (kReader == "vtk-image") ingest(readVtkImage(file(".vtk")));
  else if (kReader == "vti") ingest(readVtkImage(file(".vti")));
  else if (kReader == "slc") ingest(readVtkImage(file(".slc")));
  else if (kReader == "vtk-polylines") withoutOutlierPoints(readVtkPolylines(file(".vtk"), StreamlineSeeding{200, 1, 0.01, {}}));
  else if (kReader == "trackvis") withoutOutlierPoints(readTrackVis(file(".trk")));
  else if (kReader == "tck") withoutOutlierPoints(readTck(file(".tck")));
  else if (kReader == "csv-trajectories") withoutOutlierPoints(readTrajectories(file(".csv")));
  else if (kReader == "json-trajectories") withoutOutlierPoints(readTrajectories(file(".json")));
  else if (kReader == "transfer-function") TransferFunction::fromJson(text, "tf.json").visibleValues();
  else if (kReader == "camera") Camera::fromJson(text, "camera.json").eye();
  else if (kReader == "brush") BrushStroke::fromJson(text, "stroke.json").coalesced();
  else if (kReader == "events") loadEvents(file(".json"));
  else std::abort();  // a target named for no reader
}

}  // namespace
}  // namespace voxlens::fuzz

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  voxlens::fuzz::expectReadOrError([&] { voxlens::fuzz::read(data, size); });
  return 0;
}
