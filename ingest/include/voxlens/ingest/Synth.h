/// @file Synth.h
/// @brief Deterministic synthetic scans with ground-truth labels, for demos, tests and benchmarks.
#pragma once

#include <voxlens/sparse/Volume.h>

namespace voxlens {

/// Label ids of the synthetic bag (documented with densities in data/baggage.md).
enum BaggageLabel : int {
  kBagAir = 0, kBagShell = 1, kBagFrame = 2, kBagWheels = 3, kBagHandleRods = 4, kBagClothes = 5,
  kBagMugA = 6, kBagMugB = 7, kBagMugC = 8, kBagShuriken = 9, kBagBottle = 10, kBagLiquid = 11,
  kBagEngine = 12, kBagScissors = 13
};

/// @brief A CT-like suitcase (values in HU) of size^3 voxels over a 640 mm cube: shell with
/// frame, wheels and handle rods; folded clothes; three ceramic mugs with a shuriken of the same
/// density wedged between them, touching two; a metal bottle holding liquid; an engine-like block;
/// small scissors as a lure. The "labels" grid holds one id per object (BaggageLabel).
/// The same size always gives the same voxels. @throw Error for size outside [32, 1024].
Volume synthBaggage(int size);

/// Label ids of the synthetic chest (documented in data/chest.md).
enum ChestLabel : int {
  kChestAir = 0, kChestFat = 1, kChestMuscle = 2, kChestLungs = 3, kChestHeart = 4, kChestSpine = 5, kChestRibs = 6,
  kChestTumour = 7
};

/// @brief A chest-like CT phantom (HU) of size^3 voxels over a 400 mm cube, the body along y and
/// its front towards +z: skin and fat, a muscle wall with rib hoops 20 mm tall and 5 mm apart,
/// lungs filling the thorax, heart, spine, and a 44 mm tumour of muscle density in the right
/// lung just behind a rib: the thesis' hard-to-see tumour (section 4.6.3).
/// @throw Error for size outside [32, 1024].
Volume synthChest(int size);

}  // namespace voxlens
