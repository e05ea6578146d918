#include <voxlens/render/Camera.h>
#include <voxlens/sparse/Volume.h>

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <iterator>

namespace voxlens {

using openvdb::Vec3d;
using openvdb::math::Quatd;

namespace {
double radians(double degrees) { return degrees * M_PI / 180.0; }
}  // namespace

Camera Camera::fitted(const openvdb::BBoxd& bounds, double azimuthDeg, double elevationDeg, double zoom) {
  Camera c;
  c.target = bounds.getCenter();
  const double radius = 0.5 * bounds.extents().length();
  c.distance = radius / std::sin(radians(c.fovYDegrees) / 2.0) / std::max(zoom, 1e-3);
  c.orthoHeight = 2.0 * radius / std::max(zoom, 1e-3);
  c.orbit(azimuthDeg, elevationDeg);
  return c;
}

Quatd savedRotation(const Quatd& raw, const std::string& what) {
  const double norm = std::sqrt(raw.dot(raw));
  if (!(norm > 1e-6 && norm < 1e12)) throw Error(what + " is not a rotation (a quaternion of length " + std::to_string(norm) + ")");
  return raw.unit();
}

Camera Camera::patientView(const openvdb::BBoxd& bounds, const std::string& frame, const std::string& view, double zoom) {
  if (frame != "LPS" && frame != "RAS")
    throw Error("--view " + view + ": the volume states no patient frame (LPS or RAS) to take it in");
  struct Named {
    const char* name;
    Vec3d forward, up;  // in LPS: x to the patient's left, y to the back, z to the head
  };
  static const Named kViews[] = {{"anterior", {0, 1, 0}, {0, 0, 1}},  {"posterior", {0, -1, 0}, {0, 0, 1}},
                                 {"left", {-1, 0, 0}, {0, 0, 1}},     {"right", {1, 0, 0}, {0, 0, 1}},
                                 {"superior", {0, 0, -1}, {0, -1, 0}}, {"inferior", {0, 0, 1}, {0, -1, 0}}};
  const auto named = std::find_if(std::begin(kViews), std::end(kViews), [&](const Named& n) { return view == n.name; });
  if (named == std::end(kViews))
    throw Error("--view " + view + ": use anterior, posterior, left, right, superior or inferior");
  const Vec3d toRas(frame == "RAS" ? -1.0 : 1.0, frame == "RAS" ? -1.0 : 1.0, 1.0);
  const Vec3d forward = named->forward * toRas, up = named->up * toRas;
  Camera c = fitted(bounds, 0.0, 0.0, zoom);
  // The rotation taking the default view (right x, up y, forward -z) to this one. OpenVDB
  // multiplies row vectors: the matrix's rows are the images of x, y and z.
  openvdb::Mat3d rotation;
  rotation.setRows(forward.cross(up), up, -forward);
  c.orientation = Quatd(rotation).unit();
  return c;
}

Camera Camera::opening(const openvdb::BBoxd& bounds, const std::string& frame, const std::string& view,
                       std::optional<double> azimuthDeg, std::optional<double> elevationDeg, double zoom) {
  if (view.empty() && frame != "LPS" && frame != "RAS")
    return fitted(bounds, azimuthDeg.value_or(30.0), elevationDeg.value_or(20.0), zoom);
  Camera c = patientView(bounds, frame, view.empty() ? "anterior" : view, zoom);
  // As orbit() turns the default view about y then its own x: about this view's up, then right.
  c = c.turnedAbout(c.target, c.up(), azimuthDeg.value_or(0.0));
  return c.turnedAbout(c.target, c.right(), -elevationDeg.value_or(0.0));
}

Vec3d Camera::forward() const { return orientation.rotateVector(Vec3d(0, 0, -1)); }
Vec3d Camera::up() const { return orientation.rotateVector(Vec3d(0, 1, 0)); }
Vec3d Camera::right() const { return orientation.rotateVector(Vec3d(1, 0, 0)); }
Vec3d Camera::eye() const { return target - forward() * distance + right() * pan.x() + up() * pan.y(); }

Ray Camera::rayThrough(double x, double y, int width, int height) const {
  return RayGenerator(*this, width, height)(x, y);
}

openvdb::Vec2d Camera::project(const Vec3d& world, int width, int height) const {
  const Vec3d to = world - eye();
  const double aspect = double(width) / double(height);
  double u, v;
  if (orthographic) {
    u = to.dot(right()) / (orthoHeight / 2.0 * aspect);
    v = to.dot(up()) / (orthoHeight / 2.0);
  } else {
    const double depth = to.dot(forward()), half = std::tan(radians(fovYDegrees) / 2.0);
    u = to.dot(right()) / depth / (half * aspect);
    v = to.dot(up()) / depth / half;
  }
  return openvdb::Vec2d((u + 1.0) * 0.5 * width, (1.0 - v) * 0.5 * height);
}

RayGenerator::RayGenerator(const Camera& camera, int width, int height)
    : eye_(camera.eye()), forward_(camera.forward()), right_(camera.right()), up_(camera.up()),
      width_(width), height_(height), twoOverWidth_(2.0 / width), twoOverHeight_(2.0 / height),
      orthographic_(camera.orthographic) {
  const double aspect = double(width) / double(height);
  const double half = orthographic_ ? camera.orthoHeight / 2.0 : std::tan(radians(camera.fovYDegrees) / 2.0);
  scaleX_ = half * aspect;
  scaleY_ = half;
}

void Camera::orbit(double azimuthDeg, double elevationDeg) {
  const Quatd yaw(Vec3d(0, 1, 0), radians(azimuthDeg));
  const Quatd pitch(yaw.rotateVector(right()), -radians(elevationDeg));  // about the turned camera's x
  orientation = (pitch * yaw * orientation).unit();
}

Camera Camera::turnedAbout(const Vec3d& centre, const Vec3d& axis, double degrees) const {
  const Quatd turn(axis.unitSafe(), radians(degrees));
  Camera c = *this;  // pan is in the camera's own frame: it turns with it
  c.target = centre + turn.rotateVector(target - centre);
  c.orientation = (turn * orientation).unit();
  return c;
}

Vec3d Camera::vertical() const {
  const Vec3d u = up();
  const int axis = std::abs(u.x()) >= std::abs(u.y()) && std::abs(u.x()) >= std::abs(u.z()) ? 0 : std::abs(u.y()) >= std::abs(u.z()) ? 1 : 2;
  Vec3d v(0.0);
  v[axis] = u[axis] < 0.0 ? -1.0 : 1.0;
  return v;
}

Camera Camera::shiftedSideways(double offset) const {
  Camera c = *this;  // parallel eyes: eye and target move together
  c.target = target + right() * offset;
  return c;
}

std::string Camera::toJson() const {
  nlohmann::json j;
  j["target"] = {target.x(), target.y(), target.z()};
  j["distance"] = distance;
  j["orientation"] = {orientation.x(), orientation.y(), orientation.z(), orientation.w()};
  j["fov_y_degrees"] = fovYDegrees;
  j["orthographic"] = orthographic;
  j["ortho_height"] = orthoHeight;
  j["pan"] = {pan.x(), pan.y()};
  return j.dump(2);
}

Camera Camera::fromJson(const std::string& text, const std::string& what) {
  try {
    const auto j = nlohmann::json::parse(text);
    Camera c;
    const auto& t = j.at("target");
    c.target = Vec3d(t.at(0), t.at(1), t.at(2));
    c.distance = j.at("distance");
    const auto& q = j.at("orientation");
    const Quatd raw(q.at(0).get<double>(), q.at(1).get<double>(), q.at(2).get<double>(), q.at(3).get<double>());
    c.orientation = savedRotation(raw, what + ": camera orientation");
    c.fovYDegrees = j.value("fov_y_degrees", 30.0);
    c.orthographic = j.value("orthographic", false);
    c.orthoHeight = j.value("ortho_height", 1.0);
    if (j.contains("pan")) c.pan = openvdb::Vec2d(j["pan"].at(0), j["pan"].at(1));
    if (!(c.distance > 0.0 && c.distance < 1e12) || !(c.fovYDegrees > 0.0 && c.fovYDegrees < 180.0) ||
        !(c.orthoHeight > 0.0 && c.orthoHeight < 1e12))
      throw errorAbout(what, "camera needs distance and ortho_height in (0, 1e12) and fov_y_degrees in (0, 180)");
    for (const double v : {c.target.x(), c.target.y(), c.target.z(), c.pan.x(), c.pan.y()})
      if (!(std::abs(v) < 1e12)) throw errorAbout(what, "camera target and pan must be finite (below 1e12)");
    return c;
  } catch (const nlohmann::json::exception& e) {
    throw errorAbout(what, std::string("malformed camera JSON (") + e.what() + ")");
  }
}

Camera Camera::load(const std::filesystem::path& path) {
  return fromJson(readTextFile(path, "camera file"), path.string());
}

void Camera::save(const std::filesystem::path& path) const {
  writeFileAtomically(path, [&](const std::filesystem::path& tmp) {
    std::ofstream out(tmp);
    out << toJson();
    if (!out) throw errorAbout(path.string(), "cannot write camera file");
  });
}

}  // namespace voxlens
