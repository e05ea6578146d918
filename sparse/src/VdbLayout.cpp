// The framing OpenVDB 10 reads, in its order: io/Archive.cc (readHeader, readGridCompression,
// doReadGrid), io/GridDescriptor.cc, MetaMap::readMeta, math/Transform.cc and math/Maps.h (the
// maps' read), tree/RootNode.h (readTopology, the current format). Values are little-endian.
#include "VdbLayout.h"

#include <voxlens/sparse/Error.h>

#include <algorithm>
#include <cctype>
#include <cstdint>
#include <fstream>
#include <map>
#include <optional>
#include <string>
#include <vector>

namespace voxlens::sparse_internal {

namespace {

namespace fs = std::filesystem;

/// Grids compressed per grid (OPENVDB_FILE_VERSION_NODE_MASK_COMPRESSION); older files keep a
/// layout of their own in every part this walk reads.
constexpr std::uint32_t kOldestFormat = 222;

/// The bytes each map type's read takes (Maps.h): a Mat4d, Vec3ds, or a frustum's box, taper,
/// depth and second map.
const std::map<std::string, std::uint64_t> kMapBytes = {
    {"AffineMap", 128},         {"UnitaryMap", 128},        {"ScaleMap", 120},
    {"UniformScaleMap", 120},   {"TranslationMap", 24},     {"ScaleTranslateMap", 144},
    {"UniformScaleTranslateMap", 144}};
const std::string kFrustumMap = "NonlinearFrustumMap";

/// What TypedMetadata<T>::readValue reads: sizeof(T) (MetaTypes and the point index types).
const std::map<std::string, std::uint64_t> kMetadataBytes = {
    {"bool", 1},   {"float", 4},   {"double", 8},  {"int32", 4},   {"int64", 8},   {"vec2i", 8},   {"vec2s", 8},
    {"vec2d", 16}, {"vec3i", 12},  {"vec3s", 12},  {"vec3d", 24},  {"vec4i", 16},  {"vec4s", 16},  {"vec4d", 32},
    {"mat4s", 64}, {"mat4d", 128}, {"ptidx32", 4}, {"ptidx64", 8}, {"ptdataidx32", 4}, {"ptdataidx64", 8}};
const std::string kDelayedLoad = "__delayedload";

/// Every leaf node's topology holds its 64-byte value mask at least: the leaf count a grid's
/// bytes can hold.
constexpr std::uint64_t kLeafTopologyBytes = 64;

/// The value types of the trees the walk follows ("Tree_NAME_5_4_3"): sizeof(ValueType), its
/// size when saved as half float (0: not a real type), and how its leaf nodes store values.
enum class Leaves { Values, Bools, Mask };
struct ValueLayout {
  std::uint64_t bytes, halfBytes;
  Leaves leaves = Leaves::Values;
};
const std::map<std::string, ValueLayout> kValueLayouts = {
    {"float", {4, 2}},  {"double", {8, 2}},  {"int32", {4, 0}},           {"int64", {8, 0}},
    {"vec3i", {12, 0}}, {"vec3s", {12, 6}},  {"vec3d", {24, 6}},          {"bool", {1, 0, Leaves::Bools}},
    {"mask", {1, 0, Leaves::Mask}}};

/// io::Compression.h: the per-grid flags, and the metadata byte before each node's values.
constexpr std::uint32_t kZip = 0x1, kActiveMask = 0x2, kBlosc = 0x4;
enum NodeValues : unsigned char {
  kNoMaskOrInactive = 0, kNoMaskMinusBackground, kNoMaskOneInactive, kMaskNoInactive, kMaskOneInactive,
  kMaskTwoInactive, kNoMaskAllValues
};

/// Whether 36 characters are a UUID as boost writes it: hex digits in groups of 8-4-4-4-12.
bool isUuid(const std::string& text) {
  if (text.size() != 36) return false;
  for (std::size_t i = 0; i < text.size(); ++i) {
    const bool dash = i == 8 || i == 13 || i == 18 || i == 23;
    if (dash ? text[i] != '-' : !std::isxdigit(static_cast<unsigned char>(text[i]))) return false;
  }
  return true;
}

/// A type name as a one-line message shows it: 40 characters at most, other bytes as '?'.
std::string printable(const std::string& name) {
  std::string text = name.substr(0, 40);
  for (char& c : text)
    if (c < 0x20 || c > 0x7e) c = '?';
  return text;
}

class VdbWalk {
 public:
  explicit VdbWalk(const fs::path& path) : path_(path), in_(path, std::ios::binary) {
    std::error_code ec;
    size_ = fs::file_size(path, ec);
    if (!in_ || ec) throw errorAbout(path.string(), "cannot be opened");
  }

  void run() {
    if (bytes(8) != std::string(" BDV\0\0\0\0", 8)) return;  // not a .vdb: OpenVDB says so
    const std::uint32_t version = u32();
    if (version < kOldestFormat)
      refuse("its file format version " + std::to_string(version) + " is older than " + std::to_string(kOldestFormat) +
             ", the oldest voxlens reads");
    at_ += 8;  // the library's major and minor version
    const bool gridOffsets = bytes(1) != std::string(1, '\0');
    if (!isUuid(bytes(36))) refuse("its header's UUID at byte " + std::to_string(at_ - 36) + " is damaged");
    metadata("the file's metadata", size_ / kLeafTopologyBytes);
    const std::uint64_t countAt = at_;
    const auto grids = std::int32_t(u32());
    // A descriptor holds three strings and three offsets: 36 bytes at least.
    if (grids < 0 || std::uint64_t(grids) * 36 > left())
      refuse("its grid count " + std::to_string(grids) + " at byte " + std::to_string(countAt) + " does not fit in the " +
             std::to_string(left()) + " bytes left");
    for (std::int32_t i = 0; i < grids; ++i) {
      const std::string grid = "grid " + std::to_string(i + 1) + "'s ";
      const std::string name = sized(grid + "name");
      const std::string type = sized(grid + "type");
      const bool instance = !sized(grid + "parent name").empty();  // it shares its parent's tree
      const std::uint64_t offsetsAt = at_;
      const std::int64_t gridPos = i64(), blockPos = i64(), endPos = i64();
      if (gridOffsets && (gridPos != std::int64_t(at_) || blockPos < gridPos || endPos < blockPos ||
                          std::uint64_t(endPos) > size_))
        refuse(grid + "offsets at byte " + std::to_string(offsetsAt) + " (" + std::to_string(gridPos) + ", " +
               std::to_string(blockPos) + ", " + std::to_string(endPos) + ") do not follow it in order within the file");
      const std::uint64_t end = gridOffsets ? std::uint64_t(endPos) : size_;
      if (walkGrid(grid, type, instance, end)) {
        if (gridOffsets && at_ != end)
          refuse(grid + "data ends at byte " + std::to_string(at_) + ", not at byte " + std::to_string(end) +
                 " where its descriptor says");
      } else if (gridOffsets) {
        unwalked_.push_back(name);
        at_ = end;
      } else {
        refuse(grid + "tree (" + printable(type) + ") is written without grid offsets, so nothing after it can be found");
      }
    }
  }

  /// The grids (by name) whose trees the walk did not follow: read their metadata only.
  const std::vector<std::string>& unwalked() const { return unwalked_; }

 private:
  /// A grid's compression, metadata, transform and tree, up to `end`. Returns false, having
  /// walked its transform, for a tree of a type the walk does not follow (point data).
  bool walkGrid(const std::string& grid, const std::string& type, bool instance, std::uint64_t end) {
    compression_ = u32();
    metadata(grid + "metadata", room(end) / kLeafTopologyBytes);
    transform(grid + "transform");
    if (instance) return true;
    const std::string half = "_HalfFloat", prefix = "Tree_", config = "_5_4_3";
    const bool asHalf = type.size() > half.size() && type.compare(type.size() - half.size(), half.size(), half) == 0;
    const std::string tree = asHalf ? type.substr(0, type.size() - half.size()) : type;
    const bool standard = tree.size() > prefix.size() + config.size() && tree.rfind(prefix, 0) == 0 &&
                          tree.compare(tree.size() - config.size(), config.size(), config) == 0;
    const auto layout =
        kValueLayouts.find(standard ? tree.substr(prefix.size(), tree.size() - prefix.size() - config.size()) : "");
    if (layout == kValueLayouts.end()) return false;
    const ValueLayout& value = layout->second;
    const std::uint64_t bytes = asHalf && value.halfBytes ? value.halfBytes : value.bytes;
    at_ += 4;  // the tree's buffer count
    // RootNode::readTopology: background, tile and child counts, then tiles (origin, value,
    // active flag) and children (origin, node). It loops over the counts whatever the stream
    // holds: they must fit in the grid.
    at_ += value.bytes;
    const std::uint64_t countsAt = at_;
    const std::uint64_t tiles = u32(), children = u32();
    const std::uint64_t need = tiles * (12 + value.bytes + 1) + children * (12 + 2 * 4096);
    if (need > room(end))
      refuse(grid + "root at byte " + std::to_string(countsAt) + " declares " + std::to_string(tiles) + " tiles and " +
             std::to_string(children) + " children, " + std::to_string(need) + " bytes at least; the grid has " +
             std::to_string(room(end)) + " left");
    for (std::uint64_t t = 0; t < tiles; ++t) {
      at_ += 12 + value.bytes;
      flag(grid + "root tile's active flag");
    }
    std::vector<std::string> leafMasks;
    for (std::uint64_t c = 0; c < children; ++c) {
      at_ += 12;
      internal(grid, 5, value, bytes, leafMasks, end);
    }
    // Tree::readBuffers: each leaf in the same order. A value leaf's buffer repeats its value
    // mask, which OpenVDB skips in a file (it keeps the topology's) and mask compression counts.
    for (const std::string& topologyMask : leafMasks) {
      if (value.leaves == Leaves::Mask) {
        at_ += 64 + 12;  // its bits and origin
      } else if (value.leaves == Leaves::Bools) {
        at_ += 64 + 12 + 64;  // value mask, origin, bits
      } else {
        const std::uint64_t maskAt = at_;
        if (mask(64) != topologyMask)
          refuse(grid + "leaf at byte " + std::to_string(maskAt) + " has a value mask other than its topology's");
        values(grid + "leaf", 512, topologyMask, value.bytes, bytes, end);
      }
    }
    return true;
  }

  /// InternalNode::readTopology: child and value masks, every value, then each child in order.
  void internal(const std::string& grid, int log2, const ValueLayout& value, std::uint64_t bytes,
                std::vector<std::string>& leafMasks, std::uint64_t end) {
    const std::uint64_t count = 1ull << (3 * log2);
    const std::string childMask = mask(count / 8);
    const std::string valueMask = mask(count / 8);
    values(grid + "node", count, valueMask, value.bytes, bytes, end);
    for (std::uint64_t i = 0; i < count; ++i) {
      if (!(static_cast<unsigned char>(childMask[i / 8]) >> (i % 8) & 1)) continue;
      if (log2 == 5) {
        internal(grid, 4, value, bytes, leafMasks, end);
      } else {
        leafMasks.push_back(mask(64));  // a leaf's topology: its value mask (or a mask leaf's bits)
      }
    }
    if (at_ > end) refuse(grid + "nodes run past its end at byte " + std::to_string(end));
  }

  /// io::readCompressedValues: a metadata byte, inactive values, a selection mask, then the
  /// values (only the active ones under mask compression) as a chunk. A raw chunk (a negative
  /// size) is read whole before OpenVDB compares its size with the node's: one longer than the
  /// node overflowed the node's buffer (a fuzz finding).
  void values(const std::string& what, std::uint64_t count, const std::string& valueMask, std::uint64_t valueBytes,
              std::uint64_t storedBytes, std::uint64_t end) {
    const std::uint64_t metaAt = at_;
    const auto metadata = static_cast<unsigned char>(bytes(1)[0]);
    if (metadata > kNoMaskAllValues)
      refuse(what + " values' metadata at byte " + std::to_string(metaAt) + " is " + std::to_string(metadata) +
             ", not one OpenVDB writes");
    if (metadata == kNoMaskOneInactive || metadata == kMaskOneInactive || metadata == kMaskTwoInactive) at_ += valueBytes;
    if (metadata == kMaskTwoInactive) at_ += valueBytes;
    if (metadata == kMaskNoInactive || metadata == kMaskOneInactive || metadata == kMaskTwoInactive) at_ += count / 8;
    std::uint64_t stored = count;
    if ((compression_ & kActiveMask) && metadata != kNoMaskAllValues) {
      stored = 0;
      for (const char byte : valueMask) stored += std::uint64_t(__builtin_popcount(static_cast<unsigned char>(byte)));
    }
    if (storedBytes < valueBytes && stored == 0) return;  // HalfReader reads nothing for no values
    const std::uint64_t expected = stored * storedBytes;
    if (!(compression_ & (kZip | kBlosc))) {
      at_ += expected;
      return;
    }
    const std::uint64_t chunkAt = at_;
    const std::int64_t chunk = i64();
    // Negated as unsigned: -2^63 (a fuzz finding) has no positive int64.
    const std::uint64_t length = chunk < 0 ? std::uint64_t(0) - std::uint64_t(chunk) : std::uint64_t(chunk);
    if (chunk <= 0 && length != expected)
      refuse(what + " values at byte " + std::to_string(chunkAt) + " are " + std::to_string(length) +
             " raw bytes where the node holds " + std::to_string(expected));
    if (length > room(end))
      refuse(what + " values at byte " + std::to_string(chunkAt) + " declare " + std::to_string(length) +
             " bytes; the grid has " + std::to_string(room(end)) + " left");
    // Blosc reads as many compressed bytes as its header says, whatever the chunk holds.
    if (chunk > 0 && (compression_ & kBlosc) && (length < 16 || number(at_ + 12, 4) > length))
      refuse(what + " values at byte " + std::to_string(chunkAt) + " are a damaged Blosc chunk");
    at_ += length;
  }

  /// A node mask's bytes (fewer at the file's end: the rest are off, as OpenVDB leaves them).
  std::string mask(std::uint64_t size) {
    std::string bits = bytes(size);
    bits.resize(std::size_t(size), '\0');
    return bits;
  }

  void flag(const std::string& what) {
    const std::uint64_t flagAt = at_;
    if (static_cast<unsigned char>(bytes(1)[0]) > 1)
      refuse(what + " at byte " + std::to_string(flagAt) + " is a bool neither 0 nor 1");
  }

  std::uint64_t room(std::uint64_t end) const { return end > at_ ? end - at_ : 0; }

  /// MetaMap::readMeta: a count, then for each a name, a type name, a 4-byte size and the value,
  /// read as Metadata::readValue reads it. `leaves`: the most leaf nodes the grid's bytes hold.
  void metadata(const std::string& what, std::uint64_t leaves) {
    const std::uint64_t countAt = at_;
    const std::uint64_t count = u32();
    if (count * 12 > left())  // two string lengths and a value size each
      refuse(what + " count " + std::to_string(count) + " at byte " + std::to_string(countAt) + " does not fit in the " +
             std::to_string(left()) + " bytes left");
    for (std::uint64_t i = 0; i < count; ++i) {
      sized(what + " name");
      const std::string type = sized(what + " type");
      const std::uint64_t valueAt = at_;
      const std::uint32_t size = u32();
      const auto fixed = kMetadataBytes.find(type);
      if (fixed != kMetadataBytes.end()) {  // TypedMetadata reads sizeof(T), whatever the size says
        const std::string value = bytes(fixed->second);
        if (type == "bool" && static_cast<unsigned char>(value[0]) > 1)
          refuse(what + " value at byte " + std::to_string(valueAt + 4) + " is a bool neither 0 nor 1");
      } else if (type == kDelayedLoad) {
        if (size == 0) continue;
        const std::uint64_t start = at_;
        delayedLoad(what, leaves);
        // OpenVDB then skips what it did not read of the declared size (forward compatibility):
        // unfollowed, the walk had read on from elsewhere than OpenVDB (a fuzz finding).
        if (at_ - start < size) {
          if (start + size > size_)
            refuse(what + " value at byte " + std::to_string(valueAt) + " declares " + std::to_string(size) + " bytes; " +
                   std::to_string(size_ - start) + " are left");
          at_ = start + size;
        }
      } else {  // a string, or bytes OpenVDB keeps as they are
        at_ = valueAt;
        sized(what + " value");
      }
    }
  }

  /// DelayedLoadMetadata::readValue: a mask and a compressed size per leaf node, each either
  /// compressed (a byte count, then the bytes) or not (a count of values). OpenVDB sizes both
  /// by the leaf count before it reads them.
  void delayedLoad(const std::string& what, std::uint64_t leaves) {
    const std::uint64_t countAt = at_;
    const std::uint64_t count = u32();
    if (count > leaves)
      refuse(what + " at byte " + std::to_string(countAt) + " declares " + std::to_string(count) +
             " leaf nodes; the grid's bytes hold " + std::to_string(leaves) + " at most");
    for (const std::uint64_t valueBytes : {std::uint64_t(1), std::uint64_t(8)}) {  // masks, then sizes
      const std::uint64_t bytesAt = at_;
      const std::uint32_t compressed = u32();
      if (valueBytes == 8 && compressed == 0xffffffffu) return;  // no sizes stored
      const std::uint64_t length = compressed > 0 ? compressed : count * valueBytes;
      if (length > left())
        refuse(what + " at byte " + std::to_string(bytesAt) + " declares " + std::to_string(length) + " bytes; " +
               std::to_string(left()) + " are left");
      at_ += length;
    }
  }

  /// Transform::read: the map's type name and its data.
  void transform(const std::string& what) {
    const std::string type = sized(what + "'s type");
    if (type == kFrustumMap) {
      at_ += 48 + 16;  // box, taper and depth
      const std::string second = sized(what + "'s second map");
      skipMap(what, second);
      return;
    }
    skipMap(what, type);
  }

  void skipMap(const std::string& what, const std::string& type) {
    const auto size = kMapBytes.find(type);
    if (size == kMapBytes.end()) refuse(what + " has a map type OpenVDB does not know ('" + printable(type) + "')");
    at_ += size->second;
  }

  /// A 4-byte length, then that many bytes: OpenVDB allocates the length before it reads.
  std::string sized(const std::string& what) {
    const std::uint64_t lengthAt = at_;
    const std::uint64_t length = u32();
    if (length > left())
      refuse(what + " at byte " + std::to_string(lengthAt) + " declares " + std::to_string(length) + " bytes; " +
             std::to_string(left()) + " are left");
    return bytes(length);
  }

  [[noreturn]] void refuse(const std::string& why) const {
    throw errorAbout(path_.string(), "not a readable OpenVDB file (" + why + ")");
  }

  std::uint64_t left() const { return size_ > at_ ? size_ - at_ : 0; }
  /// The next `count` bytes (fewer at the file's end), and the walk moves past them. Read
  /// through a window of the file, so that walking a tree of small nodes costs few reads.
  std::string bytes(std::uint64_t count) {
    const std::uint64_t n = std::min(count, left());
    if (n == 0) {
      at_ += count;
      return {};
    }
    if (at_ < windowAt_ || at_ + n > windowAt_ + window_.size()) {
      window_.resize(std::size_t(std::min(std::max(n, kWindowBytes), size_ - at_)));
      in_.clear();
      in_.seekg(std::streamoff(at_));
      in_.read(window_.data(), std::streamsize(window_.size()));
      windowAt_ = at_;
    }
    std::string out = window_.substr(std::size_t(at_ - windowAt_), std::size_t(n));
    at_ += count;
    return out;
  }
  /// The little-endian number of `size` bytes at `at`, the walk staying where it is.
  std::uint64_t number(std::uint64_t at, int size) {
    const std::uint64_t here = at_;
    at_ = at;
    const std::uint64_t value = number(size);
    at_ = here;
    return value;
  }
  std::uint64_t number(int size) {
    const std::string b = bytes(std::uint64_t(size));
    std::uint64_t value = 0;
    for (std::size_t i = 0; i < b.size(); ++i) value |= std::uint64_t(static_cast<unsigned char>(b[i])) << (8 * i);
    return value;
  }
  std::uint32_t u32() { return std::uint32_t(number(4)); }
  std::int64_t i64() { return std::int64_t(number(8)); }

  fs::path path_;
  std::ifstream in_;
  std::uint64_t size_ = 0, at_ = 0;
  static constexpr std::uint64_t kWindowBytes = 1 << 20;
  std::string window_;  // the file's bytes from windowAt_
  std::uint64_t windowAt_ = 0;
  std::uint32_t compression_ = 0;  // the grid being walked
  std::vector<std::string> unwalked_;
};

}  // namespace

std::vector<std::string> checkVdbLayout(const fs::path& path) {
  VdbWalk walk(path);
  walk.run();
  return walk.unwalked();
}

}  // namespace voxlens::sparse_internal
