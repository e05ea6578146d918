// bench/mesh: marching cubes on the sparse grid beside OpenVDB's tools::volumeToMesh on the same
// grid and VTK's vtkFlyingEdges3D and vtkMarchingCubes on its dense copy, in the same run (each
// timed run in a forked child, and warm, repeated in-process: min/median seconds, triangles, peak RSS); then Embree's BVH build
// and a 1280x720 surface frame. Cases: the synthetic bag (metal) and a real CT (bone).
// Usage: voxlens_bench_mesh [bag size=512] [runs=3] [outdir=bench-out]
#include "BenchUtil.h"

#include <voxlens/ingest/Ingest.h>
#include <voxlens/ingest/Synth.h>
#include <voxlens/ingest/VtkImage.h>
#include <voxlens/render/Mesh.h>
#include <voxlens/render/Surface.h>

#include <openvdb/tools/VolumeToMesh.h>

#include <vtkFlyingEdges3D.h>
#include <vtkImageData.h>
#include <vtkMarchingCubes.h>
#include <vtkNew.h>
#include <vtkPolyData.h>

#include <chrono>
#include <filesystem>

using namespace voxlens;
namespace fs = std::filesystem;

namespace {

struct Row {
  std::string volume, method, mode;  // mode: "cold" (a fresh child each run) or "warm" (repeated in-process)
  bench::Measurement m;
  std::size_t triangles = 0;
};

/// Times a mesher both ways: cold, each run in a fresh child, and warm, repeated in this process
/// after one untimed run; the triangle count comes from one run here.
template <typename Mesher>
void timeMesher(std::vector<Row>& rows, const std::string& volume, const std::string& method, int runs, Mesher&& mesher) {
  rows.push_back({volume, method, "cold", bench::measure(method, runs, [&] { mesher(); }), 0});
  rows.push_back({volume, method, "warm", bench::measureWarm(method, runs, [&] { mesher(); }), 0});
  rows[rows.size() - 2].triangles = rows.back().triangles = mesher();
}

template <typename Filter>
std::size_t vtkTriangles(vtkImageData* image, float iso) {
  vtkNew<Filter> filter;
  filter->SetInputData(image);
  filter->SetValue(0, iso);
  filter->ComputeNormalsOn();
  filter->Update();
  return std::size_t(filter->GetOutput()->GetNumberOfPolys());
}

}  // namespace

int main(int argc, char** argv) {
  const int bagSize = argc > 1 ? std::atoi(argv[1]) : 512;
  const int runs = argc > 2 ? std::atoi(argv[2]) : 3;
  const fs::path out = argc > 3 ? fs::path(argv[3]) : fs::path("bench-out");
  fs::create_directories(out);
  struct Case { std::string name; Volume volume; float iso; };
  std::vector<Case> cases;
  cases.push_back({"bag" + std::to_string(bagSize) + " metal 2000", synthBaggage(bagSize), 2000.0f});
  const fs::path ct = fs::path(VOXLENS_SHARED_DATA) / "dicom/ct_philips_phantom_s2010";
  if (fs::exists(ct)) cases.push_back({"ct_philips bone 300", ingest(readDicom({ct}, {})), 300.0f});

  std::vector<Row> rows;
  for (const Case& c : cases) {
    const auto& grid = *c.volume.grid;
    // The scan's domain, as the CLI meshes it: the surface VTK makes of the dense copy.
    IsosurfaceOptions options;
    options.domain = openvdb::CoordBBox(openvdb::Coord(0), c.volume.info.dims.offsetBy(-1));
    timeMesher(rows, c.name, "voxlens marching cubes", runs, [&] { return extractIsosurface(grid, c.iso, options).triangles.size(); });
    timeMesher(rows, c.name, "OpenVDB volumeToMesh", runs, [&] {
      std::vector<openvdb::Vec3s> points;
      std::vector<openvdb::Vec3I> triangles;
      std::vector<openvdb::Vec4I> quads;
      openvdb::tools::volumeToMesh(grid, points, triangles, quads, double(c.iso));
      return triangles.size() + 2 * quads.size();
    });
    {
      // VTK works on the dense array (made once, here, outside the timed runs).
      const vtkSmartPointer<vtkImageData> image = toVtkImage(c.volume);
      timeMesher(rows, c.name, "VTK vtkFlyingEdges3D", runs, [&] { return vtkTriangles<vtkFlyingEdges3D>(image, c.iso); });
      timeMesher(rows, c.name, "VTK vtkMarchingCubes", runs, [&] { return vtkTriangles<vtkMarchingCubes>(image, c.iso); });
    }
    // Embree: BVH build and one 1280x720 frame of the voxlens mesh.
    const Mesh mesh = extractIsosurface(grid, c.iso, options);
    std::vector<double> builds, frames;
    RenderSettings s;
    s.width = 1280;
    s.height = 720;
    Image image;
    for (int r = 0; r < runs; ++r) {
      const SurfaceRenderer surface(mesh);
      builds.push_back(surface.buildMs() / 1e3);
      const Camera camera = Camera::fitted(mesh.points.empty() ? openvdb::BBoxd(openvdb::Vec3d(0), openvdb::Vec3d(1))
                                                               : meshFacts(mesh).bounds, 30, 20, 1.0);
      const auto start = std::chrono::steady_clock::now();
      image = surface.render(camera, s, Rgba{0.85f, 0.8f, 0.7f, 1.0f});
      frames.push_back(std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count());
    }
    writePng(image, out / (c.name.substr(0, c.name.find(' ')) + "-surface.png"));
    rows.push_back({c.name, "Embree BVH build", "warm", bench::Measurement{"", builds, 0.0}, mesh.triangles.size()});
    rows.push_back({c.name, "Embree 1280x720 frame", "warm", bench::Measurement{"", frames, 0.0}, mesh.triangles.size()});
  }
  std::printf("\n%-24s %-24s %-5s %10s %10s %11s %10s %16s\n", "volume", "method", "mode", "min s", "median s", "triangles",
              "peak MiB", "time / voxlens");
  for (const Row& r : rows) {
    double voxlens = 0.0;  // voxlens' median in the same mode (Embree's rows: the warm mesher)
    for (const Row& o : rows)
      if (o.volume == r.volume && o.method == "voxlens marching cubes" && o.mode == r.mode) voxlens = o.m.median();
    std::printf("%-24s %-24s %-5s %10.4f %10.4f %11zu %10.0f %16.2f\n", r.volume.c_str(), r.method.c_str(), r.mode.c_str(),
                r.m.min(), r.m.median(), r.triangles, r.m.peakRssMiB, r.m.median() / voxlens);
  }
  std::printf("cold: each run in a fresh child (a CLI call); warm: repeated in this process after one untimed run (a viewer\n"
              "or script meshing again). Peak RSS is each cold child's: it includes the volume (and for VTK its dense copy).\n"
              "targets: on the dense CT at least as fast as vtkFlyingEdges3D, cold and warm; on the sparse bag faster than\n"
              "vtkFlyingEdges3D and volumeToMesh in both modes\n");
  return 0;
}
