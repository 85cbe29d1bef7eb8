#include "cli/options.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <set>
#include <vector>

namespace rackdet::cli {

bool ParseNumber(const std::string& text, long* value) {
  char* end = nullptr;
  *value = std::strtol(text.c_str(), &end, 10);
  return !text.empty() && *end == '\0';
}

bool ParseNumber(const std::string& text, std::uint64_t* value) {
  char* end = nullptr;
  *value = static_cast<std::uint64_t>(std::strtoull(text.c_str(), &end, 10));
  return !text.empty() && text[0] != '-' && *end == '\0';
}

bool ParseNumber(const std::string& text, double* value) {
  char* end = nullptr;
  *value = std::strtod(text.c_str(), &end);
  return !text.empty() && *end == '\0';
}

std::string FormatNumber(double value) {
  char buf[64];
  if (std::isfinite(value) && value == std::floor(value) && std::fabs(value) < 1e15) {
    std::snprintf(buf, sizeof buf, "%.0f", value);
  } else {
    std::snprintf(buf, sizeof buf, "%g", value);
  }
  return buf;
}

CLI::Validator Between(double lo, double hi, bool lo_inclusive, bool hi_inclusive) {
  const bool has_hi = std::isfinite(hi);
  std::string range;
  if (has_hi) {
    range = std::string(lo_inclusive ? "[" : "(") + FormatNumber(lo) + ", " + FormatNumber(hi) +
            (hi_inclusive ? "]" : ")");
  } else {
    range = std::string(lo_inclusive ? ">= " : "> ") + FormatNumber(lo);
  }
  return CLI::Validator(
      [=](std::string& text) {
        double v = 0.0;
        if (!ParseNumber(text, &v)) return std::string();  // NumberSyntax reports it
        const bool ok = std::isfinite(v) && (lo_inclusive ? v >= lo : v > lo) &&
                        (!has_hi || (hi_inclusive ? v <= hi : v < hi));
        if (ok) return std::string();
        return "must be " + std::string(has_hi ? "in " : "") + range + ", got " + text;
      },
      range);
}

CLI::Validator InRange(double lo, double hi) { return Between(lo, hi, true, true); }

CLI::Validator AtLeast(double lo) { return Between(lo, INFINITY, true, false); }

CLI::Validator Above(double lo) { return Between(lo, INFINITY, false, false); }

namespace {

/// `text` with line breaks between words so that no line exceeds `width` (a longer word
/// stays whole); breaks already in it are kept.
std::string WordWrap(const std::string& text, std::size_t width) {
  std::string out;
  std::size_t line = 0;  // length of the current line
  std::size_t i = 0;
  while (i < text.size()) {
    if (text[i] == '\n') {
      out += '\n';
      line = 0;
      ++i;
      continue;
    }
    const std::size_t end = std::min(text.find_first_of(" \n", i), text.size());
    const std::string word = text.substr(i, end - i);
    if (line > 0 && line + 1 + word.size() > width) {
      out += '\n';
      line = 0;
    } else if (line > 0) {
      out += ' ';
      ++line;
    }
    out += word;
    line += word.size();
    i = end < text.size() && text[end] == ' ' ? end + 1 : end;
  }
  return out;
}

/// The options' names in alphabetical order (the set's order is the pointers').
std::string Names(const std::set<CLI::Option*>& options) {
  std::vector<std::string> names;
  for (const CLI::Option* o : options) names.push_back(o->get_name());
  std::sort(names.begin(), names.end());
  std::string s;
  for (const std::string& n : names) s += (s.empty() ? "" : ", ") + n;
  return s;
}

}  // namespace

std::string HelpFormatter::make_option_opts(const CLI::Option* opt) const {
  std::string out;
  if (opt->get_type_size() != 0 && opt->nonpositional()) {
    // CLI11 joins the type and its validators' descriptions with ':'.
    std::string type = opt->get_type_name();
    if (const auto colon = type.find(':'); colon != std::string::npos) type[colon] = ' ';
    out += " " + type;
  }
  if (opt->get_expected_max() == CLI::detail::expected_max_vector_size)
    out += opt->nonpositional() ? " ..." : "...";
  return out;
}

std::string HelpFormatter::make_option_desc(const CLI::Option* opt) const {
  std::string desc = opt->get_description();
  if (!opt->get_default_str().empty()) desc += " (default " + opt->get_default_str() + ")";
  if (opt->get_required()) desc += " (required)";
  if (!opt->get_needs().empty()) desc += "; needs " + Names(opt->get_needs());
  if (!opt->get_excludes().empty()) desc += "; not with " + Names(opt->get_excludes());
  return WordWrap(desc, width_ > column_width_ + 20 ? width_ - column_width_ : 20);
}

std::string HelpFormatter::make_group(std::string group, bool is_positional,
                                      std::vector<const CLI::Option*> opts) const {
  const bool first = is_positional || group == get_label("Options");
  std::string out = (first ? "\n" : "") + group + ":\n";
  for (const CLI::Option* opt : opts) out += make_option(opt, is_positional);
  return out;
}

Pose2 ParseMounting(const std::string& text, const std::string& flag) {
  double v[3] = {0.0, 0.0, 0.0};
  std::size_t start = 0;
  for (int k = 0; k < 3; ++k) {
    const std::size_t end = k < 2 ? text.find(',', start) : text.size();
    if (end == std::string::npos || !ParseNumber(text.substr(start, end - start), &v[k]) ||
        !std::isfinite(v[k])) {
      throw UsageError(flag + ": expects X,Y,YAW (metres, metres, radians), got '" + text + "'");
    }
    start = end + 1;
  }
  return {v[0], v[1], WrapAngle(v[2])};
}

}  // namespace rackdet::cli
