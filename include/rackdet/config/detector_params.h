// Every tunable parameter of the detector (DetectorConfig and the stage configs it holds),
// with its key in the configuration file's [detector] tables, its unit and its limits: the
// one list that the file reader (config.h) and the command line both set values through,
// so that a value is accepted or refused with the same reason wherever it comes from.
//
// The defaults are not here: they are the structs' (detect/*.h). A key is the field's
// name; where the struct holds radians and the file degrees the key ends in "_deg".
//
// Contract: the list is immutable; every function is pure and safe from any thread.
#pragma once

#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <variant>
#include <vector>

#include "rackdet/detect/detector.h"

namespace rackdet {

/// A value as a configuration file or a command line gives it, in the file's unit.
/// std::monostate: something of no parameter's type (an array, a table, a date).
using ParamValue = std::variant<std::monostate, bool, std::int64_t, double, std::string>;

/// One parameter: where it lives in the file and in DetectorConfig, and what it accepts.
struct DetectorParam {
  enum class Type { kBool, kInt, kReal, kMethod };
  template <typename T>
  using Field = T& (*)(DetectorConfig&);

  const char* table = "";  ///< "raster": [detector.raster]; "": [detector] itself
  const char* key = "";    ///< in that table
  const char* unit = "";   ///< of the file's value: "m", "deg", "rad", "cells", "" ...
  Type type = Type::kReal;
  /// Limits of kInt and kReal, in the file's unit: min <= v (min < v when min_open),
  /// v <= max.
  double min = 0.0, max = 0.0;
  bool min_open = false;
  bool degrees = false;  ///< the file has degrees, the struct radians
  /// The member it sets: the one of the parameter's type (the others are null).
  Field<bool> boolean = nullptr;
  Field<int> integer = nullptr;
  Field<double> real = nullptr;
  Field<DetectionMethod> method = nullptr;

  /// The key as the file qualifies it: "detector.raster.resolution", "detector.method".
  std::string Name() const;
  /// "[0.005, 0.5] m", "(0, 1]", "haar, f-haar, f-haar-icp or proposed", "true or false".
  std::string Accepted() const;
};

/// Every parameter, in the order the file lists them (the pipeline's).
const std::vector<DetectorParam>& DetectorParams();

/// The parameter of a qualified key ("detector.raster.resolution"); nullptr if none.
const DetectorParam* FindDetectorParam(const std::string& name);

/// Checks a value's type and limits and sets it (degrees converted to radians). Returns
/// an empty string, or the reason ("must be in [0.005, 0.5] m, got 0.001") and leaves
/// `config` unchanged. An integer is accepted where a real number is expected.
std::string SetDetectorParam(const DetectorParam& param, const ParamValue& value,
                             DetectorConfig* config);

/// The value in the file's unit (radians converted to degrees for the _deg keys).
ParamValue GetDetectorParam(const DetectorParam& param, const DetectorConfig& config);

/// A constraint between parameters that their limits alone do not express.
struct ParamConflict {
  std::vector<const DetectorParam*> params;  ///< the parameters involved
  std::string reason;                        ///< names them and their values
};

/// The constraints between parameters (e.g. matcher.alignment_bonus below matcher.beta);
/// the first one violated, if any. DetectorConfig's defaults satisfy all of them.
std::optional<ParamConflict> CheckDetectorConfig(const DetectorConfig& config);

/// The parameters whose struct values differ (exactly, not rounded through the file's
/// units), in DetectorParams() order; empty when the two configurations are the same.
std::vector<std::string> DifferingDetectorParams(const DetectorConfig& a, const DetectorConfig& b);

/// As TOML writes it: true, 3, 0.0528, "proposed".
std::string FormatParamValue(const ParamValue& value);

}  // namespace rackdet
