// The plant's compiled step, in C++: a handle on the plant's Pinocchio model and plain C functions that
// compiled (numba) kernels call directly, with no Python in between.
//
// A handle owns a copy of the plant's pinocchio::Model built in Python (fpr_sim/plant.py, handed over
// serialised), its Data and work arrays. The functions:
//   fpr_plant_accelerations  the 18 accelerations (ABA) at (q, v) under the drone wrenches: the inputs' wrench
//                            rows plus, with drag, the drag of eq. (42), built here and only here;
//   fpr_plant_rk4_step       one classical RK4 step: four stages of those accelerations;
//   fpr_plant_frames         forward kinematics, then the rotations and local velocities of the drone joints and
//                            of the platform's;
//   fpr_plant_contact_wrench the tool-scene contact wrench of the last RK4 step (contact.hpp), which the
//                            accelerations apply to the platform when a scene is set (set_contact), at every stage.
// Arrays are C-contiguous doubles; matrices row-major. Python registers the functions' addresses with
// LLVM under these names (fpr_sim/plant_step.py), so cached kernels link to them.
#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/algorithm/kinematics.hpp>
#include <pinocchio/multibody.hpp>
#include <pinocchio/serialization.hpp>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include "contact.hpp"

#include <cstdint>
#include <map>
#include <stdexcept>
#include <string>
#include <vector>

namespace py = pybind11;
using Vector = Eigen::VectorXd;

namespace {

struct PlantHandle {
  PlantHandle(const std::string& model_text, const std::vector<int>& drone_joints, int platform_joint)
      : drone_joints(drone_joints), frame_joints(drone_joints), platform_joint(platform_joint) {
    model.loadFromString(model_text);
    data = pinocchio::Data(model);
    frame_joints.push_back(platform_joint);
    for (int joint : frame_joints) {
      if (joint <= 0 || joint >= model.njoints) throw std::invalid_argument("joint id out of range");
    }
    fext.assign(model.njoints, pinocchio::Force::Zero());
    zero_tau = Vector::Zero(model.nv);
    stage_q = Vector::Zero(model.nq);
    stage_v = Vector::Zero(model.nv);
    y = Eigen::MatrixXd::Zero(4, model.nv);
  }

  // ABA at (q, v) with the drone wrenches in their joint frames: the constant rows (thrust and torques,
  // zero-order held) plus, with drag, eq. (42)'s wrench drag_map_t[i]^T v_joint (linear in the joint's local
  // spatial velocity, so re-evaluated at every stage; one 6 x 6 map per drone, as each has its own joint offset).
  template <typename Q, typename V>
  const Vector& accelerations(const Q& q, const V& v, const double* constant_wrenches, const double* drag_map_t, bool drag) {
    if (drag || contact.active()) pinocchio::forwardKinematics(model, data, q, v);
    for (std::size_t i = 0; i < drone_joints.size(); ++i) {
      Eigen::Matrix<double, 6, 1> wrench = Eigen::Map<const Eigen::Matrix<double, 6, 1>>(constant_wrenches + 6 * i);
      Eigen::Map<const Eigen::Matrix<double, 6, 6, Eigen::RowMajor>> drag_t(drag_map_t + 36 * i);
      if (drag) wrench.noalias() += drag_t.transpose() * data.v[drone_joints[i]].toVector();
      fext[drone_joints[i]] = pinocchio::Force(wrench);
    }
    if (contact.active()) fext[platform_joint] = contact.wrench(data.oMi[platform_joint], data.v[platform_joint]);
    return pinocchio::aba(model, data, q, v, zero_tau, fext, pinocchio::Convention::WORLD);
  }

  std::vector<int> drone_joints;
  std::vector<int> frame_joints;  // the drone joints, then the platform's: the bodies of fpr_plant_frames
  int platform_joint;
  fpr_contact::Contact contact;  // inactive (skipped) without a tool and a non-empty scene
  Eigen::Matrix<double, 6, 1> contact_wrench = Eigen::Matrix<double, 6, 1>::Zero();  // the last step's, RK4-weighted
  pinocchio::Model model;
  pinocchio::Data data;
  pinocchio::container::aligned_vector<pinocchio::Force> fext;
  Vector zero_tau, stage_q, stage_v;
  Eigen::MatrixXd y;  // RK4 stage accelerations a1..a4
};

}  // namespace

extern "C" {

// a_out = the accelerations at (q, v) under the drone wrenches (see PlantHandle::accelerations).
void fpr_plant_accelerations(void* handle, const double* q, const double* v, const double* constant_wrenches,
                             const double* drag_map_t, std::int64_t drag, double* a_out) {
  PlantHandle& self = *static_cast<PlantHandle*>(handle);
  const Eigen::Index n = self.model.nv;
  Eigen::Map<Vector>(a_out, n) = self.accelerations(Eigen::Map<const Vector>(q, self.model.nq),
                                                    Eigen::Map<const Vector>(v, n), constant_wrenches, drag_map_t,
                                                    drag != 0);
}

// (q, v) advanced by h with the drone wrenches held in their joint frames; returns the squared
// norm of the result (non-finite: a failed step). q_out, v_out may not alias q, v.
double fpr_plant_rk4_step(void* handle, const double* q, const double* v, const double* constant_wrenches,
                          const double* drag_map_t, std::int64_t drag, double h, double* q_out, double* v_out) {
  PlantHandle& self = *static_cast<PlantHandle*>(handle);
  const Eigen::Index n = self.model.nv;
  Eigen::Map<const Vector> q0(q, n), v0(v, n);
  auto& y = self.y;
  self.stage_q = q0;
  self.stage_v = v0;
  const double half = 0.5 * h;
  for (int k = 0; k < 4; ++k) {
    y.row(k) = self.accelerations(self.stage_q, self.stage_v, constant_wrenches, drag_map_t, drag != 0).transpose();
    if (self.contact.active()) {  // the wrench the step's update applies: the stages' with RK4's weights
      const double weight = (k == 0 || k == 3 ? 1.0 : 2.0) / 6.0;
      if (k == 0) self.contact_wrench.setZero();
      self.contact_wrench += weight * self.contact.world_wrench();
    }
    // x + h/2 k1, x + h/2 k2, x + h k3 (q' = v, v' = a)
    if (k == 0) {
      self.stage_q = q0 + half * v0;
      self.stage_v = v0 + half * y.row(0).transpose();
    } else if (k == 1) {
      self.stage_q = q0 + half * v0 + (half * half) * y.row(0).transpose();
      self.stage_v = v0 + half * y.row(1).transpose();
    } else if (k == 2) {
      self.stage_q = q0 + h * v0 + (half * h) * y.row(1).transpose();
      self.stage_v = v0 + h * y.row(2).transpose();
    }
  }
  // x + h/6 (k1 + 2 k2 + 2 k3 + k4)
  Eigen::Map<Vector> q_new(q_out, n), v_new(v_out, n);
  q_new = q0 + h * v0 + (h * h / 6.0) * (y.row(0) + y.row(1) + y.row(2)).transpose();
  v_new = v0 + (h / 6.0) * (y.row(0) + 2.0 * y.row(1) + 2.0 * y.row(2) + y.row(3)).transpose();
  return q_new.squaredNorm() + v_new.squaredNorm();
}

// Forward kinematics at (q, v); rotations (bodies x 3 x 3, row-major) and local spatial velocities
// (bodies x 6, linear then angular) of the drone joints, then of the platform joint (bodies = drones + 1).
void fpr_plant_frames(void* handle, const double* q, const double* v, double* rotations, double* velocities) {
  PlantHandle& self = *static_cast<PlantHandle*>(handle);
  pinocchio::forwardKinematics(self.model, self.data, Eigen::Map<const Vector>(q, self.model.nq),
                               Eigen::Map<const Vector>(v, self.model.nv));
  for (std::size_t i = 0; i < self.frame_joints.size(); ++i) {
    Eigen::Map<Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(rotations + 9 * i) =
        self.data.oMi[self.frame_joints[i]].rotation();
    Eigen::Map<Eigen::Matrix<double, 6, 1>>(velocities + 6 * i) = self.data.v[self.frame_joints[i]].toVector();
  }
}

// out (6) = the contact wrench of the last RK4 step: force, then torque about the tool frame's origin, world frame
// (the stages' wrenches with RK4's weights); zeros without contact.
void fpr_plant_contact_wrench(void* handle, double* out) {
  Eigen::Map<Eigen::Matrix<double, 6, 1>> wrench(out);
  wrench = static_cast<PlantHandle*>(handle)->contact_wrench;
}

}  // extern "C"

PYBIND11_MODULE(_plant_step, module) {
  module.doc() = "The plant's Pinocchio handle and the C functions its compiled step calls (src/plant_step.cpp).";
  // The serialised model comes from the Python `pinocchio`: it must be the Pinocchio built against.
  module.attr("pinocchio_version") = PINOCCHIO_VERSION;
  py::class_<PlantHandle>(module, "PlantHandle")
      .def(py::init<const std::string&, const std::vector<int>&, int>(), py::arg("model_text"),
           py::arg("drone_joints"), py::arg("platform_joint"))
      .def_property_readonly("address", [](PlantHandle& self) { return reinterpret_cast<std::uintptr_t>(&self); })
      .def(
          "set_joint_placement",
          [](PlantHandle& self, int joint, py::array_t<double, py::array::c_style | py::array::forcecast> rotation,
             py::array_t<double, py::array::c_style | py::array::forcecast> translation) {
            if (joint <= 0 || joint >= self.model.njoints) throw std::invalid_argument("joint id out of range");
            if (rotation.size() != 9 || translation.size() != 3) throw std::invalid_argument("expected 3x3 and 3");
            Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>> r(rotation.data());
            Eigen::Map<const Eigen::Vector3d> t(translation.data());
            self.model.jointPlacements[joint] = pinocchio::SE3(r, t);
          },
          py::arg("joint"), py::arg("rotation"), py::arg("translation"),
          "Mirror a joint placement changed on the Python model (the plant's charts).")
      .def(
          "set_contact",
          [](PlantHandle& self, const std::vector<double>& tool, const std::vector<double>& planes,
             const std::vector<double>& holes, const std::vector<double>& law) {
            self.contact.set(tool, planes, holes, law);
            self.contact_wrench.setZero();
          },
          py::arg("tool"), py::arg("planes"), py::arg("holes"), py::arg("law"),
          "The tool (in the platform joint's frame) and the scene the accelerations apply the contact of "
          "(contact.hpp gives the layouts); an empty scene or no tool switches the contact off.")
      .def(
          "contact_wrench_at",
          [](PlantHandle& self, py::array_t<double, py::array::c_style | py::array::forcecast> q,
             py::array_t<double, py::array::c_style | py::array::forcecast> v) {
            if (q.size() != self.model.nq || v.size() != self.model.nv) throw std::invalid_argument("expected q, v");
            std::vector<double> wrench(6, 0.0);
            if (!self.contact.active()) return wrench;
            pinocchio::forwardKinematics(self.model, self.data, Eigen::Map<const Vector>(q.data(), self.model.nq),
                                         Eigen::Map<const Vector>(v.data(), self.model.nv));
            self.contact.wrench(self.data.oMi[self.platform_joint], self.data.v[self.platform_joint]);
            Eigen::Map<Eigen::Matrix<double, 6, 1>>(wrench.data()) = self.contact.world_wrench();
            return wrench;
          },
          py::arg("q"), py::arg("v"),
          "The contact wrench at the internal (q, v): force, then torque about the tool frame's origin, world frame.")
      .def_property_readonly("contact_wrench", [](const PlantHandle& self) {
        return std::vector<double>(self.contact_wrench.data(), self.contact_wrench.data() + 6);
      });
  module.def("symbols", [] {
    return std::map<std::string, std::uintptr_t>{
        {"fpr_plant_accelerations", reinterpret_cast<std::uintptr_t>(&fpr_plant_accelerations)},
        {"fpr_plant_rk4_step", reinterpret_cast<std::uintptr_t>(&fpr_plant_rk4_step)},
        {"fpr_plant_frames", reinterpret_cast<std::uintptr_t>(&fpr_plant_frames)},
        {"fpr_plant_contact_wrench", reinterpret_cast<std::uintptr_t>(&fpr_plant_contact_wrench)}};
  }, "name -> address of the C functions, for LLVM's symbol table.");
}
