/// @file Streamlines.h
/// @brief Vector fields traced into streamlines, for the readers of flow fields.
#pragma once

#include <voxlens/ingest/Polylines.h>

#include <string>

class vtkDataSet;
class vtkPolyData;

namespace voxlens::ingest_internal {

/// The lines of a polydata as polylines (polylines of one point are left out). @throw Error
/// naming file where it holds none, or a line refers to a missing point or a point is not finite.
PolylineSet linesOf(vtkPolyData* data, const std::string& file);

/// @brief Streamlines of the field's point vectors from pseudo-random seeds where the flow
/// moves: vtkStreamTracer, RK4, both directions, at most 4000 steps each. Refuses fields whose
/// geometry is damaged (points not finite, or orders of magnitude from their cells) and seed
/// counts over the step budget. @throw Error naming file.
PolylineSet traceStreamlines(vtkDataSet* field, const std::string& file, const StreamlineSeeding& seeding);

}  // namespace voxlens::ingest_internal
