// A rack hypothesis against the whole scan (see beam_verifier.h).
#include "rackdet/detect/beam_verifier.h"

#include <algorithm>
#include <cmath>

namespace rackdet {

BeamEvidence ScoreBeams(const RackModel& rack, const Scan& scan, const Pose2& T_sensor_rack,
                        const RangeNoise& noise, const BeamVerifierConfig& config,
                        PlacedRackModel* placed, std::vector<int>* beams, Points2* dirs) {
  BeamEvidence ev;
  placed->Place(rack, T_sensor_rack);
  beams->clear();
  placed->BeamsNearLegs(scan, config.free_margin, beams);
  BeamDirections(scan, *beams, dirs);
  const double range_max = scan.range_max > 0.0 ? scan.range_max : 30.0;
  const double log_through = std::log(config.outlier / (1.0 - config.no_echo));
  const double log_no_echo = std::log(config.dropout / config.no_echo);
  const double log_adjacent = std::log(config.adjacent);
  const double log_norm = -0.5 * std::log(2.0 * kPi);
  // Per leg (the first kTracked): whether a return touches it, and its hits' evidence.
  constexpr std::size_t kTracked = 32;
  unsigned touched = 0;
  double hit_llr[kTracked] = {};
  for (std::size_t k = 0; k < beams->size(); ++k) {
    const auto i = static_cast<std::size_t>((*beams)[k]);
    const float raw = scan.ranges[i];
    if (std::isnan(raw) || (std::isfinite(raw) && raw < scan.range_min)) continue;  // invalid
    const bool echo = std::isfinite(raw) && raw <= scan.range_max;
    const double r = static_cast<double>(raw);
    const Point2& dir = (*dirs)[k];
    const RayOnRack hit = placed->Cast(dir);
    if (hit.on_leg()) {
      const double h = hit.range;
      const double sigma = noise.Sigma(h);
      // A beam whose line crosses the leg by less than half its footprint (plus the pose's
      // few millimetres) may have missed it: a return beyond says nothing there.
      const double edge = 0.5 * scan.angle_increment * h + config.edge;
      const bool at_edge = placed->LegReach(static_cast<std::size_t>(hit.leg), dir) < edge;
      if ((!echo || r > h + config.gate * sigma) && at_edge) {
        ++ev.edge;
      } else if (!echo) {
        ++ev.no_echo;
        ev.llr += log_no_echo;
      } else if (r < h - config.gate * sigma) {
        ++ev.occluded;
      } else if (r <= h + config.gate * sigma) {
        ++ev.hits;
        const double u = (r - h) / sigma;
        const double llr =
            log_norm - std::log(sigma) - 0.5 * u * u + std::log(std::max(sigma, range_max - h));
        const auto leg = static_cast<std::size_t>(hit.leg);
        (leg < kTracked ? hit_llr[leg] : ev.llr) += llr;
      } else {
        ++ev.through;
        ev.llr += log_through;
      }
      continue;
    }
    if (hit.what != RayOnRack::What::kNothing || !echo) continue;  // a panel, or open space
    // Beside a leg, clear of it by more than half the beam's footprint, `edge` and
    // `touch_clearance` (nearer, the beam may have grazed the leg itself, or the pose be that
    // far off): a return at its depth touches it.
    for (std::size_t leg = 0; leg < rack.legs.size(); ++leg) {
      const double reach = placed->LegReach(leg, dir);
      const double depth = placed->leg_center(leg).dot(dir);
      const double clear = 0.5 * scan.angle_increment * depth + config.edge + config.touch_clearance;
      if (reach >= -clear || reach < -config.free_margin) continue;
      const double half = 0.5 * rack.legs[leg].size;
      if (std::abs(r - depth) <= half + config.gate * noise.Sigma(depth)) {
        ++ev.adjacent;
        if (leg < kTracked) touched |= 1u << leg;
        break;
      }
    }
  }
  // Whether a leg stands free is one fact per leg, however many beams show it. The hits of a
  // touched leg count for nothing: the surface they found is there under both hypotheses
  // (the touching object's, or part of it), so they cannot tell a rack's leg from a wider
  // object's.
  for (std::size_t leg = 0; leg < std::min(kTracked, rack.legs.size()); ++leg) {
    if ((touched >> leg) & 1u) {
      ++ev.touched;
      ev.llr += log_adjacent;
    } else {
      ev.llr += hit_llr[leg];
    }
  }
  return ev;
}

}  // namespace rackdet
