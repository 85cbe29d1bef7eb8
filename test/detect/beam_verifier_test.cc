// The beam verifier (beam_verifier.h): the beams' log-likelihood ratio of "rack here" against
// "no rack here", on scenes ray cast by the simulator (exact ranges; one noisy case).
#include "rackdet/detect/beam_verifier.h"

#include <gtest/gtest.h>

#include <random>
#include <vector>

#include "rackdet/sim/raycast.h"
#include "rackdet/sim/simulator.h"
#include "support/test_racks.h"

namespace rackdet {
namespace {

using testing::RoundRack;
using testing::SquareRack;

const Pose2 kRack(2.0, 0.1, DegToRad(10.0));

BeamEvidence Score(const RackModel& rack, const Scan& scan, const Pose2& T) {
  PlacedRackModel placed;
  std::vector<int> beams;
  Points2 dirs;
  return ScoreBeams(rack, scan, T, RangeNoise{}, BeamVerifierConfig{}, &placed, &beams, &dirs);
}

Scan Exact(const RaycastScene& scene) {
  return SimulateScanExact(*SensorPreset("tim571"), scene, Pose2());
}

// A rack in full view: every beam on its legs is a hit, the evidence is large; under the
// simulator's noise too.
TEST(BeamVerifierTest, ARackInViewHasStrongEvidence) {
  for (const RackModel& rack : {SquareRack(), RoundRack()}) {
    RaycastScene scene;
    scene.AddRackParts(rack, kRack, 0);
    scene.AddSegment({4.0, -3.0}, {4.0, 3.0});  // a wall behind
    const BeamEvidence exact = Score(rack, Exact(scene), kRack);
    EXPECT_GE(exact.hits, 8) << rack.name;
    EXPECT_EQ(exact.through, 0);
    EXPECT_GT(exact.llr, 30.0) << rack.name;
    std::mt19937_64 rng(3);
    const BeamEvidence noisy =
        Score(rack, SimulateScan(*SensorPreset("tim571"), scene, Pose2(), NoiseModel{}, rng, 0.0),
              kRack);
    EXPECT_GT(noisy.llr, 20.0) << rack.name;
  }
}

// Nothing where the hypothesis puts the rack: the beams go through its legs to the wall.
TEST(BeamVerifierTest, NoRackThereIsEvidenceAgainst) {
  RaycastScene scene;
  scene.AddSegment({4.0, -3.0}, {4.0, 3.0});
  const BeamEvidence ev = Score(SquareRack(), Exact(scene), kRack);
  EXPECT_EQ(ev.hits, 0);
  EXPECT_GE(ev.through, 6);
  EXPECT_LT(ev.llr, -20.0);
  // Open space behind: no echo through the legs, evidence against as well.
  const BeamEvidence open = Score(SquareRack(), Exact(RaycastScene{}), kRack);
  EXPECT_GE(open.no_echo, 6);
  EXPECT_LT(open.llr, -10.0);
}

// Something in front of a leg hides it: no evidence either way from those beams, so the
// rack's evidence falls by what the hidden leg's hits gave, and is not turned against it.
TEST(BeamVerifierTest, OcclusionIsNoEvidence) {
  const RackModel rack = SquareRack();
  RaycastScene open;
  open.AddRackParts(rack, kRack, 0);
  const BeamEvidence seen = Score(rack, Exact(open), kRack);
  RaycastScene hidden = open;
  // A post between the sensor and the nearest leg.
  const Point2 leg = kRack * rack.legs[1].center;
  hidden.AddCircle(0.5 * leg, 0.06);
  const BeamEvidence ev = Score(rack, Exact(hidden), kRack);
  EXPECT_GT(ev.occluded, 0);
  EXPECT_LT(ev.hits, seen.hits);
  EXPECT_EQ(ev.through, 0);
  EXPECT_LT(ev.llr, seen.llr);
  EXPECT_GT(ev.llr, 0.5 * seen.llr);  // three legs still speak for it
}

// A leg flush with a wall: the beams beside it return at its depth, which a free-standing
// leg does not show.
TEST(BeamVerifierTest, ALegFlushWithAWallLosesEvidence) {
  const RackModel rack = SquareRack();
  RaycastScene free;
  free.AddRackParts(rack, kRack, 0);
  RaycastScene flush = free;
  // A box pressed against the left near leg's outer side, as long as the rack is wide.
  const Point2 c = kRack * (rack.legs[1].center + Point2(0.0, 0.025 + 0.15));
  flush.AddBox(Pose2(c.x(), c.y(), kRack.yaw), 0.025, 0.15);
  const BeamEvidence a = Score(rack, Exact(free), kRack);
  const BeamEvidence b = Score(rack, Exact(flush), kRack);
  EXPECT_EQ(a.adjacent, 0);
  EXPECT_GT(b.adjacent, 0);
  EXPECT_EQ(b.touched, 1);
  EXPECT_LT(b.llr, a.llr);
  EXPECT_GT(b.llr, 20.0);  // its three free legs still carry it
}

// Four posts where a rack's legs stand, but wider than its legs (10 cm: a pallet's blocks,
// a cart's casters): each returns on beams that pass clear beside the rack's leg at its
// depth. Its hits are the wider object's under both hypotheses: the evidence is against the
// rack. (The beams that only graze a leg's own outline, within half their footprint plus the
// clearances, touch nothing: the true rack has none.)
TEST(BeamVerifierTest, WiderLegsAtARacksSpacingAreRefuted) {
  const RackModel rack = RoundRack();  // 4 cm round legs
  RaycastScene real, wide;
  real.AddRackParts(rack, kRack, 0);
  for (const RackLeg& leg : rack.legs) wide.AddCircle(kRack * leg.center, 0.05);
  real.AddSegment({4.0, -3.0}, {4.0, 3.0});
  wide.AddSegment({4.0, -3.0}, {4.0, 3.0});
  const BeamEvidence a = Score(rack, Exact(real), kRack);
  const BeamEvidence b = Score(rack, Exact(wide), kRack);
  EXPECT_EQ(a.touched, 0);
  EXPECT_GT(a.llr, 30.0);
  EXPECT_GE(b.touched, 3);
  EXPECT_GT(b.hits, 4);  // the beams on the rack's outline do find a surface there
  EXPECT_LT(b.llr, 0.0);
}

}  // namespace
}  // namespace rackdet
