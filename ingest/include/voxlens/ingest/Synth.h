/// @file Synth.h
/// @brief Deterministic synthetic scans with ground-truth labels, for demos, tests and benchmarks.
#pragma once

#include <voxlens/ingest/Density.h>
#include <voxlens/ingest/Polylines.h>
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
/// The same size always gives the same voxels. @throw Error for size outside [32, 2048] (2048:
/// about 4 GB on disk, for distributed rendering).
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

/// Tags of the synthetic polyline sets (PolylineSet::tags): the hidden structure is 1, and it is
/// label 1 of the density volume's labels grid.
enum PolylineTag : int { kContextLines = 0, kHiddenLines = 1 };

/// @brief The thesis' flow case: streamlines through a 128 x 85 x 42 basin along +x, bent around
/// a buried spherical vortex of radius 8 at the centre, made of slow, tightly turning lines
/// (1 in 32 of the lines). The default count gives about 183K points, like the thesis' set.
PolylineSet synthFlowLines(int lines = 4595);

/// @brief The thesis' flight case (metres, heights x 10 as readTrajectories makes them): trails
/// crossing an 800 km square at cruise levels, plus one eight-shaped holding pattern flown
/// three times at 15000 ft under them.
PolylineSet synthFlightTrails(int trails = 300);

/// @brief The thesis' DTI case (RAS mm): a compact bridge-like slab of fibres (one in eight)
/// crossing left-right, under a fan of terminal fibres that rise around and over it to a cortex
/// 55..65 mm from the centre.
/// 120593 fibres of 53 points give the thesis' 6.4M points.
PolylineSet synthFibreTracts(int fibres = 20000, int pointsPerFibre = 53);

/// The density volume of a tagged set with its ground truth: labels grid 1 (named hiddenName)
/// where the hidden lines give at least half of the density and at least 5% of their own peak.
Volume synthDensity(const PolylineSet& set, const KdeOptions& options, const std::string& hiddenName,
                    const Progress& progress = {});

/// A polyline case as its density volume with ground truth, size voxels along the longest side:
/// "flow" (hidden "vortex", kernel radius size / 64), "flights" ("holding pattern", size / 64) or
/// "fibres" ("bridge bundle", 15 voxels at 512 as in the thesis, scaled with size).
/// @throw Error for other kinds.
Volume synthPolylineVolume(const std::string& kind, int size, const Progress& progress = {});

/// A synthetic case by name, as `voxlens synth` makes it: the scans "baggage" and "chest" (size
/// voxels along each side), or a polyline case's density with its hidden structure (above).
/// @throw Error for other kinds, or a size outside 32..1024.
Volume synthVolume(const std::string& kind, int size, const Progress& progress = {});

}  // namespace voxlens
