// bench/render: voxlens frames beside VTK's CPU ray caster (vtkFixedPointVolumeRayCastMapper) at
// the same step, transfer function, shading, camera and image size, offscreen, and one frame of
// OpenVDB's vdb_render (volume mode, on the opacity as density) at 640x360. voxlens runs once per
// SIMD target this machine offers (forced through useSimdTarget, as VOXLENS_SIMD does), and each
// row says how far its image is from VTK's and from the converged image (voxlens at step 1/8), in
// 8-bit grey levels over the pixels either covers.
// At 1280x720 the bag is also rendered with a mug erased and with it selected, each row giving
// its time over the plain frame's on the same target.
// Needs a display: run through tools/bench-render.sh (xvfb-run). Saves both images of each case.
// Usage: voxlens_bench_render [bag sizes, e.g. 256,512] [runs=5] [outdir=bench-out] [no-vtk] [no-shading]
//        [only=TARGET] (one SIMD target's rows, e.g. only=avx2, for quick loops and profiles)
#include "BenchUtil.h"

#include <voxlens/ingest/Ingest.h>
#include <voxlens/ingest/Synth.h>
#include <voxlens/ingest/VtkImage.h>
#include <voxlens/render/Raycaster.h>
#include <voxlens/render/Simd.h>

#include <vtkCamera.h>
#include <vtkLight.h>
#include <vtkLightCollection.h>
#include <vtkColorTransferFunction.h>
#include <vtkFixedPointVolumeRayCastMapper.h>
#include <vtkFloatArray.h>
#include <vtkImageData.h>
#include <vtkNew.h>
#include <vtkPNGWriter.h>
#include <vtkPiecewiseFunction.h>
#include <vtkPointData.h>
#include <vtkRenderWindow.h>
#include <vtkRenderer.h>
#include <vtkVolume.h>
#include <vtkVolumeProperty.h>
#include <vtkWindowToImageFilter.h>

#include <openvdb/tools/ChangeBackground.h>

#include <algorithm>
#include <chrono>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <optional>
#include <sstream>

using namespace voxlens;
namespace fs = std::filesystem;

namespace {

/// The mask of the first labelled object whose name holds `name` (none if the volume has none).
openvdb::MaskGrid::Ptr firstLabelNamed(const Volume& volume, const std::string& name) {
  if (!volume.labels) return nullptr;
  for (const auto& [label, labelName] : volume.labelNames)
    if (labelName.find(name) != std::string::npos) return labelMask(volume, label);
  return nullptr;
}

double seconds(const std::function<void()>& f) {
  const auto start = std::chrono::steady_clock::now();
  f();
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

/// An image as 8-bit RGB over black, row 0 at the top.
struct Rgb8 {
  int width = 0, height = 0;
  std::vector<unsigned char> rgb;
};

Rgb8 toRgb8(const Image& image) {
  Rgb8 out{image.width, image.height, std::vector<unsigned char>(size_t(image.width) * size_t(image.height) * 3)};
  for (size_t i = 0; i < image.pixels.size(); ++i) {
    const Rgba& p = image.pixels[i];  // premultiplied: over black is the colour itself
    const float channels[3] = {p.r, p.g, p.b};
    for (int c = 0; c < 3; ++c) out.rgb[3 * i + c] = (unsigned char)std::lround(std::clamp(channels[c], 0.0f, 1.0f) * 255.0f);
  }
  return out;
}

/// Mean grey levels of both and their mean absolute difference, over the pixels either shows.
struct Difference {
  double meanA = 0.0, meanB = 0.0, meanDifference = 0.0;
};
Difference compare(const Rgb8& a, const Rgb8& b) {
  Difference d;
  if (a.width != b.width || a.height != b.height) return d;
  std::size_t pixels = 0;
  for (size_t i = 0; i < a.rgb.size(); i += 3) {
    double greyA = 0.0, greyB = 0.0, difference = 0.0;
    for (int c = 0; c < 3; ++c) {
      greyA += a.rgb[i + c] / 3.0;
      greyB += b.rgb[i + c] / 3.0;
      difference += std::abs(int(a.rgb[i + c]) - int(b.rgb[i + c])) / 3.0;
    }
    if (greyA == 0.0 && greyB == 0.0) continue;
    d.meanA += greyA;
    d.meanB += greyB;
    d.meanDifference += difference;
    ++pixels;
  }
  if (pixels) {
    d.meanA /= double(pixels);
    d.meanB /= double(pixels);
    d.meanDifference /= double(pixels);
  }
  return d;
}

struct Row {
  std::string volume, size, renderer;
  bench::Measurement m;
  double samplesPerSecond = 0.0;
  std::optional<Rgb8> image;  // the frame, to compare with VTK's and the converged one
  std::optional<Difference> fromVtk, fromConverged;
};

/// The same scene in VTK: dense copy of the values, same TF points, same shading and camera.
std::vector<double> timeVtk(const Volume& volume, const TransferFunction& tf, const Camera& camera,
                            const RenderSettings& s, int runs, const fs::path& png, Rgb8& frame) {
  const vtkSmartPointer<vtkImageData> image = toVtkImage(volume);

  vtkNew<vtkColorTransferFunction> color;
  for (const auto& c : tf.colors()) color->AddRGBPoint(c.value, c.r, c.g, c.b);
  vtkNew<vtkPiecewiseFunction> opacity;
  for (const auto& o : tf.opacities()) opacity->AddPoint(o.value, o.alpha);
  vtkNew<vtkVolumeProperty> property;
  property->SetColor(color);
  property->SetScalarOpacity(opacity);
  property->SetScalarOpacityUnitDistance(volume.info.spacing.x());  // opacity per voxel, as voxlens
  property->SetInterpolationTypeToLinear();
  if (s.shading.enabled) {
    property->ShadeOn();
    property->SetAmbient(s.shading.ambient);
    property->SetDiffuse(s.shading.diffuse);
    property->SetSpecular(s.shading.specular);
    property->SetSpecularPower(s.shading.shininess);
  }
  vtkNew<vtkFixedPointVolumeRayCastMapper> mapper;
  mapper->SetInputData(image);
  mapper->SetSampleDistance(float(s.step * volume.info.spacing.x()));
  mapper->SetImageSampleDistance(1.0f);
  mapper->AutoAdjustSampleDistancesOff();
  mapper->SetNumberOfThreads(2);
  vtkNew<vtkVolume> actor;
  actor->SetMapper(mapper);
  actor->SetProperty(property);
  vtkNew<vtkRenderer> renderer;
  renderer->AddVolume(actor);
  renderer->SetBackground(0, 0, 0);
  vtkNew<vtkRenderWindow> window;
  window->SetOffScreenRendering(1);
  window->AddRenderer(renderer);
  window->SetSize(s.width, s.height);
  vtkCamera* vc = renderer->GetActiveCamera();
  const auto eye = camera.eye(), target = camera.eye() + camera.forward() * camera.distance, up = camera.up();
  vc->SetPosition(eye.x(), eye.y(), eye.z());
  vc->SetFocalPoint(target.x(), target.y(), target.z());
  vc->SetViewUp(up.x(), up.y(), up.z());
  vc->SetViewAngle(camera.fovYDegrees);
  renderer->ResetCameraClippingRange();
  // VTK's automatic headlight has a black ambient colour, which drops the ambient term that
  // voxlens (and the property above) applies: give it a white one, so that both shade alike.
  window->Render();
  vtkLightCollection* lights = renderer->GetLights();
  lights->InitTraversal();
  for (vtkLight* light = lights->GetNextItem(); light; light = lights->GetNextItem()) light->SetAmbientColor(1.0, 1.0, 1.0);
  window->Render();  // warm-up: builds VTK's own acceleration structures
  std::vector<double> times;
  for (int r = 0; r < runs; ++r) times.push_back(seconds([&] { window->Render(); }));
  vtkNew<vtkWindowToImageFilter> grab;
  grab->SetInput(window);
  grab->Update();
  vtkImageData* grabbed = grab->GetOutput();
  const int components = grabbed->GetNumberOfScalarComponents();
  frame = Rgb8{s.width, s.height, std::vector<unsigned char>(size_t(s.width) * size_t(s.height) * 3)};
  const auto* pixels = static_cast<const unsigned char*>(grabbed->GetScalarPointer());
  for (int y = 0; y < s.height; ++y)  // VTK's rows run bottom up
    for (int x = 0; x < s.width; ++x)
      for (int c = 0; c < 3; ++c)
        frame.rgb[(size_t(y) * size_t(s.width) + size_t(x)) * 3 + size_t(c)] =
            pixels[(size_t(s.height - 1 - y) * size_t(s.width) + size_t(x)) * size_t(components) + size_t(c)];
  vtkNew<vtkPNGWriter> writer;
  writer->SetFileName(png.c_str());
  writer->SetInputConnection(grab->GetOutputPort());
  writer->Write();
  return times;
}

/// OpenVDB's vdb_render in its dense-volume mode, one frame, as a second peer for timing. It has no
/// transfer functions, so it renders a copy of the grid holding the transfer function's opacity
/// as density (a different light model: absorption and single scattering with shadow rays).
/// Returns its own "ray-tracing" time in seconds, or a negative number if it could not run.
double timeVdbRender(const Volume& volume, const TransferFunction& tf, const Camera& camera, const RenderSettings& s,
                     const fs::path& dir, const std::string& name) {
  auto density = volume.grid->deepCopy();
  for (auto it = density->tree().beginValueAll(); it; ++it) it.setValue(tf.opacity(*it));
  openvdb::tools::changeBackground(density->tree(), tf.opacity(volume.grid->background()));
  const fs::path vdb = dir / (name + "-opacity.vdb"), png = dir / (name + "-vdb_render.png"), log = dir / (name + "-vdb_render.log");
  openvdb::io::File(vdb.string()).write({density});
  const openvdb::Vec3d eye = camera.eye(), target = eye + camera.forward() * camera.distance, up = camera.up();
  const double aspect = double(s.width) / double(s.height);
  const double fovX = 2.0 * std::atan(std::tan(camera.fovYDegrees * M_PI / 360.0) * aspect) * 180.0 / M_PI;
  std::ostringstream cmd;
  cmd << "vdb_render " << vdb << " " << png << " -res " << s.width << "x" << s.height << " -step " << s.step
      << " -cpus 2 -v -fov " << fovX << " -translate " << eye.x() << "," << eye.y() << "," << eye.z() << " -lookat "
      << target.x() << "," << target.y() << "," << target.z() << " -up " << up.x() << "," << up.y() << "," << up.z()
      << " > " << log << " 2>&1";
  if (std::system(cmd.str().c_str()) != 0) return -1.0;
  std::ifstream in(log);
  double seconds = -1.0;
  for (std::string line; std::getline(in, line);) {
    const auto at = line.find("...completed in ");
    if (at != std::string::npos) seconds = std::atof(line.c_str() + at + 16);  // the last one is the render
  }
  fs::remove(vdb);
  return seconds;
}

}  // namespace

int main(int argc, char** argv) {
  std::vector<int> bagSizes{256, 512};
  if (argc > 1) {
    bagSizes.clear();
    std::istringstream in(argv[1]);
    for (std::string item; std::getline(in, item, ',');) bagSizes.push_back(std::stoi(item));
  }
  const int runs = argc > 2 ? std::atoi(argv[2]) : 5;
  const fs::path out = argc > 3 ? fs::path(argv[3]) : fs::path("bench-out");
  const std::string outName = out.string();
  if (outName == "no-vtk" || outName == "no-shading" || outName.rfind("only=", 0) == 0) {
    std::fprintf(stderr, "voxlens_bench_render: the third argument is the output folder, and '%s' is an option: put the folder first\n",
                 outName.c_str());
    return 2;
  }
  bool withVtk = true, shading = true;
  std::string onlyTarget;
  for (int a = 4; a < argc; ++a) {
    const std::string option = argv[a];
    withVtk = withVtk && option != "no-vtk";  // quick loops on voxlens alone
    shading = shading && option != "no-shading";  // the two images compared without lighting
    if (option.rfind("only=", 0) == 0) onlyTarget = option.substr(5);
  }
  std::vector<std::string> targets = simdTargets();
  if (!onlyTarget.empty()) {
    if (std::find(targets.begin(), targets.end(), onlyTarget) == targets.end()) {
      std::fprintf(stderr, "voxlens_bench_render: only=%s is not a SIMD target of this machine\n", onlyTarget.c_str());
      return 2;
    }
    targets = {onlyTarget};
  }
  fs::create_directories(out);

  struct Case { std::string name; Volume volume; TransferFunction tf; double azimuth, elevation, zoom; };
  std::vector<Case> cases;
  for (int size : bagSizes)
    cases.push_back({"bag" + std::to_string(size), synthBaggage(size), baggagePreset(2.0), 20, 25, 1.3});
  const fs::path ct = fs::path(VOXLENS_SHARED_DATA) / "dicom/ct_philips_phantom_s2010";
  if (fs::exists(ct))
    cases.push_back({"ct_philips 512x512x28", ingest(readDicom({ct}, {})), ctPreset("bone"), 0, 70, 1.0});

  std::vector<Row> rows;
  for (auto& c : cases) {
    Raycaster raycaster(c.volume);
    double maskMs = 1e9;
    for (int r = 0; r < 5; ++r) {
      raycaster.setTransferFunction(c.tf);
      maskMs = std::min(maskMs, raycaster.lastMaskBuildMs());
    }
    std::printf("%s: %zu visible blocks, transfer-function mask rebuilt in %.2f ms (min of 5)\n", c.name.c_str(),
                raycaster.visibleBlocks(), maskMs);
    const Camera camera = Camera::fitted(raycaster.worldBounds(), c.azimuth, c.elevation, c.zoom);
    for (const auto& [w, h] : {std::pair{1280, 720}, std::pair{640, 360}}) {
      RenderSettings s;
      s.width = w;
      s.height = h;
      s.step = 1.0;  // VTK's peer at equal step
      s.shading.enabled = shading;
      const std::string size = std::to_string(w) + "x" + std::to_string(h);
      const std::size_t first = rows.size();
      // Step 1 on every SIMD target, step 0.5 on the best; at 1280x720, frames of the bag with a
      // mug erased and with it selected (grey), beside the plain frame of the same target.
      const auto timed = [&](const std::string& renderer, const RenderSettings& settings, Image& image) {
        Row row{c.name, size, renderer, {}, 0.0, {}, {}, {}};
        RenderStats stats;
        raycaster.render(camera, settings, image, nullptr, &stats);  // warm-up; image reused, as VTK reuses its buffers
        for (int r = 0; r < runs; ++r) row.m.seconds.push_back(seconds([&] { raycaster.render(camera, settings, image, nullptr, &stats); }));
        row.samplesPerSecond = double(stats.samples) / row.m.median();
        return row;
      };
      const openvdb::MaskGrid::Ptr mug = w == 1280 ? firstLabelNamed(c.volume, "mug") : nullptr;
      for (const std::string& target : targets)
        for (double step : {1.0, 0.5}) {
          if (step != 1.0 && target != targets.front()) continue;
          useSimdTarget(target);
          s.step = step;
          Image image;
          Row row = timed("voxlens " + target + " step " + std::to_string(step).substr(0, 3), s, image);
          if (step == 1.0) row.image = toRgb8(image);
          rows.push_back(row);
          if (w == 1280 && step == 1.0 && target == targets.front())
            writePng(image, out / (c.name.substr(0, c.name.find(' ')) + "-voxlens.png"));
          if (!mug || step != 1.0) continue;
          RenderSettings erased = s, selected = s;
          erased.view = VoxelView{mug.get(), false, true};
          selected.grey = mug.get();
          for (const auto& [what, edited] : {std::pair{"erased", &erased}, std::pair{"selected", &selected}}) {
            Row editedRow = timed("", *edited, image);
            char name[64];
            std::snprintf(name, sizeof name, "voxlens %s mug %s %.2fx", target.c_str(), what, editedRow.m.median() / row.m.median());
            editedRow.renderer = name;
            rows.push_back(editedRow);
          }
        }
      useSimdTarget("best");
      // The converged image (step 1/8): how far each step-1 image is from it says how much of
      // their difference from each other is where their lattices fall (aliasing at step 1).
      s.step = 0.125;
      const Rgb8 converged = toRgb8(raycaster.render(camera, s));
      for (std::size_t i = first; i < rows.size(); ++i)
        if (rows[i].image) rows[i].fromConverged = compare(*rows[i].image, converged);
      if (!withVtk) continue;
      s.step = 1.0;
      Row vtk{c.name, size, "VTK FixedPoint step 1", {}, 0.0, {}, {}, {}};
      Rgb8 vtkFrame;
      vtk.m.seconds = timeVtk(c.volume, c.tf, camera, s, runs,
                              out / (c.name.substr(0, c.name.find(' ')) + "-vtk-" + size + ".png"), vtkFrame);
      for (std::size_t i = first; i < rows.size(); ++i)
        if (rows[i].image) rows[i].fromVtk = compare(*rows[i].image, vtkFrame);
      vtk.fromConverged = compare(vtkFrame, converged);
      rows.push_back(vtk);
      if (w == 640) {  // vdb_render takes seconds per frame: one frame at the smaller size
        Row vdb{c.name, size, "vdb_render step 1 (1 run)", {}, 0.0, {}, {}, {}};
        const double t = timeVdbRender(c.volume, c.tf, camera, s, out, c.name.substr(0, c.name.find(' ')));
        if (t > 0.0) {
          vdb.m.seconds = {t};
          rows.push_back(vdb);
        }
      }
    }
  }
  std::printf("\n%-22s %-10s %-34s %9s %9s %12s %12s %-40s %s\n", "volume", "size", "renderer", "min ms", "median ms",
              "Msamples/s", "VTK/voxlens", "grey voxlens / VTK / mean |difference|", "|difference| from step 1/8");
  for (size_t i = 0; i < rows.size(); ++i) {
    const Row& r = rows[i];
    // The VTK row of this volume and size, for the ratio at equal step.
    double vtkMedian = 0.0;
    for (const Row& o : rows)
      if (o.volume == r.volume && o.size == r.size && o.renderer.rfind("VTK", 0) == 0) vtkMedian = o.m.median();
    char difference[64] = "";
    if (r.fromVtk)
      std::snprintf(difference, sizeof difference, "%.1f / %.1f / %.1f", r.fromVtk->meanA, r.fromVtk->meanB,
                    r.fromVtk->meanDifference);
    char converged[32] = "";
    if (r.fromConverged) std::snprintf(converged, sizeof converged, "%.1f", r.fromConverged->meanDifference);
    std::printf("%-22s %-10s %-34s %9.1f %9.1f %12.1f %12.2f %-40s %s\n", r.volume.c_str(), r.size.c_str(), r.renderer.c_str(),
                r.m.min() * 1e3, r.m.median() * 1e3, r.samplesPerSecond / 1e6, vtkMedian / r.m.median(), difference, converged);
  }
  rusage usage{};
  ::getrusage(RUSAGE_SELF, &usage);
  std::printf("peak RSS of this run: %.0f MiB%s\n", double(usage.ru_maxrss) / 1024.0,
              withVtk ? " (includes VTK's dense copies)" : " (voxlens only: sparse grids, labels and render buffers)");
  std::printf("machine: %s; targets (2 cores): 512^3 bag 1280x720 step 1 >= 5x VTK on avx2, >= 6x on avx512; "
              "640x360 >= 15 frames/s on avx2; CT phantom 1280x720 >= 3x VTK on avx2\n",
              simdTargets().front().c_str());
  return 0;
}
