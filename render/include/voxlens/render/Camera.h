/// @file Camera.h
/// @brief A pinhole or orthographic camera orbiting a target, saved and loaded as JSON.
#pragma once

#include <openvdb/openvdb.h>
#include <openvdb/math/Quat.h>

#include <filesystem>
#include <optional>
#include <string>

namespace voxlens {

struct Ray {
  openvdb::Vec3d origin;
  openvdb::Vec3d direction;  ///< unit length, world space
};

/// The camera looks at `target` from `distance`, rotated by `orientation` from the default view
/// (eye on +z looking down -z, y up). Azimuth turns about y, elevation about the camera's x.
struct Camera {
  openvdb::Vec3d target{0.0, 0.0, 0.0};
  double distance = 1.0;
  openvdb::math::Quatd orientation = openvdb::math::Quatd::identity();
  double fovYDegrees = 30.0;
  bool orthographic = false;
  double orthoHeight = 1.0;  ///< world height of the view in orthographic mode
  openvdb::Vec2d pan{0.0, 0.0};  ///< image-plane offset of the target, world units

  /// A camera that frames the box from the given azimuth/elevation (degrees), zoom > 1 closer.
  static Camera fitted(const openvdb::BBoxd& worldBounds, double azimuthDeg = 0.0, double elevationDeg = 0.0,
                       double zoom = 1.0);

  /// @brief A patient view, as 3D Slicer stands the patient: "anterior" (from the front, head
  /// up), "posterior", "left" and "right" (from the patient's left or right side, head up),
  /// "superior" (from above, face up) and "inferior" (from below, face up), framing the box.
  /// `frame` is the patient frame of world positions, "LPS" or "RAS".
  /// @throw Error for another view name or a volume in no patient frame.
  static Camera patientView(const openvdb::BBoxd& worldBounds, const std::string& frame, const std::string& view,
                            double zoom = 1.0);

  /// The camera a volume opens in: `view` if given; otherwise the anterior view where world
  /// positions are in a patient frame (LPS, RAS), and else the box seen from 30 degrees round
  /// and 20 up. Then turned by the given azimuth (about the view's vertical) and elevation.
  static Camera opening(const openvdb::BBoxd& worldBounds, const std::string& frame, const std::string& view = "",
                        std::optional<double> azimuthDeg = std::nullopt, std::optional<double> elevationDeg = std::nullopt,
                        double zoom = 1.0);

  openvdb::Vec3d forward() const;  ///< unit view direction
  openvdb::Vec3d up() const;
  openvdb::Vec3d right() const;
  openvdb::Vec3d eye() const;

  /// Ray through the point (x, y) of a width x height image (pixel centres at +0.5, y down).
  Ray rayThrough(double x, double y, int width, int height) const;

  /// Where a world point lands in a width x height image (pixels, y down; the inverse of rayThrough).
  openvdb::Vec2d project(const openvdb::Vec3d& world, int width, int height) const;

  /// Rotates about the target (orbit), by angles in degrees.
  void orbit(double azimuthDeg, double elevationDeg);

  /// The camera turned rigidly by `degrees` about the line through `centre` along `axis`
  /// (right-handed): a turntable's frames.
  Camera turnedAbout(const openvdb::Vec3d& centre, const openvdb::Vec3d& axis, double degrees) const;
  /// The world axis (+-x, +-y or +-z) nearest to the view's up: the vertical of the scene as the
  /// view stands it, which a turntable turns about (keeping the view's elevation).
  openvdb::Vec3d vertical() const;

  /// The same camera moved sideways by `offset` (stereo eyes), keeping the same target.
  Camera shiftedSideways(double offset) const;

  std::string toJson() const;
  /// @throw Error naming `what` for malformed JSON or missing fields.
  static Camera fromJson(const std::string& json, const std::string& what);
  static Camera load(const std::filesystem::path& path);
  void save(const std::filesystem::path& path) const;
};

/// A rotation read from a file, made unit again. @throw Error "<what> is not a rotation (a
/// quaternion of length L)" for one of no length, or of an absurd one.
openvdb::math::Quatd savedRotation(const openvdb::math::Quatd& raw, const std::string& what);

/// The rays of one image: the camera's frame computed once rather than for every ray.
class RayGenerator {
 public:
  RayGenerator(const Camera& camera, int width, int height);
  /// Inline: a frame asks for a ray per pixel (a call into the library cost 2% of a CT frame).
  Ray operator()(double x, double y) const {
    Ray ray;
    if (orthographic_) {
      ray.origin = eye_ + planeOffset(x, y);
      ray.direction = forward_;
    } else {
      ray.origin = eye_;
      const openvdb::Vec3d p = planePoint(x, y);
      ray.direction = p * (1.0 / p.length());  // one division where unitSafe() takes three (p is never 0)
    }
    return ray;
  }
  /// Perspective: the point of the image plane at unit distance through (x, y), from the eye.
  openvdb::Vec3d planePoint(double x, double y) const { return forward_ + planeOffset(x, y); }
  /// Perspective: the image plane's units (at unit distance) per pixel.
  double planeUnitsPerPixel() const { return 2.0 * scaleY_ / height_; }

 private:
  /// From the image centre, along right and up.
  openvdb::Vec3d planeOffset(double x, double y) const {
    // Image-plane coordinates in [-1, 1]^2, y up.
    const double u = x * twoOverWidth_ - 1.0, v = 1.0 - y * twoOverHeight_;
    return right_ * (u * scaleX_) + up_ * (v * scaleY_);
  }
  openvdb::Vec3d eye_, forward_, right_, up_;
  double scaleX_, scaleY_;  // image-plane half extents at unit distance (or in world units, orthographic)
  double width_, height_;
  double twoOverWidth_, twoOverHeight_;  // multiplied by: a division per ray costs more
  bool orthographic_;
};

}  // namespace voxlens
