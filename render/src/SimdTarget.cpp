#include <voxlens/render/Simd.h>

#include "RayPackets.h"
#include "SimdDispatch.h"

#include <voxlens/sparse/Error.h>

#include <hwy/targets.h>

#include <cstdlib>
#include <mutex>

namespace voxlens {
namespace {

struct NamedTarget {
  const char* name;
  std::int64_t target;
};
// Best first. AVX3_DL (AVX-512 with Ice Lake's extensions) is compiled only by native builds
// on such processors (VOXLENS_NATIVE); HWY_SCALAR is the portable baseline of builds made with
// HWY_COMPILE_ONLY_SCALAR.
constexpr NamedTarget kTargets[] = {{"avx512", HWY_AVX3_DL}, {"avx512", HWY_AVX3}, {"avx2", HWY_AVX2},
                                    {"sse4", HWY_SSE4},      {"scalar", HWY_EMU128}, {"scalar", HWY_SCALAR}};

/// What the processor runs, read before any target is forced.
std::int64_t processorTargets() {
  static const std::int64_t supported = hwy::SupportedTargets() | HWY_EMU128 | HWY_SCALAR;
  return supported;
}

std::int64_t available() { return render_internal::kernelTargets() & processorTargets(); }

std::string joined(const std::vector<std::string>& names) {
  std::string text;
  for (const std::string& name : names) text += (text.empty() ? "" : ", ") + name;
  return text;
}

}  // namespace

std::vector<std::string> simdTargets() {
  std::vector<std::string> names;
  for (const NamedTarget& t : kTargets)
    if ((available() & t.target) && (names.empty() || names.back() != t.name)) names.push_back(t.name);
  return names;
}

std::string simdTarget() {
  const std::int64_t target = render_internal::kernelTarget();
  for (const NamedTarget& t : kTargets)
    if (t.target == target) return t.name;
  return hwy::TargetName(target);
}

int simdLanes() { return render_internal::RayPackets::vectorLanes(); }

namespace {

void force(const std::string& name) {
  processorTargets();  // read while nothing is forced
  std::int64_t chosen = 0;
  if (name != "best") {
    for (const NamedTarget& t : kTargets)
      if (name == t.name) chosen |= t.target & available();
    if (!chosen)
      throw Error("SIMD target '" + name + "': not one this build and processor run (" + joined(simdTargets()) +
                  ", or best)");
  }
  hwy::SetSupportedTargetsForTest(chosen);  // 0: the processor's own again
  hwy::GetChosenTarget().Update(hwy::SupportedTargets());
}

}  // namespace

void useSimdTarget(const std::string& name) {
  render_internal::chooseSimdTarget();  // VOXLENS_SIMD first, so that it does not undo this later
  force(name);
}

namespace render_internal {

void chooseSimdTarget() {
  static std::once_flag once;
  std::call_once(once, [] {
    const char* forced = std::getenv("VOXLENS_SIMD");
    if (forced && *forced) {
      try {
        force(forced);
      } catch (const Error& e) {
        throw Error(std::string("VOXLENS_SIMD=") + forced + ": " + e.what());
      }
    }
  });
}

}  // namespace render_internal
}  // namespace voxlens
