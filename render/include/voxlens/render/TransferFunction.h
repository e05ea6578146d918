/// @file TransferFunction.h
/// @brief 1D piecewise-linear colour and opacity over a volume's values, and the built-in presets.
#pragma once

#include <voxlens/render/Image.h>
#include <voxlens/sparse/Selection.h>
#include <voxlens/sparse/Volume.h>

#include <filesystem>
#include <optional>
#include <string>
#include <vector>

namespace voxlens {

/// Colour and opacity as piecewise-linear functions of the value (in the volume's units).
/// Opacity is per voxel of path length; the raycaster corrects it for its step.
class TransferFunction {
 public:
  struct ColorPoint { float value; float r, g, b; };
  struct OpacityPoint { float value; float alpha; };

  TransferFunction() = default;
  TransferFunction(std::vector<ColorPoint> colors, std::vector<OpacityPoint> opacities);

  /// Colour (r,g,b) and opacity at a value; constant beyond the first and last points.
  Rgba evaluate(float value) const;
  float opacity(float value) const;
  /// The largest opacity over [lo, hi]: exact for a piecewise-linear function.
  float maxOpacity(float lo, float hi) const;
  /// The values of non-zero opacity, as closed intervals (selections grow through these).
  ValueIntervals visibleValues() const;

  const std::vector<ColorPoint>& colors() const { return colors_; }
  /// The same points (a renderer keeps what it made for a function until it changes).
  bool operator==(const TransferFunction& other) const;
  const std::vector<OpacityPoint>& opacities() const { return opacities_; }

  /// Linear blend of two functions that share colour points (the baggage presets).
  static TransferFunction blend(const TransferFunction& a, const TransferFunction& b, float t);

  /// {"colors": [[v, r, g, b], ...], "opacities": [[v, a], ...]}. @throw Error naming what.
  static TransferFunction fromJson(const std::string& json, const std::string& what);
  static TransferFunction load(const std::filesystem::path& path);
  std::string toJson() const;

 private:
  std::vector<ColorPoint> colors_;
  std::vector<OpacityPoint> opacities_;
};

/// @brief Baggage preset at continuous position p in [0, 5] (HU-like values): one colour map
/// (orange organic / low density, green medium or mixed, blue metal) and six opacity curves,
/// from 0 (every density) to 5 (metal only); fractional p blends the neighbouring presets.
/// @throw Error if p is outside [0, 5].
TransferFunction baggagePreset(double p);

/// CT presets in HU: "bone", "soft-tissue", "lung". @throw Error for other names.
TransferFunction ctPreset(const std::string& name);

/// A perceptual (viridis-like) map over [lo, hi] with opacity rising with density.
TransferFunction densityPreset(float lo, float hi);

/// The presets a volume's modality offers, as the viewer's strip shows them and `--tf auto`
/// takes them: baggage CT (HU, modality "baggage-CT") the six baggage positions, which blend;
/// other CT in HU bone, soft tissue and lung; any other scan density maps over 0..1, 0.5, 0.25
/// and 0.1 of its value range.
class ModalityPresets {
 public:
  explicit ModalityPresets(const VolumeInfo& info);
  const std::vector<std::string>& names() const { return names_; }
  /// Whether positions between presets blend (baggage); else they round to the nearest one.
  bool blends() const { return blends_; }
  /// Where a view opens: baggage "default", CT soft tissue, densities over the whole range.
  double opening() const { return opening_; }
  /// The transfer function at a position, clamped to 0 .. names().size() - 1.
  TransferFunction at(double position) const;

 private:
  VolumeInfo info_;
  std::vector<std::string> names_;
  bool blends_ = false;
  double opening_ = 0.0;
};

/// @brief A transfer function by the name the CLI's --tf takes, for a volume:
/// - "auto": its modality's presets (ModalityPresets) at `position`, or where they open;
/// - "baggage": the baggage preset at `position` (default 2);
/// - "ct:bone", "ct:soft-tissue", "ct:lung";
/// - "density": over the volume's value range;
/// - a .json file.
/// @throw Error for other names, or a position a preset does not have.
TransferFunction namedTransferFunction(const std::string& name, std::optional<double> position, const VolumeInfo& info);

}  // namespace voxlens
