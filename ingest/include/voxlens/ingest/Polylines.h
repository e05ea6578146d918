/// @file Polylines.h
/// @brief Curves users bring as polylines: streamlines and fibre tracts (VTK polydata, TrackVis
/// .trk, MRtrix .tck), streamlines traced in a VTK flow field, and aircraft trajectories (ADS-B
/// CSV / JSON exports and readsb traces). They become density volumes with Density.h.
///
/// Readers check every count against the bytes the file holds before allocating, and throw
/// voxlens::Error with one line naming the file and the problem (bad header, NaN coordinates,
/// empty file, missing fields, unknown format).
#pragma once

#include <voxlens/sparse/Error.h>
#include <voxlens/sparse/Progress.h>

#include <openvdb/openvdb.h>

#include <cstdint>
#include <filesystem>
#include <map>
#include <optional>
#include <string>
#include <vector>

namespace voxlens {

/// Polylines stored back to back: polyline i is points[starts[i]] .. points[starts[i + 1] - 1].
struct PolylineSet {
  std::vector<openvdb::Vec3f> points;
  std::vector<std::uint64_t> starts{0};  ///< one more entry than there are polylines
  std::vector<int> tags;                 ///< optional, one per polyline (synthetic ground truth)
  std::string lengthUnit = "mm";         ///< unit of the coordinates
  std::string source;                    ///< what it was read or made from
  std::map<std::string, std::string> attributes;  ///< frame, projection, what was dropped

  std::size_t count() const { return starts.size() - 1; }
  std::size_t size(std::size_t i) const { return std::size_t(starts[i + 1] - starts[i]); }
  const openvdb::Vec3f* begin(std::size_t i) const { return points.data() + starts[i]; }
  /// Appends one polyline (the tag only if the set is tagged).
  void add(const std::vector<openvdb::Vec3f>& polyline, int tag = 0);
  double length(std::size_t i) const;
  double totalLength() const;
  /// Bounds of all points (empty box when there are none).
  openvdb::BBoxd bounds() const;
};

/// Kept polylines: at least minLength long (in the set's unit) and, with bounds, every point
/// inside. Tags and attributes travel along; attributes count what was dropped.
struct PolylineFilter {
  double minLength = 0.0;
  std::optional<openvdb::BBoxd> bounds;
};
PolylineSet filterPolylines(const PolylineSet& set, const PolylineFilter& filter);

/// TrackVis .trk (version 1 or 2, either byte order, gzip-compressed or not): points mapped to
/// RAS+ mm through the header's voxel-to-RAS matrix and voxel order, as nibabel does. Per-point
/// scalars and per-track properties are skipped.
PolylineSet readTrackVis(const std::filesystem::path& path);

/// MRtrix .tck: Float32/Float64, little or big endian, scanner-space mm.
PolylineSet readTck(const std::filesystem::path& path);

/// TRX (.trx, a zip with header.json, positions.3.float16|float32|float64 in RAS+ mm and
/// offsets.uint32|uint64), through libzip. VOXEL_TO_RASMM and DIMENSIONS, the reference grid,
/// are checked and kept in attributes["trx_reference"]; per-vertex and per-streamline data and
/// groups are not read.
PolylineSet readTrx(const std::filesystem::path& path);

/// Seeds for tracing streamlines in a vector field.
struct StreamlineSeeding {
  int seeds = 4595;            ///< the thesis' count for its flow case
  std::uint32_t randomSeed = 1;
  double minSpeedFraction = 0.01;  ///< seeds go where the speed is above this fraction of the maximum
  /// Hears the tracing's progress (0..1); an exception it throws stops the tracing and comes out.
  Progress progress;
};

/// VTK polydata with lines (legacy .vtk, XML .vtp); or a legacy .vtk / XML .vti / .vts vector field
/// on structured points or a structured grid, traced with vtkStreamTracer (RK4, both directions)
/// from pseudo-random seeds.
PolylineSet readVtkPolylines(const std::filesystem::path& path, const StreamlineSeeding& seeding = {});

/// Whether path is a PLOT3D grid (XYZ) file: named .xyz, .x, .g, .p3d, .bin or .dat, with a
/// size that fits a layout vtkMultiBlockPLOT3DReader detects.
bool isPlot3dGrid(const std::filesystem::path& path);

/// A PLOT3D flow solution: the XYZ grid and the Q file (density, momentum, energy) through
/// vtkMultiBlockPLOT3DReader with its layout detected, the velocity (momentum / density) of the
/// first grid traced as readVtkPolylines traces a vector field. @throw Error naming the file.
PolylineSet readPlot3dFlow(const std::filesystem::path& grid, const std::filesystem::path& solution,
                           const StreamlineSeeding& seeding = {});

/// Names of the trajectory fields, and how to cut and project them.
struct TrajectoryOptions {
  std::string timestamp = "timestamp";  ///< seconds or milliseconds since the epoch, or ISO 8601 UTC
  std::string id = "icao24";
  std::string callsign = "callsign";
  std::string latitude = "latitude";
  std::string longitude = "longitude";
  std::string altitude = "altitude";    ///< feet
  std::string onGround = "onground";    ///< optional: true marks a report on the ground
  double maxGapSeconds = 600.0;         ///< a longer silence starts a new flight
  double altitudeScale = 10.0;          ///< height multiplier, so that it is legible beside 100 km trails
  std::optional<std::pair<double, double>> timeWindow;  ///< [from, to] seconds since the epoch
};

/// ADS-B exports: CSV with a header row; JSON as a list of records or as columns (pandas
/// orient=columns or list); a readsb/tar1090 trace ({"timestamp", "trace": [[dt, lat, lon, alt,
/// ...]]}); any of them gzip-compressed. Flights are split by aircraft id and time gaps. Points
/// with null or impossible positions or altitudes, and those on the ground (altitude "ground", or
/// the optional onGround field true), are dropped and counted in the
/// attributes. Positions are projected with an azimuthal-equidistant projection about the data's
/// centre (x east, y north, metres; z = altitude in metres times altitudeScale).
PolylineSet readTrajectories(const std::filesystem::path& path, const TrajectoryOptions& options = {});

/// Whether a path names a polyline format by its extension (.trk, .trk.gz, .tck, .vtp, .csv,
/// .json, and their .gz); legacy .vtk is both a scan and a polyline format, decided by the caller.
bool isPolylineFile(const std::filesystem::path& path);

struct PolylineReadOptions {
  StreamlineSeeding seeding;
  TrajectoryOptions trajectories;
};

/// @brief The set without the points that lie orders of magnitude away from their polyline: over
/// 1000 times the set's median segment length from both neighbours (a spike out and back, as a
/// flipped exponent makes), or from the one neighbour of an end. attributes
/// ["dropped_outlier_points"] counts them; a polyline left with one point is dropped.
PolylineSet withoutOutlierPoints(const PolylineSet& set);

/// Picks the reader from the extension (.vtk is read as polydata or a vector field), and drops
/// outlier points (withoutOutlierPoints).
PolylineSet readPolylines(const std::filesystem::path& path, const PolylineReadOptions& options = {});

/// Seconds since the epoch from text: a number of seconds (or milliseconds, when above 1e11) or
/// an ISO 8601 UTC time ("2018-05-30 15:21:38", "2018-05-30T15:21:38.5Z", "+02:00"); NaN otherwise.
double parseTime(const std::string& text);

/// Azimuthal-equidistant projection on the mean Earth sphere: metres east and north of centre.
openvdb::Vec2d azimuthalEquidistant(double latitude, double longitude, double centreLatitude,
                                    double centreLongitude);

}  // namespace voxlens
