#include "sim/internal/look_alike_items.h"

#include <algorithm>
#include <cmath>
#include <cstddef>

#include "sim/internal/sim_common.h"

namespace rackdet::internal {

namespace {

// Whether leg spacings sx x sy are within `tol` of a rack type's, either way round.
bool RackLike(const std::vector<RackModel>& racks, double sx, double sy, double tol) {
  for (const RackModel& r : racks) {
    const RackExtent e = ExtentOf(r);
    if (std::abs(sx - e.spacing_x) < tol && std::abs(sy - e.spacing_y) < tol) return true;
    if (std::abs(sx - e.spacing_y) < tol && std::abs(sy - e.spacing_x) < tol) return true;
  }
  return false;
}

}  // namespace

LookAlikeItem DrawPallet(std::mt19937_64& rng) {
  const bool eur = Chance(rng, 0.5);
  const bool loaded = Chance(rng, 0.35);
  LookAlikeItem it;
  it.half_x = eur ? 0.6 : 0.6095;
  it.half_y = eur ? 0.4 : 0.508;
  it.stop_x = -(it.half_x + Uniform(rng, 0.3, 0.6));
  // EUR: blocks 145 mm along the length, 100 mm across in the outer rows and 145 mm in the
  // middle one; US: 140 mm square blocks.
  const double block_x = eur ? 0.145 : 0.14;
  const double outer_y = eur ? 0.10 : 0.14, middle_y = eur ? 0.145 : 0.14;
  const double hx = it.half_x, hy = it.half_y;
  it.add = [=](World& w, const Pose2& T) {
    const int tag = LookAlikeObject(LookAlike::kPallet);
    if (loaded) {
      w.statics.AddBox(T, hx, hy, tag);
      return;
    }
    for (int i = -1; i <= 1; ++i) {
      for (int j = -1; j <= 1; ++j) {
        const Point2 c = T * Point2(i * (hx - block_x / 2.0), j * (hy - outer_y / 2.0));
        const double by = j == 0 ? middle_y : outer_y;
        w.statics.AddBox(Pose2(c.x(), c.y(), T.yaw), block_x / 2.0, by / 2.0, tag);
      }
    }
  };
  return it;
}

LookAlikeItem DrawTable(const std::vector<RackModel>& racks, std::mt19937_64& rng) {
  double sx = 0.0, sy = 0.0;
  if (Chance(rng, 0.4)) {
    const int n = static_cast<int>(racks.size());
    const RackExtent e = ExtentOf(racks[static_cast<std::size_t>(UniformInt(rng, 0, n - 1))]);
    const double off = Uniform(rng, 0.10, 0.20);
    const double d1 = RandomSign(rng) * off, d2 = Uniform(rng, -off, off);
    const bool along_x = Chance(rng, 0.5);
    sx = std::max(0.3, e.spacing_x + (along_x ? d1 : d2));
    sy = std::max(0.3, e.spacing_y + (along_x ? d2 : d1));
  } else {
    for (int attempt = 0; attempt < 100; ++attempt) {
      sx = Uniform(rng, 0.5, 1.8);
      sy = Uniform(rng, 0.45, 1.0);
      if (!RackLike(racks, sx, sy, 0.2)) break;
    }
  }
  const bool round = Chance(rng, 0.5);
  const double leg = Uniform(rng, 0.02, 0.06);
  LookAlikeItem it;
  it.half_x = (sx + leg) / 2.0;
  it.half_y = (sy + leg) / 2.0;
  it.add = [=](World& w, const Pose2& T) {
    AddFourLegs(w, T, sx, sy, round, leg, LookAlikeObject(LookAlike::kTable));
  };
  return it;
}

LookAlikeItem DrawChair(std::mt19937_64& rng) {
  const double sx = Uniform(rng, 0.38, 0.48), sy = Uniform(rng, 0.38, 0.48);
  const bool round = Chance(rng, 0.6);
  const double leg = Uniform(rng, 0.02, 0.035);
  LookAlikeItem it;
  it.half_x = (sx + leg) / 2.0;
  it.half_y = (sy + leg) / 2.0;
  it.add = [=](World& w, const Pose2& T) {
    AddFourLegs(w, T, sx, sy, round, leg, LookAlikeObject(LookAlike::kChair));
  };
  return it;
}

LookAlikeItem DrawCart(std::mt19937_64& rng) {
  const double sx = Uniform(rng, 0.5, 1.0), sy = Uniform(rng, 0.5, sx);
  const double caster = Uniform(rng, 0.05, 0.08);
  const bool panel = Chance(rng, 0.4);
  const double side = RandomSign(rng);
  LookAlikeItem it;
  it.half_x = (sx + caster) / 2.0;
  it.half_y = (sy + caster) / 2.0 + (panel ? 0.02 : 0.0);
  it.add = [=](World& w, const Pose2& T) {
    const int tag = LookAlikeObject(LookAlike::kCart);
    AddFourLegs(w, T, sx, sy, true, caster, tag);
    if (panel) {
      const Point2 c = T * Point2(0.0, side * ((sy + caster) / 2.0 + 0.01));
      w.statics.AddBox(Pose2(c.x(), c.y(), T.yaw), (sx + caster) / 2.0, 0.01, tag);
    }
  };
  return it;
}

LookAlikeItem DrawOtherRack(const std::vector<RackModel>& racks, std::mt19937_64& rng) {
  const int n = static_cast<int>(racks.size());
  const RackModel model = racks[static_cast<std::size_t>(UniformInt(rng, 0, n - 1))];
  const double sign = RandomSign(rng);
  const double f = 1.0 + sign * Uniform(rng, 0.15, 0.40);
  LookAlikeItem it;
  for (const RackLeg& leg : model.legs) {
    it.half_x = std::max(it.half_x, std::abs(f * leg.center.x()) + leg.size / 2.0);
    it.half_y = std::max(it.half_y, std::abs(f * leg.center.y()) + leg.size / 2.0);
  }
  for (const RackPanel& p : model.panels) {
    it.half_x = std::max({it.half_x, std::abs(f * p.a.x()), std::abs(f * p.b.x())});
    it.half_y = std::max({it.half_y, std::abs(f * p.a.y()), std::abs(f * p.b.y())});
  }
  it.add = [model, f](World& w, const Pose2& T) {
    const int tag = LookAlikeObject(LookAlike::kOtherRack);
    for (const RackLeg& leg : model.legs) {
      const Point2 c = T * Point2(f * leg.center);
      if (leg.shape == RackLeg::Shape::kRound) {
        w.statics.AddCircle(c, leg.size / 2.0, tag);
      } else {
        w.statics.AddBox(Pose2(c.x(), c.y(), T.yaw), leg.size / 2.0, leg.size / 2.0, tag);
      }
    }
    for (const RackPanel& p : model.panels)
      w.statics.AddSegment(T * Point2(f * p.a), T * Point2(f * p.b), tag);
  };
  return it;
}

LookAlikeItem RackItem(const std::vector<RackModel>& racks, int model) {
  const RackExtent e = ExtentOf(racks[static_cast<std::size_t>(model)]);
  LookAlikeItem it;
  it.half_x = e.half_x;
  it.half_y = e.half_y;
  it.add = [&racks, model](World& w, const Pose2& T) { PlaceRack(w, racks, model, T); };
  return it;
}

}  // namespace rackdet::internal
