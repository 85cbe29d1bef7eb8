// The oracle floor: exact point-to-leg least squares (see oracle_fit.h).
#include "rackdet/eval/oracle_fit.h"

namespace rackdet {

Points2 SelectPointsOnLegs(const RackModel& rack, const Points2& points_sensor,
                           const Pose2& T_sensor_rack_truth, double max_distance) {
  const Pose2 T_rack_sensor = T_sensor_rack_truth.Inverse();
  Points2 on_legs;
  for (const Point2& p_sensor : points_sensor) {
    if (DistanceToLegs(rack, T_rack_sensor * p_sensor) <= max_distance) {
      on_legs.push_back(p_sensor);
    }
  }
  return on_legs;
}

Pose2 OracleFit(const RackModel& rack, const Points2& points_sensor_on_legs,
                const Pose2& T_sensor_rack_truth, const OracleFitConfig& config) {
  // Tied at the truth: fitting a square face by the distance to the whole square boundary
  // would be biased (a point that noise pushes inside near a corner measures to the adjacent
  // face, so inward errors count less than outward ones: -2.4 mm on x with 10 mm noise on
  // 5 cm legs).
  return FitLegSurfaces(rack, points_sensor_on_legs, T_sensor_rack_truth, T_sensor_rack_truth,
                        config);
}

}  // namespace rackdet
