// The Cramér-Rao bound of a rack's pose (see crb.h), on the simulator's exact ray cast.
#include "rackdet/eval/crb.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <limits>
#include <utility>

#include "rackdet/sim/raycast.h"

namespace rackdet {
namespace {

// The surface at a ray's hit: where, its unit normal facing the ray, the angle between them,
// and the range's gradient over the pose of the rack whose origin is `rack_origin`.
struct Surface {
  double incidence = 0.0;  // [rad]
  Eigen::Vector3d gradient = Eigen::Vector3d::Zero();
};

Surface SurfaceAt(const RaycastScene& scene, int primitive, const Point2& dir, double range,
                  const Point2& rack_origin) {
  const Point2 p = range * dir;  // the sensor is the origin
  const std::size_t nc = scene.circles.size();
  const auto k = static_cast<std::size_t>(primitive);
  Point2 n;
  if (k < nc) {
    n = (p - scene.circles[k].center).normalized();
  } else {
    const Point2 e = scene.segments[k - nc].b - scene.segments[k - nc].a;
    n = Point2(-e.y(), e.x()).normalized();
  }
  double nd = n.dot(dir);
  if (nd > 0.0) {  // a segment has two sides: the one the ray meets
    n = -n;
    nd = -nd;
  }
  Surface s;
  s.incidence = std::acos(std::clamp(-nd, -1.0, 1.0));
  const Point2 arm = p - rack_origin;
  // The material point at p moves by (dx, dy) + dyaw * perp(arm); the range by n.v / n.d.
  s.gradient = Eigen::Vector3d(n.x(), n.y(), n.x() * -arm.y() + n.y() * arm.x()) / nd;
  return s;
}

// The bound is local: each beam is tied to the surface it hits at the truth. A spread that
// reaches the legs' size (in x, y, or the yaw's motion of the farthest leg) would move the
// beams off those surfaces, and the bound would say nothing.
bool WithinItsModel(const RackModel& rack, const Eigen::Matrix3d& covariance,
                    const CrbConfig& config) {
  double smallest = std::numeric_limits<double>::infinity(), reach = 0.0;
  for (const RackLeg& leg : rack.legs) {
    smallest = std::min(smallest, leg.size);
    reach = std::max(reach, leg.center.norm());
  }
  const double limit = config.max_spread * smallest;
  return std::sqrt(covariance(0, 0)) <= limit && std::sqrt(covariance(1, 1)) <= limit &&
         reach * std::sqrt(covariance(2, 2)) <= limit;
}

}  // namespace

RackCrb CrbFromInformation(const Eigen::Matrix3d& information, int beams, double min_eigen_ratio) {
  RackCrb out;
  out.beams = beams;
  out.information = information;
  if (beams < 3) return out;
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(information);
  if (eig.info() != Eigen::Success) return out;
  const Eigen::Vector3d lambda = eig.eigenvalues();  // increasing
  if (!(lambda(2) > 0.0) || !(lambda(0) > min_eigen_ratio * lambda(2))) return out;
  out.covariance =
      eig.eigenvectors() * lambda.cwiseInverse().asDiagonal() * eig.eigenvectors().transpose();
  out.bounded = true;
  return out;
}

std::vector<BeamHit> CastBeamsAtRack(const RackModel& rack, const Pose2& T_sensor_rack,
                                     const std::vector<double>& angles) {
  RaycastScene scene;
  scene.AddRackParts(rack, T_sensor_rack, 0);
  const std::vector<RayHit> hits = CastRays(scene, Point2::Zero(), angles);
  std::vector<BeamHit> out(angles.size());
  for (std::size_t i = 0; i < angles.size(); ++i) {
    const RayHit& h = hits[i];
    if (!h.hit() || ObjectLegIndex(h.object) < 0) continue;
    const Point2 dir(std::cos(angles[i]), std::sin(angles[i]));
    const Surface s =
        SurfaceAt(scene, h.primitive, dir, h.range, Point2(T_sensor_rack.x, T_sensor_rack.y));
    BeamHit& b = out[i];
    b.hit = true;
    b.leg = ObjectLegIndex(h.object);
    b.primitive = h.primitive;
    b.range = h.range;
    b.incidence = s.incidence;
    b.gradient = s.gradient;
  }
  return out;
}

std::vector<RackCrb> ScanCrb(const std::vector<PlacedRack>& racks, const Scan& scan,
                             const RangeNoise& noise, const CrbConfig& config) {
  RaycastScene scene;
  for (std::size_t r = 0; r < racks.size(); ++r) {
    if (racks[r].model)
      scene.AddRackParts(*racks[r].model, racks[r].T_sensor_rack, static_cast<int>(r));
  }
  const std::size_t n = scan.ranges.size();
  std::vector<double> angles(n);
  for (std::size_t i = 0; i < n; ++i) angles[i] = scan.Angle(i);
  const std::vector<RayHit> hits = CastRays(scene, Point2::Zero(), angles);

  std::vector<Eigen::Matrix3d> information(racks.size(), Eigen::Matrix3d::Zero());
  std::vector<std::vector<int>> used(racks.size());
  const double cos_max = std::cos(config.max_incidence);
  const std::size_t nc = scene.circles.size();
  for (std::size_t i = 0; i < n; ++i) {
    const RayHit& c = hits[i];
    const int r = ObjectRackIndex(c.object);
    if (!c.hit() || r < 0 || ObjectLegIndex(c.object) < 0) continue;
    if (c.range < scan.range_min || c.range > scan.range_max) continue;
    const Point2 dir(std::cos(angles[i]), std::sin(angles[i]));
    const auto k = static_cast<std::size_t>(c.primitive);
    if (k >= nc) {  // a square leg's face: not at its ends
      const RaycastScene::Segment& face = scene.segments[k - nc];
      const Point2 p = c.range * dir;
      if ((p - face.a).norm() < config.edge_margin || (p - face.b).norm() < config.edge_margin)
        continue;
    }
    const double sigma = noise.Sigma(c.range);
    if (config.measured_gate_sigmas > 0.0 &&
        !(scan.IsValid(i) &&
          std::abs(scan.ranges[i] - c.range) <= config.measured_gate_sigmas * sigma)) {
      continue;
    }
    const PlacedRack& rack = racks[static_cast<std::size_t>(r)];
    const Surface s = SurfaceAt(scene, c.primitive, dir, c.range,
                                Point2(rack.T_sensor_rack.x, rack.T_sensor_rack.y));
    if (std::cos(s.incidence) < cos_max) continue;
    information[static_cast<std::size_t>(r)] +=
        s.gradient * s.gradient.transpose() / (sigma * sigma);
    used[static_cast<std::size_t>(r)].push_back(static_cast<int>(i));
  }
  std::vector<RackCrb> out;
  out.reserve(racks.size());
  for (std::size_t r = 0; r < racks.size(); ++r) {
    out.push_back(CrbFromInformation(information[r], static_cast<int>(used[r].size()),
                                     config.min_eigen_ratio));
    out.back().beam_index = std::move(used[r]);
    if (out.back().bounded && !WithinItsModel(*racks[r].model, out.back().covariance, config)) {
      out.back().bounded = false;
      out.back().covariance.setZero();
    }
  }
  return out;
}

}  // namespace rackdet
