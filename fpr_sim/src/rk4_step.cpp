// One classical RK4 step of the fpr plant (fpr_sim/plant.py) on Pinocchio's ABA, as a Python extension.
//
// The model is the Python plant's own pinocchio::Model, handed over serialised, so that it is
// built in one place; Plant.step calls `step` once per control period. Python owns the state
// layout, the charts and the input checks; this file does only what costs time per step:
// four stages of forward kinematics, drone wrenches (thrust, torques, the drag of eq. 42) and ABA.
#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/algorithm/kinematics.hpp>
#include <pinocchio/multibody.hpp>
#include <pinocchio/serialization.hpp>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <stdexcept>
#include <string>
#include <vector>

namespace py = pybind11;
using Vector = Eigen::VectorXd;
using Wrenches = Eigen::Matrix<double, Eigen::Dynamic, 6, Eigen::RowMajor>;
using Map6 = Eigen::Map<const Eigen::Matrix<double, 6, 6, Eigen::RowMajor>>;
using InArray = py::array_t<double, py::array::c_style | py::array::forcecast>;
using OutArray = py::array_t<double, py::array::c_style>;

namespace {

const double* checked(const InArray& array, py::ssize_t size, const char* name) {
  if (array.size() != size) {
    throw std::invalid_argument(std::string(name) + " must hold " + std::to_string(size) + " numbers");
  }
  return array.data();
}

class Rk4Stepper {
 public:
  Rk4Stepper(const std::string& model_text, const std::vector<int>& drone_joints) : drone_joints_(drone_joints) {
    model_.loadFromString(model_text);
    data_ = pinocchio::Data(model_);
    for (int joint : drone_joints_) {
      if (joint <= 0 || joint >= model_.njoints) throw std::invalid_argument("drone joint id out of range");
    }
    fext_.assign(model_.njoints, pinocchio::Force::Zero());
    zero_tau_ = Vector::Zero(model_.nv);
    y_ = Eigen::MatrixXd::Zero(6, model_.nv);
    stage_q_ = Vector::Zero(model_.nq);
    stage_v_ = Vector::Zero(model_.nv);
  }

  // The charts of the Python plant move joints by changing their placements; mirror them here.
  void set_joint_placement(int joint, const InArray& rotation, const InArray& translation) {
    if (joint <= 0 || joint >= model_.njoints) throw std::invalid_argument("joint id out of range");
    Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>> r(checked(rotation, 9, "rotation"));
    Eigen::Map<const Eigen::Vector3d> t(checked(translation, 3, "translation"));
    model_.jointPlacements[joint] = pinocchio::SE3(r, t);
  }

  // Advance (q, v) by h with the drone wrenches held in their joint frames (rows of
  // `constant_wrenches`), plus, with `drag`, the drag wrench drag_map_t^T v_joint at each stage.
  // Writes q_out, v_out; returns the squared norm of the new state (non-finite: a bad step).
  double step(const InArray& q, const InArray& v, const InArray& constant_wrenches, const InArray& drag_map_t,
              bool drag, double h, OutArray q_out, OutArray v_out) {
    const py::ssize_t n = model_.nv, drones = static_cast<py::ssize_t>(drone_joints_.size());
    Eigen::Map<const Vector> q0(checked(q, n, "q"), n), v0(checked(v, n, "v"), n);
    Eigen::Map<const Wrenches> constant(checked(constant_wrenches, 6 * drones, "constant_wrenches"), drones, 6);
    Map6 drag_t(checked(drag_map_t, 36, "drag_map_t"));
    if (q_out.size() != n || v_out.size() != n) throw std::invalid_argument("q_out and v_out must hold nv numbers");
    {
      py::gil_scoped_release release;  // pure C++ from here: other Python threads may run
      y_.row(0) = q0.transpose();
      y_.row(1) = v0.transpose();
      stage_q_ = q0;
      stage_v_ = v0;
      const double half = 0.5 * h;
      for (int k = 0; k < 4; ++k) {
        apply_wrenches(constant, drag_t, drag);
        y_.row(2 + k) = pinocchio::aba(model_, data_, stage_q_, stage_v_, zero_tau_, fext_,
                                       pinocchio::Convention::WORLD).transpose();
        // x + h/2 k1, x + h/2 k2, x + h k3 (q' = v, v' = a)
        if (k == 0) {
          stage_q_ = q0 + half * v0;
          stage_v_ = v0 + half * y_.row(2).transpose();
        } else if (k == 1) {
          stage_q_ = q0 + half * v0 + (half * half) * y_.row(2).transpose();
          stage_v_ = v0 + half * y_.row(3).transpose();
        } else if (k == 2) {
          stage_q_ = q0 + h * v0 + (half * h) * y_.row(3).transpose();
          stage_v_ = v0 + h * y_.row(4).transpose();
        }
      }
      // x + h/6 (k1 + 2 k2 + 2 k3 + k4)
      Eigen::Map<Vector> q_new(q_out.mutable_data(), n), v_new(v_out.mutable_data(), n);
      q_new = q0 + h * v0 + (h * h / 6.0) * (y_.row(2) + y_.row(3) + y_.row(4)).transpose();
      v_new = v0 + (h / 6.0) * (y_.row(2) + 2.0 * y_.row(3) + 2.0 * y_.row(4) + y_.row(5)).transpose();
      return q_new.squaredNorm() + v_new.squaredNorm();
    }
  }

 private:
  void apply_wrenches(const Eigen::Map<const Wrenches>& constant, const Map6& drag_t, bool drag) {
    if (drag) pinocchio::forwardKinematics(model_, data_, stage_q_, stage_v_);
    for (std::size_t i = 0; i < drone_joints_.size(); ++i) {
      Eigen::Matrix<double, 6, 1> wrench = constant.row(static_cast<Eigen::Index>(i)).transpose();
      if (drag) wrench.noalias() += drag_t.transpose() * data_.v[drone_joints_[i]].toVector();
      fext_[drone_joints_[i]] = pinocchio::Force(wrench);
    }
  }

  std::vector<int> drone_joints_;
  pinocchio::Model model_;
  pinocchio::Data data_;
  pinocchio::container::aligned_vector<pinocchio::Force> fext_;
  Vector zero_tau_, stage_q_, stage_v_;
  Eigen::MatrixXd y_;  // rows q, v, a1..a4
};

}  // namespace

PYBIND11_MODULE(_rk4_step, module) {
  module.doc() = "One RK4 step of the fpr plant on Pinocchio's ABA (see fpr_sim/src/rk4_step.cpp).";
  py::class_<Rk4Stepper>(module, "Rk4Stepper")
      .def(py::init<const std::string&, const std::vector<int>&>(), py::arg("model_text"), py::arg("drone_joints"))
      .def("set_joint_placement", &Rk4Stepper::set_joint_placement, py::arg("joint"), py::arg("rotation"),
           py::arg("translation"))
      .def("step", &Rk4Stepper::step, py::arg("q"), py::arg("v"), py::arg("constant_wrenches"),
           py::arg("drag_map_t"), py::arg("drag"), py::arg("h"), py::arg("q_out"), py::arg("v_out"));
}
