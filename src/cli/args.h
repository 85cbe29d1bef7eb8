// A small, strict command-line parser for the subcommands: `--name value` options,
// `--flag` switches and positional arguments. Unknown options are usage errors.
#pragma once

#include <map>
#include <optional>
#include <set>
#include <stdexcept>
#include <string>
#include <vector>

namespace rackdet::cli {

/// Thrown for a usage error; the message is meant for the user.
struct UsageError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

class ArgParser {
 public:
  /// `options` take a value, `flags` do not; names without the leading "--".
  ArgParser(std::set<std::string> options, std::set<std::string> flags);

  /// Throws UsageError on an unknown option or a missing value.
  void Parse(const std::vector<std::string>& args);

  bool Has(const std::string& name) const;
  std::string Get(const std::string& name, const std::string& fallback) const;
  std::optional<std::string> Get(const std::string& name) const;
  /// Numeric getters throw UsageError naming the option when the value is not a number.
  double GetDouble(const std::string& name, double fallback) const;
  long GetInt(const std::string& name, long fallback) const;
  /// Every value given for a repeatable option, in order.
  std::vector<std::string> GetAll(const std::string& name) const;
  const std::vector<std::string>& positional() const { return positional_; }

 private:
  std::set<std::string> options_, flags_;
  std::multimap<std::string, std::string> values_;
  std::set<std::string> seen_flags_;
  std::vector<std::string> positional_;
};

}  // namespace rackdet::cli
