// Mesh files: binary PLY and STL and text OBJ written here (their layouts are a few lines), VTK
// XML PolyData through VTK's writer. Every file goes to a temporary beside it, then is renamed.
#include <voxlens/render/Mesh.h>

#include <voxlens/sparse/Error.h>
#include <voxlens/sparse/Volume.h>

#include <vtkCellArray.h>
#include <vtkFloatArray.h>
#include <vtkNew.h>
#include <vtkPointData.h>
#include <vtkPoints.h>
#include <vtkPolyData.h>
#include <vtkXMLPolyDataWriter.h>

#include <cstdio>
#include <cstring>
#include <fstream>

namespace voxlens {

namespace fs = std::filesystem;

namespace {

class BinaryFile {
 public:
  BinaryFile(const fs::path& tmp, const fs::path& shownAs) : out_(tmp, std::ios::binary), shownAs_(shownAs) {
    if (!out_) throw errorAbout(shownAs.string(), "cannot open for writing");
  }
  template <typename T>
  void put(const T& value) { out_.write(reinterpret_cast<const char*>(&value), sizeof value); }
  void text(const std::string& s) { out_ << s; }
  void close() {
    out_.close();
    if (!out_) throw errorAbout(shownAs_.string(), "cannot write (disk full?)");
  }

 private:
  std::ofstream out_;
  fs::path shownAs_;
};

// The binary layouts below are little-endian, as on every machine voxlens builds for.
static_assert(__BYTE_ORDER__ == __ORDER_LITTLE_ENDIAN__, "mesh writers assume a little-endian host");

void writePly(const Mesh& mesh, BinaryFile& out) {
  out.text("ply\nformat binary_little_endian 1.0\ncomment voxlens isosurface, mm\nelement vertex " +
           std::to_string(mesh.points.size()) +
           "\nproperty float x\nproperty float y\nproperty float z\nproperty float nx\nproperty float ny\n"
           "property float nz\nelement face " + std::to_string(mesh.triangles.size()) +
           "\nproperty list uchar int vertex_indices\nend_header\n");
  for (size_t i = 0; i < mesh.points.size(); ++i) {
    out.put(mesh.points[i]);
    out.put(mesh.normals[i]);
  }
  for (const openvdb::Vec3I& t : mesh.triangles) {
    out.put(std::uint8_t(3));
    for (int k = 0; k < 3; ++k) out.put(std::int32_t(t[k]));
  }
}

void writeStl(const Mesh& mesh, BinaryFile& out) {
  char header[80] = {};
  std::snprintf(header, sizeof header, "voxlens isosurface, mm");
  out.put(header);
  out.put(std::uint32_t(mesh.triangles.size()));
  for (const openvdb::Vec3I& t : mesh.triangles) {
    const openvdb::Vec3f &a = mesh.points[t[0]], &b = mesh.points[t[1]], &c = mesh.points[t[2]];
    out.put((b - a).cross(c - a).unitSafe());
    out.put(a);
    out.put(b);
    out.put(c);
    out.put(std::uint16_t(0));
  }
}

void writeObj(const Mesh& mesh, BinaryFile& out) {
  out.text("# voxlens isosurface, mm\n");
  char line[128];
  for (const openvdb::Vec3f& p : mesh.points) {
    std::snprintf(line, sizeof line, "v %.6g %.6g %.6g\n", p.x(), p.y(), p.z());
    out.text(line);
  }
  for (const openvdb::Vec3f& n : mesh.normals) {
    std::snprintf(line, sizeof line, "vn %.5f %.5f %.5f\n", n.x(), n.y(), n.z());
    out.text(line);
  }
  for (const openvdb::Vec3I& t : mesh.triangles) {  // OBJ counts from 1
    std::snprintf(line, sizeof line, "f %u//%u %u//%u %u//%u\n", t[0] + 1, t[0] + 1, t[1] + 1, t[1] + 1, t[2] + 1,
                  t[2] + 1);
    out.text(line);
  }
}

void writeVtp(const Mesh& mesh, const fs::path& tmp, const fs::path& shownAs) {
  vtkNew<vtkPoints> points;
  points->SetDataTypeToFloat();
  points->SetNumberOfPoints(vtkIdType(mesh.points.size()));
  vtkNew<vtkFloatArray> normals;
  normals->SetName("Normals");
  normals->SetNumberOfComponents(3);
  normals->SetNumberOfTuples(vtkIdType(mesh.points.size()));
  for (size_t i = 0; i < mesh.points.size(); ++i) {
    points->SetPoint(vtkIdType(i), mesh.points[i].x(), mesh.points[i].y(), mesh.points[i].z());
    normals->SetTypedTuple(vtkIdType(i), mesh.normals[i].asPointer());
  }
  vtkNew<vtkCellArray> triangles;
  for (const openvdb::Vec3I& t : mesh.triangles) {
    const vtkIdType ids[3] = {t[0], t[1], t[2]};
    triangles->InsertNextCell(3, ids);
  }
  vtkNew<vtkPolyData> poly;
  poly->SetPoints(points);
  poly->SetPolys(triangles);
  poly->GetPointData()->SetNormals(normals);
  vtkNew<vtkXMLPolyDataWriter> writer;
  writer->SetFileName(tmp.c_str());
  writer->SetInputData(poly);
  writer->SetDataModeToBinary();
  if (writer->Write() != 1) throw errorAbout(shownAs.string(), "VTK could not write the PolyData");
}

}  // namespace

void writeMesh(const Mesh& mesh, const fs::path& path) {
  std::string extension = path.extension().string();
  std::transform(extension.begin(), extension.end(), extension.begin(), [](unsigned char c) { return std::tolower(c); });
  if (extension != ".ply" && extension != ".obj" && extension != ".stl" && extension != ".vtp")
    throw errorAbout(path.string(), "unknown mesh format '" + extension + "' (.ply, .obj, .stl or .vtp)");
  writeFileAtomically(path, [&](const fs::path& tmp) {
    if (extension == ".vtp") return writeVtp(mesh, tmp, path);
    BinaryFile out(tmp, path);
    if (extension == ".ply") writePly(mesh, out);
    else if (extension == ".stl") writeStl(mesh, out);
    else writeObj(mesh, out);
    out.close();
  });
}

}  // namespace voxlens
