// Streamlines of a vector field, traced with vtkStreamTracer: shared by the VTK flow fields
// (Polylines.cpp) and PLOT3D solutions (Plot3d.cpp).
#include "Streamlines.h"

#include "VtkErrors.h"

#include <vtkCallbackCommand.h>
#include <vtkCommand.h>
#include <vtkDataArray.h>
#include <vtkGenericCell.h>
#include <vtkIdList.h>
#include <vtkNew.h>
#include <vtkPointData.h>
#include <vtkPoints.h>
#include <vtkPolyData.h>
#include <vtkStreamTracer.h>

#include <algorithm>
#include <cmath>
#include <exception>
#include <random>
#include <set>
#include <sstream>
#include <vector>

namespace voxlens::ingest_internal {

using openvdb::Vec3d;

namespace {

/// @brief Refuses a vector field whose geometry is damaged: a point or vector that is not finite,
/// or a point that lies orders of magnitude away from the points it shares cells with (a
/// flipped exponent). Such a point stretches the bounds the seeds are drawn from by as much, so
/// nearly every seed would miss the field and the tracing would search for ever.
void checkPlausibleField(vtkDataSet* field, vtkDataArray* vectors, const std::string& file) {
  const vtkIdType points = field->GetNumberOfPoints(), cells = field->GetNumberOfCells();
  for (vtkIdType i = 0; i < points; ++i) {
    double p[3], v[3];
    field->GetPoint(i, p);
    vectors->GetTuple(i, v);
    for (int a = 0; a < 3; ++a)
      if (!std::isfinite(p[a]) || !std::isfinite(v[a]))
        throw errorAbout(file, std::string("point ") + std::to_string(i) + (std::isfinite(p[a]) ? " has a vector" : " has a position") +
                                   " that is NaN or infinite");
  }
  if (cells == 0) throw errorAbout(file, "the vector field has no cells to trace through");
  // The typical size of a cell: the median of their bounding-box diagonals.
  std::vector<double> sizes(static_cast<size_t>(cells));
  for (vtkIdType c = 0; c < cells; ++c) {
    double b[6];
    field->GetCellBounds(c, b);
    sizes[size_t(c)] = std::sqrt((b[1] - b[0]) * (b[1] - b[0]) + (b[3] - b[2]) * (b[3] - b[2]) + (b[5] - b[4]) * (b[5] - b[4]));
  }
  std::vector<double> sorted = sizes;
  std::nth_element(sorted.begin(), sorted.begin() + cells / 2, sorted.end());
  const double typical = sorted[size_t(cells / 2)], tooFar = 1000.0 * std::max(typical, 1e-30);
  // In a cell a thousand times the typical size, the point farthest from the cell's median
  // point is the one that jumped.
  std::set<vtkIdType> outliers;
  vtkNew<vtkIdList> ids;
  for (vtkIdType c = 0; c < cells; ++c) {
    if (!(sizes[size_t(c)] > tooFar)) continue;
    field->GetCellPoints(c, ids);
    std::array<std::vector<double>, 3> coordinates;
    for (vtkIdType k = 0; k < ids->GetNumberOfIds(); ++k)
      for (int a = 0; a < 3; ++a) coordinates[size_t(a)].push_back(field->GetPoint(ids->GetId(k))[a]);
    Vec3d median;
    for (int a = 0; a < 3; ++a) {
      auto& values = coordinates[size_t(a)];
      std::nth_element(values.begin(), values.begin() + values.size() / 2, values.end());
      median[a] = values[values.size() / 2];
    }
    for (vtkIdType k = 0; k < ids->GetNumberOfIds(); ++k) {
      const double* p = field->GetPoint(ids->GetId(k));
      if ((Vec3d(p[0], p[1], p[2]) - median).length() > tooFar) outliers.insert(ids->GetId(k));
    }
  }
  if (!outliers.empty()) {
    const vtkIdType first = *outliers.begin();
    const double* p = field->GetPoint(first);
    std::ostringstream s;
    s.precision(4);
    s << "point " << first << " at (" << p[0] << ", " << p[1] << ", " << p[2] << ") lies orders of magnitude away from its neighbours "
      << "(cells are about " << typical << " across; " << outliers.size() << " such point" << (outliers.size() == 1 ? "" : "s")
      << " in all): the field's geometry is damaged";
    throw errorAbout(file, s.str());
  }
}

/// Streamlines of a vector field from pseudo-random seeds where the flow moves.
}  // namespace

PolylineSet traceStreamlines(vtkDataSet* field, const std::string& file, const StreamlineSeeding& seeding) {
  vtkDataArray* vectors = field->GetPointData()->GetVectors();
  if (!vectors || vectors->GetNumberOfComponents() != 3) throw errorAbout(file, "holds neither lines nor a vector field");
  if (seeding.seeds < 1 || seeding.seeds > 10'000'000)
    throw errorAbout(file, "seed count " + std::to_string(seeding.seeds) + " is out of range [1, 10000000]");
  // Each seed is traced both ways for at most kMaxSteps steps.
  constexpr double kMaxSteps = 4000, kStepBudget = 4e8;
  if (const double steps = double(seeding.seeds) * 2.0 * kMaxSteps; steps > kStepBudget) {
    std::ostringstream s;
    s.precision(2);
    s << "tracing would take up to " << steps << " steps (" << seeding.seeds << " seeds x 2 directions x " << int(kMaxSteps)
      << " steps), over the budget of " << kStepBudget << "; lower --seeds";
    throw errorAbout(file, s.str());
  }
  checkPlausibleField(field, vectors, file);
  double maxSpeed = 0.0;
  for (vtkIdType i = 0; i < vectors->GetNumberOfTuples(); ++i) {
    double v[3];
    vectors->GetTuple(i, v);
    maxSpeed = std::max(maxSpeed, std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]));
  }
  if (!(maxSpeed > 0.0)) throw errorAbout(file, "the vector field is zero everywhere: no streamline to trace");

  double b[6];
  field->GetBounds(b);
  std::mt19937 random(seeding.randomSeed);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  vtkNew<vtkPoints> seedPoints;
  const long long tries = 1000LL * seeding.seeds;
  for (long long t = 0; t < tries && seedPoints->GetNumberOfPoints() < seeding.seeds; ++t) {
    double p[3] = {b[0] + unit(random) * (b[1] - b[0]), b[2] + unit(random) * (b[3] - b[2]),
                         b[4] + unit(random) * (b[5] - b[4])};
    const vtkIdType nearest = field->FindPoint(p);
    if (nearest < 0) continue;
    double v[3];
    vectors->GetTuple(nearest, v);
    if (std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]) > seeding.minSpeedFraction * maxSpeed) seedPoints->InsertNextPoint(p);
  }
  vtkNew<vtkPolyData> seeds;
  seeds->SetPoints(seedPoints);

  vtkNew<vtkStreamTracer> tracer;
  tracer->SetInputData(field);
  tracer->SetSourceData(seeds);
  tracer->SetIntegratorTypeToRungeKutta4();
  tracer->SetIntegrationDirectionToBoth();
  tracer->SetIntegrationStepUnit(vtkStreamTracer::CELL_LENGTH_UNIT);
  tracer->SetInitialIntegrationStep(0.25);
  tracer->SetMaximumNumberOfSteps(vtkIdType(kMaxSteps));
  tracer->SetMaximumPropagation(2.0 * std::sqrt((b[1] - b[0]) * (b[1] - b[0]) + (b[3] - b[2]) * (b[3] - b[2]) +
                                                (b[5] - b[4]) * (b[5] - b[4])));
  tracer->SetTerminalSpeed(seeding.minSpeedFraction * maxSpeed * 0.1);
  // VTK's progress events reach the caller's progress; what it throws aborts the tracer and
  // is rethrown once VTK has unwound.
  std::exception_ptr stopped;
  vtkNew<vtkCallbackCommand> onProgress;
  auto hear = [&](vtkObject*, double fraction) {
    try {
      if (seeding.progress && !stopped) seeding.progress(fraction);
    } catch (...) {
      stopped = std::current_exception();
      tracer->AbortExecuteOn();
    }
  };
  using Hear = decltype(hear);
  onProgress->SetClientData(&hear);
  onProgress->SetCallback([](vtkObject* caller, unsigned long, void* client, void* data) {
    (*static_cast<Hear*>(client))(caller, *static_cast<double*>(data));
  });
  tracer->AddObserver(vtkCommand::ProgressEvent, onProgress);
  if (seeding.progress) seeding.progress(0.0);
  updateOrThrow(file, "VTK stream tracer failed", tracer);
  if (stopped) std::rethrow_exception(stopped);
  PolylineSet set = linesOf(tracer->GetOutput(), file);
  set.attributes["streamlines"] = "traced by vtkStreamTracer (RK4, both directions) from " +
                                  std::to_string(seedPoints->GetNumberOfPoints()) + " pseudo-random seeds (seed " +
                                  std::to_string(seeding.randomSeed) + ")";
  return set;
}


}  // namespace voxlens::ingest_internal
