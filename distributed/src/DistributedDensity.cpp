#include <voxlens/distributed/Distributed.h>

#include <mpi.h>

#include <algorithm>
#include <climits>

namespace voxlens {

using openvdb::Coord;
using LeafT = openvdb::FloatTree::LeafNodeType;

namespace {

/// Leaves on their way between ranks: origins, and each leaf's 512 values (0 where off).
struct LeafParcel {
  std::vector<int> origins;  // x, y, z per leaf
  std::vector<float> values;
  void add(const LeafT& leaf) {
    for (int a = 0; a < 3; ++a) origins.push_back(leaf.origin()[a]);
    const size_t at = values.size();
    values.resize(at + LeafT::SIZE, 0.0f);
    for (auto v = leaf.cbeginValueOn(); v; ++v) values[at + v.pos()] = *v;
  }
  size_t leaves() const { return origins.size() / 3; }
  /// Adds every leaf's values into `tree`, turning those voxels on.
  void addInto(openvdb::FloatTree& tree) const {
    for (size_t l = 0; l < leaves(); ++l) {
      LeafT* leaf = tree.touchLeaf(Coord(origins[3 * l], origins[3 * l + 1], origins[3 * l + 2]));
      for (openvdb::Index i = 0; i < LeafT::SIZE; ++i)
        if (const float v = values[l * LeafT::SIZE + i]; v != 0.0f) leaf->setValueOn(i, leaf->getValue(i) + v);
    }
  }
};

/// MPI counts and offsets are ints: a parcel beyond them is refused before anything is sent.
int countOf(size_t n) {
  if (n > size_t(INT_MAX)) throw Error("a rank's share of the density is too large to send through MPI; use more ranks or a lower --resolution");
  return int(n);
}

/// The displacements of counts laid end to end.
std::vector<int> offsetsOf(const std::vector<int>& counts) {
  std::vector<int> offsets(counts.size(), 0);
  for (size_t i = 1; i < counts.size(); ++i) offsets[i] = offsets[i - 1] + counts[i - 1];
  return offsets;
}

/// Every rank's parcels for every rank, delivered: parcels[r] goes to rank r.
LeafParcel exchanged(const std::vector<LeafParcel>& parcels) {
  const int ranks = int(parcels.size());
  std::vector<int> sendLeaves(parcels.size()), receiveLeaves(parcels.size());
  for (int r = 0; r < ranks; ++r) sendLeaves[size_t(r)] = countOf(parcels[size_t(r)].leaves());
  MPI_Alltoall(sendLeaves.data(), 1, MPI_INT, receiveLeaves.data(), 1, MPI_INT, MPI_COMM_WORLD);
  LeafParcel sent, received;
  for (const LeafParcel& parcel : parcels) {
    sent.origins.insert(sent.origins.end(), parcel.origins.begin(), parcel.origins.end());
    sent.values.insert(sent.values.end(), parcel.values.begin(), parcel.values.end());
  }
  const auto scaled = [](std::vector<int> counts, int by) {
    for (int& c : counts) c = countOf(size_t(c) * size_t(by));
    return counts;
  };
  size_t total = 0;
  for (int n : receiveLeaves) total += size_t(n);
  received.origins.resize(total * 3);
  received.values.resize(total * LeafT::SIZE);
  const auto sendOrigins = scaled(sendLeaves, 3), receiveOrigins = scaled(receiveLeaves, 3);
  MPI_Alltoallv(sent.origins.data(), sendOrigins.data(), offsetsOf(sendOrigins).data(), MPI_INT, received.origins.data(),
                receiveOrigins.data(), offsetsOf(receiveOrigins).data(), MPI_INT, MPI_COMM_WORLD);
  const auto sendValues = scaled(sendLeaves, int(LeafT::SIZE)), receiveValues = scaled(receiveLeaves, int(LeafT::SIZE));
  MPI_Alltoallv(sent.values.data(), sendValues.data(), offsetsOf(sendValues).data(), MPI_FLOAT, received.values.data(),
                receiveValues.data(), offsetsOf(receiveValues).data(), MPI_FLOAT, MPI_COMM_WORLD);
  return received;
}

/// Polylines [first, last) of rank `rank`: an equal share of the points.
std::pair<size_t, size_t> shareOf(const PolylineSet& set, int rank, int ranks) {
  const auto startOf = [&](int r) {
    const std::uint64_t target = set.points.size() * std::uint64_t(r) / std::uint64_t(ranks);
    return size_t(std::lower_bound(set.starts.begin(), set.starts.end() - 1, target) - set.starts.begin());
  };
  return {startOf(rank), rank + 1 == ranks ? set.count() : startOf(rank + 1)};
}

}  // namespace

std::optional<Volume> densityOnRanks(const Ranks& ranks, const PolylineSet& given, const PolylineFilter& filter,
                                     const KdeOptions& options) {
  PolylineSet filtered;
  const PolylineSet* set = &given;
  KdeFrame frame;
  openvdb::FloatGrid::Ptr deposits;
  std::vector<Coord> reached;
  ranks.together([&] {
    if (filters(filter)) set = &(filtered = filteredForDensity(given, filter));
    frame = kdeFrame(*set, options);
    refuseDensityOverBudget(*set, frame, options);
    const auto [first, last] = shareOf(*set, ranks.rank(), ranks.size());
    deposits = depositedWeights(*set, frame, options, first, last);
    reached = reachedBricks(deposits->tree(), options);
    countOf(reached.size() * 3 * size_t(ranks.size()));
  });

  // Every brick some rank's deposits reach; each rank owns a run of them in sorted order.
  std::vector<int> mine;
  for (const Coord& brick : reached)
    for (int a = 0; a < 3; ++a) mine.push_back(brick[a]);
  std::vector<int> counts(size_t(ranks.size()));
  const int myCount = int(mine.size());
  MPI_Allgather(&myCount, 1, MPI_INT, counts.data(), 1, MPI_INT, MPI_COMM_WORLD);
  std::vector<int> everyone(size_t(offsetsOf(counts).back() + counts.back()));
  MPI_Allgatherv(mine.data(), myCount, MPI_INT, everyone.data(), counts.data(), offsetsOf(counts).data(), MPI_INT, MPI_COMM_WORLD);
  std::vector<Coord> bricks;
  for (size_t i = 0; i + 2 < everyone.size(); i += 3) bricks.emplace_back(everyone[i], everyone[i + 1], everyone[i + 2]);
  std::sort(bricks.begin(), bricks.end(), [](const Coord& a, const Coord& b) { return a < b; });
  bricks.erase(std::unique(bricks.begin(), bricks.end()), bricks.end());
  const auto owner = [&](const Coord& brick) {
    const size_t index = size_t(std::lower_bound(bricks.begin(), bricks.end(), brick, [](const Coord& a, const Coord& b) { return a < b; }) - bricks.begin());
    return int(index * size_t(ranks.size()) / bricks.size());
  };

  // Each owner gets every rank's deposits that its bricks' halos meet, and sums them.
  std::vector<LeafParcel> outgoing(size_t(ranks.size()));
  ranks.together([&] {
    for (auto leaf = deposits->tree().cbeginLeaf(); leaf; ++leaf) {
      std::vector<int> owners;
      for (const Coord& brick : bricksReachedFrom(leaf->origin(), options)) owners.push_back(owner(brick));
      std::sort(owners.begin(), owners.end());
      owners.erase(std::unique(owners.begin(), owners.end()), owners.end());
      for (int r : owners) outgoing[size_t(r)].add(*leaf);
    }
    for (const LeafParcel& parcel : outgoing) countOf(parcel.values.size());
  });
  const LeafParcel incoming = exchanged(outgoing);
  outgoing.clear();
  deposits.reset();

  // Owners convolve their bricks; rank 0 gathers the density and makes the volume.
  LeafParcel density;
  ranks.together([&] {
    openvdb::FloatTree summed(0.0f);
    incoming.addInto(summed);
    std::vector<Coord> owned;
    for (const Coord& brick : bricks)
      if (owner(brick) == ranks.rank()) owned.push_back(brick);
    const auto convolved = convolvedBricks(summed, owned, options);
    for (auto leaf = convolved->tree().cbeginLeaf(); leaf; ++leaf) density.add(*leaf);
    countOf(density.values.size());
  });
  std::vector<LeafParcel> toRankZero(size_t(ranks.size()));
  toRankZero[0] = std::move(density);
  const LeafParcel gathered = exchanged(toRankZero);
  if (ranks.rank() != 0) return std::nullopt;
  auto grid = openvdb::FloatGrid::create(0.0f);
  gathered.addInto(grid->tree());
  return densityVolume(grid, frame, *set, options);
}

}  // namespace voxlens
