/// @file Surface.h
/// @brief Meshes ray-traced with Embree (BVH over the triangles), with the cameras of the volume
/// renderer, so an isosurface can be drawn alone or inside the volume (RenderSettings::behind).
#pragma once

#include <voxlens/render/Camera.h>
#include <voxlens/render/Image.h>
#include <voxlens/render/Mesh.h>
#include <voxlens/render/Raycaster.h>

#include <memory>
#include <optional>

namespace voxlens {

class SurfaceRenderer {
 public:
  /// Builds Embree's BVH over the mesh (kept by reference: the mesh must outlive the renderer).
  explicit SurfaceRenderer(const Mesh& mesh);
  ~SurfaceRenderer();
  double buildMs() const { return buildMs_; }

  /// The surface in `colour`, Blinn-Phong lit from the camera (settings.shading), opaque where
  /// hit, with the hit distance as depth. Parallel over rows with TBB.
  Image render(const Camera& camera, const RenderSettings& settings, const Rgba& colour) const;

  /// The first surface point on the ray through pixel (x, y) of a width x height image.
  std::optional<openvdb::Vec3d> pick(const Camera& camera, int width, int height, double x, double y) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  double buildMs_ = 0.0;
};

}  // namespace voxlens
