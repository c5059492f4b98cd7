// The tool-scene contact of the plant's step: the compliant contact wrench on the platform body at one state.
//
// The model (docs/interaction.md; the scene's layout: fpr_sim/plant/scene.py, the tool's: fpr_sim/plant/plant.py):
// the tool is a set of sample points of the platform body, each with a radius: a sphere tool is its centre with
// the sphere's radius; a peg is two rings of kRingPoints points on the rims of its end faces (radius 0), and, for
// each hole, the points of its side at the depths of the hole's entry edges (the edge-on-side contact of a
// jamming peg). Each point is tested against each plane and hole block by a closed-form signed distance (a
// half-space; a block is a box intersected with a solid of revolution: the half-space below the entry face minus
// the hole and its 45-degree chamfer, whose distance is that to four segments in the (rho, z) half-plane). A
// penetration d > 0 along the solid's outward normal n gives the Hunt-Crossley force
// F_n = max(0, k d^n + c d^n d_dot) and the regularised Coulomb friction F_t = -mu F_n v_t / sqrt(|v_t|^2 + eps^2),
// applied at the point's deepest point (its centre less its radius along n).
#pragma once

#include <pinocchio/multibody.hpp>  // the spatial algebra (SE3, Motion, Force) with it

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <vector>

namespace fpr_contact {

using Vector3 = Eigen::Vector3d;
using Vector6 = Eigen::Matrix<double, 6, 1>;

constexpr int kRingPoints = 12;  // per peg rim: a rim point is within r (1 - cos 15 deg) = 3.4 % of r of the circle

// Layouts shared with fpr_sim/plant/scene.py (Scene.arrays) and fpr_sim/plant/plant.py (the tool's array).
constexpr int kPlaneSize = 6, kHoleSize = 14, kLawSize = 5, kToolSize = 15;
enum Geometry { kNone = 0, kSphere = 1, kPeg = 2 };

struct Plane {
  Vector3 point, normal;
};

struct Hole {
  Vector3 entry, axis, across, other;  // other = axis x across: the block's edges across are `across` and `other`
  double radius, depth, chamfer, width, thickness;
};

class Contact {
 public:
  // tool: geometry, origin (3) and rotation (3 x 3, row-major) of the tool frame in the platform joint's frame,
  // radius, length; planes (n x 6), holes (m x 14), law (5): stiffness, damping, exponent, friction, eps.
  void set(const std::vector<double>& tool, const std::vector<double>& planes, const std::vector<double>& holes,
           const std::vector<double>& law) {
    if (tool.size() != kToolSize || planes.size() % kPlaneSize || holes.size() % kHoleSize || law.size() != kLawSize)
      throw std::invalid_argument("contact arrays of the wrong sizes");
    geometry_ = static_cast<int>(tool[0]);
    tool_origin_ = Vector3(tool[1], tool[2], tool[3]);
    tool_axis_ = Vector3(tool[6], tool[9], tool[12]);  // z_t: the rotation's third column
    radius_ = tool[13];
    length_ = tool[14];
    planes_.clear();
    for (std::size_t k = 0; k < planes.size(); k += kPlaneSize)
      planes_.push_back({Vector3(planes[k], planes[k + 1], planes[k + 2]),
                         Vector3(planes[k + 3], planes[k + 4], planes[k + 5])});
    holes_.clear();
    for (std::size_t k = 0; k < holes.size(); k += kHoleSize) {
      const double* h = holes.data() + k;
      Hole hole{Vector3(h[0], h[1], h[2]), Vector3(h[3], h[4], h[5]), Vector3(h[6], h[7], h[8]), Vector3::Zero(),
                h[9], h[10], h[11], h[12], h[13]};
      hole.other = hole.axis.cross(hole.across);
      holes_.push_back(hole);
    }
    stiffness_ = law[0], damping_ = law[1], exponent_ = law[2], friction_ = law[3], eps_ = law[4];
    body_points_.clear();
    if (geometry_ == kSphere) {
      body_points_.push_back(tool_origin_);
    } else if (geometry_ == kPeg) {
      const Vector3 x_t(tool[4], tool[7], tool[10]), y_t(tool[5], tool[8], tool[11]);
      for (double s : {0.0, length_}) {
        for (int j = 0; j < kRingPoints; ++j) {
          const double angle = 2.0 * M_PI * j / kRingPoints;
          const Vector3 rim = std::cos(angle) * x_t + std::sin(angle) * y_t;
          body_points_.push_back(tool_origin_ - s * tool_axis_ + radius_ * rim);
        }
      }
    }
    active_ = geometry_ != kNone && !(planes_.empty() && holes_.empty());
    if (!active_) world_wrench_.setZero();
  }

  bool active() const { return active_; }

  // The contact wrench on the platform body in its joint's local frame (Pinocchio's fext), from the joint's
  // placement and local spatial velocity; the same wrench in the world, about the tool frame's origin, is kept
  // (world_wrench).
  pinocchio::Force wrench(const pinocchio::SE3& placement, const pinocchio::Motion& velocity) {
    const Eigen::Matrix3d& rotation = placement.rotation();
    origin_ = placement.translation();
    linear_velocity_ = rotation * velocity.linear();
    angular_velocity_ = rotation * velocity.angular();
    force_.setZero();
    torque_.setZero();  // about the platform joint's origin, world frame
    const double point_radius = geometry_ == kSphere ? radius_ : 0.0;
    for (const Vector3& local : body_points_) touch(placement.act(local), point_radius);
    if (geometry_ == kPeg) {
      const Vector3 tip = placement.act(tool_origin_), axis = rotation * tool_axis_;
      for (const Hole& hole : holes_) {
        peg_side(tip, axis, hole, 0.0);
        if (hole.chamfer > 0.0) peg_side(tip, axis, hole, -hole.chamfer);
      }
    }
    const Vector3 tool = placement.act(tool_origin_);
    world_wrench_.head<3>() = force_;
    world_wrench_.tail<3>() = torque_ + (origin_ - tool).cross(force_);
    return pinocchio::Force(rotation.transpose() * force_, rotation.transpose() * torque_);
  }

  // The wrench of the last `wrench` call: force, then torque about the tool frame's origin, world frame.
  const Vector6& world_wrench() const { return world_wrench_; }

 private:
  // Every contact of one sample point (centre, radius) with the scene, added to force_ and torque_.
  void touch(const Vector3& centre, double point_radius) {
    for (const Plane& plane : planes_) {
      const double depth = point_radius - plane.normal.dot(centre - plane.point);
      if (depth > 0.0) apply(centre - point_radius * plane.normal, plane.normal, depth);
    }
    for (const Hole& hole : holes_) {
      Vector3 normal;
      const double depth = point_radius - block_distance(hole, centre, normal);
      if (depth > 0.0) apply(centre - point_radius * normal, normal, depth);
    }
  }

  // The point of the peg's side, at the hole depth z_edge (0: the entry face, -chamfer: the chamfer's foot),
  // farthest from the hole's axis: where a tilted or off-centre peg bears on the hole's entry edge.
  void peg_side(const Vector3& tip, const Vector3& axis, const Hole& hole, double z_edge) {
    const double slope = hole.axis.dot(axis);
    if (std::abs(slope) < 1e-6) return;  // a peg lying across the axis: its rims bear
    const double s = (hole.axis.dot(tip - hole.entry) - z_edge) / slope;
    if (!(s > 0.0 && s < length_)) return;
    const Vector3 centre = tip - s * axis;
    Vector3 lateral = centre - hole.entry;
    lateral -= lateral.dot(hole.axis) * hole.axis;
    lateral -= lateral.dot(axis) * axis;
    const double norm = lateral.norm();
    if (norm < 1e-12) return;  // a centred peg bears evenly: nothing to single out
    touch(centre + (radius_ / norm) * lateral, 0.0);
  }

  // Hunt-Crossley normal force and regularised Coulomb friction at a world point of the platform body.
  void apply(const Vector3& point, const Vector3& normal, double depth) {
    const Vector3 velocity = linear_velocity_ + angular_velocity_.cross(point - origin_);
    const double normal_speed = normal.dot(velocity);
    const double normal_force = std::pow(depth, exponent_) * std::max(0.0, stiffness_ - damping_ * normal_speed);
    if (normal_force <= 0.0) return;
    const Vector3 slip = velocity - normal_speed * normal;
    const Vector3 force =
        normal_force * normal - (friction_ * normal_force / std::sqrt(slip.squaredNorm() + eps_ * eps_)) * slip;
    force_ += force;
    torque_ += (point - origin_).cross(force);
  }

  // Signed distance from a world point to a hole block (negative inside), and the block's outward normal there.
  static double block_distance(const Hole& hole, const Vector3& point, Vector3& normal) {
    const Vector3 relative = point - hole.entry;
    const double x = relative.dot(hole.across), y = relative.dot(hole.other), z = relative.dot(hole.axis);
    // The box: |x|, |y| <= width / 2, -thickness <= z <= 0.
    const Vector3 half(0.5 * hole.width, 0.5 * hole.width, 0.5 * hole.thickness);
    const Vector3 local(x, y, z + half.z());
    const Vector3 q = local.cwiseAbs() - half;
    Vector3 box_normal;
    double box_distance;
    if ((q.array() > 0.0).any()) {
      const Vector3 outside = q.cwiseMax(0.0);
      box_distance = outside.norm();
      box_normal = outside.cwiseProduct(local.cwiseSign()) / box_distance;
    } else {
      Eigen::Index axis;
      box_distance = q.maxCoeff(&axis);
      box_normal = Vector3::Zero();
      box_normal[axis] = local[axis] >= 0.0 ? 1.0 : -1.0;
    }
    // The solid of revolution, in the (rho, z) half-plane: the boundary runs along the face (z = 0) from infinity
    // to the chamfer's top edge, down the chamfer, down the wall (rho = radius), across the bottom to the axis.
    const double rho = std::hypot(x, y), top = hole.radius + hole.chamfer;
    const double corners[5][2] = {{std::max(rho, top) + 1.0, 0.0}, {top, 0.0}, {hole.radius, -hole.chamfer},
                                  {hole.radius, -hole.depth}, {0.0, -hole.depth}};
    double best = INFINITY, near_rho = 0.0, near_z = 0.0;
    int segment = 0;
    for (int k = 0; k < 4; ++k) {
      const double ar = corners[k][0], az = corners[k][1], dr = corners[k + 1][0] - ar, dz = corners[k + 1][1] - az;
      const double length2 = dr * dr + dz * dz;
      const double t = length2 > 0.0 ? std::clamp(((rho - ar) * dr + (z - az) * dz) / length2, 0.0, 1.0) : 0.0;
      const double pr = ar + t * dr, pz = az + t * dz, distance2 = (rho - pr) * (rho - pr) + (z - pz) * (z - pz);
      if (distance2 < best) best = distance2, near_rho = pr, near_z = pz, segment = k;
    }
    const bool in_cavity = (z >= -hole.depth && rho <= hole.radius) || (z >= -hole.chamfer && rho <= top + z);
    const bool inside = z <= 0.0 && !in_cavity;
    const double distance = std::sqrt(best);
    double normal_rho, normal_z;
    if (distance > 1e-12) {
      const double sign = inside ? -1.0 : 1.0;  // outward: from the point to the boundary when inside
      normal_rho = sign * (rho - near_rho) / distance, normal_z = sign * (z - near_z) / distance;
    } else {  // on the boundary: the segment's own outward normal
      constexpr double kNormals[4][2] = {{0.0, 1.0}, {-M_SQRT1_2, M_SQRT1_2}, {-1.0, 0.0}, {0.0, 1.0}};
      normal_rho = kNormals[segment][0], normal_z = kNormals[segment][1];
    }
    const Vector3 radial = rho > 1e-12 ? Vector3((x * hole.across + y * hole.other) / rho) : hole.across;
    const double revolution_distance = inside ? -distance : distance;
    // The block is the intersection of the two: the larger signed distance, and its normal.
    if (box_distance >= revolution_distance) {
      normal = box_normal.x() * hole.across + box_normal.y() * hole.other + box_normal.z() * hole.axis;
      return box_distance;
    }
    normal = normal_rho * radial + normal_z * hole.axis;
    return revolution_distance;
  }

  bool active_ = false;
  int geometry_ = kNone;
  Vector3 tool_origin_ = Vector3::Zero(), tool_axis_ = Vector3::UnitZ();
  double radius_ = 0.0, length_ = 0.0;
  std::vector<Plane> planes_;
  std::vector<Hole> holes_;
  double stiffness_ = 0.0, damping_ = 0.0, exponent_ = 1.0, friction_ = 0.0, eps_ = 1.0;
  std::vector<Vector3> body_points_;  // the tool's sample points in the platform joint's frame
  Vector3 origin_, linear_velocity_, angular_velocity_, force_, torque_;  // of the current evaluation, world frame
  Vector6 world_wrench_ = Vector6::Zero();
};

}  // namespace fpr_contact
