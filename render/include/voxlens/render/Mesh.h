/// @file Mesh.h
/// @brief Isosurfaces of sparse grids by marching cubes, their facts, and mesh files.
///
/// Marching cubes visits only the cells around active voxels (the active topology dilated by
/// one voxel), leaf by leaf in parallel with TBB, with the 256-case triangle table of VTK
/// (vtkMarchingCubesTriangleCases, which resolves each ambiguous face the same way from both of
/// its cells, so closed objects give closed meshes). Each edge crossing is one vertex shared by
/// the triangles around it; normals come from the grid's gradient; positions are world (mm).
#pragma once

#include <voxlens/sparse/Progress.h>
#include <voxlens/sparse/Volume.h>

#include <openvdb/openvdb.h>

#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <utility>
#include <vector>

namespace voxlens {

/// Memory for a mesh's arrays. Arrays of several megabytes are aligned to 2 MB and offered huge
/// pages (madvise): a mesh's first writes would otherwise fault in thousands of 4 KB pages, at a
/// few microseconds each.
void* allocateMeshMemory(std::size_t bytes);
void releaseMeshMemory(void* memory, std::size_t bytes);

/// The allocator of a mesh's arrays: elements made without a value are left uninitialised, as
/// `new T` leaves them. The mesher sizes each array once and then writes every element in
/// parallel; std::vector's resize would first zero them all, serially.
template <typename T>
struct MeshAllocator {
  using value_type = T;
  MeshAllocator() = default;
  template <typename U>
  MeshAllocator(const MeshAllocator<U>&) {}
  T* allocate(std::size_t n) { return static_cast<T*>(allocateMeshMemory(n * sizeof(T))); }
  void deallocate(T* p, std::size_t n) { releaseMeshMemory(p, n * sizeof(T)); }
  template <typename U, typename... Args>
  void construct(U* p, Args&&... args) {
    if constexpr (sizeof...(Args) == 0) ::new (static_cast<void*>(p)) U;
    else ::new (static_cast<void*>(p)) U(std::forward<Args>(args)...);
  }
  template <typename U>
  bool operator==(const MeshAllocator<U>&) const { return true; }
  template <typename U>
  bool operator!=(const MeshAllocator<U>&) const { return false; }
};
template <typename T>
using MeshArray = std::vector<T, MeshAllocator<T>>;

struct Mesh {
  MeshArray<openvdb::Vec3f> points;     ///< world coordinates (mm)
  MeshArray<openvdb::Vec3f> normals;    ///< unit, pointing out of the object (towards lower values)
  MeshArray<openvdb::Vec3I> triangles;  ///< counter-clockwise seen from outside
};

struct IsosurfaceOptions {
  const openvdb::MaskGrid* mask = nullptr;  ///< one object: values outside the mask count as background
  std::optional<openvdb::CoordBBox> region; ///< only cells whose lower corner lies in this index box
  /// The scan's voxels (VolumeInfo::dims): only cells with all eight corners inside, so that the
  /// surface ends open where an object meets the scan's faces, as VTK's and OpenVDB's meshers
  /// make it. Unset, the values beyond the scan are the background and close it there (mesh --close).
  std::optional<openvdb::CoordBBox> domain;
  /// A surface with more vertices is refused as it is counted, before its triangles are made
  /// (0: meshVertexBudget(); never more than 32-bit indices reach).
  std::uint64_t maxVertices = 0;
  Progress progress;  ///< hears the fraction of blocks done; what it throws ends the extraction
};

/// A scan's voxels as an IsosurfaceOptions::domain: none when the volume states no dims (a
/// density, a grid made in memory), whose surfaces close at the background.
std::optional<openvdb::CoordBBox> scanDomain(const VolumeInfo& info);

/// The vertices a mesh may have on this machine: its 32-bit indices, and a quarter of the
/// memory at about 100 bytes a vertex while the mesh is assembled.
std::uint64_t meshVertexBudget();

/// @brief The surface where the grid crosses `iso`, the object being the values at or above it.
/// @throw Error if iso is not above the grid's background (the surface would wrap all space), or
/// when the surface has more vertices than options.maxVertices (naming --iso and --mask).
Mesh extractIsosurface(const openvdb::FloatGrid& grid, float iso, const IsosurfaceOptions& options = {});

/// Why an isosurface came out empty, with the range the volume's values span.
std::string emptySurfaceMessage(const VolumeInfo& info, float iso);

struct MeshFacts {
  std::size_t points = 0, triangles = 0;
  double area = 0.0;          ///< mm^2
  double volume = 0.0;        ///< mm^3 enclosed (divergence theorem; meaningful when closed)
  bool closed = false;        ///< every edge is shared by exactly two triangles
  std::size_t openEdges = 0;  ///< edges with one triangle
  openvdb::BBoxd bounds;
};
MeshFacts meshFacts(const Mesh& mesh);

/// Writes the mesh by the file's extension: .ply (binary little-endian, with normals), .obj
/// (with normals), .stl (binary) or .vtp (VTK XML PolyData), to a temporary file then renamed.
/// @throw Error naming the file for other extensions or when it cannot be written.
void writeMesh(const Mesh& mesh, const std::filesystem::path& path);

}  // namespace voxlens
