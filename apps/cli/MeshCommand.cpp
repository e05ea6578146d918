// voxlens mesh: the marching-cubes isosurface to a mesh file, and its facts.
#include "Command.h"

#include <CLI/CLI.hpp>
#include <voxlens/render/Mesh.h>

#include <iomanip>
#include <iostream>

namespace voxlens::cli {

namespace fs = std::filesystem;

namespace {

/// The options and the job of `voxlens mesh`.
class MeshCommand final : public Command {
 public:
  explicit MeshCommand(CLI::App& cli) {
    meshCmd = cli.add_subcommand("mesh", "Marching-cubes isosurface of a .vdb to a mesh file");
    meshCmd->add_option("input", meshIn, ".vdb volume")->required();
    meshCmd->add_option("--iso", meshIso, "iso-value, in the volume's units")->required();
    meshCmd->add_option("--mask", meshMask, "a .vdb selection: only the object under its active voxels");
    meshCmd->add_option("--region", meshRegion, "index box X0 Y0 Z0 X1 Y1 Z1")->expected(6);
    meshCmd->add_flag("--close", meshClose, "cap the surface where objects meet the scan's faces (for printing); by default it ends open there, as VTK's");
    meshCmd->add_option("-o,--output", meshOut, "output .ply | .obj | .stl | .vtp")->required();
    app = meshCmd;
  }

  int run() override {
    refuseBadOutput(meshOut, {meshIn, meshMask});
    const Volume volume = readVolume(meshIn);
    IsosurfaceOptions options;
    openvdb::MaskGrid::Ptr mask;
    if (!meshMask.empty()) {
      mask = readMask(meshMask);
      options.mask = mask.get();
    }
    if (!meshRegion.empty())
      options.region = openvdb::CoordBBox(openvdb::Coord(meshRegion[0], meshRegion[1], meshRegion[2]),
                                          openvdb::Coord(meshRegion[3], meshRegion[4], meshRegion[5]));
    if (!meshClose) options.domain = scanDomain(volume.info);
    options.progress = progressBar("meshing", false);
    const Mesh mesh = extractIsosurface(*volume.grid, meshIso, options);
    if (mesh.triangles.empty()) throw Error(emptySurfaceMessage(volume.info, meshIso));
    writeMesh(mesh, meshOut);
    const MeshFacts facts = meshFacts(mesh);
    std::cout << std::setprecision(6) << "wrote " << meshOut.string() << "\n"
              << "points     " << withThousands(facts.points) << "\n"
              << "triangles  " << withThousands(facts.triangles) << "\n"
              << "area       " << facts.area << " mm^2\n";
    if (facts.closed) std::cout << "volume     " << facts.volume << " mm^3 (" << facts.volume / 1000.0 << " ml), closed\n";
    else std::cout << "volume     open surface (" << withThousands(facts.openEdges) << " open edges)\n";
    std::cout << "bounds     " << facts.bounds.min() << " .. " << facts.bounds.max() << " mm\n";
    return 0;
  }

 private:
  CLI::App* meshCmd = nullptr;
  fs::path meshIn, meshOut, meshMask;
  float meshIso = 0.0f;
  std::vector<int> meshRegion;
  bool meshClose = false;
};

}  // namespace

std::unique_ptr<Command> meshCommand(CLI::App& cli) { return std::make_unique<MeshCommand>(cli); }

}  // namespace voxlens::cli
