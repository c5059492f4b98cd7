// The Pinocchio calls of the controller's per-step kernels, in C++: a model handle and plain C
// functions that compiled (numba) kernels call directly, with no Python in between. (The plant's step
// is fpr_sim's own: fpr_sim/src/plant_step.cpp.)
//
// A handle owns a copy of a pinocchio::Model built in Python (handed over serialised, so every
// model is built in one place: fpr_control/reduced_model.py), its Data and work arrays. The functions:
//   fpr_rnea         M(q) a + c(q, v) by RNEA, the left side of eq. 22;
//   fpr_tip_jacobian the stacked linear rows of the tip frames' Jacobians (J of eq. 10);
//   fpr_aba          M(q)^-1 (tau - c(q, v)) by ABA, eq. 22 solved for the accelerations.
// Arrays are C-contiguous doubles; matrices row-major. Python registers the functions' addresses
// with LLVM under these names (fpr_control/pinocchio_bridge.py), so cached kernels link to them.
#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/jacobian.hpp>
#include <pinocchio/algorithm/rnea.hpp>
#include <pinocchio/multibody.hpp>
#include <pinocchio/serialization.hpp>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cstdint>
#include <map>
#include <stdexcept>
#include <string>
#include <vector>

namespace py = pybind11;
using Vector = Eigen::VectorXd;
using RowMajor = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

namespace {

struct Handle {
  Handle(const std::string& model_text, const std::vector<int>& tip_frames) {
    model.loadFromString(model_text);
    data = pinocchio::Data(model);
    for (int frame : tip_frames) {
      if (frame < 0 || frame >= static_cast<int>(model.nframes)) throw std::invalid_argument("frame id out of range");
      this->tip_frames.push_back(static_cast<pinocchio::FrameIndex>(frame));
    }
    frame_jacobian = pinocchio::Data::Matrix6x::Zero(6, model.nv);
  }

  std::vector<pinocchio::FrameIndex> tip_frames;
  pinocchio::Model model;
  pinocchio::Data data;
  pinocchio::Data::Matrix6x frame_jacobian;
};

}  // namespace

extern "C" {

// out = M(q) a + c(q, v): Pinocchio's RNEA.
void fpr_rnea(void* handle, const double* q, const double* v, const double* a, double* out) {
  Handle& self = *static_cast<Handle*>(handle);
  const Eigen::Index n = self.model.nv;
  Eigen::Map<Vector>(out, n) = pinocchio::rnea(self.model, self.data, Eigen::Map<const Vector>(q, self.model.nq),
                                               Eigen::Map<const Vector>(v, n), Eigen::Map<const Vector>(a, n));
}

// out (3 * tips x nv, row-major): the linear rows of each tip frame's Jacobian, LOCAL_WORLD_ALIGNED.
void fpr_tip_jacobian(void* handle, const double* q, double* out) {
  Handle& self = *static_cast<Handle*>(handle);
  const Eigen::Index n = self.model.nv;
  pinocchio::computeJointJacobians(self.model, self.data, Eigen::Map<const Vector>(q, self.model.nq));
  Eigen::Map<RowMajor> stacked(out, 3 * static_cast<Eigen::Index>(self.tip_frames.size()), n);
  for (std::size_t i = 0; i < self.tip_frames.size(); ++i) {
    self.frame_jacobian.setZero();
    pinocchio::getFrameJacobian(self.model, self.data, self.tip_frames[i], pinocchio::LOCAL_WORLD_ALIGNED,
                                self.frame_jacobian);
    stacked.middleRows(3 * static_cast<Eigen::Index>(i), 3) = self.frame_jacobian.topRows(3);
  }
}

// out = M(q)^-1 (tau - c(q, v)): Pinocchio's ABA.
void fpr_aba(void* handle, const double* q, const double* v, const double* tau, double* out) {
  Handle& self = *static_cast<Handle*>(handle);
  const Eigen::Index n = self.model.nv;
  Eigen::Map<Vector>(out, n) = pinocchio::aba(self.model, self.data, Eigen::Map<const Vector>(q, self.model.nq),
                                              Eigen::Map<const Vector>(v, n), Eigen::Map<const Vector>(tau, n));
}

}  // extern "C"

PYBIND11_MODULE(_pinocchio_bridge, module) {
  module.doc() = "Pinocchio model handles and the C functions compiled kernels call (src/pinocchio_bridge.cpp).";
  // The serialised models come from the Python `pinocchio`: it must be the Pinocchio built against.
  module.attr("pinocchio_version") = PINOCCHIO_VERSION;
  py::class_<Handle>(module, "Handle")
      .def(py::init<const std::string&, const std::vector<int>&>(), py::arg("model_text"),
           py::arg("tip_frames") = std::vector<int>())
      .def_property_readonly("address", [](Handle& self) { return reinterpret_cast<std::uintptr_t>(&self); });
  module.def("symbols", [] {
    return std::map<std::string, std::uintptr_t>{
        {"fpr_rnea", reinterpret_cast<std::uintptr_t>(&fpr_rnea)},
        {"fpr_tip_jacobian", reinterpret_cast<std::uintptr_t>(&fpr_tip_jacobian)},
        {"fpr_aba", reinterpret_cast<std::uintptr_t>(&fpr_aba)}};
  }, "name -> address of the C functions, for LLVM's symbol table.");
}
