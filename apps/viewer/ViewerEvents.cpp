// Event scripts: the viewer's input events as JSON (--record, --replay), and JSON files written
// atomically.
#include "ViewerSession.h"

#include <algorithm>
#include <fstream>

namespace voxlens {

nlohmann::json InputEvent::toJson() const {
  nlohmann::json j = {{"type", type}, {"time", time}};
  if (type == "press" || type == "release" || type == "move" || type == "double" || type == "wheel") {
    j["x"] = x;
    j["y"] = y;
  }
  if (type == "press" || type == "release" || type == "double") j["button"] = button;
  if (mods) j["mods"] = mods;
  if (type == "wheel") j["wheel"] = wheel;
  if (!value.empty()) j["value"] = value;
  return j;
}

InputEvent InputEvent::fromJson(const nlohmann::json& j, const std::string& what) {
  static const std::vector<std::string> types = {"press", "release", "move",    "double", "wheel",
                                                 "key",   "tool",    "preset", "restore", "range", "second", "instant", "blend", "open",
                                                 "rename", "forget", "panel", "link"};
  if (!j.is_object() || !j.contains("type") || !j["type"].is_string())
    throw errorAbout(what, "an event is not an object with a \"type\"");
  InputEvent e;
  e.type = j["type"].get<std::string>();
  if (std::find(types.begin(), types.end(), e.type) == types.end())
    throw errorAbout(what, "unknown event type '" + e.type + "'");
  try {
    e.time = j.value("time", 0.0);
    e.x = j.value("x", 0.0);
    e.y = j.value("y", 0.0);
    e.button = j.value("button", 0);
    e.mods = j.value("mods", 0);
    e.wheel = j.value("wheel", 0.0);
    e.value = j.contains("value") ? (j["value"].is_string() ? j["value"].get<std::string>() : j["value"].dump()) : "";
  } catch (const nlohmann::json::exception& ex) {
    throw errorAbout(what, std::string("malformed '") + e.type + "' event: " + ex.what());
  }
  return e;
}

std::vector<InputEvent> loadEvents(const std::filesystem::path& path) {
  const std::string what = path.string();
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(readTextFile(path, "event script"));
  } catch (const nlohmann::json::exception& e) {
    throw errorAbout(what, std::string("not valid JSON: ") + e.what());
  }
  const nlohmann::json& list = j.is_object() && j.contains("events") ? j["events"] : j;
  if (!list.is_array()) throw errorAbout(what, "expected a list of events (or {\"events\": [...]})");
  std::vector<InputEvent> events;
  double previous = 0.0;
  for (const auto& item : list) {
    events.push_back(InputEvent::fromJson(item, what));
    if (events.back().time < previous) throw errorAbout(what, "event times go backwards at event " + std::to_string(events.size()));
    previous = events.back().time;
  }
  return events;
}

void saveEvents(const std::vector<InputEvent>& events, const std::filesystem::path& path) {
  nlohmann::json list = nlohmann::json::array();
  for (const auto& e : events) list.push_back(e.toJson());
  writeJsonFile(path, nlohmann::json{{"events", list}}, "event script");
}

void writeJsonFile(const std::filesystem::path& path, const nlohmann::json& j, const std::string& what) {
  const std::string text = j.dump(1) + "\n";
  writeFileAtomically(path, [&](const std::filesystem::path& tmp) {
    std::ofstream out(tmp);
    out << text;
    if (!out) throw errorAbout(path.string(), "cannot write the " + what);
  });
}

}  // namespace voxlens
