/// @file SimdDispatch.h
/// @brief Which compiled SIMD target the packet kernel runs (the public face is Simd.h).
#pragma once

#include <cstdint>

namespace voxlens::render_internal {

/// Applies VOXLENS_SIMD once, before the kernel's first dispatch. @throw Error for a target
/// this build or processor lacks (and again at the next call).
void chooseSimdTarget();
/// The Highway target the kernel dispatches to now (HWY_AVX3, HWY_AVX2, ...).
std::int64_t kernelTarget();
/// The Highway targets the kernel was compiled for (HWY_TARGETS of RayKernel.cpp).
std::int64_t kernelTargets();

}  // namespace voxlens::render_internal
