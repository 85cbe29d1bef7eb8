#include "rackdet/detect/hypothesis.h"

namespace rackdet {

const char* VerdictName(RoiVerdict v) {
  switch (v) {
    case RoiVerdict::kCascade: return "cascade";
    case RoiVerdict::kIcpDiverged: return "icp-diverged";
    case RoiVerdict::kFewInliers: return "few-inliers";
    case RoiVerdict::kFitError: return "fit-error";
    case RoiVerdict::kIcpShift: return "icp-shift";
    case RoiVerdict::kBeamEvidence: return "beam-evidence";
    case RoiVerdict::kLegAbsent: return "leg-absent";
    case RoiVerdict::kFewLegs: return "few-legs";
    case RoiVerdict::kUnexplained: return "leg-unexplained";
    case RoiVerdict::kInterior: return "interior";
    case RoiVerdict::kDuplicate: return "duplicate";
    case RoiVerdict::kExplainedAway: return "explained-away";
    case RoiVerdict::kDetected: return "detected";
  }
  return "?";
}

LegDiscs PlaceLegs(const RackModel& rack, const Pose2& T_sensor_rack) {
  LegDiscs legs;
  PlaceLegs(rack, T_sensor_rack, &legs);
  return legs;
}

void PlaceLegs(const RackModel& rack, const Pose2& T_sensor_rack, LegDiscs* legs) {
  legs->clear();
  legs->reserve(rack.legs.size());
  for (const RackLeg& leg : rack.legs) legs->push_back({T_sensor_rack * leg.center, leg.size / 2});
}

}  // namespace rackdet
