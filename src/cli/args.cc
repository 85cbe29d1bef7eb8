#include "cli/args.h"

#include <cstdlib>

namespace rackdet::cli {

ArgParser::ArgParser(std::set<std::string> options, std::set<std::string> flags)
    : options_(std::move(options)), flags_(std::move(flags)) {}

void ArgParser::Parse(const std::vector<std::string>& args) {
  for (std::size_t i = 0; i < args.size(); ++i) {
    const std::string& a = args[i];
    if (a.size() > 2 && a.compare(0, 2, "--") == 0) {
      std::string name = a.substr(2);
      std::optional<std::string> inline_value;
      if (const auto eq = name.find('='); eq != std::string::npos) {
        inline_value = name.substr(eq + 1);
        name = name.substr(0, eq);
      }
      if (flags_.count(name) && !inline_value) {
        seen_flags_.insert(name);
      } else if (options_.count(name)) {
        if (inline_value) {
          values_.emplace(name, *inline_value);
        } else if (i + 1 < args.size()) {
          values_.emplace(name, args[++i]);
        } else {
          throw UsageError("option --" + name + " needs a value");
        }
      } else {
        throw UsageError("unknown option --" + name);
      }
    } else {
      positional_.push_back(a);
    }
  }
}

bool ArgParser::Has(const std::string& name) const {
  return seen_flags_.count(name) > 0 || values_.count(name) > 0;
}

std::optional<std::string> ArgParser::Get(const std::string& name) const {
  auto range = values_.equal_range(name);
  if (range.first == range.second) return std::nullopt;
  return std::prev(range.second)->second;  // the last one given wins
}

std::string ArgParser::Get(const std::string& name, const std::string& fallback) const {
  return Get(name).value_or(fallback);
}

double ArgParser::GetDouble(const std::string& name, double fallback) const {
  const auto v = Get(name);
  if (!v) return fallback;
  char* end = nullptr;
  const double d = std::strtod(v->c_str(), &end);
  if (v->empty() || *end != '\0') throw UsageError("--" + name + " expects a number, got '" + *v + "'");
  return d;
}

long ArgParser::GetInt(const std::string& name, long fallback) const {
  const auto v = Get(name);
  if (!v) return fallback;
  char* end = nullptr;
  const long n = std::strtol(v->c_str(), &end, 10);
  if (v->empty() || *end != '\0') throw UsageError("--" + name + " expects an integer, got '" + *v + "'");
  return n;
}

std::vector<std::string> ArgParser::GetAll(const std::string& name) const {
  std::vector<std::string> out;
  auto range = values_.equal_range(name);
  for (auto it = range.first; it != range.second; ++it) out.push_back(it->second);
  return out;
}

}  // namespace rackdet::cli
