// Marching cubes on sparse grids: analytic sphere and torus, VTK's marching cubes and flying
// edges on the same dense volume, export round trips through VTK's readers, bad input.
#include "TestUtil.h"

#include <voxlens/ingest/Ingest.h>
#include <voxlens/ingest/Synth.h>
#include <voxlens/ingest/VtkImage.h>
#include <voxlens/render/Mesh.h>

#include <vtkFlyingEdges3D.h>
#include <vtkImageData.h>
#include <vtkMarchingCubes.h>
#include <vtkMassProperties.h>
#include <vtkNew.h>
#include <vtkOBJReader.h>
#include <vtkPLYReader.h>
#include <vtkPointData.h>
#include <vtkPolyData.h>
#include <vtkSTLReader.h>
#include <vtkTriangleFilter.h>
#include <vtkXMLPolyDataReader.h>

#include <cmath>
#include <limits>
#include <thread>

namespace voxlens {
namespace {

using openvdb::Coord;
using openvdb::Vec3d;

/// A volume whose value at each voxel is field(world position); voxels below -3 are left out.
template <typename Field>
Volume fieldVolume(const Coord& dims, const Vec3d& spacing, Field&& field,
                   const openvdb::Mat3d& orientation = openvdb::Mat3d::identity()) {
  DenseSource source{dims, [&](int z0, int z1, float* out) {
                       size_t n = 0;
                       for (int z = z0; z < z1; ++z)
                         for (int y = 0; y < dims.y(); ++y)
                           for (int x = 0; x < dims.x(); ++x)
                             out[n++] = float(field(Vec3d(x * spacing.x(), y * spacing.y(), z * spacing.z())));
                     }};
  VolumeInfo info;
  info.spacing = spacing;
  info.orientation = orientation;
  const float threshold = -3.0f;
  return makeVolume(source, info, &threshold);
}

double smallestTriangleArea(const Mesh& mesh) {
  double smallest = 1e30;
  for (const auto& t : mesh.triangles) {
    const Vec3d a(mesh.points[t[0]]), b(mesh.points[t[1]]), c(mesh.points[t[2]]);
    smallest = std::min(smallest, 0.5 * (b - a).cross(c - a).length());
  }
  return smallest;
}

TEST(Mesh, SphereIsClosedAndHasTheAnalyticAreaAndVolume) {
  const Vec3d center(25.1, 24.7, 25.3);
  const double radius = 20.3;
  const Vec3d spacing(0.5, 0.5, 0.6);  // non-uniform: areas and volumes must be in mm all the same
  const Volume sphere = fieldVolume(Coord(100, 100, 86), spacing, [&](const Vec3d& p) { return radius - (p - center).length(); });
  const Mesh mesh = extractIsosurface(*sphere.grid, 0.0f);
  const MeshFacts facts = meshFacts(mesh);
  EXPECT_TRUE(facts.closed) << facts.openEdges << " open edges";
  double worst = 0.0;
  for (const auto& p : mesh.points) worst = std::max(worst, std::abs((Vec3d(p) - center).length() - radius));
  EXPECT_LT(worst, 0.01) << "mm off the sphere";
  EXPECT_NEAR(facts.area, 4.0 * M_PI * radius * radius, 0.01 * 4.0 * M_PI * radius * radius);
  EXPECT_NEAR(facts.volume, 4.0 / 3.0 * M_PI * std::pow(radius, 3), 0.01 * 4.0 / 3.0 * M_PI * std::pow(radius, 3));
  EXPECT_GT(smallestTriangleArea(mesh), 1e-9);
  // Normals point outwards.
  for (size_t i = 0; i < mesh.points.size(); i += 97)
    EXPECT_GT(Vec3d(mesh.normals[i]).dot((Vec3d(mesh.points[i]) - center).unitSafe()), 0.99);
  EXPECT_TRUE(facts.bounds.min().eq(center - Vec3d(radius), 0.05));
}

TEST(Mesh, TrianglesWindOutwardUnderAMirroringOrientation) {
  // Scans often store rows downwards: j = (0, -1, 0), a map of negative determinant.
  const Vec3d center(12.2, 11.8, 12.5);
  const double radius = 9.1;
  openvdb::Mat3d mirrored = openvdb::Mat3d::identity();
  mirrored[1][1] = -1.0;
  for (const openvdb::Mat3d& orientation : {openvdb::Mat3d::identity(), mirrored}) {
    const Volume sphere = fieldVolume(Coord(26, 26, 26), Vec3d(1.0), [&](const Vec3d& p) { return radius - (p - center).length(); },
                                      orientation);
    const Mesh mesh = extractIsosurface(*sphere.grid, 0.0f);
    const MeshFacts facts = meshFacts(mesh);
    EXPECT_TRUE(facts.closed);
    const double analytic = 4.0 / 3.0 * M_PI * std::pow(radius, 3);
    EXPECT_NEAR(facts.volume, analytic, 0.02 * analytic) << "det " << orientation.det();
    const Vec3d worldCenter = sphere.grid->transform().indexToWorld(center);
    for (const auto& t : mesh.triangles) {
      const Vec3d a(mesh.points[t[0]]), b(mesh.points[t[1]]), c(mesh.points[t[2]]);
      const Vec3d outward = (a + b + c) / 3.0 - worldCenter;
      ASSERT_GT((b - a).cross(c - a).dot(outward), 0.0) << "a triangle winds inward, det " << orientation.det();
      ASSERT_GT(Vec3d(mesh.normals[t[0]]).dot(outward), 0.0) << "a normal points inward, det " << orientation.det();
    }
  }
}

TEST(Mesh, TorusIsClosedAndHasTheAnalyticAreaAndVolume) {
  const Vec3d center(30.2, 29.9, 15.1);
  const double ring = 20.0, tube = 7.7;
  const Volume torus = fieldVolume(Coord(121, 121, 61), Vec3d(0.5), [&](const Vec3d& p) {
    const Vec3d d = p - center;
    return tube - std::hypot(std::hypot(d.x(), d.y()) - ring, d.z());
  });
  const Mesh mesh = extractIsosurface(*torus.grid, 0.0f);
  const MeshFacts facts = meshFacts(mesh);
  EXPECT_TRUE(facts.closed) << facts.openEdges << " open edges";
  const double area = 4.0 * M_PI * M_PI * ring * tube, volume = 2.0 * M_PI * M_PI * ring * tube * tube;
  EXPECT_NEAR(facts.area, area, 0.01 * area);
  EXPECT_NEAR(facts.volume, volume, 0.01 * volume);
  EXPECT_GT(smallestTriangleArea(mesh), 1e-9);
}

double vtkArea(vtkPolyData* poly) {
  vtkNew<vtkTriangleFilter> triangles;
  triangles->SetInputData(poly);
  vtkNew<vtkMassProperties> mass;
  mass->SetInputConnection(triangles->GetOutputPort());
  mass->Update();
  return mass->GetSurfaceArea();
}

TEST(Mesh, MatchesVtkOnTheSameDenseVolume) {
  // The bag's metal and ceramic (1000 HU) at 128^3: many objects, thin walls, sharp corners.
  const Volume bag = synthBaggage(128);
  const Mesh mesh = extractIsosurface(*bag.grid, 1000.0f);
  const MeshFacts facts = meshFacts(mesh);
  const vtkSmartPointer<vtkImageData> image = toVtkImage(bag);
  vtkNew<vtkMarchingCubes> marching;
  marching->SetInputData(image);
  marching->SetValue(0, 1000.0);
  marching->ComputeNormalsOff();
  marching->Update();
  vtkNew<vtkFlyingEdges3D> flying;
  flying->SetInputData(image);
  flying->SetValue(0, 1000.0);
  flying->Update();
  for (vtkPolyData* peer : {marching->GetOutput(), flying->GetOutput()}) {
    const double area = vtkArea(peer);
    std::printf("voxlens %zu triangles, %.1f mm^2; VTK %lld triangles, %.1f mm^2\n", facts.triangles, facts.area,
                static_cast<long long>(peer->GetNumberOfPolys()), area);
    EXPECT_NEAR(facts.area, area, 0.005 * area);
    EXPECT_NEAR(double(facts.triangles), double(peer->GetNumberOfPolys()), 0.01 * double(peer->GetNumberOfPolys()));
  }
}

/// The flying-edges area of a volume's dense image at iso.
double flyingEdgesArea(const Volume& volume, float iso) {
  const vtkSmartPointer<vtkImageData> image = toVtkImage(volume);
  vtkNew<vtkFlyingEdges3D> flying;
  flying->SetInputData(image);
  flying->SetValue(0, iso);
  flying->Update();
  return vtkArea(flying->GetOutput());
}

TEST(Mesh, AnObjectCutByTheScansFacesEndsOpenThereLikeVtkUnlessClosed) {
  // A cylinder of radius 12.3 about z through the whole 40 x 40 x 20 scan: cut by its top and
  // bottom faces, as a scan cuts a body.
  const Coord dims(40, 40, 20);
  const Volume cylinder = fieldVolume(dims, Vec3d(1.0), [](const Vec3d& p) { return 12.3 - std::hypot(p.x() - 19.5, p.y() - 19.5); });
  IsosurfaceOptions domain;
  domain.domain = openvdb::CoordBBox(Coord(0), dims.offsetBy(-1));
  const MeshFacts open = meshFacts(extractIsosurface(*cylinder.grid, 0.0f, domain));
  EXPECT_FALSE(open.closed);
  EXPECT_NEAR(open.bounds.min().z(), 0.0, 1e-6);
  EXPECT_NEAR(open.bounds.max().z(), 19.0, 1e-6);
  // The side of a cylinder 19 mm high, as flying edges meshes it (and analytically within 1%).
  const double vtk = flyingEdgesArea(cylinder, 0.0f);
  EXPECT_NEAR(open.area, vtk, 0.005 * vtk);
  EXPECT_NEAR(open.area, 2.0 * M_PI * 12.3 * 19.0, 0.01 * 2.0 * M_PI * 12.3 * 19.0);
  // Closed (mesh --close): capped beyond the faces, enclosing at least the cylinder's 19 mm.
  const MeshFacts closed = meshFacts(extractIsosurface(*cylinder.grid, 0.0f));
  EXPECT_TRUE(closed.closed);
  EXPECT_GT(closed.area, open.area + 2.0 * 0.95 * M_PI * 12.3 * 12.3);
  EXPECT_GT(closed.volume, 0.98 * M_PI * 12.3 * 12.3 * 19.0);
}

TEST(Mesh, TheCtPhantomCutByItsFirstAndLastSlicesHasFlyingEdgesArea) {
  const Volume phantom = ingest(readDicom({test::sharedData("dicom/ct_philips_phantom_s2010")}, {}));
  IsosurfaceOptions domain;
  domain.domain = openvdb::CoordBBox(Coord(0), phantom.info.dims.offsetBy(-1));
  const MeshFacts facts = meshFacts(extractIsosurface(*phantom.grid, -500.0f, domain));
  const double vtk = flyingEdgesArea(phantom, -500.0f);
  std::printf("voxlens %.1f mm^2 (%zu open edges); vtkFlyingEdges3D %.1f mm^2\n", facts.area, facts.openEdges, vtk);
  EXPECT_FALSE(facts.closed);
  EXPECT_NEAR(facts.area, vtk, 0.005 * vtk);
}

TEST(Mesh, EveryFormatReadsBackWithTheSameCounts) {
  const Volume sphere = fieldVolume(Coord(40, 40, 40), Vec3d(1.0), [](const Vec3d& p) { return 12.2 - (p - Vec3d(19.6)).length(); });
  const Mesh mesh = extractIsosurface(*sphere.grid, 0.0f);
  test::TempDir dir;
  auto counts = [](auto& reader, const std::string& path) {
    reader->SetFileName(path.c_str());
    reader->Update();
    return std::pair{reader->GetOutput()->GetNumberOfPoints(), reader->GetOutput()->GetNumberOfPolys()};
  };
  const std::pair expected{vtkIdType(mesh.points.size()), vtkIdType(mesh.triangles.size())};
  writeMesh(mesh, dir / "s.ply");
  vtkNew<vtkPLYReader> ply;
  EXPECT_EQ(counts(ply, (dir / "s.ply").string()), expected);
  writeMesh(mesh, dir / "s.obj");
  vtkNew<vtkOBJReader> obj;
  EXPECT_EQ(counts(obj, (dir / "s.obj").string()), expected);
  writeMesh(mesh, dir / "s.stl");
  vtkNew<vtkSTLReader> stl;  // merges the three corners of each facet back into shared points
  EXPECT_EQ(counts(stl, (dir / "s.stl").string()), expected);
  writeMesh(mesh, dir / "s.vtp");
  vtkNew<vtkXMLPolyDataReader> vtp;
  EXPECT_EQ(counts(vtp, (dir / "s.vtp").string()), expected);
  EXPECT_NE(vtp->GetOutput()->GetPointData()->GetNormals(), nullptr);
}

TEST(Mesh, BadInputGetsClearErrors) {
  const Volume sphere = fieldVolume(Coord(24, 24, 24), Vec3d(1.0), [](const Vec3d& p) { return 8.3 - (p - Vec3d(11.5)).length(); });
  EXPECT_TRUE(extractIsosurface(*sphere.grid, 100.0f).triangles.empty());  // above every value: nothing
  EXPECT_NE(test::errorOf([&] { extractIsosurface(*sphere.grid, -50.0f); }).find("not above the background"),
            std::string::npos);
  const Mesh mesh = extractIsosurface(*sphere.grid, 0.0f);
  test::TempDir dir;
  EXPECT_NE(test::errorOf([&] { writeMesh(mesh, dir / "s.dae"); }).find("unknown mesh format"), std::string::npos);
  EXPECT_NE(test::errorOf([&] { writeMesh(mesh, dir / "missing" / "s.ply"); }).find("does not exist"), std::string::npos);
  EXPECT_FALSE(std::filesystem::exists(dir / "s.dae"));
}

TEST(Mesh, ASurfaceOverItsVertexBudgetIsRefusedAndProgressCanCancel) {
  const Volume sphere = fieldVolume(Coord(40, 40, 40), Vec3d(1.0), [](const Vec3d& p) { return 15.2 - (p - Vec3d(19.6)).length(); });
  const Mesh whole = extractIsosurface(*sphere.grid, 0.0f);
  IsosurfaceOptions options;
  // Exactly its own vertex count passes; one fewer is refused, naming what bounds it.
  options.maxVertices = whole.points.size();
  EXPECT_EQ(extractIsosurface(*sphere.grid, 0.0f, options).points.size(), whole.points.size());
  options.maxVertices = whole.points.size() - 1;
  const std::string message = test::errorOf([&] { extractIsosurface(*sphere.grid, 0.0f, options); });
  EXPECT_NE(message.find("has more than " + std::to_string(whole.points.size() - 1) + " vertices"), std::string::npos) << message;
  EXPECT_NE(message.find("raise --iso, or mesh one object with --mask"), std::string::npos) << message;
  // The machine's budget: 32-bit indices at most, and some millions on any machine that runs us.
  EXPECT_LE(meshVertexBudget(), std::uint64_t(std::numeric_limits<std::uint32_t>::max()));
  EXPECT_GT(meshVertexBudget(), std::uint64_t(1e6));

  // Progress rises to 1 and comes from the calling thread; what it throws ends the extraction.
  options.maxVertices = 0;
  std::vector<double> reported;
  const auto caller = std::this_thread::get_id();
  options.progress = [&](double f) {
    EXPECT_EQ(std::this_thread::get_id(), caller);
    reported.push_back(f);
  };
  EXPECT_EQ(extractIsosurface(*sphere.grid, 0.0f, options).triangles.size(), whole.triangles.size());
  ASSERT_GE(reported.size(), 2u);
  EXPECT_TRUE(std::is_sorted(reported.begin(), reported.end()));
  EXPECT_DOUBLE_EQ(reported.back(), 1.0);
  options.progress = [](double) { throw Error("meshing: cancelled"); };
  EXPECT_EQ(test::errorOf([&] { extractIsosurface(*sphere.grid, 0.0f, options); }), "meshing: cancelled");
}

TEST(Mesh, MaskAndRegionLimitTheSurface) {
  // Two spheres; the mask holds one of them.
  const Volume two = fieldVolume(Coord(60, 30, 30), Vec3d(1.0), [](const Vec3d& p) {
    return std::max(8.1 - (p - Vec3d(14.5, 14.5, 14.5)).length(), 8.1 - (p - Vec3d(44.5, 14.5, 14.5)).length());
  });
  const MeshFacts both = meshFacts(extractIsosurface(*two.grid, 0.0f));
  openvdb::MaskGrid mask;
  mask.topologyUnion(*two.grid);
  mask.clip(openvdb::CoordBBox(Coord(0), Coord(29, 29, 29)));
  IsosurfaceOptions options;
  options.mask = &mask;
  const MeshFacts one = meshFacts(extractIsosurface(*two.grid, 0.0f, options));

  EXPECT_TRUE(one.closed);
  EXPECT_NEAR(one.area, both.area / 2.0, 1e-6 * both.area);
  EXPECT_LT(one.bounds.max().x(), 30.0);
  IsosurfaceOptions region;
  // Cells with lower corners x <= 14 reach x = 15: the first sphere (centre x 14.5, radius 8.1)
  // up to 0.5 past its equator, a zone of area 2 pi R (R + 0.5).
  region.region = openvdb::CoordBBox(Coord(0), Coord(14, 29, 29));
  const MeshFacts zone = meshFacts(extractIsosurface(*two.grid, 0.0f, region));
  EXPECT_FALSE(zone.closed);
  const double expected = both.area / 2.0 * (8.1 + 0.5) / (2.0 * 8.1);
  EXPECT_NEAR(zone.area, expected, 0.01 * expected);
}

}  // namespace
}  // namespace voxlens
