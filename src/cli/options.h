// What the subcommands add to CLI11 for their command lines: numbers read as the tool has
// always read them, the range checks of numeric options, the usage error type, and the
// tool's --help layout.
//
// Numbers go through AddNumber rather than CLI11's own conversion, which reads integers in
// base 0 (`--seed 010` would be 8) and decimals through long double (on amd64 that rounds a
// few, e.g. 0.002877, to the neighbouring double; on armhf it does not). Here integers are
// base 10 (strtol) and decimals strtod, so a value means the same on every architecture and
// the same as before CLI11.
#pragma once

#include <cstdint>
#include <optional>
#include <stdexcept>
#include <string>
#include <type_traits>

#include <CLI/CLI.hpp>

#include "rackdet/core/types.h"

namespace rackdet::cli {

/// Thrown for a usage error found after parsing (e.g. options that only make sense
/// together); the message is meant for the user. Exit code 2, as for CLI11's parse errors.
struct UsageError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

/// Parses `text` as the tool does; false if it is not a number of that type. Integers:
/// strtol / strtoull base 10, the whole text, no sign for the unsigned one.
bool ParseNumber(const std::string& text, long* value);
bool ParseNumber(const std::string& text, std::uint64_t* value);
bool ParseNumber(const std::string& text, double* value);

/// "X,Y,YAW" [m, m, rad] as a pose (a mounting T_base_sensor); throws UsageError naming
/// `flag` otherwise.
Pose2 ParseMounting(const std::string& text, const std::string& flag);

/// The help's rendering of a default value: integers without exponent, decimals as %g.
std::string FormatNumber(double value);

/// Checks the text is a number of type T (the message names the type), before the range
/// validators run; AddNumber puts it first.
template <typename T>
CLI::Validator NumberSyntax() {
  const char* kind = std::is_floating_point_v<T> ? "a number"
                     : std::is_unsigned_v<T>     ? "a non-negative integer"
                                                 : "an integer";
  return CLI::Validator(
      [kind](std::string& text) {
        T v{};
        return ParseNumber(text, &v) ? std::string()
                                     : std::string("expects ") + kind + ", got '" + text + "'";
      },
      "");
}

/// Adds the option `name` (e.g. "--scans") whose value is read into *value with
/// ParseNumber; the help shows *value as the default unless T is an std::optional (no
/// default: an absent option stays nullopt). The last of repeated values wins.
template <typename T>
CLI::Option* AddNumber(CLI::App& app, const std::string& name, T* value, const std::string& help) {
  constexpr bool kOptional = !std::is_arithmetic_v<T>;
  using Number = typename std::conditional_t<kOptional, T, std::optional<T>>::value_type;
  CLI::Option* opt = app.add_option_function<std::string>(
      name,
      [value](const std::string& text) {
        Number v{};
        ParseNumber(text, &v);  // NumberSyntax has accepted it
        *value = v;
      },
      help);
  opt->multi_option_policy(CLI::MultiOptionPolicy::TakeLast);
  opt->check(NumberSyntax<Number>());
  opt->type_name(std::is_floating_point_v<Number> ? "FLOAT"
                 : std::is_unsigned_v<Number>     ? "UINT"
                                                  : "INT");
  if constexpr (!kOptional) opt->default_str(FormatNumber(static_cast<double>(*value)));
  return opt;
}

/// Range checks for numeric options, shown in --help after the type ("INT:[1, 64]") and
/// failing as "--threads: must be in [1, 64], got 0". Every bound excludes inf and nan.
CLI::Validator InRange(double lo, double hi);  ///< [lo, hi]
CLI::Validator AtLeast(double lo);             ///< >= lo
CLI::Validator Above(double lo);               ///< > lo
/// (lo, hi), (lo, hi] or [lo, hi) as chosen.
CLI::Validator Between(double lo, double hi, bool lo_inclusive, bool hi_inclusive);

/// --help in the tool's style: the left column is the option and its value (with its range or
/// choices, e.g. "--threads N [1, 64]"); the right column says what it means, its default, and
/// whether it is required, needs or excludes others, word-wrapped to `width` columns.
class HelpFormatter : public CLI::Formatter {
 public:
  explicit HelpFormatter(std::size_t width = 100) : width_(width) {}
  std::string make_option_opts(const CLI::Option* opt) const override;
  std::string make_option_desc(const CLI::Option* opt) const override;
  /// One blank line between option groups: CLI11 2.1 ends every group but the last with one
  /// and starts each with one; here only the first two (positionals, "Options") start so.
  std::string make_group(std::string group, bool is_positional,
                         std::vector<const CLI::Option*> opts) const override;

 private:
  std::size_t width_;
};

}  // namespace rackdet::cli
