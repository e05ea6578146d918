// One libFuzzer target per reader: VOXLENS_FUZZ_READER (a compile definition) names the reader
// this executable feeds, so every target shares this one table of what each reader is called
// through, as ingest, render and the viewer call it. The fuzz build parses DICOM and .vdb files
// in-process (no trial-parse child: VOXLENS_TRIAL_PARSE_IN_PROCESS), so these targets run the
// code the child runs for users.
#include "FuzzInput.h"

#include "ViewerSession.h"

#include <voxlens/ingest/Ingest.h>
#include <voxlens/ingest/Polylines.h>
#include <voxlens/ingest/Synth.h>
#include <voxlens/render/Camera.h>
#include <voxlens/render/Editing.h>
#include <voxlens/render/TransferFunction.h>

#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <string_view>

namespace voxlens::fuzz {
namespace {

constexpr std::string_view kReader = VOXLENS_FUZZ_READER;

InputEvent fixtureEvent(const std::string& type, double x, double y, const std::string& value = "") {
  nlohmann::json j = {{"type", type}, {"x", x}, {"y", y}};
  if (!value.empty()) j["value"] = value;
  return InputEvent::fromJson(j, "fixture event");
}

/// The session target's viewer, on a 64^3 bag at a fixed path and modification time: the scan
/// seeds/session.json was saved for, so that inputs mutated from it get past the check that a
/// session belongs to its scan. The session's masks file is written here, once; each input is
/// then the session file restored.
struct SessionFixture {
  std::filesystem::path scan = "/tmp/voxlens-fuzz-session/bag.vdb";
  std::unique_ptr<ViewerSession> viewer;

  SessionFixture() {
    std::filesystem::create_directories(scan.parent_path());
    writeVolume(synthBaggage(64), scan);
    std::filesystem::last_write_time(scan, std::filesystem::file_time_type(std::chrono::hours(24 * 365)));
    viewer = std::make_unique<ViewerSession>(readVolume(scan), 640, 360);
    // Something of each kind a session keeps: an erasure and a selection (double-clicks along the
    // middle row until one meets an object), a snapshot.
    const auto clickAlongTheMiddleUntil = [&](const char* tool, const auto& done) {
      viewer->handle(fixtureEvent("tool", 0.0, 0.0, tool));
      for (int x = 40; x < 640 && !done(); x += 40) viewer->handle(fixtureEvent("double", x, 180.0));
    };
    clickAlongTheMiddleUntil("eraser", [&] { return viewer->edits().state().removed->activeVoxelCount() > 0; });
    clickAlongTheMiddleUntil("select", [&] { return !viewer->edits().state().selections.empty(); });
    viewer->handle(fixtureEvent("key", 0.0, 0.0, "space"));
    viewer->saveSession(scan);
    // What seeds/session.json (and seeds/masks.vdb) were copied from, before inputs overwrite it.
    std::filesystem::copy_file(ViewerSession::sessionPath(scan), scan.parent_path() / "saved-session.json",
                               std::filesystem::copy_options::overwrite_existing);
  }
};

void restoreSession(const std::uint8_t* data, std::size_t size) {
  static SessionFixture fixture;
  std::ofstream(ViewerSession::sessionPath(fixture.scan), std::ios::binary | std::ios::trunc)
      .write(reinterpret_cast<const char*>(data), std::streamsize(size));
  fixture.viewer->restoreSession(fixture.scan);  // a session it cannot use: a message and a fresh start
}

/// A DICOM series as one input: its files one after another, each followed by kSliceEnd (at most
/// 64), written into a folder of its own, which the reader walks and stacks as it does a
/// user's series folder.
constexpr std::string_view kSliceEnd = "\nVOXLENS-SLICE-END\n";

std::filesystem::path asSeriesFolder(const std::uint8_t* data, std::size_t size) {
  const auto folder = ownTemporary("voxlens-fuzz-series");
  std::filesystem::remove_all(folder);
  std::filesystem::create_directories(folder);
  const std::string_view input(reinterpret_cast<const char*>(data), size);
  std::size_t start = 0;
  for (int slice = 0; slice < 64 && start < input.size(); ++slice) {
    const std::size_t end = std::min(input.find(kSliceEnd, start), input.size());
    std::ofstream(folder / ("slice-" + std::to_string(slice) + ".dcm"), std::ios::binary)
        .write(input.data() + start, std::streamsize(end - start));
    start = end + kSliceEnd.size();
  }
  return folder;
}

void read(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  const auto file = [&](const char* extension) { return asFile(data, size, "voxlens-fuzz", extension); };
  if (kReader == "dicom") ingest(readDicom({file(".dcm")}, DicomOptions{}));
  else if (kReader == "dicom-series") ingest(readDicom({asSeriesFolder(data, size)}, DicomOptions{}));
  else if (kReader == "vdb") readVolume(file(".vdb"));
  else if (kReader == "metaimage") ingest(readMetaImage(file(".mha")));
  else if (kReader == "nrrd") ingest(readNrrd(file(".nrrd")));
  else if (kReader == "nifti") ingest(readNifti(file(".nii.gz")));  // gzread takes plain files too
  else if (kReader == "vtk-image") ingest(readVtkImage(file(".vtk")));
  else if (kReader == "vti") ingest(readVtkImage(file(".vti")));
  else if (kReader == "slc") ingest(readVtkImage(file(".slc")));
  // Flow fields: 20 streamlines an input, so that tracing fits its 10,000 executions in about 90 s.
  else if (kReader == "vtk-polylines") withoutOutlierPoints(readVtkPolylines(file(".vtk"), StreamlineSeeding{20, 1, 0.01, {}}));
  else if (kReader == "trackvis") withoutOutlierPoints(readTrackVis(file(".trk")));
  else if (kReader == "tck") withoutOutlierPoints(readTck(file(".tck")));
  else if (kReader == "trx") withoutOutlierPoints(readTrx(file(".trx")));
  else if (kReader == "csv-trajectories") withoutOutlierPoints(readTrajectories(file(".csv")));
  else if (kReader == "json-trajectories") withoutOutlierPoints(readTrajectories(file(".json")));
  else if (kReader == "transfer-function") TransferFunction::fromJson(text, "tf.json").visibleValues();
  else if (kReader == "camera") Camera::fromJson(text, "camera.json").eye();
  else if (kReader == "brush") BrushStroke::fromJson(text, "stroke.json").coalesced();
  else if (kReader == "events") loadEvents(file(".json"));
  else if (kReader == "session") restoreSession(data, size);
  else std::abort();  // a target named for no reader
}

}  // namespace
}  // namespace voxlens::fuzz

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  voxlens::fuzz::expectReadOrError([&] { voxlens::fuzz::read(data, size); });
  return 0;
}
