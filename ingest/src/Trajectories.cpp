// Aircraft trajectories from ADS-B exports (CSV, JSON records or columns, readsb traces, any of
// them gzip-compressed): positions cleaned, flights split, projected to a planar metric frame.
#include <voxlens/ingest/Polylines.h>

#include "Payload.h"
#include "TextFile.h"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <ctime>
#include <map>
#include <sstream>

namespace voxlens {

namespace fs = std::filesystem;
using namespace ingest_internal;
using nlohmann::json;

namespace {

constexpr double kEarthRadius = 6371008.8;  // mean Earth radius, metres
constexpr double kFeet = 0.3048;
constexpr double kMinAltitudeFt = -1500.0, kMaxAltitudeFt = 60000.0;

/// One position report before cleaning; NaN where the field was null or missing.
struct Report {
  double time = NAN, latitude = NAN, longitude = NAN, altitude = NAN;
  bool onGround = false;
  std::string id;
};

/// Seconds since the epoch from ISO 8601 UTC text ("2018-05-30 15:21:38", "...T...Z",
/// "+00:00", fractions); NaN when the text is not such a time.
double parseIsoTime(const std::string& text) {
  std::tm tm{};
  int consumed = 0;
  if (std::sscanf(text.c_str(), "%4d-%2d-%2d%*1[ T]%2d:%2d:%2d%n", &tm.tm_year, &tm.tm_mon, &tm.tm_mday, &tm.tm_hour,
                  &tm.tm_min, &tm.tm_sec, &consumed) != 6)
    return NAN;
  tm.tm_year -= 1900;
  tm.tm_mon -= 1;
  double seconds = double(::timegm(&tm));
  const char* rest = text.c_str() + consumed;
  if (*rest == '.') {
    char* end = nullptr;
    seconds += std::strtod(rest, &end);
    rest = end;
  }
  int zoneHours = 0, zoneMinutes = 0;
  if ((*rest == '+' || *rest == '-') && std::sscanf(rest + 1, "%2d:%2d", &zoneHours, &zoneMinutes) >= 1)
    seconds -= (*rest == '+' ? 1 : -1) * (zoneHours * 3600.0 + zoneMinutes * 60.0);
  return seconds;
}

/// Seconds since the epoch from a number (seconds, or milliseconds when it is that large) or text.
double toSeconds(double value) { return value > 1e11 ? value / 1000.0 : value; }

double numberOf(const json& value) {
  if (value.is_number()) return value.get<double>();
  if (value.is_string()) {
    const std::string text = value.get<std::string>();
    char* end = nullptr;
    const double v = std::strtod(text.c_str(), &end);
    if (end != text.c_str() && *end == '\0') return v;
  }
  return NAN;
}

double timeOf(const json& value) {
  if (value.is_string()) return parseTime(value.get<std::string>());
  return value.is_number() ? toSeconds(value.get<double>()) : NAN;
}

std::string textOf(const json& value) {
  if (value.is_string()) return value.get<std::string>();
  if (value.is_number()) return value.dump();
  return {};
}

/// The named fields of one report; a field named "" is not read.
struct FieldSet {
  const TrajectoryOptions& options;

  std::vector<std::string> required() const {
    std::vector<std::string> names{options.timestamp, options.latitude, options.longitude, options.altitude};
    if (!options.id.empty()) names.push_back(options.id);
    return names;
  }

  template <typename Get>
  Report report(Get&& get) const {
    Report r;
    r.time = timeOf(get(options.timestamp));
    r.latitude = numberOf(get(options.latitude));
    r.longitude = numberOf(get(options.longitude));
    const json altitude = get(options.altitude);
    const json ground = options.onGround.empty() ? json(nullptr) : get(options.onGround);
    r.onGround = (altitude.is_string() && lower(altitude.get<std::string>()) == "ground") ||
                 (ground.is_boolean() && ground.get<bool>()) ||
                 (ground.is_string() && (lower(ground.get<std::string>()) == "true" || ground.get<std::string>() == "1"));
    r.altitude = numberOf(altitude);
    if (!options.id.empty()) r.id = textOf(get(options.id));
    return r;
  }
};

std::string joined(const std::vector<std::string>& names) {
  std::string s;
  for (const auto& n : names) s += (s.empty() ? "" : ", ") + n;
  return s;
}

std::vector<std::string> splitCsvLine(const std::string& line) {
  std::vector<std::string> cells(1);
  bool quoted = false;
  for (std::size_t i = 0; i < line.size(); ++i) {
    const char c = line[i];
    if (quoted) {
      if (c == '"' && i + 1 < line.size() && line[i + 1] == '"') cells.back() += '"', ++i;
      else if (c == '"') quoted = false;
      else cells.back() += c;
    } else if (c == '"') quoted = true;
    else if (c == ',') cells.emplace_back();
    else if (c != '\r') cells.back() += c;
  }
  return cells;
}

std::vector<Report> readCsv(const std::string& file, const std::string& text, const FieldSet& fields) {
  std::istringstream lines(text);
  std::string line;
  if (!std::getline(lines, line)) throw errorAbout(file, "CSV has no header row");
  const std::vector<std::string> header = splitCsvLine(line);
  std::map<std::string, std::size_t> column;
  for (std::size_t i = 0; i < header.size(); ++i) column[trim(header[i])] = i;
  for (const auto& name : fields.required())
    if (!column.count(name))
      throw errorAbout(file, "CSV has no column '" + name + "' (columns: " + joined(header) + ")");
  std::vector<Report> reports;
  std::size_t row = 1;
  while (std::getline(lines, line)) {
    ++row;
    if (trim(line).empty()) continue;
    const auto cells = splitCsvLine(line);
    if (cells.size() != header.size())
      throw errorAbout(file, "CSV row " + std::to_string(row) + " has " + std::to_string(cells.size()) +
                                 " cells, the header " + std::to_string(header.size()));
    reports.push_back(fields.report([&](const std::string& name) -> json {
      const auto at = column.find(name);
      if (at == column.end() || cells[at->second].empty()) return nullptr;
      return cells[at->second];
    }));
  }
  return reports;
}

std::vector<Report> readRecords(const std::string& file, const json& records, const FieldSet& fields) {
  std::vector<Report> reports;
  reports.reserve(records.size());
  const auto names = fields.required();
  std::vector<bool> seen(names.size(), false);
  for (const json& record : records) {
    if (!record.is_object()) throw errorAbout(file, "JSON list holds a " + std::string(record.type_name()) + ", not records");
    for (std::size_t i = 0; i < names.size(); ++i) seen[i] = seen[i] || record.contains(names[i]);
    reports.push_back(fields.report([&](const std::string& name) -> json {
      const auto it = record.find(name);
      return it == record.end() ? json(nullptr) : *it;
    }));
  }
  for (std::size_t i = 0; i < names.size(); ++i)
    if (!seen[i]) throw errorAbout(file, "no JSON record has the field '" + names[i] + "'");
  return reports;
}

/// pandas orient=columns ({"col": {"0": v, ...}}) or orient=list ({"col": [v, ...]}).
std::vector<Report> readColumns(const std::string& file, const json& columns, const FieldSet& fields) {
  std::vector<std::string> present;
  for (const auto& item : columns.items()) present.push_back(item.key());
  for (const auto& name : fields.required()) {
    const auto column = columns.find(name);
    if (column == columns.end() || !(column->is_object() || column->is_array()))
      throw errorAbout(file, "JSON has no column '" + name + "' (fields: " + joined(present) + ")");
  }
  const json& times = *columns.find(fields.options.timestamp);
  std::vector<Report> reports;
  if (times.is_array()) {
    for (const auto& name : fields.required())
      if (!columns.find(name)->is_array() || columns.find(name)->size() != times.size())
        throw errorAbout(file, "JSON column '" + name + "' does not have " + std::to_string(times.size()) + " values");
    for (std::size_t i = 0; i < times.size(); ++i)
      reports.push_back(fields.report([&](const std::string& name) -> json {
        const auto column = columns.find(name);
        return column == columns.end() || !column->is_array() || i >= column->size() ? json(nullptr) : (*column)[i];
      }));
    return reports;
  }
  for (const auto& row : times.items())
    reports.push_back(fields.report([&](const std::string& name) -> json {
      const auto column = columns.find(name);
      if (column == columns.end() || !column->is_object()) return nullptr;
      const auto it = column->find(row.key());
      return it == column->end() ? json(nullptr) : *it;
    }));
  return reports;
}

/// readsb / tar1090 trace: rows [seconds after "timestamp", lat, lon, altitude ft or "ground", ...].
std::vector<Report> readReadsbTrace(const std::string& file, const json& trace) {
  const double base = numberOf(trace.value("timestamp", json(nullptr)));
  if (std::isnan(base)) throw errorAbout(file, "readsb trace has no numeric 'timestamp'");
  const std::string id = trace.contains("icao") ? textOf(trace["icao"]) : "";
  if (!trace["trace"].is_array()) throw errorAbout(file, "readsb 'trace' is not a list of rows");
  std::vector<Report> reports;
  for (const json& row : trace["trace"]) {
    if (!row.is_array() || row.size() < 4) throw errorAbout(file, "readsb trace row " + std::to_string(reports.size() + 1) + " has fewer than 4 entries");
    Report r;
    r.time = base + numberOf(row[0]);
    r.latitude = numberOf(row[1]);
    r.longitude = numberOf(row[2]);
    r.onGround = row[3].is_string() && row[3].get<std::string>() == "ground";
    r.altitude = numberOf(row[3]);
    r.id = id;
    reports.push_back(r);
  }
  return reports;
}

std::string degrees(double v) {
  std::ostringstream s;
  s.precision(6);
  s << std::fixed << v;
  return s.str();
}

}  // namespace

double parseTime(const std::string& text) {
  const double v = numberOf(json(text));
  return std::isnan(v) ? parseIsoTime(text) : toSeconds(v);
}

openvdb::Vec2d azimuthalEquidistant(double latitude, double longitude, double centreLatitude, double centreLongitude) {
  const double toRad = M_PI / 180.0;
  const double phi = latitude * toRad, phi0 = centreLatitude * toRad, dLambda = (longitude - centreLongitude) * toRad;
  const double cosC = std::clamp(std::sin(phi0) * std::sin(phi) + std::cos(phi0) * std::cos(phi) * std::cos(dLambda), -1.0, 1.0);
  const double c = std::acos(cosC);
  const double k = c < 1e-12 ? 1.0 : c / std::sin(c);
  return {kEarthRadius * k * std::cos(phi) * std::sin(dLambda),
          kEarthRadius * k * (std::cos(phi0) * std::sin(phi) - std::sin(phi0) * std::cos(phi) * std::cos(dLambda))};
}

PolylineSet readTrajectories(const fs::path& path, const TrajectoryOptions& options) {
  const std::string file = path.string();
  if (!(options.altitudeScale > 0.0) || !std::isfinite(options.altitudeScale))
    throw errorAbout(file, "altitude scale must be positive");
  if (!(options.maxGapSeconds > 0.0)) throw errorAbout(file, "the flight-splitting gap must be positive");
  const std::string text = readWholeFile(path);
  const auto first = text.find_first_not_of(" \t\r\n");
  if (first == std::string::npos) throw errorAbout(file, "holds only white space");
  const FieldSet fields{options};
  std::vector<Report> reports;
  if (text[first] == '[' || text[first] == '{') {
    json document;
    try {
      document = json::parse(text);
    } catch (const json::exception& e) {
      throw errorAbout(file, std::string("not valid JSON: ") + e.what());
    }
    if (document.is_array()) reports = readRecords(file, document, fields);
    else if (document.contains("trace")) reports = readReadsbTrace(file, document);
    else reports = readColumns(file, document, fields);
  } else {
    reports = readCsv(file, text, fields);
  }
  if (reports.empty()) throw errorAbout(file, "holds no position reports");

  // Clean: keep reports with a time, a position on the globe and an altitude an aircraft can have.
  std::size_t noTime = 0, badPosition = 0, ground = 0, badAltitude = 0, outsideWindow = 0;
  std::vector<Report> kept;
  for (const Report& r : reports) {
    if (!std::isfinite(r.time)) ++noTime;
    else if (!std::isfinite(r.latitude) || !std::isfinite(r.longitude) || std::abs(r.latitude) > 90.0 || std::abs(r.longitude) > 180.0)
      ++badPosition;
    else if (r.onGround) ++ground;
    else if (!std::isfinite(r.altitude) || r.altitude < kMinAltitudeFt || r.altitude > kMaxAltitudeFt) ++badAltitude;
    else if (options.timeWindow && (r.time < options.timeWindow->first || r.time > options.timeWindow->second)) ++outsideWindow;
    else kept.push_back(r);
  }
  const std::string dropped = std::to_string(noTime) + " without time, " + std::to_string(badPosition) +
                              " without a valid position, " + std::to_string(ground) + " on the ground, " +
                              std::to_string(badAltitude) + " without a possible altitude" +
                              (options.timeWindow ? ", " + std::to_string(outsideWindow) + " outside the time window" : "");
  if (kept.size() < 2)
    throw errorAbout(file, "fewer than two usable positions in " + std::to_string(reports.size()) + " reports (" + dropped + ")");

  // Flights: per aircraft in time order, cut where the reports stop for longer than the gap.
  std::stable_sort(kept.begin(), kept.end(), [](const Report& a, const Report& b) {
    return a.id != b.id ? a.id < b.id : a.time < b.time;
  });
  double latMin = 90, latMax = -90, lonMin = 180, lonMax = -180;
  for (const Report& r : kept) {
    latMin = std::min(latMin, r.latitude), latMax = std::max(latMax, r.latitude);
    lonMin = std::min(lonMin, r.longitude), lonMax = std::max(lonMax, r.longitude);
  }
  const double centreLat = 0.5 * (latMin + latMax), centreLon = 0.5 * (lonMin + lonMax);

  PolylineSet set;
  set.source = file;
  set.lengthUnit = "m";
  std::vector<openvdb::Vec3f> flight;
  std::size_t aircraft = 0, singlePoint = 0;
  auto finish = [&] {
    if (flight.size() >= 2) set.add(flight);
    else singlePoint += flight.size();
    flight.clear();
  };
  for (std::size_t i = 0; i < kept.size(); ++i) {
    const Report& r = kept[i];
    const bool newAircraft = i == 0 || r.id != kept[i - 1].id;
    aircraft += newAircraft;
    if (newAircraft || r.time - kept[i - 1].time > options.maxGapSeconds) finish();
    const openvdb::Vec2d xy = azimuthalEquidistant(r.latitude, r.longitude, centreLat, centreLon);
    flight.emplace_back(float(xy.x()), float(xy.y()), float(r.altitude * kFeet * options.altitudeScale));
  }
  finish();
  if (set.count() == 0) throw errorAbout(file, "no flight has two or more usable positions");
  set.attributes["projection"] = "azimuthal equidistant on a sphere of radius 6371008.8 m about latitude " +
                                 degrees(centreLat) + ", longitude " + degrees(centreLon) + " (x east, y north, m)";
  std::ostringstream height;
  height << "z = altitude in m x " << options.altitudeScale;
  set.attributes["height"] = height.str();
  set.attributes["flights"] = std::to_string(set.count()) + " flights of " + std::to_string(aircraft) +
                              " aircraft from " + std::to_string(reports.size()) + " reports";
  set.attributes["dropped"] = dropped + ", " + std::to_string(singlePoint) + " in one-point flights";
  return set;
}

}  // namespace voxlens
