// Event scripts: the viewer's typed input events as JSON (--record, --replay), checked as they
// are read, and JSON files written atomically.
#include "ViewerSession.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <iomanip>
#include <sstream>
#include <type_traits>

namespace voxlens {

namespace {

using namespace input;

/// "a, b, c": the names an error message offers.
std::string listOf(const std::vector<std::string>& names) {
  std::string list;
  for (const auto& name : names) list += (list.empty() ? "" : ", ") + name;
  return list;
}

/// A number as event scripts carry it in "value": the shortest text that reads back the same.
std::string numberText(double v) {
  std::ostringstream out;
  out << std::setprecision(17) << v;
  return out.str();
}

/// The JSON type name and the "value" of each action (empty: none).
struct Written {
  std::string type, value;
};

Written written(const InputAction& action) {
  return std::visit(
      [](const auto& a) -> Written {
        using A = std::decay_t<decltype(a)>;
        const auto second = [](const Pointer& p) { return p.inSecondView ? std::string("second") : std::string(); };
        if constexpr (std::is_same_v<A, Press>) return {"press", second(a)};
        else if constexpr (std::is_same_v<A, Release>) return {"release", second(a)};
        else if constexpr (std::is_same_v<A, Move>) return {"move", second(a)};
        else if constexpr (std::is_same_v<A, DoubleClick>) return {"double", second(a)};
        else if constexpr (std::is_same_v<A, Wheel>) return {"wheel", ""};
        else if constexpr (std::is_same_v<A, Key>) return {"key", a.name};
        else if constexpr (std::is_same_v<A, ChooseTool>) return {"tool", toolName(a.tool)};
        else if constexpr (std::is_same_v<A, Preset>) return {"preset", numberText(a.position)};
        else if constexpr (std::is_same_v<A, Blend>) return {"blend", numberText(a.position)};
        else if constexpr (std::is_same_v<A, Instant>) return {"instant", numberText(a.u)};
        else if constexpr (std::is_same_v<A, BrushRange>) return {"range", numberText(a.lo) + " " + numberText(a.hi)};
        else if constexpr (std::is_same_v<A, Separate>) return {"separate", a.on ? "on" : "off"};
        else if constexpr (std::is_same_v<A, ProbeRadius>) return {"probe-radius", numberText(a.mm)};
        else if constexpr (std::is_same_v<A, SecondView>) return {"second", a.shows};
        else if constexpr (std::is_same_v<A, LinkSecondView>) return {"link", a.linked ? "on" : "off"};
        else if constexpr (std::is_same_v<A, Panel>) return {"panel", a.name + (a.shown ? " on" : " off")};
        else if constexpr (std::is_same_v<A, RestoreSnapshot>) return {"restore", std::to_string(a.index)};
        else if constexpr (std::is_same_v<A, RenameSnapshot>) return {"rename", std::to_string(a.index) + " " + a.name};
        else if constexpr (std::is_same_v<A, ForgetSnapshot>) return {"forget", std::to_string(a.index)};
        else return {"open", a.file};
      },
      action);
}

/// Reads one event's fields, each checked, with errors that name the script and the event.
class EventReader {
 public:
  EventReader(const nlohmann::json& j, const std::string& what, std::string type)
      : j_(j), what_(what), type_(std::move(type)) {
    value_ = j.contains("value") ? (j["value"].is_string() ? j["value"].get<std::string>() : j["value"].dump()) : "";
  }

  [[noreturn]] void refuse(const std::string& expected) const {
    throw errorAbout(what_, type_ + " '" + value_ + "': expected " + expected);
  }
  double field(const char* name, double otherwise) const {
    if (!j_.contains(name)) return otherwise;
    if (!j_[name].is_number()) throw errorAbout(what_, std::string("a '") + type_ + "' event's " + name + " is not a number");
    return j_[name].get<double>();
  }
  int choice(const char* name, int lo, int hi) const {
    const double v = field(name, 0.0);
    if (!(v >= lo && v <= hi && v == std::floor(v)))
      throw errorAbout(what_, std::string("a '") + type_ + "' event's " + name + " must be an integer " + std::to_string(lo) + " to " + std::to_string(hi));
    return int(v);
  }
  const std::string& value() const { return value_; }
  double number(double lo, double hi, const std::string& expected) const {
    char* end = nullptr;
    const double v = std::strtod(value_.c_str(), &end);
    if (value_.empty() || *end != '\0' || !(v >= lo && v <= hi)) refuse(expected);
    return v;
  }
  bool onOff() const {
    if (value_ != "on" && value_ != "off") refuse("on or off");
    return value_ == "on";
  }
  /// "INDEX" or "INDEX REST": a snapshot's index and what follows it.
  std::pair<int, std::string> indexAnd(bool rest, const std::string& expected) const {
    const auto space = value_.find(' ');
    const std::string index = value_.substr(0, space);
    char* end = nullptr;
    const long n = std::strtol(index.c_str(), &end, 10);
    const std::string after = space == std::string::npos ? "" : value_.substr(space + 1);
    if (index.empty() || *end != '\0' || n < 0 || n > 1000000 || rest == after.empty()) refuse(expected);
    return {int(n), after};
  }
  template <typename P>
  P pointer() const {
    P p;
    p.x = field("x", 0.0);
    p.y = field("y", 0.0);
    p.button = choice("button", 0, 2);
    p.mods = choice("mods", 0, kShift | kCtrl | kAlt);
    if (value_ != "" && value_ != "second") refuse("no value, or \"second\" for the second view");
    p.inSecondView = value_ == "second";
    return p;
  }

 private:
  const nlohmann::json& j_;
  const std::string& what_;
  std::string type_, value_;
};

InputAction readAction(const EventReader& r, const std::string& type, const std::string& what) {
  if (type == "press") return r.pointer<Press>();
  if (type == "release") return r.pointer<Release>();
  if (type == "move") return r.pointer<Move>();
  if (type == "double") return r.pointer<DoubleClick>();
  if (type == "wheel") return Wheel{r.field("x", 0.0), r.field("y", 0.0), r.field("wheel", 0.0), r.choice("mods", 0, kShift | kCtrl | kAlt)};
  if (type == "key") {
    if (r.value().empty()) r.refuse("a key name");
    return Key{r.value(), r.choice("mods", 0, kShift | kCtrl | kAlt)};
  }
  if (type == "tool") {
    const std::optional<Tool> tool = toolNamed(r.value());
    if (!tool) {
      std::vector<std::string> known;
      for (const auto& [name, does] : ViewerSession::toolHelp()) known.push_back(name);
      r.refuse("a tool: " + listOf(known));
    }
    return ChooseTool{*tool};
  }
  const double kPresets = 1000.0;  // positions past the last preset are clamped by the session
  if (type == "preset") return Preset{r.number(-kPresets, kPresets, "a preset position")};
  if (type == "blend") return Blend{r.number(-kPresets, kPresets, "a preset position")};
  if (type == "instant") return Instant{r.number(0.0, 1.0, "a position 0 to 1 between before and after")};
  if (type == "range") {
    float lo = 0.0f, hi = 0.0f;
    char end = 0;
    if (std::sscanf(r.value().c_str(), "%f %f %c", &lo, &hi, &end) != 2 || !(lo <= hi) || !std::isfinite(lo) || !std::isfinite(hi))
      r.refuse("LO HI with LO <= HI");
    return BrushRange{lo, hi};
  }
  if (type == "separate") return Separate{r.onOff()};
  if (type == "probe-radius") return ProbeRadius{r.number(0.1, 100.0, "0.1 to 100 mm")};
  if (type == "second") {
    if (r.value() != "off" && r.value() != "erased" && r.value() != "selected") r.refuse("off, erased or selected");
    return SecondView{r.value()};
  }
  if (type == "link") return LinkSecondView{r.onOff()};
  if (type == "panel") {
    const auto space = r.value().find(' ');
    const std::string name = r.value().substr(0, space), onOff = space == std::string::npos ? "" : r.value().substr(space + 1);
    const auto& names = ViewerSession::panelNames();
    if (std::find(names.begin(), names.end(), name) == names.end() || (onOff != "on" && onOff != "off"))
      r.refuse("NAME on|off, NAME one of " + listOf(names));
    return Panel{name, onOff == "on"};
  }
  if (type == "restore") return RestoreSnapshot{r.indexAnd(false, "a snapshot's index").first};
  if (type == "forget") return ForgetSnapshot{r.indexAnd(false, "a snapshot's index").first};
  if (type == "rename") {
    const auto [index, name] = r.indexAnd(true, "INDEX NAME of a snapshot");
    return RenameSnapshot{index, name};
  }
  if (type == "open") {
    if (r.value().empty()) r.refuse("a file");
    return Open{r.value()};
  }
  throw errorAbout(what, "unknown event type '" + type + "'");
}

}  // namespace

nlohmann::json InputEvent::toJson() const {
  const Written w = written(action);
  nlohmann::json j = {{"type", w.type}, {"time", time}};
  const auto pointer = [&](const Pointer& p) {
    j["x"] = p.x;
    j["y"] = p.y;
    if (p.button) j["button"] = p.button;
    if (p.mods) j["mods"] = p.mods;
  };
  std::visit(
      [&](const auto& a) {
        using A = std::decay_t<decltype(a)>;
        if constexpr (std::is_base_of_v<Pointer, A>) pointer(a);
        if constexpr (std::is_same_v<A, Wheel>) {
          j["x"] = a.x;
          j["y"] = a.y;
          j["wheel"] = a.steps;
          if (a.mods) j["mods"] = a.mods;
        }
        if constexpr (std::is_same_v<A, Key>) {
          if (a.mods) j["mods"] = a.mods;
        }
      },
      action);
  if (!w.value.empty()) j["value"] = w.value;
  return j;
}

InputEvent InputEvent::fromJson(const nlohmann::json& j, const std::string& what) {
  if (!j.is_object() || !j.contains("type") || !j["type"].is_string())
    throw errorAbout(what, "an event is not an object with a \"type\"");
  const std::string type = j["type"].get<std::string>();
  try {
    const EventReader reader(j, what, type);
    InputEvent e;
    e.time = reader.field("time", 0.0);
    e.action = readAction(reader, type, what);
    return e;
  } catch (const nlohmann::json::exception& ex) {
    throw errorAbout(what, std::string("malformed '") + type + "' event: " + ex.what());
  }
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
