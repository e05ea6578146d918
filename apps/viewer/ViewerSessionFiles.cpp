// The session as JSON (state(), the view key) and as files beside the data.
#include "ViewerSession.h"

#include <voxlens/ingest/Ingest.h>

#include <openvdb/io/File.h>

#include <algorithm>

namespace voxlens {

using openvdb::Vec2d;
using openvdb::math::Quatd;

namespace {

nlohmann::json quatJson(const Quatd& q) { return {q.x(), q.y(), q.z(), q.w()}; }
Quatd quatOf(const nlohmann::json& j) {
  return savedRotation(Quatd(j.at(0).get<double>(), j.at(1).get<double>(), j.at(2).get<double>(), j.at(3).get<double>()),
                       "a lens rotation");
}

nlohmann::json lensJson(const LensParams& lens) {
  nlohmann::json j = {{"center", {lens.center.x(), lens.center.y()}}, {"radius", lens.radius}, {"alpha", lens.alpha},
                      {"beta", lens.beta}, {"t_min", lens.tMin}, {"blend_power", lens.blendPower}, {"axis_rotation", quatJson(lens.axisRotation)},
                      {"light_rotation", quatJson(lens.lightRotation)}, {"local_lighting", lens.localLighting},
                      {"local_opacity", lens.localOpacity}, {"focus_specular", lens.focusSpecular}};
  if (lens.gap) j["gap"] = {lens.gap->x(), lens.gap->y()};
  if (lens.pulse) j["pulse"] = {{"mean", lens.pulse->mean}, {"sigma", lens.pulse->sigma}};
  return j;
}

LensParams lensOf(const nlohmann::json& j) {
  LensParams lens;
  lens.center = Vec2d(j.at("center").at(0).get<double>(), j.at("center").at(1).get<double>());
  lens.radius = j.at("radius").get<double>();
  lens.alpha = j.at("alpha").get<double>();
  lens.beta = j.at("beta").get<double>();
  lens.tMin = j.at("t_min").get<double>();
  lens.blendPower = j.value("blend_power", 2.0);  // sessions saved before the power existed had the thesis' 2
  lens.axisRotation = quatOf(j.at("axis_rotation"));
  lens.lightRotation = quatOf(j.at("light_rotation"));
  lens.localLighting = j.at("local_lighting").get<bool>();
  lens.localOpacity = j.at("local_opacity").get<bool>();
  lens.focusSpecular = j.at("focus_specular").get<double>();
  if (j.contains("gap")) lens.gap = Vec2d(j.at("gap").at(0).get<double>(), j.at("gap").at(1).get<double>());
  if (j.contains("pulse")) lens.pulse = ValuePulse{j.at("pulse").at("mean").get<float>(), j.at("pulse").at("sigma").get<float>()};
  return lens;
}

nlohmann::json pointJson(const openvdb::Vec3d& p) { return {p.x(), p.y(), p.z()}; }
openvdb::Vec3d pointOf(const nlohmann::json& j) { return {j.at(0).get<double>(), j.at(1).get<double>(), j.at(2).get<double>()}; }

nlohmann::json rulersJson(const std::vector<Ruler>& rulers) {
  nlohmann::json list = nlohmann::json::array();
  for (const Ruler& r : rulers) list.push_back({{"a", pointJson(r.a)}, {"b", pointJson(r.b)}, {"mm", r.lengthMm()}});
  return list;
}

/// The rulers of a session file (none in sessions saved before rulers existed).
std::vector<Ruler> rulersOf(const nlohmann::json& j) {
  std::vector<Ruler> rulers;
  for (const auto& r : j.value("rulers", nlohmann::json::array())) rulers.push_back(Ruler{pointOf(r.at("a")), pointOf(r.at("b"))});
  return rulers;
}

/// What identifies the version of a scan a session was saved for.
nlohmann::json scanIdentity(const std::filesystem::path& scan) {
  std::error_code ec;
  const auto bytes = std::filesystem::is_directory(scan, ec) ? 0 : std::filesystem::file_size(scan, ec);
  const auto modified = std::filesystem::last_write_time(scan, ec).time_since_epoch().count();
  return {{"path", std::filesystem::absolute(scan).string()}, {"bytes", bytes}, {"modified", modified}};
}

std::filesystem::path masksPath(const std::filesystem::path& scan, const std::string& name) {
  return scan.parent_path() / (scan.filename().string() + ".voxlens" + (name.empty() ? "" : "-" + name) + "-masks.vdb");
}

}  // namespace

nlohmann::json ViewerSession::state() const {
  nlohmann::json selections = nlohmann::json::array();
  for (const auto& s : edits_.state().selections)
    selections.push_back({{"id", s.id}, {"name", s.name}, {"voxels", s.mask ? s.mask->activeVoxelCount() : 0}});
  nlohmann::json j = {{"tool", toolName(tool_)},
                      {"camera", nlohmann::json::parse(camera_.toJson())},
                      {"preset", preset_},
                      {"selections", selections},
                      {"erased_voxels", edits_.state().removed ? edits_.state().removed->activeVoxelCount() : 0},
                      {"snapshots", snapshots_.size()},
                      {"brush_range", {brushRange_.first, brushRange_.second}},
                      {"second_view", secondView_},
                      {"hidden_panels", hiddenPanels_},
                      {"second_camera", secondCamera_ ? nlohmann::json::parse(secondCamera_->toJson()) : nlohmann::json("linked")},
                      {"stereo", stereo_},
                      {"slice_view", sliceView_},
                      {"locked", locked_.has_value()},
                      {"rulers", rulersJson(rulers_)},
                      {"ruler_started", rulerStart_.has_value()},
                      {"separate", separating_},
                      {"probe_radius_mm", probeRadius_},
                      {"instances", instancesSerial_},
                      {"status", status_},
                      {"message", message_}};
  if (lens_) {
    j["lens"] = lensJson(*lens_);
    j["lens"]["openness"] = lens_->openness;
  }
  if (probe_) {
    const SelectionFacts& f = probe_->facts;
    j["probe"] = {{"centre", pointJson(probe_->centre)}, {"radius_mm", probe_->radiusMm}, {"voxels", f.voxels},
                  {"mean", f.mean}, {"sd", f.standardDeviation}, {"min", f.min}, {"max", f.max}};
  }
  return j;
}

std::string ViewerSession::viewKey() const {
  nlohmann::json j = state();
  j.erase("status");
  j.erase("message");
  return j.dump();
}

Volume openForViewing(const std::filesystem::path& file) {
  if (file.extension() == ".vdb") return readVolume(file);
  ScanOptions options;
  options.warn = stderrWarnings(/*quiet=*/false);
  return ingest(readScan({file}, options));
}

std::filesystem::path ViewerSession::sessionPath(const std::filesystem::path& scan, const std::string& name) {
  return scan.parent_path() / (scan.filename().string() + ".voxlens" + (name.empty() ? "" : "-" + name) + ".json");
}

void ViewerSession::saveSession(const std::filesystem::path& scan, const std::string& name) const {
  nlohmann::json selections = nlohmann::json::array(), snapshots = nlohmann::json::array();
  openvdb::GridPtrVec masks;
  auto named = [&](openvdb::MaskGrid::ConstPtr mask, const std::string& name) {
    auto grid = mask->deepCopy();
    grid->setName(name);
    masks.push_back(grid);
  };
  named(edits_.state().removed, "removed");
  for (const auto& sel : edits_.state().selections) {
    selections.push_back({{"id", sel.id}, {"name", sel.name}, {"grid", "selection_" + std::to_string(sel.id)}});
    named(sel.mask, "selection_" + std::to_string(sel.id));
  }
  for (const auto& snap : snapshots_)
    snapshots.push_back({{"name", snap.name}, {"camera", nlohmann::json::parse(snap.camera.toJson())}, {"preset", snap.preset},
                         {"lens", snap.lens ? lensJson(*snap.lens) : nlohmann::json(nullptr)}, {"rulers", rulersJson(snap.rulers)}});
  const nlohmann::json j = {{"voxlens_session", 1},
                            {"scan", scanIdentity(scan)},
                            {"camera", nlohmann::json::parse(camera_.toJson())},
                            {"preset", preset_},
                            {"tool", toolName(tool_)},
                            {"lens", lens_ && !lensAnimation_ ? lensJson(*lens_) : nlohmann::json(nullptr)},
                            {"second_view", secondView_},
                            {"hidden_panels", hiddenPanels_},
                            {"second_camera", secondCamera_ ? nlohmann::json::parse(secondCamera_->toJson()) : nlohmann::json(nullptr)},
                            {"brush_range", {brushRange_.first, brushRange_.second}},
                            {"rulers", rulersJson(rulers_)},
                            {"separate", separating_},
                            {"probe_radius_mm", probeRadius_},
                            {"selections", selections},
                            {"snapshots", snapshots},
                            {"masks", masksPath(scan, name).filename().string()}};
  writeFileAtomically(masksPath(scan, name), [&](const std::filesystem::path& tmp) { openvdb::io::File(tmp.string()).write(masks); });
  writeJsonFile(sessionPath(scan, name), j, "session");
}

bool ViewerSession::restoreSession(const std::filesystem::path& scan, const std::string& name) {
  const auto path = sessionPath(scan, name);
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) return false;
  try {
    const nlohmann::json j = nlohmann::json::parse(readTextFile(path, "session"));
    if (j.at("scan") != scanIdentity(scan)) {
      message_ = path.filename().string() + " was saved for another version of " + scan.filename().string() + ": starting afresh";
      return false;
    }
    const auto masks = readMaskGrids(masksPath(scan, name));
    auto mask = [&](const std::string& grid) {
      const auto found = masks.find(grid);
      if (found == masks.end()) throw errorAbout(masksPath(scan, name).string(), "has no mask grid '" + grid + "'");
      return found->second;
    };
    EditSession edits;
    if (auto removed = mask("removed"); removed && removed->activeVoxelCount() > 0) edits.removeVoxels(*removed);
    for (const auto& sel : j.at("selections")) edits.addSelection(sel.at("name").get<std::string>(), mask(sel.at("grid").get<std::string>()));
    std::vector<Snapshot> snapshots;
    for (const auto& snap : j.at("snapshots")) {
      Snapshot s;
      s.name = snap.at("name").get<std::string>();
      s.camera = Camera::fromJson(snap.at("camera").dump(), path.string());
      s.preset = snap.at("preset").get<double>();
      if (!snap.at("lens").is_null()) s.lens = lensOf(snap.at("lens"));
      s.rulers = rulersOf(snap);
      snapshots.push_back(s);
    }
    const Camera camera = Camera::fromJson(j.at("camera").dump(), path.string());
    std::optional<Camera> secondCamera;  // sessions saved before it existed: linked
    if (j.contains("second_camera") && !j.at("second_camera").is_null())
      secondCamera = Camera::fromJson(j.at("second_camera").dump(), path.string());
    const std::string tool = j.at("tool").get<std::string>();
    std::vector<Ruler> rulers = rulersOf(j);
    const double probeRadius = j.value("probe_radius_mm", probeRadius_);
    const bool separating = j.value("separate", true);
    if (!(probeRadius >= 0.1 && probeRadius <= 100.0)) throw Error("probe_radius_mm out of range");
    // Everything read: now apply it.
    edits_ = std::move(edits);
    snapshots_ = std::move(snapshots);
    ++snapshotsSerial_;
    camera_ = camera;
    preset_ = j.at("preset").get<double>();
    raycaster_.setTransferFunction(transferFunction());
    if (const std::optional<Tool> named = toolNamed(tool)) tool_ = *named;
    lens_.reset();
    if (!j.at("lens").is_null()) lens_ = lensOf(j.at("lens"));
    secondView_ = j.at("second_view").get<std::string>();
    secondCamera_ = secondCamera;
    hiddenPanels_.clear();
    // Sessions saved before panels could be hidden have none hidden; unknown names are dropped.
    for (const auto& name : j.value("hidden_panels", nlohmann::json::array()))
      if (name.is_string() && std::count(panelNames().begin(), panelNames().end(), name.get<std::string>()))
        hiddenPanels_.push_back(name.get<std::string>());
    std::sort(hiddenPanels_.begin(), hiddenPanels_.end());
    brushRange_ = {j.at("brush_range").at(0).get<float>(), j.at("brush_range").at(1).get<float>()};
    rulers_ = std::move(rulers);
    separating_ = separating;
    probeRadius_ = probeRadius;
    updateSelectedVoxels();
    message_ = "reopened the session of " + scan.filename().string();
    return true;
  } catch (const std::exception& e) {
    message_ = path.filename().string() + " cannot be read (" + std::string(e.what()).substr(0, 120) + "): starting afresh";
    return false;
  }
}

}  // namespace voxlens
