/// @file TransferTable.h
/// @brief A transfer function sampled for the raycaster's inner loop.
///
/// The raycaster looks colours and step-corrected opacities up in a table of kEntries + 1 values
/// over the volume's value range (nearest entry), so a sample costs one load instead of four
/// searches and a pow. Empty-space skipping asks the same table which value ranges can be
/// visible (a sparse table answers range maxima in constant time), so skipping stays exact with
/// respect to what the inner loop would composite.
#pragma once

#include <voxlens/render/TransferFunction.h>

#include <algorithm>
#include <cmath>
#include <vector>

namespace voxlens::render_internal {

class TransferTable {
 public:
  static constexpr int kEntries = 4096;

  TransferTable(const TransferFunction& tf, float lo, float hi, double step)
      : lo_(lo), scale_(hi > lo ? float(kEntries) / (hi - lo) : 0.0f), entries_(kEntries + 1) {
    for (int i = 0; i <= kEntries; ++i) {
      Rgba c = tf.evaluate(lo + (hi - lo) * float(i) / float(kEntries));
      if (c.a > 0.0f) c.a = 1.0f - std::pow(1.0f - std::min(c.a, 0.999999f), float(step));
      entries_[size_t(i)] = c;
    }
    buildMaxima();
  }

  /// This table for empty-space skipping where opacity can also rise over the values (lo, hi):
  /// their entries count as visible.
  TransferTable liftedOver(float lo, float hi) const {
    TransferTable lifted = *this;
    for (int i = index(lo); i <= index(hi); ++i) lifted.entries_[size_t(i)].a = 1.0f;
    lifted.buildMaxima();
    return lifted;
  }

  int index(float value) const {
    // Truncation after +0.5 rounds to nearest here: anything below 0 is clamped to entry 0.
    return std::clamp(int((value - lo_) * scale_ + 0.5f), 0, kEntries);
  }
  const Rgba& operator()(float value) const { return entries_[size_t(index(value))]; }
  /// The table as index() reads it, for lookups many at a time: entry i is (r, g, b, a) at
  /// floats 4i to 4i + 3.
  const float* data() const { return &entries_.front().r; }
  float lo() const { return lo_; }
  float scale() const { return scale_; }

  /// Whether every value in [lo, hi] gets some opacity (a linear scan: once per frame at most).
  bool visibleThroughout(float lo, float hi) const {
    for (int i = index(lo); i <= index(hi); ++i)
      if (!(entries_[size_t(i)].a > 0.0f)) return false;
    return true;
  }

  /// Whether every value the table makes clear sees only clear values on its way to `value`
  /// (the visible values form an up-set above it and a down-set below it): then a cell whose
  /// values are all clear stays clear when some of them are replaced by `value`.
  bool clearTowards(float value) const {
    const int from = index(value);
    for (const int direction : {1, -1}) {
      bool visibleSeen = false;
      for (int i = from; i >= 0 && i <= kEntries; i += direction) {
        const bool visible = entries_[size_t(i)].a > 0.0f;
        if (visibleSeen && !visible) return false;
        visibleSeen = visibleSeen || visible;
      }
    }
    return true;
  }

  /// The largest opacity the table gives to any value in [lo, hi].
  float maxOpacity(float lo, float hi) const {
    const int a = index(lo), b = index(hi);
    const int level = 31 - __builtin_clz(unsigned(b - a + 1));
    return std::max(maxima_[size_t(level)][size_t(a)], maxima_[size_t(level)][size_t(b - (1 << level) + 1)]);
  }

 private:
  void buildMaxima() {
    // maxima[level][i] = max alpha over entries [i, i + 2^level).
    maxima_.assign(1, {});
    for (const Rgba& e : entries_) maxima_[0].push_back(e.a);
    for (size_t width = 2; width <= entries_.size(); width *= 2) {
      const auto& previous = maxima_.back();
      std::vector<float> level(entries_.size() - width + 1);
      for (size_t i = 0; i < level.size(); ++i) level[i] = std::max(previous[i], previous[i + width / 2]);
      maxima_.push_back(std::move(level));
    }
  }

  float lo_, scale_;
  std::vector<Rgba> entries_;
  std::vector<std::vector<float>> maxima_;
};

}  // namespace voxlens::render_internal
