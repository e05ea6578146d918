// NIfTI-1 and NIfTI-2 (.nii, .nii.gz; .hdr/.img pairs) through Debian's NIfTI C library
// (nifti2_io reads both versions, either byte order, gzip through znzlib). voxlens picks the
// affine as nibabel and 3D Slicer do (sform where its code is set, else qform) and turns it from
// NIfTI's RAS+ into the LPS that DICOM and the rest of voxlens use.
#include "Payload.h"

#include <voxlens/ingest/Nifti.h>
#include <voxlens/sparse/Sandbox.h>
#include <voxlens/sparse/Selection.h>

extern "C" {
#include <nifti2_io.h>
}

#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <memory>
#include <sstream>

namespace voxlens {

namespace fs = std::filesystem;
using namespace ingest_internal;

namespace {

struct NiftiFree {
  void operator()(nifti_image* nim) const { nifti_image_free(nim); }
};
using NiftiPtr = std::unique_ptr<nifti_image, NiftiFree>;

/// The NIfTI version of the file's header (1 or 2). @throw Error where it has neither, or where
/// its dim[0] (the number of dimensions, in either byte order) is not 0 to 7: nifti_image_read
/// mends dim[2..dim[0]] in place, past the header's 8 dims for more (a fuzz finding: a stack
/// overflow in nifti_convert_n2hdr2nim). The library swaps a NIfTI-1 header whose dim[0] is out
/// of range, and a NIfTI-2 header whose size reads swapped.
int niftiVersion(const fs::path& path) {
  int version = 0;
  const std::unique_ptr<void, decltype(&std::free)> header(nifti_read_header(path.c_str(), &version, /*check=*/0), &std::free);
  if (!header || (version != 1 && version != 2))
    throw errorAbout(path.string(), "not a NIfTI file (no valid NIfTI-1 or NIfTI-2 header)");
  std::int64_t dims = 0;
  if (version == 1) {
    const std::int16_t dim0 = static_cast<const nifti_1_header*>(header.get())->dim[0];
    dims = dim0 >= 0 && dim0 <= 7 ? dim0 : std::int16_t(__builtin_bswap16(std::uint16_t(dim0)));
  } else {
    const auto* h = static_cast<const nifti_2_header*>(header.get());
    dims = h->sizeof_hdr == int(sizeof(nifti_2_header)) ? h->dim[0] : std::int64_t(__builtin_bswap64(std::uint64_t(h->dim[0])));
  }
  if (dims < 0 || dims > 7)
    throw errorAbout(path.string(), "damaged NIfTI header: " + std::to_string(dims) + " dimensions, where NIfTI has at most 7");
  return version;
}

/// The header, checked: a readable NIfTI file with 3D or 4D data of a type voxlens reads.
NiftiPtr readHeader(const fs::path& path) {
  nifti_set_debug_level(0);  // the library's own complaints: voxlens names the problem itself
  niftiVersion(path);
  NiftiPtr nim(nifti_image_read(path.c_str(), /*read_data=*/0));
  if (!nim) throw errorAbout(path.string(), "damaged NIfTI header (dimensions, data type or data file unreadable)");
  for (int a = 5; a <= 7; ++a)
    if (nim->dim[0] >= a && nim->dim[a] > 1)
      throw errorAbout(path.string(), "has " + std::to_string(nim->dim[0]) +
                                          "-dimensional data (vectors or tensors per voxel); voxlens reads 3D and 4D NIfTI");
  return nim;
}

ScalarType scalarTypeOf(const fs::path& path, int datatype) {
  switch (datatype) {
    case DT_UINT8: return ScalarType::U8;
    case DT_INT8: return ScalarType::I8;
    case DT_UINT16: return ScalarType::U16;
    case DT_INT16: return ScalarType::I16;
    case DT_UINT32: return ScalarType::U32;
    case DT_INT32: return ScalarType::I32;
    case DT_FLOAT32: return ScalarType::F32;
    case DT_FLOAT64: return ScalarType::F64;
    default:
      throw errorAbout(path.string(), std::string("voxel type ") + nifti_datatype_to_string(datatype) +
                                          " is not supported (voxlens reads 8 to 32-bit integers and 32/64-bit floats)");
  }
}

const char* xformName(int code) {
  switch (code) {
    case NIFTI_XFORM_SCANNER_ANAT: return "scanner";
    case NIFTI_XFORM_ALIGNED_ANAT: return "aligned";
    case NIFTI_XFORM_TALAIRACH: return "Talairach";
    case NIFTI_XFORM_MNI_152: return "MNI152";
    case NIFTI_XFORM_TEMPLATE_OTHER: return "template";
    default: return "unknown";
  }
}

/// Millimetres per unit of the header's xyz units (unknown units are mm, as nibabel takes them).
double millimetresPer(int units) {
  switch (units) {
    case NIFTI_UNITS_METER: return 1000.0;
    case NIFTI_UNITS_MICRON: return 0.001;
    default: return 1.0;
  }
}

/// Spacing, unit axes and origin in LPS from a RAS+ affine; false where its axes are not
/// orthogonal (a sheared sform), which voxlens' grids cannot hold.
bool placeFromAffine(const nifti_dmat44& ras, double scale, VolumeInfo& info) {
  openvdb::Mat3d axes;
  for (int a = 0; a < 3; ++a) {
    openvdb::Vec3d column;
    for (int row = 0; row < 3; ++row) column[row] = (row < 2 ? -1.0 : 1.0) * ras.m[row][a] * scale;  // RAS -> LPS
    info.spacing[a] = column.length();
    if (!(info.spacing[a] > 0.0) || !std::isfinite(info.spacing[a])) return false;
    for (int row = 0; row < 3; ++row) axes[row][a] = column[row] / info.spacing[a];
  }
  if (!(std::abs(std::abs(axes.det()) - 1.0) < 1e-4)) return false;
  info.orientation = axes;
  info.origin = openvdb::Vec3d(-ras.m[0][3] * scale, -ras.m[1][3] * scale, ras.m[2][3] * scale);
  return true;
}

/// Volume `frame`'s `bytes` voxel bytes, read here rather than by nifti_read_collapsed_image,
/// which frees the caller's buffer when a read comes up short; swapped into this machine's byte
/// order. The buffer grows only as data arrives, so that a header claiming gigabytes in a small
/// file is refused without allocating them.
std::vector<std::byte> readVolumeBytes(const fs::path& path, const nifti_image& nim, int64_t frame, std::size_t bytes) {
  const bool compressed = nifti_is_gzfile(nim.iname);
  znzFile in = znzopen(nim.iname, "rb", compressed);
  if (znz_isnull(in)) throw errorAbout(path.string(), std::string("cannot open its voxel data ") + nim.iname);
  const int64_t offset = nim.iname_offset + frame * int64_t(bytes);
  bool read = offset >= 0 && znzseek(in, znz_off_t(offset), SEEK_SET) >= 0;
  std::vector<std::byte> out;
  // A plain file's size says at once whether it holds them; a compressed one's is read to find out.
  std::error_code error;
  const auto fileBytes = fs::file_size(nim.iname, error);
  if (!compressed && !error && offset >= 0 && fileBytes >= std::uintmax_t(offset) + bytes) out.reserve(bytes);
  constexpr std::size_t kChunk = std::size_t(64) << 20;
  while (read && out.size() < bytes) {
    const std::size_t done = out.size(), next = std::min(bytes - done, kChunk);
    out.resize(done + next);
    read = znzread(out.data() + done, 1, next, in) == next;
  }
  znzclose(in);
  if (!read) throw errorAbout(path.string(), "voxel data is truncated or its compression is damaged");
  if (nim.byteorder != nifti_short_order() && nim.swapsize > 1)
    nifti_swap_Nbytes(int64_t(out.size()) / nim.swapsize, nim.swapsize, out.data());
  return out;
}

}  // namespace

bool isNiftiPath(const fs::path& path) {
  const std::string name = lower(path.filename().string());
  const auto endsWith = [&](const std::string& tail) {
    return name.size() > tail.size() && name.compare(name.size() - tail.size(), tail.size(), tail) == 0;
  };
  return endsWith(".nii") || endsWith(".nii.gz");
}

Scan readNifti(const fs::path& path, int frame) {
  // The C library trusts its header; a damaged one is read first in a child process.
  trialParseInChild(path.string(), [&] { readHeader(path); });
  const NiftiPtr nim = readHeader(path);
  const ScalarType stored = scalarTypeOf(path, nim->datatype);
  for (int a = 1; a <= 3; ++a)
    if (nim->dim[a] > (1 << 30)) throw errorAbout(path.string(), "dimension " + std::to_string(nim->dim[a]) + " is absurd");
  const openvdb::Coord dims(int(nim->nx), int(nim->ny), int(nim->nz));
  const std::size_t bytes = checkedArrayBytes(path.string(), dims, stored);
  const int64_t frames = nim->dim[0] >= 4 ? std::max<int64_t>(nim->nt, 1) : 1;
  if (frame < 0 || frame >= frames)
    throw errorAbout(path.string(), "--frame " + std::to_string(frame) + ": the file holds " + std::to_string(frames) +
                                        (frames == 1 ? " volume (frame 0)" : " volumes (frames 0 to " + std::to_string(frames - 1) + ")"));

  Scan scan;
  scan.dims = dims;
  scan.type = stored;
  scan.bytes = readVolumeBytes(path, *nim, frame, bytes);

  // Scaling as nibabel applies it: a slope of 0 (or not finite) means none.
  const double slope = nim->scl_slope, intercept = nim->scl_inter;
  VolumeInfo& info = scan.info;
  if (std::isfinite(slope) && slope != 0.0 && std::isfinite(intercept) && (slope != 1.0 || intercept != 0.0)) {
    // The stored values as floats (the conversion every scan's voxels take), then scaled.
    const std::size_t count = bytes / scalarSize(stored);
    std::vector<std::byte> scaled(count * sizeof(float));
    float* out = reinterpret_cast<float*>(scaled.data());
    scan.source().fill(0, dims.z(), out);
    for (std::size_t i = 0; i < count; ++i) out[i] = float(double(out[i]) * slope + intercept);
    scan.bytes = std::move(scaled);
    scan.type = ScalarType::F32;
    std::ostringstream s;
    s << "stored " << scalarTypeName(stored) << " x " << slope << " + " << intercept;
    info.attributes["scaling"] = s.str();
  }

  info.dims = dims;
  info.source = path.string();
  info.modality = "unknown";
  const double scale = millimetresPer(nim->xyz_units);
  const bool sform = nim->sform_code > 0, qform = nim->qform_code > 0;
  std::string from;
  if (sform && placeFromAffine(nim->sto_xyz, scale, info)) {
    from = std::string("sform (") + xformName(nim->sform_code) + ")";
  } else if (qform && placeFromAffine(nim->qto_xyz, scale, info)) {
    from = std::string("qform (") + xformName(nim->qform_code) + ")" + (sform ? "; the sform's axes are sheared" : "");
  } else if (sform || qform) {
    throw errorAbout(path.string(), "its affine's axes are sheared or degenerate; voxlens needs orthogonal axes");
  } else {
    // Neither form set (Analyze-style): the voxel grid alone, in no patient frame.
    for (int a = 0; a < 3; ++a) info.spacing[a] = std::abs(nim->pixdim[a + 1]) * scale > 0 ? std::abs(nim->pixdim[a + 1]) * scale : 1.0;
    from = "neither qform nor sform set: voxel sizes only, no patient frame";
  }
  if (sform || qform) info.frame = "LPS";
  info.attributes["affine_from"] = from;
  if (frames > 1) info.attributes["volume"] = std::to_string(frame) + " of " + std::to_string(frames) + " (--frame N)";
  info.attributes["format"] = "NIfTI-" + std::to_string(niftiVersion(path));
  return scan;
}

void writeNiftiLabelMap(const openvdb::MaskGrid& mask, const VolumeInfo& info, const fs::path& path) {
  if (!isNiftiPath(path)) throw errorAbout(path.string(), "a NIfTI label map is written as .nii or .nii.gz");
  const bool compressed = lower(path.extension().string()) == ".gz";
  const openvdb::Coord dims = info.dims;
  checkedArrayBytes(path.string(), dims, ScalarType::U8);

  // One label (1) where the mask is on, on the scan's own grid, so that the map overlays it.
  int64_t shape[8] = {3, dims.x(), dims.y(), dims.z(), 1, 1, 1, 1};
  const NiftiPtr nim(nifti_make_new_nim(shape, DT_UINT8, /*data_fill=*/1));
  if (!nim) throw errorAbout(path.string(), "cannot make a NIfTI image of " + std::to_string(dims.x()) + "x" +
                                                std::to_string(dims.y()) + "x" + std::to_string(dims.z()));
  auto* labels = static_cast<std::uint8_t*>(nim->data);
  for (auto voxel = mask.cbeginValueOn(); voxel; ++voxel) {
    const openvdb::CoordBBox box = voxel.getBoundingBox();
    for (auto it = box.begin(); it; ++it) {
      const openvdb::Coord c = *it;
      if (c.x() >= 0 && c.y() >= 0 && c.z() >= 0 && c.x() < dims.x() && c.y() < dims.y() && c.z() < dims.z())
        labels[size_t(c.x()) + size_t(dims.x()) * (size_t(c.y()) + size_t(dims.y()) * size_t(c.z()))] = 1;
    }
  }

  // The scan's LPS geometry as a RAS+ affine, stored as both sform and qform (scanner space), so
  // that every reader (ITK-SNAP, FSL, 3D Slicer, nibabel) places it alike.
  nifti_dmat44 ras;
  for (int row = 0; row < 4; ++row)
    for (int col = 0; col < 4; ++col) ras.m[row][col] = row == 3 ? (col == 3 ? 1.0 : 0.0) : 0.0;
  for (int row = 0; row < 3; ++row) {
    const double flip = row < 2 ? -1.0 : 1.0;
    for (int a = 0; a < 3; ++a) ras.m[row][a] = flip * info.orientation[row][a] * info.spacing[a];
    ras.m[row][3] = flip * info.origin[row];
  }
  nim->sto_xyz = ras;
  nim->sform_code = nim->qform_code = NIFTI_XFORM_SCANNER_ANAT;
  double dx, dy, dz;
  nifti_dmat44_to_quatern(ras, &nim->quatern_b, &nim->quatern_c, &nim->quatern_d, &nim->qoffset_x, &nim->qoffset_y,
                          &nim->qoffset_z, &dx, &dy, &dz, &nim->qfac);
  nim->qto_xyz = ras;
  nim->dx = nim->pixdim[1] = dx;
  nim->dy = nim->pixdim[2] = dy;
  nim->dz = nim->pixdim[3] = dz;
  nim->xyz_units = NIFTI_UNITS_MM;
  nim->intent_code = NIFTI_INTENT_LABEL;
  nim->cal_min = 0;
  nim->cal_max = 1;
  nim->nifti_type = NIFTI_FTYPE_NIFTI1_1;
  nim->iname_offset = 352;  // the 348-byte header and a 4-byte empty extension flag
  std::snprintf(nim->descrip, sizeof(nim->descrip), "voxlens selection");
  nifti_1_header header;
  if (nifti_convert_nim2n1hdr(nim.get(), &header) != 0) throw errorAbout(path.string(), "cannot make a NIfTI-1 header");

  writeFileAtomically(path, [&](const fs::path& tmp) {
    znzFile out = znzopen(tmp.c_str(), "wb", compressed ? 1 : 0);
    if (znz_isnull(out)) throw errorAbout(path.string(), "cannot open for writing");
    const char extender[4] = {0, 0, 0, 0};
    const size_t voxels = size_t(nim->nvox);
    const bool written = znzwrite(&header, sizeof header, 1, out) == 1 && znzwrite(extender, 1, 4, out) == 4 &&
                         znzwrite(nim->data, 1, voxels, out) == voxels;
    if (znzclose(out) != 0 || !written) throw errorAbout(path.string(), "write failed (disk full?)");
  });
}

void writeSelection(const Volume& volume, const openvdb::MaskGrid::Ptr& mask, const fs::path& path) {
  if (isNiftiPath(path)) return writeNiftiLabelMap(*mask, volume.info, path);
  Volume cut;
  cut.grid = valuesUnder(*volume.grid, *mask);
  cut.info = volume.info;
  cut.info.source = "selection of " + volume.info.source;
  cut.mask = mask;
  writeVolume(cut, path);
}

}  // namespace voxlens
