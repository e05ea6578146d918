// The module `voxlens._voxlens`: voxlens' errors as voxlens.Error, and the bindings.
#include "Bindings.h"

#include <voxlens/sparse/Error.h>

namespace voxlens::python {

Progress progressFrom(const py::object& callback) {
  if (callback.is_none()) return {};
  return [callback](double fraction) {
    py::gil_scoped_acquire gil;
    callback(fraction);
  };
}

}  // namespace voxlens::python

PYBIND11_MODULE(_voxlens, m) {
  namespace py = pybind11;
  m.doc() = "voxlens: explore volumetric scans without being blinded by occlusion";
  m.attr("__version__") = VOXLENS_VERSION;
  // The one-line messages the CLI prints, as a ValueError of voxlens' own.
  static py::exception<voxlens::Error> error(m, "Error", PyExc_ValueError);
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const voxlens::Error& e) {
      error(e.what());
    }
  });
  voxlens::python::bindVolumes(m);
  voxlens::python::bindRendering(m);
}
