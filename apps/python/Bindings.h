// Shared pieces of the Python bindings: the Python side of a volume, progress callbacks, and
// the two halves of the module (volumes and files; cameras, rendering and meshes).
#pragma once

#include <voxlens/render/Raycaster.h>
#include <voxlens/sparse/Progress.h>
#include <voxlens/sparse/Volume.h>

#include <pybind11/pybind11.h>

#include <memory>
#include <mutex>
#include <optional>
#include <string>

namespace voxlens::python {

namespace py = pybind11;

/// A volume as Python holds it: the library's Volume, never changed once made (images,
/// meshes and arrays made from it are copies), and the raycaster of its last render, kept while
/// the transfer function stays the same (the skip structures cost more than a frame).
class PyVolume {
 public:
  explicit PyVolume(Volume volume) : volume_(std::move(volume)) {}
  const Volume& volume() const { return volume_; }
  /// The raycaster, made on first use, with whatever transfer function it last had (call with
  /// the GIL released and renderLock() held).
  const Raycaster& raycaster();
  /// The raycaster with this transfer function.
  const Raycaster& raycaster(const TransferFunction& tf);
  /// The world bounds of what can be seen (Raycaster::worldBounds, which walks the whole tree),
  /// found once.
  const openvdb::BBoxd& worldBounds();
  std::mutex& renderLock() { return renderLock_; }

 private:
  Volume volume_;
  std::unique_ptr<Raycaster> raycaster_;
  std::string tfJson_;
  std::optional<openvdb::BBoxd> worldBounds_;
  std::mutex renderLock_;
};

/// A Python callable (or None) as a Progress: it hears fractions 0..1 with the GIL held, and an
/// exception it raises (KeyboardInterrupt in a notebook) ends the job.
Progress progressFrom(const py::object& callback);

void bindVolumes(py::module_& m);
void bindRendering(py::module_& m);

}  // namespace voxlens::python
