// The Pinocchio calls of the per-step kernels, in C++: a model handle and plain C functions that
// compiled (numba) kernels call directly, with no Python in between.
//
// A handle owns a copy of a pinocchio::Model built in Python (handed over serialised, so every
// model is built in one place), its Data and work arrays. The functions:
//   fpr_rk4_step     one classical RK4 step of a plant (four stages of forward kinematics, drone
//                    wrenches with the drag of eq. 42, ABA), fpr_sim/plant.py;
//   fpr_drone_frames forward kinematics, then the drone joints' rotations and local velocities;
//   fpr_rnea         M(q) a + c(q, v) by RNEA, the left side of eq. 22;
//   fpr_tip_jacobian the stacked linear rows of the tip frames' Jacobians (J of eq. 10);
//   fpr_aba          M(q)^-1 (tau - c(q, v)) by ABA, eq. 22 solved for the accelerations.
// Arrays are C-contiguous doubles; matrices row-major. Python registers the functions' addresses
// with LLVM under these names (fpr_control/pinocchio_bridge.py), so cached kernels link to them.
#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/jacobian.hpp>
#include <pinocchio/algorithm/kinematics.hpp>
#include <pinocchio/algorithm/rnea.hpp>
#include <pinocchio/multibody.hpp>
#include <pinocchio/serialization.hpp>
#include <pybind11/numpy.h>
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
  Handle(const std::string& model_text, const std::vector<int>& drone_joints, const std::vector<int>& tip_frames)
      : drone_joints(drone_joints) {
    model.loadFromString(model_text);
    data = pinocchio::Data(model);
    for (int joint : drone_joints) {
      if (joint <= 0 || joint >= model.njoints) throw std::invalid_argument("drone joint id out of range");
    }
    for (int frame : tip_frames) {
      if (frame < 0 || frame >= static_cast<int>(model.nframes)) throw std::invalid_argument("frame id out of range");
      this->tip_frames.push_back(static_cast<pinocchio::FrameIndex>(frame));
    }
    fext.assign(model.njoints, pinocchio::Force::Zero());
    zero_tau = Vector::Zero(model.nv);
    stage_q = Vector::Zero(model.nq);
    stage_v = Vector::Zero(model.nv);
    y = Eigen::MatrixXd::Zero(6, model.nv);
    frame_jacobian = pinocchio::Data::Matrix6x::Zero(6, model.nv);
  }

  // Drone wrenches at (stage_q, stage_v): the constant rows plus, with drag, drag_map_t^T v_joint.
  void apply_wrenches(const double* constant_wrenches, const double* drag_map_t, bool drag) {
    if (drag) pinocchio::forwardKinematics(model, data, stage_q, stage_v);
    Eigen::Map<const Eigen::Matrix<double, 6, 6, Eigen::RowMajor>> drag_t(drag_map_t);
    for (std::size_t i = 0; i < drone_joints.size(); ++i) {
      Eigen::Matrix<double, 6, 1> wrench = Eigen::Map<const Eigen::Matrix<double, 6, 1>>(constant_wrenches + 6 * i);
      if (drag) wrench.noalias() += drag_t.transpose() * data.v[drone_joints[i]].toVector();
      fext[drone_joints[i]] = pinocchio::Force(wrench);
    }
  }

  std::vector<int> drone_joints;
  std::vector<pinocchio::FrameIndex> tip_frames;
  pinocchio::Model model;
  pinocchio::Data data;
  pinocchio::container::aligned_vector<pinocchio::Force> fext;
  Vector zero_tau, stage_q, stage_v;
  Eigen::MatrixXd y;  // RK4 rows: q, v, a1..a4
  pinocchio::Data::Matrix6x frame_jacobian;
};

}  // namespace

extern "C" {

// (q, v) advanced by h with the drone wrenches held in their joint frames; returns the squared
// norm of the result (non-finite: a failed step). q_out, v_out may not alias q, v.
double fpr_rk4_step(void* handle, const double* q, const double* v, const double* constant_wrenches,
                    const double* drag_map_t, std::int64_t drag, double h, double* q_out, double* v_out) {
  Handle& self = *static_cast<Handle*>(handle);
  const Eigen::Index n = self.model.nv;
  Eigen::Map<const Vector> q0(q, n), v0(v, n);
  auto& y = self.y;
  self.stage_q = q0;
  self.stage_v = v0;
  const double half = 0.5 * h;
  for (int k = 0; k < 4; ++k) {
    self.apply_wrenches(constant_wrenches, drag_map_t, drag != 0);
    y.row(2 + k) = pinocchio::aba(self.model, self.data, self.stage_q, self.stage_v, self.zero_tau, self.fext,
                                  pinocchio::Convention::WORLD).transpose();
    // x + h/2 k1, x + h/2 k2, x + h k3 (q' = v, v' = a)
    if (k == 0) {
      self.stage_q = q0 + half * v0;
      self.stage_v = v0 + half * y.row(2).transpose();
    } else if (k == 1) {
      self.stage_q = q0 + half * v0 + (half * half) * y.row(2).transpose();
      self.stage_v = v0 + half * y.row(3).transpose();
    } else if (k == 2) {
      self.stage_q = q0 + h * v0 + (half * h) * y.row(3).transpose();
      self.stage_v = v0 + h * y.row(4).transpose();
    }
  }
  // x + h/6 (k1 + 2 k2 + 2 k3 + k4)
  Eigen::Map<Vector> q_new(q_out, n), v_new(v_out, n);
  q_new = q0 + h * v0 + (h * h / 6.0) * (y.row(2) + y.row(3) + y.row(4)).transpose();
  v_new = v0 + (h / 6.0) * (y.row(2) + 2.0 * y.row(3) + 2.0 * y.row(4) + y.row(5)).transpose();
  return q_new.squaredNorm() + v_new.squaredNorm();
}

// Forward kinematics at (q, v); rotations (drones x 3 x 3, row-major) and local spatial velocities
// (drones x 6, linear then angular) of the drone joints.
void fpr_drone_frames(void* handle, const double* q, const double* v, double* rotations, double* velocities) {
  Handle& self = *static_cast<Handle*>(handle);
  pinocchio::forwardKinematics(self.model, self.data, Eigen::Map<const Vector>(q, self.model.nq),
                               Eigen::Map<const Vector>(v, self.model.nv));
  for (std::size_t i = 0; i < self.drone_joints.size(); ++i) {
    Eigen::Map<Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(rotations + 9 * i) =
        self.data.oMi[self.drone_joints[i]].rotation();
    Eigen::Map<Eigen::Matrix<double, 6, 1>>(velocities + 6 * i) = self.data.v[self.drone_joints[i]].toVector();
  }
}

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
      .def(py::init<const std::string&, const std::vector<int>&, const std::vector<int>&>(), py::arg("model_text"),
           py::arg("drone_joints") = std::vector<int>(), py::arg("tip_frames") = std::vector<int>())
      .def_property_readonly("address", [](Handle& self) { return reinterpret_cast<std::uintptr_t>(&self); })
      .def(
          "set_joint_placement",
          [](Handle& self, int joint, py::array_t<double, py::array::c_style | py::array::forcecast> rotation,
             py::array_t<double, py::array::c_style | py::array::forcecast> translation) {
            if (joint <= 0 || joint >= self.model.njoints) throw std::invalid_argument("joint id out of range");
            if (rotation.size() != 9 || translation.size() != 3) throw std::invalid_argument("expected 3x3 and 3");
            Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>> r(rotation.data());
            Eigen::Map<const Eigen::Vector3d> t(translation.data());
            self.model.jointPlacements[joint] = pinocchio::SE3(r, t);
          },
          py::arg("joint"), py::arg("rotation"), py::arg("translation"),
          "Mirror a joint placement changed on the Python model (the plant's charts).");
  module.def("symbols", [] {
    return std::map<std::string, std::uintptr_t>{
        {"fpr_rk4_step", reinterpret_cast<std::uintptr_t>(&fpr_rk4_step)},
        {"fpr_drone_frames", reinterpret_cast<std::uintptr_t>(&fpr_drone_frames)},
        {"fpr_rnea", reinterpret_cast<std::uintptr_t>(&fpr_rnea)},
        {"fpr_tip_jacobian", reinterpret_cast<std::uintptr_t>(&fpr_tip_jacobian)},
        {"fpr_aba", reinterpret_cast<std::uintptr_t>(&fpr_aba)}};
  }, "name -> address of the C functions, for LLVM's symbol table.");
}
