#include "rackdet/config/detector_params.h"

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <iterator>

namespace rackdet {

namespace {

using Type = DetectorParam::Type;
template <typename T>
using Field = DetectorParam::Field<T>;

struct Limits {
  double min, max;
  bool min_open;
};
constexpr Limits In(double min, double max) { return {min, max, false}; }    // [min, max]
constexpr Limits Above(double min, double max) { return {min, max, true}; }  // (min, max]

DetectorParam Param(const char* table, const char* key, const char* unit, Field<double> f,
                    Limits l) {
  DetectorParam p;
  p.table = table, p.key = key, p.unit = unit, p.type = Type::kReal;
  p.min = l.min, p.max = l.max, p.min_open = l.min_open;
  p.real = f;
  return p;
}

DetectorParam Degrees(const char* table, const char* key, Field<double> f, Limits l) {
  DetectorParam p = Param(table, key, "deg", f, l);
  p.degrees = true;
  return p;
}

DetectorParam Param(const char* table, const char* key, const char* unit, Field<int> f, Limits l) {
  DetectorParam p;
  p.table = table, p.key = key, p.unit = unit, p.type = Type::kInt;
  p.min = l.min, p.max = l.max, p.min_open = l.min_open;
  p.integer = f;
  return p;
}

DetectorParam Param(const char* table, const char* key, Field<bool> f) {
  DetectorParam p;
  p.table = table, p.key = key, p.type = Type::kBool;
  p.boolean = f;
  return p;
}

DetectorParam Param(const char* table, const char* key, Field<DetectionMethod> f) {
  DetectorParam p;
  p.table = table, p.key = key, p.type = Type::kMethod;
  p.method = f;
  return p;
}

// The member of DetectorConfig a parameter sets.
#define RACKDET_FIELD(T, member) [](DetectorConfig& c) -> T& { return c.member; }

// Limits keep a value where the stage works as documented and its cost stays bounded (the
// raster's cells, the template bank's headings, the iterations); a negative value where the
// struct says "< 0: not checked" is allowed as -1 at least.
std::vector<DetectorParam> MakeParams() {
  return {
      Param("", "method", RACKDET_FIELD(DetectionMethod, method)),
      // RasterConfig, eq. (4)
      Param("raster", "resolution", "m", RACKDET_FIELD(double, raster.resolution), In(0.005, 0.5)),
      Param("raster", "half_extent", "m", RACKDET_FIELD(double, raster.half_extent), In(0.5, 30)),
      // TemplateMatcherConfig, eq. (5)
      Degrees("matcher", "heading_step_deg", RACKDET_FIELD(double, matcher.heading_step),
              In(0.1, 30)),
      Param("matcher", "alpha", "", RACKDET_FIELD(double, matcher.alpha), In(0, 100)),
      Param("matcher", "beta", "", RACKDET_FIELD(double, matcher.beta), Above(0, 100)),
      Param("matcher", "hit_tolerance_cells", "cells",
            RACKDET_FIELD(int, matcher.hit_tolerance_cells), In(0, 3)),
      Param("matcher", "alignment_bonus", "", RACKDET_FIELD(double, matcher.alignment_bonus),
            In(0, 100)),
      Param("matcher", "free_penalty", "", RACKDET_FIELD(double, matcher.free_penalty), In(0, 100)),
      Param("matcher", "min_hit_fraction", "", RACKDET_FIELD(double, matcher.min_hit_fraction),
            Above(0, 1)),
      Param("matcher", "include_panels", RACKDET_FIELD(bool, matcher.include_panels)),
      Param("matcher", "panel_spacing", "m", RACKDET_FIELD(double, matcher.panel_spacing),
            In(0.01, 1)),
      Param("matcher", "nms_radius_cells", "cells", RACKDET_FIELD(int, matcher.nms_radius_cells),
            In(0, 10)),
      Param("matcher", "max_candidates", "", RACKDET_FIELD(int, matcher.max_candidates),
            In(1, 100000)),
      // RoiMergeConfig
      Param("merge", "radius", "m", RACKDET_FIELD(double, merge.radius), Above(0, 5)),
      Degrees("merge", "yaw_tolerance_deg", RACKDET_FIELD(double, merge.yaw_tolerance), In(0, 180)),
      Param("merge", "max_rois", "", RACKDET_FIELD(int, merge.max_rois), In(1, 1000)),
      // The 2nd classifier's use of the cascade (DetectorConfig)
      Param("cascade", "cascade_slack", "stages", RACKDET_FIELD(double, cascade_slack), In(0, 100)),
      Param("cascade", "roi_attempts", "", RACKDET_FIELD(int, roi_attempts), In(1, 1000)),
      Param("cascade", "roi_jitter", "cells", RACKDET_FIELD(double, roi_jitter), In(0, 5)),
      // IcpConfig, eqs. (7)-(9)
      Param("icp", "crop_margin", "m", RACKDET_FIELD(double, icp.crop_margin), In(0, 2)),
      Param("icp", "max_iterations", "", RACKDET_FIELD(int, icp.max_iterations), In(1, 1000)),
      Param("icp", "initial_max_distance", "m", RACKDET_FIELD(double, icp.initial_max_distance),
            Above(0, 2)),
      Param("icp", "final_max_distance", "m", RACKDET_FIELD(double, icp.final_max_distance),
            Above(0, 2)),
      Param("icp", "gate_shrink", "", RACKDET_FIELD(double, icp.gate_shrink), Above(0, 1)),
      Param("icp", "sigma_factor", "", RACKDET_FIELD(double, icp.sigma_factor), Above(0, 100)),
      Param("icp", "translation_tolerance", "m", RACKDET_FIELD(double, icp.translation_tolerance),
            Above(0, 0.1)),
      Param("icp", "rotation_tolerance", "rad", RACKDET_FIELD(double, icp.rotation_tolerance),
            Above(0, 0.1)),
      Param("icp", "min_inliers", "", RACKDET_FIELD(int, icp.min_inliers), In(2, 10000)),
      Param("icp", "reject_back_facing", RACKDET_FIELD(bool, icp.reject_back_facing)),
      Param("icp", "facing_max_distance", "m", RACKDET_FIELD(double, icp.facing_max_distance),
            In(0, 2)),
      Param("icp", "point_to_plane", RACKDET_FIELD(bool, icp.point_to_plane)),
      Param("icp", "point_to_plane_iterations", "",
            RACKDET_FIELD(int, icp.point_to_plane_iterations), In(0, 1000)),
      Param("icp", "max_rotation_step", "rad", RACKDET_FIELD(double, icp.max_rotation_step),
            Above(0, 1)),
      Param("icp", "refinement_max_step", "m", RACKDET_FIELD(double, icp.refinement_max_step),
            Above(0, 1)),
      Param("icp", "refinement_max_rotation", "rad",
            RACKDET_FIELD(double, icp.refinement_max_rotation), Above(0, 1)),
      Param("icp", "selection_distance", "m", RACKDET_FIELD(double, icp.selection_distance),
            Above(0, 2)),
      // Which ICP fits are accepted (DetectorConfig)
      Param("icp_check", "min_inliers", "", RACKDET_FIELD(int, min_inliers), In(0, 10000)),
      Param("icp_check", "max_fit_error", "m", RACKDET_FIELD(double, max_fit_error), Above(0, 1)),
      Param("icp_check", "max_fit_error_per_m", "m/m", RACKDET_FIELD(double, max_fit_error_per_m),
            In(0, 0.1)),
      Param("icp_check", "max_icp_shift", "m", RACKDET_FIELD(double, max_icp_shift), In(0, 5)),
      // LegFitConfig (the proposed method's last stage)
      Param("leg_fit", "enabled", RACKDET_FIELD(bool, leg_fit.enabled)),
      Param("leg_fit", "max_distance", "m", RACKDET_FIELD(double, leg_fit.max_distance),
            Above(0, 0.5)),
      Param("leg_fit", "beam_tolerance", "m", RACKDET_FIELD(double, leg_fit.beam_tolerance),
            In(-1, 0.5)),
      Param("leg_fit", "rounds", "", RACKDET_FIELD(int, leg_fit.rounds), In(1, 100)),
      Param("leg_fit", "min_points", "", RACKDET_FIELD(int, leg_fit.min_points), In(1, 100000)),
      Param("leg_fit", "min_legs", "", RACKDET_FIELD(int, leg_fit.min_legs), In(1, 100)),
      Param("leg_fit", "max_shift", "m", RACKDET_FIELD(double, leg_fit.max_shift), In(0, 1)),
      Param("leg_fit", "max_rotation", "rad", RACKDET_FIELD(double, leg_fit.max_rotation),
            In(0, 1)),
      Param("leg_fit", "huber", "sigmas", RACKDET_FIELD(double, leg_fit.huber), In(0, 100)),
      Param("leg_fit", "round_leg_prior", "", RACKDET_FIELD(double, leg_fit.round_leg_prior),
            In(0, 100)),
      // LegSurfaceFitConfig (the leg fit's solver)
      Param("leg_fit.solver", "max_iterations", "",
            RACKDET_FIELD(int, leg_fit.solver.max_iterations), In(1, 1000)),
      Param("leg_fit.solver", "step_tolerance", "m or rad",
            RACKDET_FIELD(double, leg_fit.solver.step_tolerance), Above(0, 1)),
      // RangeFitConfig (after the leg fit: the ranges' maximum likelihood, the covariance);
      // its noise model is [sensor]'s (config.cc), the one eval's bound uses
      Param("range_fit", "enabled", RACKDET_FIELD(bool, range_fit.enabled)),
      Param("range_fit", "max_incidence", "rad", RACKDET_FIELD(double, range_fit.max_incidence),
            Above(0, 1.5707963267948966)),
      Param("range_fit", "edge_margin", "m", RACKDET_FIELD(double, range_fit.edge_margin),
            In(0, 0.1)),
      Param("range_fit", "gate", "sigmas", RACKDET_FIELD(double, range_fit.gate), Above(0, 100)),
      Param("range_fit", "huber", "sigmas", RACKDET_FIELD(double, range_fit.huber), In(0, 100)),
      Param("range_fit", "pass_margin", "m", RACKDET_FIELD(double, range_fit.pass_margin),
            In(0, 0.1)),
      Param("range_fit", "max_rounds", "", RACKDET_FIELD(int, range_fit.max_rounds), In(1, 100)),
      Param("range_fit", "max_iterations", "", RACKDET_FIELD(int, range_fit.max_iterations),
            In(1, 1000)),
      Param("range_fit", "step_tolerance", "m or rad",
            RACKDET_FIELD(double, range_fit.step_tolerance), Above(0, 1)),
      Param("range_fit", "cost_tolerance", "", RACKDET_FIELD(double, range_fit.cost_tolerance),
            In(0, 1)),
      Param("range_fit", "min_beams", "", RACKDET_FIELD(int, range_fit.min_beams), In(3, 100000)),
      Param("range_fit", "min_legs", "", RACKDET_FIELD(int, range_fit.min_legs), In(1, 100)),
      Param("range_fit", "max_shift", "m", RACKDET_FIELD(double, range_fit.max_shift), In(0, 1)),
      Param("range_fit", "max_rotation", "rad", RACKDET_FIELD(double, range_fit.max_rotation),
            In(0, 1)),
      Param("range_fit", "bias_correction", RACKDET_FIELD(bool, range_fit.bias_correction)),
      // BeamVerifierConfig (the beams' evidence, after the range fit)
      Param("verifier", "enabled", RACKDET_FIELD(bool, verifier.enabled)),
      Param("verifier", "reject", RACKDET_FIELD(bool, verifier.reject)),
      Param("verifier", "min_llr", "", RACKDET_FIELD(double, verifier.min_llr), In(-1e6, 1e6)),
      Param("verifier", "gate", "sigmas", RACKDET_FIELD(double, verifier.gate), Above(0, 100)),
      Param("verifier", "outlier", "", RACKDET_FIELD(double, verifier.outlier), Above(0, 1)),
      Param("verifier", "dropout", "", RACKDET_FIELD(double, verifier.dropout), Above(0, 1)),
      Param("verifier", "no_echo", "", RACKDET_FIELD(double, verifier.no_echo), Above(0, 0.999)),
      Param("verifier", "edge", "m", RACKDET_FIELD(double, verifier.edge), In(0, 0.1)),
      Param("verifier", "touch_clearance", "m", RACKDET_FIELD(double, verifier.touch_clearance),
            In(0, 0.1)),
      Param("verifier", "free_margin", "m", RACKDET_FIELD(double, verifier.free_margin),
            In(0, 0.5)),
      Param("verifier", "adjacent", "", RACKDET_FIELD(double, verifier.adjacent), Above(0, 1)),
      // LegCheckConfig (the leg evidence check)
      Param("legs", "check_legs", RACKDET_FIELD(bool, check_legs)),
      Param("legs", "core_fraction", "", RACKDET_FIELD(double, legs.core_fraction), Above(0, 1)),
      Param("legs", "support_distance", "m", RACKDET_FIELD(double, legs.support_distance),
            Above(0, 1)),
      Param("legs", "through_margin", "m", RACKDET_FIELD(double, legs.through_margin), In(0, 1)),
      Param("legs", "min_present", "", RACKDET_FIELD(int, legs.min_present), In(0, 100)),
      Param("legs", "max_unexplained", "", RACKDET_FIELD(int, legs.max_unexplained), In(0, 100)),
      Param("legs", "interior_margin", "m", RACKDET_FIELD(double, legs.interior_margin), In(0, 1)),
      Param("legs", "max_interior", "", RACKDET_FIELD(int, legs.max_interior), In(-1, 100000)),
      Param("legs", "silhouette_margin", "m", RACKDET_FIELD(double, legs.silhouette_margin),
            In(0, 1)),
      Param("legs", "silhouette_span", "m", RACKDET_FIELD(double, legs.silhouette_span),
            Above(0, 1)),
      Param("legs", "max_width_excess", "m", RACKDET_FIELD(double, legs.max_width_excess),
            In(-1, 1)),
      Param("legs", "width_step", "m", RACKDET_FIELD(double, legs.width_step), Above(0, 1)),
      // One detection per rack (DetectorConfig)
      Param("duplicates", "duplicate_radius", "m", RACKDET_FIELD(double, duplicate_radius),
            In(0, 10)),
      Param("duplicates", "leg_clearance", "m", RACKDET_FIELD(double, leg_clearance), In(0, 1)),
      Param("duplicates", "coincident_leg", "", RACKDET_FIELD(double, coincident_leg), In(0, 1)),
  };
}

#undef RACKDET_FIELD

constexpr DetectionMethod kMethods[] = {DetectionMethod::kTraditionalHaar, DetectionMethod::kFHaar,
                                        DetectionMethod::kFHaarSingleIcp,
                                        DetectionMethod::kProposed};

std::string FormatNumber(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.15g", v);
  return buf;
}

std::string WithUnit(const std::string& text, const char* unit) {
  return *unit ? text + " " + unit : text;
}

const char* Expected(Type type) {
  switch (type) {
    case Type::kBool:
      return "expected true or false";
    case Type::kInt:
      return "expected an integer";
    case Type::kReal:
      return "expected a number";
    case Type::kMethod:
      return "expected a string";
  }
  return "expected a value";
}

std::string OutOfRange(const DetectorParam& p, const std::string& got) {
  return "must be in " + p.Accepted() + ", got " + got;
}

/// The limits apply to the value as the file writes it (degrees for a _deg key).
std::string SetReal(const DetectorParam& p, double v, DetectorConfig* config) {
  if (!std::isfinite(v)) return "must be finite";
  if (v < p.min || (p.min_open && v == p.min) || v > p.max) return OutOfRange(p, FormatNumber(v));
  p.real(*config) = p.degrees ? DegToRad(v) : v;
  return "";
}

std::string SetInt(const DetectorParam& p, std::int64_t v, DetectorConfig* config) {
  const auto lo = static_cast<std::int64_t>(p.min) + (p.min_open ? 1 : 0);
  if (v < lo || v > static_cast<std::int64_t>(p.max)) return OutOfRange(p, std::to_string(v));
  p.integer(*config) = static_cast<int>(v);
  return "";
}

std::string SetMethod(const DetectorParam& p, const std::string& name, DetectorConfig* config) {
  DetectionMethod m = DetectionMethod::kProposed;
  if (!ParseMethod(name, &m)) return "must be one of " + p.Accepted() + ", got \"" + name + "\"";
  p.method(*config) = m;
  return "";
}

}  // namespace

std::string DetectorParam::Name() const {
  std::string name = "detector.";
  if (*table) name += std::string(table) + ".";
  return name + key;
}

std::string DetectorParam::Accepted() const {
  switch (type) {
    case Type::kBool:
      return "true or false";
    case Type::kMethod: {
      std::string names;
      for (std::size_t i = 0; i < std::size(kMethods); ++i) {
        names += i == 0 ? "" : (i + 1 == std::size(kMethods) ? " or " : ", ");
        names += MethodName(kMethods[i]);
      }
      return names;
    }
    case Type::kInt:
    case Type::kReal:
      break;
  }
  return WithUnit((min_open ? "(" : "[") + FormatNumber(min) + ", " + FormatNumber(max) + "]",
                  unit);
}

const std::vector<DetectorParam>& DetectorParams() {
  static const std::vector<DetectorParam> params = MakeParams();
  return params;
}

const DetectorParam* FindDetectorParam(const std::string& name) {
  for (const DetectorParam& p : DetectorParams()) {
    if (p.Name() == name) return &p;
  }
  return nullptr;
}

std::string SetDetectorParam(const DetectorParam& param, const ParamValue& value,
                             DetectorConfig* config) {
  switch (param.type) {
    case Type::kBool:
      if (const bool* b = std::get_if<bool>(&value)) {
        param.boolean(*config) = *b;
        return "";
      }
      break;
    case Type::kInt:
      if (const auto* i = std::get_if<std::int64_t>(&value)) return SetInt(param, *i, config);
      break;
    case Type::kReal:
      if (const double* d = std::get_if<double>(&value)) return SetReal(param, *d, config);
      if (const auto* i = std::get_if<std::int64_t>(&value)) {
        return SetReal(param, static_cast<double>(*i), config);
      }
      break;
    case Type::kMethod:
      if (const auto* s = std::get_if<std::string>(&value)) return SetMethod(param, *s, config);
      break;
  }
  return Expected(param.type);
}

ParamValue GetDetectorParam(const DetectorParam& param, const DetectorConfig& config) {
  DetectorConfig c = config;  // the accessors hand out a mutable member
  switch (param.type) {
    case Type::kBool:
      return param.boolean(c);
    case Type::kInt:
      return static_cast<std::int64_t>(param.integer(c));
    case Type::kReal:
      return param.degrees ? RadToDeg(param.real(c)) : param.real(c);
    case Type::kMethod:
      return std::string(MethodName(param.method(c)));
  }
  return {};
}

std::optional<ParamConflict> CheckDetectorConfig(const DetectorConfig& config) {
  const auto conflict = [](const char* a, const char* b, std::string reason) {
    return ParamConflict{{FindDetectorParam(a), FindDetectorParam(b)}, std::move(reason)};
  };
  // TemplateMatcher: the bonus only orders poses of equal hit count.
  const TemplateMatcherConfig& m = config.matcher;
  if (m.alignment_bonus > 0.0 && m.alignment_bonus >= m.beta) {
    return conflict("detector.matcher.alignment_bonus", "detector.matcher.beta",
                    "detector.matcher.alignment_bonus (" + FormatNumber(m.alignment_bonus) +
                        ") must be below detector.matcher.beta (" + FormatNumber(m.beta) +
                        ") or 0");
  }
  const IcpConfig& icp = config.icp;
  if (icp.final_max_distance > icp.initial_max_distance) {
    return conflict("detector.icp.final_max_distance", "detector.icp.initial_max_distance",
                    "detector.icp.final_max_distance (" + FormatNumber(icp.final_max_distance) +
                        " m) must not exceed detector.icp.initial_max_distance (" +
                        FormatNumber(icp.initial_max_distance) + " m)");
  }
  // The raster (and the sliding baseline's grid, 1.4 times wider) is allocated per scan.
  constexpr double kMaxCells = 4096;
  const double cells = 2.0 * config.raster.half_extent / config.raster.resolution;
  if (!(cells <= kMaxCells)) {
    return conflict("detector.raster.resolution", "detector.raster.half_extent",
                    "the raster would be " + FormatNumber(std::ceil(cells)) +
                        " cells across (2 x detector.raster.half_extent / "
                        "detector.raster.resolution), at most " +
                        FormatNumber(kMaxCells));
  }
  return std::nullopt;
}

std::vector<std::string> DifferingDetectorParams(const DetectorConfig& a, const DetectorConfig& b) {
  DetectorConfig ca = a, cb = b;  // the accessors hand out a mutable member
  std::vector<std::string> names;
  for (const DetectorParam& p : DetectorParams()) {
    bool same = true;
    switch (p.type) {
      case Type::kBool:
        same = p.boolean(ca) == p.boolean(cb);
        break;
      case Type::kInt:
        same = p.integer(ca) == p.integer(cb);
        break;
      case Type::kReal:
        same = p.real(ca) == p.real(cb);
        break;
      case Type::kMethod:
        same = p.method(ca) == p.method(cb);
        break;
    }
    if (!same) names.push_back(p.Name());
  }
  return names;
}

std::string FormatParamValue(const ParamValue& value) {
  if (const bool* b = std::get_if<bool>(&value)) return *b ? "true" : "false";
  if (const auto* i = std::get_if<std::int64_t>(&value)) return std::to_string(*i);
  if (const double* d = std::get_if<double>(&value)) {
    // The shortest of 15 or 17 digits that reads back as the same double.
    char buf[32];
    std::snprintf(buf, sizeof buf, "%.15g", *d);
    if (std::strtod(buf, nullptr) != *d) std::snprintf(buf, sizeof buf, "%.17g", *d);
    std::string s = buf;
    if (s.find_first_of(".eni") == std::string::npos) s += ".0";  // a TOML float
    return s;
  }
  if (const auto* s = std::get_if<std::string>(&value)) return "\"" + *s + "\"";
  return "(none)";
}

}  // namespace rackdet
