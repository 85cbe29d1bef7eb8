// The shipped racks' geometry (models/rack-a.rack, models/rack-b.rack) built in code, for
// tests that must not depend on reading the model files.
#pragma once

#include "rackdet/core/types.h"

namespace rackdet::testing {

inline RackModel SquareRack() {  // models/rack-a.rack
  RackModel m;
  m.name = "rack-a";
  m.symmetry = 2;
  for (const double x : {0.55, -0.55}) {
    for (const double y : {0.45, -0.45}) m.legs.push_back({RackLeg::Shape::kSquare, {x, y}, 0.05});
  }
  return m;
}

inline RackModel RoundRack() {  // models/rack-b.rack
  RackModel m;
  m.name = "rack-b";
  m.symmetry = 2;
  for (const double x : {0.4, -0.4}) {
    for (const double y : {0.3, -0.3}) m.legs.push_back({RackLeg::Shape::kRound, {x, y}, 0.04});
  }
  return m;
}

}  // namespace rackdet::testing
