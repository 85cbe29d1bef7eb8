// The scenarios' worlds (simulator.cc, look_alike.cc): what stands where, the free-space
// bookkeeping that keeps things apart, and the scene at a time (people walk). Private to
// rackdet_sim.
#pragma once

#include <random>
#include <vector>

#include "rackdet/core/types.h"
#include "rackdet/sim/raycast.h"
#include "rackdet/sim/simulator.h"

namespace rackdet::internal {

// A rack's leg layout: footprint half extents and leg-centre spacings.
struct RackExtent {
  double half_x = 0.0, half_y = 0.0;        ///< [m] outer footprint
  double spacing_x = 0.0, spacing_y = 0.0;  ///< [m] between leg centres
};

RackExtent ExtentOf(const RackModel& rack);

struct PlacedRack {
  int model = 0;  ///< index into ScenarioConfig::racks
  Pose2 T_world_rack;
};

// A person walking back and forth between a and b (speed 0: standing at a).
struct Person {
  Point2 a = Point2::Zero(), b = Point2::Zero();
  double speed = 0.0;         ///< [m/s]
  double phase = 0.0;         ///< [m] along the walk at t = 0
  int object = kBeamClutter;  ///< the legs' object id
};

// Free space bookkeeping for placing clutter: occupied discs and rectangles.
struct Rect {
  Pose2 T_world_rect;
  double half_x = 0.0, half_y = 0.0;
};

struct World {
  RaycastScene statics;  ///< walls, clutter and racks (parts tagged by rack index)
  std::vector<PlacedRack> racks;
  std::vector<Person> people;
  std::vector<Rect> occupied;
  std::vector<Rect> rack_footprints;  ///< racks' leg extents, which people walk around
  std::vector<Pose2> tables;          ///< clutter-negative: the tables' frames, to drive under
  std::vector<double> table_half_x;
};

bool Overlaps(const Rect& r, const Point2& c, double radius);
/// No occupied rectangle within `radius` of c.
bool IsFree(const World& w, const Point2& c, double radius);
void Occupy(World& w, const Pose2& T, double half_x, double half_y);
/// A wall segment (clutter), occupied 5 cm to either side.
void AddWall(World& w, const Point2& a, const Point2& b);
/// The walls of a room [-hx, hx] x [-hy, hy] with a 1.5 m door in the +y wall from x = door.
void AddRoomWalls(World& w, double hx, double hy, double door);
/// A truth rack of models[model] at T: its parts tagged by its index in w.racks.
void PlaceRack(World& w, const std::vector<RackModel>& models, int model, const Pose2& T);
/// Four legs at (+-sx/2, +-sy/2) of T, round (diameter `size`) or square (side `size`).
void AddFourLegs(World& w, const Pose2& T, double sx, double sy, bool round, double size,
                 int object = kBeamClutter);
/// Tries to place one random clutter item (box, post, barrel, pallet, chair) inside the
/// region [x0, x1] x [y0, y1]; skips it if no free spot is found.
void AddRandomClutter(World& w, std::mt19937_64& rng, double x0, double x1, double y0, double y1);
/// Whether a person's walk (or standing place) keeps their legs out of every rack's footprint.
bool WalkClearOfRacks(const World& w, const Person& p);
/// A person walking in [x0, x1] x [y0, y1], clear of the racks; skipped if none is found.
void AddRandomPerson(World& w, std::mt19937_64& rng, double x0, double x1, double y0, double y1);
/// The static scene plus the people's legs at time t [s].
RaycastScene SceneAt(const World& w, double t);

}  // namespace rackdet::internal
