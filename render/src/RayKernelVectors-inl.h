// Highway vectors for the packet kernel (RayKernel.cpp): one lane per ray, doubles in one or two
// vectors per packet, lane masks as bits, gathers that read only valid addresses, a few vector
// formulas, and skip maps as the gathers read them. Re-included for each SIMD target.
#if defined(VOXLENS_RAY_KERNEL_VECTORS_INL_H_) == defined(HWY_TARGET_TOGGLE)
#ifdef VOXLENS_RAY_KERNEL_VECTORS_INL_H_
#undef VOXLENS_RAY_KERNEL_VECTORS_INL_H_
#else
#define VOXLENS_RAY_KERNEL_VECTORS_INL_H_
#endif

#include <hwy/highway.h>

#include "RayPackets.h"

#ifndef VOXLENS_KERNEL_INLINE
// For the kernel's lambdas that GCC would otherwise call out of line, passing vectors through
// memory: always inlined, as Highway's HWY_INLINE does for functions.
#define VOXLENS_KERNEL_INLINE __attribute__((always_inline))
#endif

HWY_BEFORE_NAMESPACE();
namespace voxlens::render_internal {
namespace HWY_NAMESPACE {
namespace hn = hwy::HWY_NAMESPACE;

using DF = hn::CappedTag<float, RayPackets::kMostVectorLanes>;  // one lane per ray
using DI = hn::RebindToSigned<DF>;
using DU = hn::RebindToUnsigned<DF>;
using VF = hn::Vec<DF>;
using VU = hn::Vec<DU>;
using VI = hn::Vec<DI>;
using MF = hn::Mask<DF>;
constexpr DF df;
constexpr DI di;
constexpr DU du;

// Doubles take twice the bits of floats: a vector of them holds half the lanes, and a packet's
// doubles take two vectors. On the one-lane baseline (HWY_SCALAR) one vector holds them all.
#if HWY_TARGET == HWY_SCALAR
constexpr int kParts = 1;
using DFPart = DF;
#else
constexpr int kParts = 2;
using DFPart = hn::Half<DF>;
#endif
using DIPart = hn::RebindToSigned<DFPart>;
using DD = hn::Rebind<double, DFPart>;
using VD = hn::Vec<DD>;
constexpr DFPart dfPart;
constexpr DIPart diPart;
constexpr DD dd;

/// Part p of the lanes of a float or int vector, and the vector of its parts.
template <class D, class V>
HWY_INLINE auto partOf(D d, V v, int p) {
#if HWY_TARGET == HWY_SCALAR
  (void)d;
  (void)p;
  return v;
#else
  return p == 0 ? hn::LowerHalf(d, v) : hn::UpperHalf(d, v);
#endif
}
template <class D, class VPart>
HWY_INLINE auto joinParts(D d, VPart p0, [[maybe_unused]] VPart p1) {
#if HWY_TARGET == HWY_SCALAR
  (void)d;
  return p0;
#else
  return hn::Combine(d, p1, p0);
#endif
}

/// A double per lane, in kParts vectors.
struct Doubles {
  VD part[kParts];
};
template <typename F>
HWY_INLINE Doubles each(F f) {
  Doubles out;
  for (int p = 0; p < kParts; ++p) out.part[p] = f(p);
  return out;
}
HWY_INLINE Doubles doublesAt(const double* at) { return each([&](int p) { return hn::Load(dd, at + p * hn::Lanes(dd)); }); }
HWY_INLINE Doubles broadcast(double v) { return each([&](int) { return hn::Set(dd, v); }); }
HWY_INLINE Doubles operator+(Doubles a, Doubles b) { return each([&](int p) { return hn::Add(a.part[p], b.part[p]); }); }
HWY_INLINE Doubles operator*(Doubles a, Doubles b) { return each([&](int p) { return hn::Mul(a.part[p], b.part[p]); }); }
HWY_INLINE Doubles toDoubles(VI v) { return each([&](int p) { return hn::PromoteTo(dd, partOf(diPart, v, p)); }); }
/// Doubles to floats (rounding to nearest).
HWY_INLINE VF toFloats(Doubles a) {
  return joinParts(df, hn::DemoteTo(dfPart, a.part[0]), hn::DemoteTo(dfPart, a.part[kParts - 1]));
}

/// Lane masks to and from bits (bit i: lane i).
HWY_INLINE LaneBits bitsOf(MF m) {
  uint8_t bits[8] = {};
  hn::StoreMaskBits(df, m, bits);
  return LaneBits(bits[0]) | (LaneBits(bits[1]) << 8);
}
HWY_INLINE MF maskOf(LaneBits lanes) {
  const uint8_t bits[8] = {uint8_t(lanes & 0xff), uint8_t(lanes >> 8)};
  return hn::LoadMaskBits(df, bits);
}

HWY_INLINE VF lerp(VF a, VF b, VF t) { return hn::Add(a, hn::Mul(hn::Sub(b, a), t)); }
/// a0 * b0 + a1 * b1 + a2 * b2, in that order.
HWY_INLINE VF dot(VF a0, VF a1, VF a2, VF b0, VF b1, VF b2) {
  return hn::Add(hn::Add(hn::Mul(a0, b0), hn::Mul(a1, b1)), hn::Mul(a2, b2));
}
/// (x, y, z) / |(x, y, z)|, or +x for the zero vector, in place.
HWY_INLINE void unitOrX(VF& x, VF& y, VF& z) {
  const VF lengthSquared = dot(x, y, z, x, y, z);
  const MF zero = hn::Eq(lengthSquared, hn::Zero(df));
  const VF inverseLength = hn::Div(hn::Set(df, 1.0f), hn::Sqrt(lengthSquared));
  x = hn::IfThenElse(zero, hn::Set(df, 1.0f), hn::Mul(x, inverseLength));
  y = hn::IfThenZeroElse(zero, hn::Mul(y, inverseLength));
  z = hn::IfThenZeroElse(zero, hn::Mul(z, inverseLength));
}
/// Gathers 32-bit words base[index] for the lanes `lanes` (the others read base[0], which exists,
/// and get 0).
HWY_INLINE VI gatherWords(MF lanes, const int32_t* base, VI index) {
  const hn::Mask<DI> in = hn::RebindMask(di, lanes);
  return hn::IfThenElseZero(in, hn::GatherIndex(di, base, hn::IfThenElseZero(in, index)));
}
HWY_INLINE VF gatherFloats(MF lanes, const float* base, VI index) {
  return hn::IfThenElseZero(lanes, hn::GatherIndex(df, base, hn::IfThenElseZero(hn::RebindMask(di, lanes), index)));
}
/// Gathers the neighbouring floats at byte offsets `bytes` and bytes + 4 of base for the lanes
/// `lanes` (the others read base[0] and base[1], and get 0), as one 64-bit word a lane: the
/// processors' gathers cost by the element, so this takes half the time of two 32-bit gathers
/// (a 64-bit gather of 4 lanes, 3.2 ns here, against 3.4 ns for a 32-bit one of 8).
HWY_INLINE void gatherPairs(MF lanes, const float* base, VI bytes, VF& first, VF& second) {
  const VI offsets = hn::IfThenElseZero(hn::RebindMask(di, lanes), bytes);
#if HWY_TARGET == HWY_SCALAR
  first = hn::IfThenElseZero(lanes, hn::GatherOffset(df, base, offsets));
  second = hn::IfThenElseZero(lanes, hn::GatherOffset(df, base + 1, offsets));
#else
  const hn::Repartition<int64_t, DF> dw;
  const hn::Half<DI> dh;
  const int64_t* words = reinterpret_cast<const int64_t*>(base);
  const VF lower = hn::BitCast(df, hn::GatherOffset(dw, words, hn::PromoteTo(dw, hn::LowerHalf(dh, offsets))));
  const VF upper = hn::BitCast(df, hn::GatherOffset(dw, words, hn::PromoteTo(dw, hn::UpperHalf(dh, offsets))));
  first = hn::IfThenElseZero(lanes, hn::ConcatEven(df, upper, lower));
  second = hn::IfThenElseZero(lanes, hn::ConcatOdd(df, upper, lower));
#endif
}

/// A skip map as gathers read it.
struct MapView {
  const BlockField* field = nullptr;  // looked up lane by lane where it is sparse (no entries)
  const int32_t* entries = nullptr;   // BlockField::entryData()
  const SkipMap* map = nullptr;
  const int32_t* codes = nullptr;     // SkipMap::cellCodes
  VI octantWords = hn::Zero(di);      // between two octants' codes: candidates * 64
  VI lo[3] = {hn::Zero(di), hn::Zero(di), hn::Zero(di)}, size[3] = {hn::Zero(di), hn::Zero(di), hn::Zero(di)};
  VI strideX = hn::Zero(di), strideY = hn::Zero(di);
  MapView() = default;  // no map: never read
  explicit MapView(const SkipMap& map)
      : field(&map.field), entries(reinterpret_cast<const int32_t*>(map.field.entryData())), map(&map),
        codes(reinterpret_cast<const int32_t*>(map.cellCodes.get())) {
    // Codes are gathered only where the arena's byte offsets fit (not wideArena), and then so
    // do their word indices: 512 code words a candidate to its 1,458 arena bytes.
    octantWords = hn::Set(di, int(std::min(map.candidates * SkipMap::kCodeWords, std::size_t(std::numeric_limits<int>::max()))));
    const Coord fieldLo = map.field.blockLo(), fieldSize = map.field.blockSize();
    for (int a = 0; a < 3; ++a) {
      lo[a] = hn::Set(di, fieldLo[a]);
      size[a] = hn::Set(di, fieldSize[a]);
    }
    strideX = hn::Set(di, fieldSize.y() * fieldSize.z());
    strideY = hn::Set(di, fieldSize.z());
  }
};

/// What lanes found of their cells in a skip map: the field entry of the cell's block (-1
/// outside the field), whether it is a slot, the cell's visibility, the side of the empty cube
/// ahead of an invisible cell (SkipMap::cellCodes), and where the block's values lie in the
/// arena.
struct Cells {
  VI entry, emptySide, valuesAt, candidate;  // candidate: of a block (BlockField::kMade), else 0
  MF hasBlock, visible;
};

}  // namespace HWY_NAMESPACE
}  // namespace voxlens::render_internal
HWY_AFTER_NAMESPACE();

#endif  // include guard
