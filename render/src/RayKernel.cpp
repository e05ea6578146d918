// The packet kernel, written once over Highway's portable vectors and compiled for each SIMD
// target (foreach_target); RayPackets::march dispatches to the processor's best, or to the one
// SimdTarget.h forces.
#undef HWY_TARGET_INCLUDE
#define HWY_TARGET_INCLUDE "src/RayKernel.cpp"
#include <hwy/foreach_target.h>  // IWYU pragma: keep
#include <hwy/contrib/math/math-inl.h>
#include <hwy/highway.h>

#include "RayKernelVectors-inl.h"
#include "RayPackets.h"

#include <atomic>
#include <cmath>
#include <cstddef>

HWY_BEFORE_NAMESPACE();
namespace voxlens::render_internal {
namespace HWY_NAMESPACE {
namespace hn = hwy::HWY_NAMESPACE;

/// What a march is compiled for: the common frame has none of these (RayPackets::march says
/// which applies); kViews: a view or grey mask; kRest: the focus' effects or sphere map, an
/// observer, the every-cell map or a wide arena.
enum Features : int { kViews = 1, kRest = 2 };

template <int kFeatures>
HWY_INLINE LaneBits March(RayPackets& packets, LaneBits liveBits) {
  constexpr bool kRestCompiled = (kFeatures & kRest) != 0;
  static_assert(sizeof(std::atomic<int>) == 4);  // the field's entries, gathered as words
  const VI made = hn::Set(di, BlockField::kMade);
  const ViewMasks* views = (kFeatures & kViews) ? packets.views_ : nullptr;
  const int32_t* viewStates = views ? reinterpret_cast<const int32_t*>(views->stateData()) : nullptr;
  const int32_t* viewBits = views ? reinterpret_cast<const int32_t*>(views->bitData()) : nullptr;
  const bool greyMask = packets.settings_.grey != nullptr, cutAway = packets.settings_.view.mask && packets.settings_.view.cutAway;
  const VF background = hn::Set(df, packets.blocks_.background), half = hn::Set(df, 0.5f);
  const VF selectionGrey = hn::Set(df, kSelectionGrey);
  const MapView frameMap(*packets.maps_.frame);
  const MapView sphereMap = packets.maps_.sphere ? MapView(*packets.maps_.sphere) : MapView();
  const std::uint16_t* arena = packets.blocks_.valueArena.get();
  const ValueCode& code = packets.blocks_.code;
  const auto decode = [&](VI codes) VOXLENS_KERNEL_INLINE {
    return hn::Add(hn::Set(df, code.lo), hn::Mul(hn::Set(df, code.step), hn::ConvertTo(df, codes)));
  };
  const VI one = hn::Set(di, 1), three = hn::Set(di, 3), seven = hn::Set(di, 7);
  const VI zero = hn::Zero(di), minusOne = hn::Set(di, -1);
  const VF zerof = hn::Zero(df), onef = hn::Set(df, 1.0f);
  const RenderSettings& settings = packets.settings_;
  const Doubles step = broadcast(settings.step);
  const VF stepF = hn::Set(df, float(settings.step)), inverseStepF = hn::Set(df, float(1.0 / settings.step));
  const VF infinity = hn::Set(df, std::numeric_limits<float>::infinity());
  // A leap stops this far (relative) short of its exit: float rounding of the exit (a few ulps)
  // never carries a lattice point past it.
  const VF leapSlack = hn::Set(df, 1.0f - 1.0f / (1 << 20));
  const VF earlyTermination = hn::Set(df, settings.earlyTermination);
  const TransferTable& table = packets.table_;
  const VF tableLo = hn::Set(df, table.lo()), tableScale = hn::Set(df, table.scale());
  const VI tableLast = hn::Set(di, TransferTable::kEntries);
  const float* tableData = table.data();
  const Shading& shading = settings.shading;
  const VF ambient = hn::Set(df, shading.ambient), diffuseK = hn::Set(df, shading.diffuse),
           specularK = hn::Set(df, shading.specular);
  const VF powerIntervals = hn::Set(df, float(SpecularPower::kIntervals));
  const VI powerLast = hn::Set(di, SpecularPower::kIntervals);
  const float* powerTable = packets.power_.table();
  VF m[9];
  for (int i = 0; i < 9; ++i) m[i] = hn::Set(df, packets.toWorld_(i / 3, i % 3));

  RayPackets::Lanes& l = packets.state_;
  const PacketMaps& maps = packets.maps_;
  const bool everyCell = kRestCompiled && (maps.frameEveryCell || maps.sphereEveryCell);
  const bool backgroundShown = !(packets.settings_.view.mask && packets.settings_.view.only);
  // Arenas past 32-bit offsets are read lane by lane (VolumeBlocks::arenaIndexFits).
  const bool wideArena = kRestCompiled && !packets.blocks_.arenaIndexFits;

  /// One vector of the packet's lanes, from lane `base` on: what its rays' stretches fix, and
  /// what the march carries from one lattice point to the next.
  struct Vector {
    size_t base;
    // Lattice point k lies at start + heading * (k * step) (RayPackets::Lanes).
    VF ox, oy, oz, dx, dy, dz;
    Doubles tStart;
    // Axes along which a ray moves (the others have no exit plane) and those it climbs.
    MF movesX, movesY, movesZ, upX, upY, upZ;
    VI octant;      // the octant its rays head into (SkipMap::cellCodes, BlockField)
    VI octantBits;  // where its code lies in a block field entry: 3 octant
    VI last, k, taken, samples;
    VF r, g, b, a, depth;
    // Lanes over the sphere's map, over the every-cell map (which sample the background where
    // no block is), and under the focus' effects.
    MF sphereLanes, everyCellLanes, focusLanes;
    MF live, ended;
  };
  const auto loaded = [&](size_t base) VOXLENS_KERNEL_INLINE {
    Vector v;
    v.base = base;
    v.ox = hn::Load(df, l.start[0] + base), v.oy = hn::Load(df, l.start[1] + base), v.oz = hn::Load(df, l.start[2] + base);
    v.dx = hn::Load(df, l.heading[0] + base), v.dy = hn::Load(df, l.heading[1] + base), v.dz = hn::Load(df, l.heading[2] + base);
    v.tStart = doublesAt(l.tStart + base);
    v.movesX = hn::Ne(v.dx, zerof), v.movesY = hn::Ne(v.dy, zerof), v.movesZ = hn::Ne(v.dz, zerof);
    v.upX = hn::Gt(v.dx, zerof), v.upY = hn::Gt(v.dy, zerof), v.upZ = hn::Gt(v.dz, zerof);
    const auto bit = [&](MF up, int value) VOXLENS_KERNEL_INLINE { return hn::IfThenElseZero(hn::RebindMask(di, up), hn::Set(di, value)); };
    v.octant = hn::Or(bit(v.upX, 1), hn::Or(bit(v.upY, 2), bit(v.upZ, 4)));
    v.octantBits = hn::Mul(v.octant, three);
    v.last = hn::Load(di, l.last + base);
    v.k = hn::Load(di, l.k + base), v.taken = hn::Load(di, l.taken + base), v.samples = hn::Load(di, l.samples + base);
    v.r = hn::Load(df, l.r + base), v.g = hn::Load(df, l.g + base), v.b = hn::Load(df, l.b + base), v.a = hn::Load(df, l.a + base);
    v.depth = hn::Load(df, l.depth + base);
    const LaneBits sphere = kRestCompiled ? packets.sphereLanes_ >> base : 0;
    v.sphereLanes = maskOf(sphere);
    v.everyCellLanes = maskOf((maps.sphereEveryCell ? sphere : 0) | (maps.frameEveryCell ? ~sphere : 0));
    v.focusLanes = maskOf(kRestCompiled && packets.focus_ ? packets.focusLanes_ >> base : 0);
    v.live = maskOf(liveBits >> base);
    v.ended = hn::FirstN(df, 0);
    return v;
  };
  const auto stored = [&](const Vector& v) VOXLENS_KERNEL_INLINE {
    hn::Store(v.k, di, l.k + v.base);
    hn::Store(v.taken, di, l.taken + v.base);
    hn::Store(v.samples, di, l.samples + v.base);
    hn::Store(v.r, df, l.r + v.base);
    hn::Store(v.g, df, l.g + v.base);
    hn::Store(v.b, df, l.b + v.base);
    hn::Store(v.a, df, l.a + v.base);
    hn::Store(v.depth, df, l.depth + v.base);
    return bitsOf(v.ended) << v.base;
  };

  // Takes one lattice point of every live lane of a vector.
  const auto advance = [&](Vector& vector) VOXLENS_KERNEL_INLINE {
    const size_t base = vector.base;
    const VF ox = vector.ox, oy = vector.oy, oz = vector.oz, dx = vector.dx, dy = vector.dy, dz = vector.dz;
    const Doubles tStart = vector.tStart;
    const MF movesX = vector.movesX, movesY = vector.movesY, movesZ = vector.movesZ;
    const MF upX = vector.upX, upY = vector.upY, upZ = vector.upZ;
    const VI last = vector.last;
    VI &k = vector.k, &taken = vector.taken, &samples = vector.samples;
    VF &r = vector.r, &g = vector.g, &b = vector.b, &a = vector.a, &depth = vector.depth;
    const MF sphereLanes = vector.sphereLanes, everyCellLanes = vector.everyCellLanes, focusLanes = vector.focusLanes;
    MF &live = vector.live, &ended = vector.ended;
    // The lattice point, its cell and the cell's block.
    const VF along = hn::Mul(hn::ConvertTo(df, k), stepF);  // t - tStart
    const VF px = hn::Add(ox, hn::Mul(dx, along)), py = hn::Add(oy, hn::Mul(dy, along)), pz = hn::Add(oz, hn::Mul(dz, along));
    const VF fx = hn::Floor(px), fy = hn::Floor(py), fz = hn::Floor(pz);
    const VI ix = hn::ConvertTo(di, fx), iy = hn::ConvertTo(di, fy), iz = hn::ConvertTo(di, fz);
    // The lattice point's ray parameter in full, for depths, the focus and observers.
    const auto rayT = [&]() VOXLENS_KERNEL_INLINE { return tStart + toDoubles(k) * step; };
    const VI cx = hn::ShiftRight<3>(ix), cy = hn::ShiftRight<3>(iy), cz = hn::ShiftRight<3>(iz);
    const VI bx = hn::And(ix, seven), by = hn::And(iy, seven), bz = hn::And(iz, seven);
    const auto cellsIn = [&](const SkipMap& map, const MapView& view, MF lanes) VOXLENS_KERNEL_INLINE {
      Cells c;
      // The field entries of the lanes' blocks: kMade | the candidate for made blocks.
      const auto entries = [&]() VOXLENS_KERNEL_INLINE {
        if (view.field->sparse()) {
          // A table of slots, not a field: looked up lane by lane.
          alignas(64) int32_t x[RayPackets::kMostVectorLanes], y[RayPackets::kMostVectorLanes], z[RayPackets::kMostVectorLanes],
              found[RayPackets::kMostVectorLanes];
          hn::Store(cx, di, x);
          hn::Store(cy, di, y);
          hn::Store(cz, di, z);
          const LaneBits in = bitsOf(lanes);
          for (size_t lane = 0; lane < hn::Lanes(df); ++lane)
            found[lane] = ((in >> lane) & 1u) ? VolumeBlocks::madeEntry(map, view.field->entry(Coord(x[lane], y[lane], z[lane]))) : -1;
          return hn::Load(di, found);
        }
        const VI ax = hn::Sub(cx, view.lo[0]), ay = hn::Sub(cy, view.lo[1]), az = hn::Sub(cz, view.lo[2]);
        const auto below = [](VI v, VI size) { return hn::RebindMask(df, hn::Lt(hn::BitCast(du, v), hn::BitCast(du, size))); };
        const MF inField =
            hn::And(lanes, hn::And(below(ax, view.size[0]), hn::And(below(ay, view.size[1]), below(az, view.size[2]))));
        const VI fieldIndex = hn::Add(hn::Mul(ax, view.strideX), hn::Add(hn::Mul(ay, view.strideY), az));
        return hn::IfThenElse(hn::RebindMask(di, inField), gatherWords(inField, view.entries, fieldIndex), minusOne);
      };
      c.entry = entries();
      const MF unmade = hn::And(lanes, hn::RebindMask(df, hn::And(hn::Gt(c.entry, minusOne), hn::Eq(hn::And(c.entry, made), zero))));
      if (!hn::AllFalse(df, unmade)) {
        // Slots: made now (or found empty), their entries say so.
        alignas(64) int slots[RayPackets::kMostVectorLanes];
        hn::Store(c.entry, di, slots);
        packets.makeBlocks(map, slots, bitsOf(unmade));
        c.entry = entries();
      }
      std::atomic_thread_fence(std::memory_order_acquire);  // a block's codes after its entry
      c.hasBlock = hn::And(lanes, hn::RebindMask(df, hn::Gt(c.entry, minusOne)));
      c.candidate = hn::IfThenElseZero(hn::RebindMask(di, c.hasBlock), hn::AndNot(made, c.entry));
      c.valuesAt = wideArena ? zero : hn::Mul(c.candidate, hn::Set(di, BlockValues::kCount));
      // Cell c = (x << 6) | (y << 3) | z has 4 bits at 4 (c % 8) of word c / 8 of the octant's
      // codes: 0 where it can be visible, else the side of the empty cube ahead of it.
      const VI cell = hn::Or(hn::ShiftLeft<6>(bx), hn::Or(hn::ShiftLeft<3>(by), bz));
      VI codes;
      if (wideArena) {
        alignas(64) int32_t candidates[RayPackets::kMostVectorLanes], octants[RayPackets::kMostVectorLanes],
            words[RayPackets::kMostVectorLanes];
        hn::Store(c.candidate, di, candidates);
        hn::Store(vector.octant, di, octants);
        hn::Store(hn::ShiftRight<3>(cell), di, words);
        const LaneBits in = bitsOf(c.hasBlock);
        for (size_t lane = 0; lane < hn::Lanes(df); ++lane)
          words[lane] = ((in >> lane) & 1u) ? int32_t(view.map->codesOf(size_t(candidates[lane]), octants[lane])[words[lane]]) : 0;
        codes = hn::Load(di, words);
      } else {
        const VI codeWord = hn::Add(hn::Mul(vector.octant, view.octantWords), hn::Add(hn::ShiftLeft<6>(c.candidate), hn::ShiftRight<3>(cell)));
        codes = gatherWords(c.hasBlock, view.codes, codeWord);
      }
      const VU shift = hn::BitCast(du, hn::ShiftLeft<2>(hn::And(cell, seven)));
      const VI code = hn::And(hn::BitCast(di, hn::BitCast(du, codes) >> shift), hn::Set(di, 15));
      c.visible = hn::And(c.hasBlock, hn::RebindMask(df, hn::Eq(code, zero)));
      c.emptySide = code;
      return c;
    };
    const MF inFrame = hn::AndNot(sphereLanes, live), inSphere = hn::And(live, sphereLanes);
    const bool anySphere = kRestCompiled && !hn::AllFalse(df, inSphere), onlySphere = anySphere && hn::AllFalse(df, inFrame);
    // Lanes over one map read only that one.
    Cells cells = onlySphere ? cellsIn(*packets.maps_.sphere, sphereMap, inSphere) : cellsIn(*packets.maps_.frame, frameMap, inFrame);
    if (anySphere && !onlySphere) {
      const Cells sphere = cellsIn(*packets.maps_.sphere, sphereMap, inSphere);
      const hn::Mask<DI> in = hn::RebindMask(di, inSphere);
      cells.entry = hn::IfThenElse(in, sphere.entry, cells.entry);
      cells.emptySide = hn::IfThenElse(in, sphere.emptySide, cells.emptySide);
      cells.valuesAt = hn::IfThenElse(in, sphere.valuesAt, cells.valuesAt);
      cells.candidate = hn::IfThenElse(in, sphere.candidate, cells.candidate);
      cells.hasBlock = hn::Or(hn::AndNot(inSphere, cells.hasBlock), sphere.hasBlock);
      cells.visible = hn::Or(hn::AndNot(inSphere, cells.visible), sphere.visible);
    }
    const MF visible = cells.visible, hasBlock = cells.hasBlock;
    // Cells of no block on the every-cell map hold only the background.
    const MF backgroundCells = everyCell ? hn::AndNot(hasBlock, hn::And(live, everyCellLanes)) : hn::FirstN(df, 0);
    MF stoppedNow = hn::FirstN(df, 0);  // lanes the observer stops at this point
    taken = hn::IfThenElse(hn::RebindMask(di, live), k, taken);
    VI next = hn::Add(k, one);

    // The frame's view and grey mask (ViewMasks): which corners of the lanes' cells are shown and
    // grey. Blocks hidden whole are leapt over.
    MF sampled = backgroundShown ? hn::Or(visible, backgroundCells) : visible;
    MF hiddenBlocks = hn::FirstN(df, 0), mixed = hn::FirstN(df, 0);
    VI shownBits[8], greyBits[8];  // per corner, 1 or 0 (read for mixed lanes)
    for (int c = 0; c < 8; ++c) {
      shownBits[c] = one;
      greyBits[c] = zero;
    }
    if (views && !hn::AllFalse(df, visible)) {
      const VI candidate = cells.candidate;
      VI state = gatherWords(visible, viewStates, candidate);
      const MF unmade = hn::And(visible, hn::RebindMask(df, hn::Lt(state, hn::Set(di, ViewMasks::kPlain))));
      if (!hn::AllFalse(df, unmade)) {
        alignas(64) int candidates[RayPackets::kMostVectorLanes];
        hn::Store(candidate, di, candidates);
        const LaneBits lanes = bitsOf(unmade);
        for (size_t lane = 0; lane < hn::Lanes(df); ++lane)
          if ((lanes >> lane) & 1u) views->state(candidates[lane]);
        state = gatherWords(visible, viewStates, candidate);
      }
      std::atomic_thread_fence(std::memory_order_acquire);  // a record's bits after its state
      hiddenBlocks = hn::And(visible, hn::RebindMask(df, hn::Eq(state, hn::Set(di, ViewMasks::kHidden))));
      mixed = hn::And(visible, hn::RebindMask(df, hn::Eq(state, hn::Set(di, ViewMasks::kMixed))));
      sampled = hn::AndNot(hiddenBlocks, sampled);
      if (!hn::AllFalse(df, mixed)) {
        const VI words = hn::Mul(candidate, hn::Set(di, ViewMasks::kWords));
        const VI cellVoxel = hn::Add(hn::Mul(bx, hn::Set(di, 81)), hn::Add(hn::Mul(by, hn::Set(di, 9)), bz));
        VI anyShown = zero;
        for (int c = 0; c < 8; ++c) {
          const VI voxel = hn::Add(cellVoxel, hn::Set(di, VisibleBlock::kCorner[c]));
          const VI word = hn::Add(words, hn::ShiftRight<5>(voxel));
          const VU bit = hn::BitCast(du, hn::And(voxel, hn::Set(di, 31)));
          const auto bitOf = [&](VI w) { return hn::And(hn::BitCast(di, hn::BitCast(du, gatherWords(mixed, viewBits, w)) >> bit), one); };
          shownBits[c] = bitOf(word);
          greyBits[c] = greyMask ? bitOf(hn::Add(word, hn::Set(di, ViewMasks::kWordsPerSet))) : zero;
          anyShown = hn::Or(anyShown, shownBits[c]);
        }
        // A cell with no corner shown is not sampled.
        sampled = hn::AndNot(hn::And(mixed, hn::RebindMask(df, hn::Eq(anyShown, zero))), sampled);
      }
    }

    if (!hn::AllFalse(df, sampled)) {
      // The trilinear sample, its colour and opacity (TransferTable), the focus effects, its
      // Blinn-Phong shading with a two-sided normal, and front-to-back compositing.
      const VI cellAt = hn::Add(cells.valuesAt, hn::Add(hn::Mul(bx, hn::Set(di, 81)), hn::Add(hn::Mul(by, hn::Set(di, 9)), bz)));
      const MF fromBlocks = hn::AndNot(backgroundCells, sampled);
      VF v[8];
      if (wideArena) {
        alignas(64) int32_t candidates[RayPackets::kMostVectorLanes], cellOffsets[RayPackets::kMostVectorLanes];
        alignas(64) float corners[8][RayPackets::kMostVectorLanes] = {};
        hn::Store(cells.candidate, di, candidates);
        hn::Store(hn::Sub(cellAt, cells.valuesAt), di, cellOffsets);
        const LaneBits lanes = bitsOf(fromBlocks);
        for (size_t lane = 0; lane < hn::Lanes(df); ++lane)
          if ((lanes >> lane) & 1u) {
            const std::uint16_t* cell = arena + size_t(candidates[lane]) * BlockValues::kCount + size_t(cellOffsets[lane]);
            for (int c = 0; c < 8; ++c) corners[c][lane] = code.decode(cell[VisibleBlock::kCorner[c]]);
          }
        for (int c = 0; c < 8; ++c) v[c] = hn::Load(df, corners[c]);
      } else {
        // Corners c and c + 4 are neighbours along z, so one 32-bit word holds both codes
        // (the lower address in the low half): four gathers for eight corners.
        const hn::Mask<DI> fromBlockInts = hn::RebindMask(di, fromBlocks);
        const int32_t* words = reinterpret_cast<const int32_t*>(arena);
        for (int c = 0; c < 4; ++c) {
          const VI byteOffset = hn::ShiftLeft<1>(hn::Add(cellAt, hn::Set(di, VisibleBlock::kCorner[c])));
          const VI pair = hn::IfThenElseZero(fromBlockInts, hn::GatherOffset(di, words, hn::IfThenElseZero(fromBlockInts, byteOffset)));
          v[c] = decode(hn::And(pair, hn::Set(di, 0xffff)));
          v[c + 4] = decode(hn::BitCast(di, hn::ShiftRight<16>(hn::BitCast(du, pair))));
        }
      }
      if (everyCell)
        for (int c = 0; c < 8; ++c) v[c] = hn::IfThenElse(backgroundCells, background, v[c]);
      const VF ux = hn::Sub(px, fx), uy = hn::Sub(py, fy), uz = hn::Sub(pz, fz);
      MF greySamples = hn::FirstN(df, 0);
      if (!hn::AllFalse(df, hn::And(sampled, mixed))) {
        // Hidden corners hold the background, as if cut away; the view keeps or drops a sample,
        // and the grey mask colours it, with its nearest voxel.
        if (cutAway)
          for (int c = 0; c < 8; ++c)
            v[c] = hn::IfThenElse(hn::And(mixed, hn::RebindMask(df, hn::Eq(shownBits[c], zero))), background, v[c]);
        const VI nearest = hn::Or(hn::IfThenElseZero(hn::RebindMask(di, hn::Ge(ux, half)), one),
                                  hn::Or(hn::IfThenElseZero(hn::RebindMask(di, hn::Ge(uy, half)), hn::Set(di, 2)),
                                         hn::IfThenElseZero(hn::RebindMask(di, hn::Ge(uz, half)), hn::Set(di, 4))));
        VI nearestShown = zero, nearestGrey = zero;
        for (int c = 0; c < 8; ++c) {
          const hn::Mask<DI> isNearest = hn::Eq(nearest, hn::Set(di, c));
          nearestShown = hn::IfThenElse(isNearest, shownBits[c], nearestShown);
          nearestGrey = hn::IfThenElse(isNearest, greyBits[c], nearestGrey);
        }
        sampled = hn::AndNot(hn::And(mixed, hn::RebindMask(df, hn::Eq(nearestShown, zero))), sampled);
        greySamples = hn::And(hn::And(sampled, mixed), hn::RebindMask(df, hn::Ne(nearestGrey, zero)));
      }
      const VF c00 = lerp(v[0], v[1], ux), c10 = lerp(v[2], v[3], ux);
      const VF c01 = lerp(v[4], v[5], ux), c11 = lerp(v[6], v[7], ux);
      const VF c0 = lerp(c00, c10, uy), c1 = lerp(c01, c11, uy);
      const VF value = lerp(c0, c1, uz);
      // TransferTable::index(): truncation after +0.5, clamped (lanes without a sample too).
      const VI entryIndex = hn::Min(
          hn::Max(hn::ConvertTo(di, hn::Add(hn::Mul(hn::Sub(value, tableLo), tableScale), hn::Set(df, 0.5f))), zero),
          tableLast);
      const VI entryAt = hn::ShiftLeft<2>(entryIndex);
      VF cr, cg, cb, ca;
      const VI entryBytes = hn::ShiftLeft<2>(entryAt);
      gatherPairs(sampled, tableData, entryBytes, cr, cg);
      gatherPairs(sampled, tableData, hn::Add(entryBytes, hn::Set(di, 8)), cb, ca);
      if (!hn::AllFalse(df, greySamples)) {
        cr = hn::IfThenElse(greySamples, selectionGrey, cr);
        cg = hn::IfThenElse(greySamples, selectionGrey, cg);
        cb = hn::IfThenElse(greySamples, selectionGrey, cb);
      }
      VF lx = hn::Load(df, l.light[0] + base), ly = hn::Load(df, l.light[1] + base), lz = hn::Load(df, l.light[2] + base);
      VF hx = hn::Load(df, l.halfway[0] + base), hy = hn::Load(df, l.halfway[1] + base), hz = hn::Load(df, l.halfway[2] + base);
      VF specular = specularK;
      const MF focused = hn::And(sampled, focusLanes);
      if (kRestCompiled && !hn::AllFalse(df, focused)) {
        // FocusEffects: (1 - d_s) * openness of the sphere's look, by the distance to its centre.
        const FocusEffects& focus = *packets.focus_;
        const VF fromNearest = hn::Sub(hn::ConvertTo(df, k), hn::Load(df, l.focusK0 + base));
        const VF ds2 = hn::Add(hn::Mul(hn::Mul(hn::Load(df, l.focusA + base), fromNearest), fromNearest), hn::Load(df, l.focusNearest + base));
        const MF inside = hn::And(focused, hn::Lt(ds2, onef));
        const VF nearness = hn::IfThenElseZero(inside, hn::Mul(hn::Sub(onef, hn::Sqrt(ds2)), hn::Set(df, focus.openness)));
        const MF near = hn::And(inside, hn::Gt(nearness, zerof));
        // The pulse Gamma around the target's value (cut off at 3 sigma), beyond t_min: the
        // share of the focus' look a sample takes.
        const MF beyond = hn::AndNot(hn::RebindMask(df, hn::Lt(k, hn::Load(di, l.opacityFrom + base))), near);
        const MF pulsedOrLit = focus.opacity || focus.pulseLighting ? beyond : hn::FirstN(df, 0);
        VF pulse = zerof;
        if (!hn::AllFalse(df, pulsedOrLit)) {
          const VF z = hn::Mul(hn::Sub(value, hn::Set(df, focus.mean)), hn::Set(df, 1.0f / focus.sigma));
          const MF pulsed = hn::And(pulsedOrLit, hn::Lt(hn::Abs(z), hn::Set(df, 3.0f)));
          if (!hn::AllFalse(df, pulsed)) pulse = hn::IfThenElseZero(pulsed, hn::CallExp(df, hn::Mul(hn::Mul(hn::Set(df, -0.5f), z), z)));
        }
        const MF lifted = focus.opacity ? beyond : hn::FirstN(df, 0);
        if (!hn::AllFalse(df, lifted)) {
          // Local opacity: the pulse added to the transfer function's, step-corrected.
          const VF unitAlpha = gatherFloats(lifted, focus.unitTable->data(), hn::Add(entryAt, three));
          const VF raised = hn::Min(hn::Add(unitAlpha, hn::Mul(nearness, pulse)), hn::Set(df, 0.999999f));
          const MF opaque = hn::And(lifted, hn::Gt(raised, zerof));
          // 1 - (1 - raised)^step; (1 - raised) >= 1e-6 has a logarithm. The default step, 0.5,
          // takes a square root instead (exp and log were 2% of a lens frame of the flights).
          const VF clear = hn::Sub(onef, raised);
          const VF corrected = hn::Sub(onef, focus.step == 1.0f   ? clear
                                             : focus.step == 0.5f ? hn::Sqrt(clear)
                                                                  : hn::CallExp(df, hn::Mul(hn::CallLog(df, clear), hn::Set(df, focus.step))));
          ca = hn::IfThenElse(lifted, hn::IfThenElseZero(opaque, corrected), ca);
        }
        // Only samples that show are lit (a clear one adds nothing); with the target's pulse,
        // only beyond t_min, where the target lies.
        const MF lit = hn::And(focus.pulseLighting ? beyond : near, hn::Gt(ca, zerof));
        if (focus.lighting && !hn::AllFalse(df, lit)) {
          // The lens' own light, blended in by nearness; its shine only on the target's values
          // where the lens knows them, so that the sphere's other matter is not drawn as a ball.
          const VF phi = hn::Set(df, focus.phi);
          const VF shine = focus.pulseLighting ? hn::Mul(nearness, pulse) : nearness;
          specular = hn::IfThenElse(lit, hn::Add(specularK, hn::Mul(hn::Sub(phi, specularK), shine)), specular);
          const VF far = hn::Sub(onef, nearness);
          VF nx = hn::Add(hn::Mul(hn::Set(df, focus.lensLight[0]), nearness), hn::Mul(lx, far));
          VF ny = hn::Add(hn::Mul(hn::Set(df, focus.lensLight[1]), nearness), hn::Mul(ly, far));
          VF nz = hn::Add(hn::Mul(hn::Set(df, focus.lensLight[2]), nearness), hn::Mul(lz, far));
          unitOrX(nx, ny, nz);
          VF mx = hn::Add(nx, hn::Load(df, l.view[0] + base));
          VF my = hn::Add(ny, hn::Load(df, l.view[1] + base));
          VF mz = hn::Add(nz, hn::Load(df, l.view[2] + base));
          unitOrX(mx, my, mz);
          lx = hn::IfThenElse(lit, nx, lx);
          ly = hn::IfThenElse(lit, ny, ly);
          lz = hn::IfThenElse(lit, nz, lz);
          hx = hn::IfThenElse(lit, mx, hx);
          hy = hn::IfThenElse(lit, my, hy);
          hz = hn::IfThenElse(lit, mz, hz);
        }
      }
      const MF seen = hn::And(sampled, hn::Gt(ca, zerof));
      const MF firstSeen = hn::And(seen, hn::Eq(depth, hn::Set(df, std::numeric_limits<float>::infinity())));
      if (!hn::AllFalse(df, firstSeen))
        depth = hn::IfThenElse(firstSeen, toFloats(doublesAt(l.depthOffset + base) + rayT() * doublesAt(l.worldPerIndex + base)), depth);
      if (shading.enabled && !hn::AllFalse(df, seen)) {
        const VF gx = lerp(lerp(hn::Sub(v[1], v[0]), hn::Sub(v[3], v[2]), uy), lerp(hn::Sub(v[5], v[4]), hn::Sub(v[7], v[6]), uy), uz);
        const VF gy = lerp(hn::Sub(c10, c00), hn::Sub(c11, c01), uz);
        const VF gz = hn::Sub(c1, c0);
        const VF wx = dot(m[0], m[1], m[2], gx, gy, gz), wy = dot(m[3], m[4], m[5], gx, gy, gz),
                 wz = dot(m[6], m[7], m[8], gx, gy, gz);
        const VF lengthSquared = dot(wx, wy, wz, wx, wy, wz);
        const MF shaded = hn::And(seen, hn::Gt(lengthSquared, hn::Set(df, 1e-12f)));
        const VF inverseLength = hn::Div(onef, hn::Sqrt(lengthSquared));
        const VF diffuse = hn::Mul(hn::Abs(dot(wx, wy, wz, lx, ly, lz)), inverseLength);
        // SpecularPower's table.
        const VF cosine = hn::Mul(hn::Abs(dot(wx, wy, wz, hx, hy, hz)), inverseLength);
        const VF powerAt = hn::Mul(hn::Min(hn::Max(cosine, zerof), onef), powerIntervals);
        // Clamped: lanes without a shaded sample may hold NaN.
        const VI powerIndex = hn::Min(hn::Max(hn::ConvertTo(di, powerAt), zero), powerLast);
        VF p0, p1;
        gatherPairs(shaded, powerTable, hn::ShiftLeft<2>(powerIndex), p0, p1);
        const VF power = hn::Add(p0, hn::Mul(hn::Sub(p1, p0), hn::Sub(powerAt, hn::ConvertTo(df, powerIndex))));
        const VF highlight = hn::Mul(specular, power);
        const VF lit = hn::Add(ambient, hn::Mul(diffuseK, diffuse));
        cr = hn::IfThenElse(shaded, hn::Add(hn::Mul(cr, lit), highlight), cr);
        cg = hn::IfThenElse(shaded, hn::Add(hn::Mul(cg, lit), highlight), cg);
        cb = hn::IfThenElse(shaded, hn::Add(hn::Mul(cb, lit), highlight), cb);
      }
      const VF w = hn::Mul(hn::Sub(onef, a), ca);
      MF composited = seen;
      if (kRestCompiled && packets.observer_ && !hn::AllFalse(df, seen)) {
        // The observer sees each sample before it counts, lane by lane.
        alignas(64) double tLanes[RayPackets::kMostVectorLanes];
        alignas(64) float values[RayPackets::kMostVectorLanes], alphas[RayPackets::kMostVectorLanes], weights[RayPackets::kMostVectorLanes];
        const Doubles t = rayT();
        for (int p = 0; p < kParts; ++p) hn::Store(t.part[p], dd, tLanes + p * hn::Lanes(dd));
        hn::Store(value, df, values);
        hn::Store(ca, df, alphas);
        hn::Store(w, df, weights);
        const LaneBits seenBits = bitsOf(seen);
        LaneBits passed = 0, stopped = 0;
        for (size_t lane = 0; lane < hn::Lanes(df); ++lane) {
          if (!((seenBits >> lane) & 1u)) continue;
          const double tl = tLanes[lane];
          const Vec3d at(l.origin[0][base + lane] + l.direction[0][base + lane] * tl, l.origin[1][base + lane] + l.direction[1][base + lane] * tl,
                         l.origin[2][base + lane] + l.direction[2][base + lane] * tl);
          const SampleUse use = packets.observer_->visit(packets.observer_->context, packets.rayOf(int(base + lane)), at,
                                                         l.depthOffset[base + lane] + tl * l.worldPerIndex[base + lane], values[lane],
                                                         alphas[lane], weights[lane]);
          if (use == SampleUse::Pass) passed |= LaneBits(1) << lane;
          if (use == SampleUse::Stop) stopped |= LaneBits(1) << lane;
        }
        composited = hn::AndNot(maskOf(passed | stopped), seen);
        packets.stoppedLanes_ |= stopped << base;
        stoppedNow = hn::Or(stoppedNow, maskOf(stopped));
      }
      r = hn::IfThenElse(composited, hn::Add(r, hn::Mul(w, cr)), r);
      g = hn::IfThenElse(composited, hn::Add(g, hn::Mul(w, cg)), g);
      b = hn::IfThenElse(composited, hn::Add(b, hn::Mul(w, cb)), b);
      a = hn::IfThenElse(composited, hn::Add(a, w), a);
      samples = hn::IfThenElse(hn::RebindMask(di, sampled), hn::Add(samples, one), samples);
    }

    // Lanes in an invisible cell leap out of its empty region: the empty cube of blocks ahead of
    // a block without a slot, a block hidden by the view, or the empty cube of cells ahead of the
    // cell in its block (a block found empty: the whole block).
    const MF blank = hn::AndNot(hn::Or(visible, backgroundCells), live);
    if (!hn::AllFalse(df, hn::Or(blank, hiddenBlocks))) {
      const MF noBlock = hn::AndNot(hasBlock, blank);
      const MF leaps = hn::Or(blank, hiddenBlocks);
      {
        // Boxes [lo, hi): the empty cubes ahead, which open towards the ray's octant, of blocks
        // and of cells (clipped to their block).
        const hn::Mask<DI> ofBlocks = hn::RebindMask(di, hn::Or(noBlock, hiddenBlocks));
        // The side of the empty cube of blocks ahead, coded in the entry (BlockField::kSides:
        // 1 to 4, then 6, 8, 12, 16); a block hidden by the view is its own.
        const VI sideCode = hn::And(hn::BitCast(di, hn::BitCast(du, hn::Not(cells.entry)) >> hn::BitCast(du, vector.octantBits)), seven);
        const VI doubling = hn::ShiftRight<1>(hn::Max(hn::Sub(sideCode, hn::Set(di, 4)), zero));
        const VI largeSide = hn::BitCast(di, hn::BitCast(du, hn::Add(hn::Set(di, 6), hn::ShiftLeft<1>(hn::And(sideCode, one))))
                                                 << hn::BitCast(du, doubling));
        const VI codedSide = hn::IfThenElse(hn::Lt(sideCode, hn::Set(di, 4)), hn::Add(sideCode, one), largeSide);
        const VI blocksSide = hn::IfThenElse(hn::RebindMask(di, noBlock), codedSide, one);
        const VI cellsSide = cells.emptySide;
        const auto axisExit = [&](VI i, VI c, MF up, MF axisMoves, VF origin, const float* inverse) VOXLENS_KERNEL_INLINE {
          const VI blockLo = hn::ShiftLeft<3>(c);
          const VI lo = hn::IfThenElse(ofBlocks, hn::ShiftLeft<3>(hn::Add(hn::Sub(c, blocksSide), one)),
                                       hn::Max(blockLo, hn::Add(hn::Sub(i, cellsSide), one)));
          const VI hi = hn::IfThenElse(ofBlocks, hn::ShiftLeft<3>(hn::Add(c, blocksSide)),
                                       hn::Min(hn::Add(blockLo, hn::Set(di, kBlock)), hn::Add(i, cellsSide)));
          // The plane ahead: hi where the ray climbs, lo where it falls.
          const VF plane = hn::ConvertTo(df, hn::IfThenElse(hn::RebindMask(di, up), hi, lo));
          return hn::IfThenElse(axisMoves, hn::Mul(hn::Sub(plane, origin), hn::Load(df, inverse)), infinity);
        };
        // The exit, as the ray parameter t - tStart.
        const VF exit = hn::Min(hn::Min(axisExit(ix, cx, upX, movesX, ox, l.inverseHeading[0] + base),
                                        axisExit(iy, cy, upY, movesY, oy, l.inverseHeading[1] + base)),
                                axisExit(iz, cz, upZ, movesZ, oz, l.inverseHeading[2] + base));
        // The first lattice point past the exit; past the stretch's last one is as good as any.
        const VF beyond = hn::Min(hn::Ceil(hn::Mul(hn::Mul(exit, leapSlack), inverseStepF)), hn::ConvertTo(df, hn::Add(last, one)));
        const MF ahead = hn::And(leaps, hn::Gt(exit, along));
        next = hn::IfThenElse(hn::RebindMask(di, ahead), hn::Max(next, hn::ConvertTo(di, beyond)), next);
      }
    }
    k = hn::IfThenElse(hn::RebindMask(di, live), next, k);
    const MF ending =
        hn::And(live, hn::Or(stoppedNow, hn::Or(hn::RebindMask(df, hn::Gt(k, last)), hn::Ge(a, earlyTermination))));
    ended = hn::Or(ended, ending);
    live = hn::AndNot(ending, live);
  };

  // The packet's vectors take their lattice points in turn: their chains of dependent loads
  // are independent, so the processor overlaps them. The march returns once every lane has
  // ended, so that the packet's neighbouring rays start together and stay in step: refilling
  // lanes while others still marched put lanes that leap beside lanes that sample (on the CT
  // phantom 40% of a vector's iterations did both, 16% now; AVX2 frames 59 -> 49 ms, and the
  // bag 512^3 129 -> 105 ms).
  Vector vectors[RayPackets::kVectors];
  const size_t lanes = hn::Lanes(df);
  for (size_t v = 0; v < RayPackets::kVectors; ++v) vectors[v] = loaded(v * lanes);
  for (bool anyLive = true; anyLive;) {
    anyLive = false;
    for (Vector& vector : vectors)
      if (!hn::AllFalse(df, vector.live)) {
        advance(vector);
        anyLive = true;
      }
  }
  LaneBits endedBits = 0;
  for (const Vector& vector : vectors) endedBits |= stored(vector);
  return endedBits;
}

LaneBits MarchPlainPackets(RayPackets& packets, LaneBits live) { return March<0>(packets, live); }
LaneBits MarchViewPackets(RayPackets& packets, LaneBits live) { return March<kViews>(packets, live); }
LaneBits MarchPackets(RayPackets& packets, LaneBits live) { return March<kViews | kRest>(packets, live); }

int PacketLanes() { return int(hn::Lanes(df)); }
int64_t PacketTarget() { return HWY_TARGET; }

}  // namespace HWY_NAMESPACE
}  // namespace voxlens::render_internal
HWY_AFTER_NAMESPACE();

#if HWY_ONCE
#include "SimdDispatch.h"

namespace voxlens::render_internal {

HWY_EXPORT(MarchPlainPackets);
HWY_EXPORT(MarchViewPackets);
HWY_EXPORT(MarchPackets);
HWY_EXPORT(PacketLanes);
HWY_EXPORT(PacketTarget);

LaneBits RayPackets::march(LaneBits live) {
  // The target was chosen when laneCount() made these packets.
  const bool rest = (focus_ && focusLanes_) || sphereLanes_ || observer_ || maps_.frameEveryCell || !blocks_.arenaIndexFits;
  if (rest) return HWY_DYNAMIC_DISPATCH(MarchPackets)(*this, live);
  return views_ ? HWY_DYNAMIC_DISPATCH(MarchViewPackets)(*this, live) : HWY_DYNAMIC_DISPATCH(MarchPlainPackets)(*this, live);
}

int RayPackets::vectorLanes() {
  chooseSimdTarget();
  return HWY_DYNAMIC_DISPATCH(PacketLanes)();
}

int RayPackets::laneCount() { return kVectors * vectorLanes(); }

std::int64_t kernelTarget() {
  chooseSimdTarget();
  return HWY_DYNAMIC_DISPATCH(PacketTarget)();
}

std::int64_t kernelTargets() { return HWY_TARGETS; }

}  // namespace voxlens::render_internal
#endif  // HWY_ONCE
