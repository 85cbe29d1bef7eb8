#include "rackdet/detect/reference_view.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace rackdet {
namespace {

std::vector<SurfaceSample> SampleSegment(const Point2& a, const Point2& b, const Point2& normal,
                                         double spacing) {
  const double length = (b - a).norm();
  const int n = std::max(1, static_cast<int>(std::ceil(length / spacing - 1e-9)));
  std::vector<SurfaceSample> out;
  for (int k = 0; k < n; ++k) {
    const double t = (k + 0.5) / n;
    out.push_back({a + t * (b - a), normal});
  }
  return out;
}

Point2 PanelNormal(const RackPanel& panel) {
  const Point2 e = panel.b - panel.a;
  const double len = e.norm();
  return len > 0.0 ? Point2(-e.y() / len, e.x() / len) : Point2(1.0, 0.0);
}

}  // namespace

std::vector<SurfaceSample> SampleLegSurface(const RackLeg& leg, double spacing) {
  const Point2 c = leg.center;
  const double h = 0.5 * leg.size;
  if (leg.shape == RackLeg::Shape::kRound) {
    const int n = std::max(8, static_cast<int>(std::ceil(2.0 * kPi * h / spacing - 1e-9)));
    std::vector<SurfaceSample> out;
    for (int k = 0; k < n; ++k) {
      const double phi = 2.0 * kPi * (k + 0.5) / n;
      const Point2 u(std::cos(phi), std::sin(phi));
      out.push_back({c + h * u, u});
    }
    return out;
  }
  std::vector<SurfaceSample> out;
  const auto add = [&](const Point2& a, const Point2& b, const Point2& normal) {
    const std::vector<SurfaceSample> s = SampleSegment(c + a, c + b, normal, spacing);
    out.insert(out.end(), s.begin(), s.end());
  };
  add({h, -h}, {h, h}, {1.0, 0.0});     // +x face
  add({h, h}, {-h, h}, {0.0, 1.0});     // +y face
  add({-h, h}, {-h, -h}, {-1.0, 0.0});  // -x face
  add({-h, -h}, {h, -h}, {0.0, -1.0});  // -y face
  return out;
}

std::vector<SurfaceSample> SamplePanelSurface(const RackPanel& panel, double spacing) {
  return SampleSegment(panel.a, panel.b, PanelNormal(panel), spacing);
}

ReferenceView BuildOutlineReference(const RackModel& rack, double point_spacing) {
  if (!(point_spacing > 0.0) || !std::isfinite(point_spacing)) {
    throw std::invalid_argument("reference views: point_spacing must be > 0");
  }
  ReferenceView view;
  view.name = kOutlineReferenceName;
  const auto add = [&](const std::vector<SurfaceSample>& samples) {
    for (const SurfaceSample& s : samples) {
      view.points_rack.push_back(s.point);
      view.normals_rack.push_back(s.normal);
    }
  };
  for (const RackLeg& leg : rack.legs) add(SampleLegSurface(leg, point_spacing));
  for (const RackPanel& panel : rack.panels) add(SamplePanelSurface(panel, point_spacing));
  return view;
}

std::vector<ReferenceView> ViewpointReferences(const std::vector<ReferenceView>& refs) {
  std::vector<ReferenceView> out;
  for (const ReferenceView& r : refs) {
    if (r.name != kOutlineReferenceName) out.push_back(r);
  }
  return out;
}

std::vector<ReferenceView> OutlineReferences(const std::vector<ReferenceView>& refs) {
  std::vector<ReferenceView> out;
  for (const ReferenceView& r : refs) {
    if (r.name == kOutlineReferenceName) out.push_back(r);
  }
  return out;
}

}  // namespace rackdet
