// An independent reference for the raycaster's images: it shares nothing with the engine but
// the transfer function's definition and the camera's rays. Every sample of the lattice the
// engine documents (index-space arc length from the ray's entry into [0, dims-1]^3, one per
// step) is taken from a dense copy of the values with its own trilinear interpolation, coloured
// by TransferFunction::evaluate (no table), shaded by Blinn-Phong from the interpolant's own
// gradient with std::pow, and composited front to back, all in double precision.
#pragma once

#include <voxlens/render/Image.h>
#include <voxlens/render/Raycaster.h>

#include <vector>

namespace voxlens::test {

struct DenseVolume {
  std::vector<float> values;  // x fastest
  openvdb::Coord dims;
  float background = 0.0f;
  openvdb::math::Transform::ConstPtr transform;
};

DenseVolume denseCopy(const Volume& volume);

/// The trilinear interpolant of the dense values at index position p (the background outside).
double valueAt(const DenseVolume& volume, const openvdb::Vec3d& p);

/// Straight rays only (settings.lens, jitter and the resolution scale are not read).
Image referenceRender(const DenseVolume& volume, const TransferFunction& tf, const Camera& camera,
                      const RenderSettings& settings);

/// Mean and largest difference of the colour channels over the pixels either image covers.
struct ImageDifference {
  double mean = 0.0, largest = 0.0;
  std::size_t pixels = 0;
};
ImageDifference compareImages(const Image& a, const Image& b);

}  // namespace voxlens::test
