/// @file Simd.h
/// @brief The SIMD targets of the raycast kernel: one binary carries the kernel for each and
/// runs the processor's best unless told otherwise (VOXLENS_SIMD=avx2, for tests and benchmarks).
#pragma once

#include <string>
#include <vector>

namespace voxlens {

/// The kernel's targets that this build has and this processor runs, best first, among
/// "avx512" (16 rays per vector), "avx2" (8), "sse4" (4) and "scalar" (4, portable C++).
std::vector<std::string> simdTargets();
/// The target the kernel uses: the best of simdTargets(), or the one VOXLENS_SIMD or
/// useSimdTarget() named.
std::string simdTarget();
/// Rays per vector of the target in use.
int simdLanes();
/// Makes the kernel use `name` ("best": the processor's best) for the frames that start after
/// it; not while frames render. @throw Error naming the targets there are, if this build or
/// processor lacks it.
void useSimdTarget(const std::string& name);

}  // namespace voxlens
