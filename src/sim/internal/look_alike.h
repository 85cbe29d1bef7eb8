// The look-alike scenario (SimulateScenario, simulator.h): a warehouse area full of things
// that look like racks, a few real racks among them, and the robot's drive through it.
// Private to rackdet_sim.
#pragma once

#include <random>
#include <vector>

#include "rackdet/core/types.h"
#include "rackdet/sim/simulator.h"
#include "sim/internal/world.h"

namespace rackdet::internal {

/// Something the robot approaches head-on, as if to dock.
struct DockTarget {
  Pose2 T_world_target;  ///< x = the direction of entry, origin at the object's centre
  double half_x = 0.0;   ///< [m] the object's half extent along x
  double stop_x = 0.0;   ///< [m] where the approach ends on the x axis: 0 under it, < 0 before it
};

struct LookAlikeWorld {
  World world;
  std::vector<DockTarget> look_alike_docks;  ///< tables, carts, pallets, racks of other sizes
  std::vector<DockTarget> rack_docks;        ///< real racks
  double half_x = 0.0;  ///< [m] the area: [-half_x, half_x] x [-half_y, half_y]
  double half_y = 0.0;  ///< [m]
};

/// The world, drawn from `rng` (the racks: every type of c.racks at least once when there
/// are 2-3 of them). Throws std::invalid_argument without rack models.
LookAlikeWorld MakeLookAlikeWorld(const ScenarioConfig& c, std::mt19937_64& rng);

/// T_world_base of `scans` scans `dt` [s] apart: a head-on approach to a look-alike, a pass
/// along the lane past a real rack, an approach to a real rack, a pass, and so on, each
/// episode from its own start (a jump between episodes).
std::vector<Pose2> DriveLookAlike(const LookAlikeWorld& a, int scans, double dt,
                                  std::mt19937_64& rng);

}  // namespace rackdet::internal
