// The things of the look-alike scenario (look_alike.cc): each drawn from the rng with its
// dimensions, then placed where there is room. Private to rackdet_sim.
#pragma once

#include <functional>
#include <random>
#include <vector>

#include "rackdet/core/types.h"
#include "sim/internal/sim_common.h"
#include "sim/internal/world.h"

namespace rackdet::internal {

/// A thing drawn but not yet placed: its footprint in its own frame and how to add it.
struct LookAlikeItem {
  double half_x = 0.0, half_y = 0.0;  ///< [m]
  /// [m] where a head-on approach ends on its x axis: 0 under it, < 0 before its face
  double stop_x = 0.0;
  std::function<void(World&, const Pose2&)> add;  ///< adds it to the world at T_world_item
};

inline double RandomSign(std::mt19937_64& rng) { return Chance(rng, 0.5) ? 1.0 : -1.0; }

/// An EUR (1.2 x 0.8 m) or US (1.219 x 1.016 m, 48 x 40 in) block pallet, x along its
/// length; 35 % loaded (a solid box), else the scan plane cuts its 9 blocks only. Approached,
/// the robot stops 0.3-0.6 m before it.
LookAlikeItem DrawPallet(std::mt19937_64& rng);
/// Four legs (round or square, 2-6 cm) 0.5-1.8 x 0.45-1.0 m apart and at least 20 cm off
/// every rack's spacing along one axis; or (40 %) 10-20 cm off a rack's spacing along one
/// axis and at most that along the other.
LookAlikeItem DrawTable(const std::vector<RackModel>& racks, std::mt19937_64& rng);
/// Four legs (2-3.5 cm, 60 % round) 0.38-0.48 m apart.
LookAlikeItem DrawChair(std::mt19937_64& rng);
/// Four round casters (5-8 cm) 0.5-1.0 m apart; 40 % with a solid side panel on a long side.
LookAlikeItem DrawCart(std::mt19937_64& rng);
/// A rack type's legs and panels, every position scaled by 1 +- (0.15-0.40) (the leg sizes
/// kept): a rack of another size. Not a truth rack.
LookAlikeItem DrawOtherRack(const std::vector<RackModel>& racks, std::mt19937_64& rng);
/// Real rack `model` of `racks` (PlaceRack: a truth rack). `racks` must outlive the item.
LookAlikeItem RackItem(const std::vector<RackModel>& racks, int model);

}  // namespace rackdet::internal
