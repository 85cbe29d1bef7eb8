#include "rackdet/formats/cascade_io.h"

#include <array>
#include <cerrno>
#include <cfloat>
#include <charconv>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <iomanip>
#include <sstream>
#include <stdexcept>
#include <string_view>
#include <system_error>
#include <utility>
#include <vector>

#include "formats/internal/line_tokens.h"

namespace rackdet {
namespace {

/// The tokens of one line: views into the text, at most kMaxTokens kept (all counted).
struct Tokens {
  static constexpr std::size_t kMaxTokens = 10;
  std::array<std::string_view, kMaxTokens> tok;
  std::size_t count = 0;

  std::size_t size() const { return count; }
  std::string operator[](std::size_t i) const { return std::string(tok[i]); }
  std::string_view view(std::size_t i) const { return tok[i]; }
};

/// ParseHaarType without a std::string: the first letter rules out most names.
bool ParseType(std::string_view name, HaarType* type) {
  for (const HaarType t : {HaarType::kEdgeX, HaarType::kEdgeY, HaarType::kLineX, HaarType::kLineY,
                           HaarType::kChecker, HaarType::kCenterSurround}) {
    const char* known = HaarTypeName(t);
    if (!name.empty() && name[0] == known[0] && name == known) {
      *type = t;
      return true;
    }
  }
  return false;
}

/// Reads meaningful lines (no comments, no blanks) split into tokens, counting lines.
class LineReader {
 public:
  LineReader(std::string_view text, std::string source)
      : lines_(text), source_(std::move(source)) {}

  /// The next meaningful line's tokens; false at the end of the input.
  bool Next(Tokens* t) {
    std::string_view line;
    while (lines_.Next(&line)) {
      const std::size_t first = line.find_first_not_of(" \t");
      if (first != std::string_view::npos && line[first] == '#') continue;  // most comments
      Split(line, t);
      if (t->count == 0 || t->tok[0][0] == '#') continue;
      return true;
    }
    at_end_ = true;
    return false;
  }
  /// Fails unless Next gives a line; `expected` says what was (built only on failure).
  template <typename Expected>
  Tokens Need(Expected expected) {
    Tokens t;
    if (!Next(&t)) Fail("unexpected end of file (truncated?), expected " + std::string(expected()));
    return t;
  }
  /// True if only comments and blanks remain.
  bool AtEnd() {
    Tokens t;
    return !Next(&t);
  }

  [[noreturn]] void Fail(const std::string& what) const {
    throw FormatError(source_, lines_.number() + (at_end_ ? 1 : 0), what);
  }

  void Expect(const Tokens& t, const char* keyword, std::size_t count, const char* form) const {
    if (t.view(0) != keyword) Fail(std::string("expected '") + form + "', got '" + t[0] + "'");
    if (t.size() != count) {
      Fail(std::string("expected '") + form + "' (" + std::to_string(count) + " fields), got " +
           std::to_string(t.size()) + " fields");
    }
  }

  // Numbers: read here where the token is plainly a number (std::from_chars for doubles: the
  // correctly rounded value, as strtod's; no allocation), otherwise strtod / strtol decide as
  // they always did (a '+', hex, out of range, garbage).
  double Double(std::string_view token, const char* what) const {
    double v = 0.0;
    const auto [ptr, ec] = std::from_chars(token.data(), token.data() + token.size(), v);
    if (ec == std::errc() && ptr == token.data() + token.size() && std::isfinite(v) &&
        (v == 0.0 || std::fabs(v) > DBL_MIN)) {  // tiny: whether it underflows, strtod says
      return v;
    }
    return SlowDouble(token, what);
  }

  long Int(std::string_view token, const char* what) const {
    // Up to 7 digits after an optional '-': within the limit, read here digit by digit.
    const char* p = token.data();
    const char* const end = p + token.size();
    const bool minus = p < end && *p == '-';
    p += minus ? 1 : 0;
    if (p < end && end - p <= 7) {
      long v = 0;
      for (; p < end && static_cast<unsigned char>(*p - '0') <= 9; ++p) v = v * 10 + (*p - '0');
      if (p == end && v <= kIntLimit) return minus ? -v : v;
    }
    return SlowInt(token, what);
  }

 private:
  static constexpr long kIntLimit = 1000000;

  double SlowDouble(std::string_view token, const char* what) const {
    const std::string tok(token);
    errno = 0;
    char* end = nullptr;
    const double v = std::strtod(tok.c_str(), &end);
    if (tok.empty() || *end != '\0' || errno == ERANGE || !std::isfinite(v)) {
      Fail(std::string("expected a finite number for ") + what + ", got '" + tok + "'");
    }
    return v;
  }
  long SlowInt(std::string_view token, const char* what) const {
    const std::string tok(token);
    errno = 0;
    char* end = nullptr;
    const long v = std::strtol(tok.c_str(), &end, 10);
    if (tok.empty() || *end != '\0' || errno == ERANGE || v < -kIntLimit || v > kIntLimit) {
      Fail(std::string("expected an integer for ") + what + ", got '" + tok + "'");
    }
    return v;
  }

  static void Split(std::string_view line, Tokens* t) {
    t->count = 0;
    const char* p = line.data();
    const char* const end = p + line.size();
    // Every blank is <= ' ', so one compare settles almost every character.
    const auto blank = [](char c) {
      return static_cast<unsigned char>(c) <= ' ' && internal::IsBlank(c);
    };
    while (true) {
      while (p < end && blank(*p)) ++p;
      if (p == end) return;
      const char* const b = p;
      while (p < end && !blank(*p)) ++p;
      if (t->count < Tokens::kMaxTokens) {
        t->tok[t->count] = std::string_view(b, static_cast<std::size_t>(p - b));
      }
      ++t->count;
    }
  }

  internal::Lines lines_;
  std::string source_;
  bool at_end_ = false;
};

}  // namespace

HaarCascade ParseHaarCascade(std::istream& in, const std::string& source) {
  std::string text;
  internal::ReadAll(in, &text);
  if (in.bad()) throw FormatError(source, 0, "read error");
  LineReader r(text, source);
  auto t = r.Need([] { return "'rackdet-cascade 1'"; });
  if (t.view(0) != "rackdet-cascade") {
    r.Fail("expected 'rackdet-cascade 1' (not a cascade file?), got '" + t[0] + "'");
  }
  r.Expect(t, "rackdet-cascade", 2, "rackdet-cascade <version>");
  if (t.view(1) != "1") {
    r.Fail("unsupported cascade format version '" + t[1] + "', this build reads version 1");
  }

  t = r.Need([] { return "'rack <name>'"; });
  r.Expect(t, "rack", 2, "rack <name>");
  const std::string rack = t[1];

  t = r.Need([] { return "'window 25 21'"; });
  r.Expect(t, "window", 3, "window <cols> <rows>");
  if (r.Int(t.view(1), "window columns") != kWindowCols ||
      r.Int(t.view(2), "window rows") != kWindowRows) {
    r.Fail("window " + t[1] + " " + t[2] + " is not supported, this build uses window " +
           std::to_string(kWindowCols) + " " + std::to_string(kWindowRows));
  }

  t = r.Need([] { return "'resolution <m_per_cell>'"; });
  r.Expect(t, "resolution", 2, "resolution <m_per_cell>");
  const double resolution = r.Double(t.view(1), "resolution");
  if (!(resolution > 0.0)) r.Fail("resolution must be > 0, got " + t[1]);

  t = r.Need([] { return "'stages <count>'"; });
  r.Expect(t, "stages", 2, "stages <count>");
  const long stage_count = r.Int(t.view(1), "stage count");
  if (stage_count < 0 || stage_count > 1000) {
    r.Fail("stage count must be in [0, 1000], got " + t[1]);
  }

  std::vector<CascadeStage> stages;
  for (long s = 0; s < stage_count; ++s) {
    const std::string stage_form = "stage " + std::to_string(s) + " <weak_count> <threshold>";
    t = r.Need([&] {
      return "'" + stage_form + "' (" + std::to_string(stage_count - s) + " more stages)";
    });
    r.Expect(t, "stage", 4, stage_form.c_str());
    if (r.Int(t.view(1), "stage index") != s) {
      r.Fail("expected stage index " + std::to_string(s) + ", got " + t[1]);
    }
    const long weak_count = r.Int(t.view(2), "weak count");
    if (weak_count < 1 || weak_count > 100000) {
      r.Fail("weak count must be in [1, 100000], got " + t[2]);
    }
    CascadeStage stage;
    stage.threshold = r.Double(t.view(3), "stage threshold");
    stage.stumps.reserve(static_cast<std::size_t>(weak_count));
    for (long i = 0; i < weak_count; ++i) {
      constexpr const char* kWeakForm =
          "weak <type> <col> <row> <cell_w> <cell_h> <threshold> <left> <right>";
      t = r.Need([&] {
        return std::string("'") + kWeakForm + "' (" + std::to_string(weak_count - i) +
               " more weak classifiers of stage " + std::to_string(s) + ")";
      });
      r.Expect(t, "weak", 9, kWeakForm);
      Stump stump;
      if (!ParseType(t.view(1), &stump.feature.type)) {
        r.Fail("unknown feature type '" + t[1] +
               "' (expected edge_x, edge_y, line_x, line_y, checker or center_surround)");
      }
      stump.feature.col = static_cast<int>(r.Int(t.view(2), "feature col"));
      stump.feature.row = static_cast<int>(r.Int(t.view(3), "feature row"));
      stump.feature.cell_w = static_cast<int>(r.Int(t.view(4), "feature cell_w"));
      stump.feature.cell_h = static_cast<int>(r.Int(t.view(5), "feature cell_h"));
      if (!stump.feature.Valid()) {
        r.Fail("feature " + t[1] + " at (" + t[2] + ", " + t[3] + ") of unit " + t[4] + "x" + t[5] +
               " does not fit in the " + std::to_string(kWindowCols) + "x" +
               std::to_string(kWindowRows) + " window");
      }
      stump.threshold = static_cast<std::int32_t>(r.Int(t.view(6), "stump threshold"));
      stump.left = r.Double(t.view(7), "left value");
      stump.right = r.Double(t.view(8), "right value");
      stage.stumps.push_back(stump);
    }
    stages.push_back(std::move(stage));
  }
  t = r.Need([] { return "'end'"; });
  if (t.view(0) != "end" || t.size() != 1) {
    r.Fail("expected 'end' after " + std::to_string(stage_count) + " stages, got '" + t[0] + "'");
  }
  if (!r.AtEnd()) r.Fail("unexpected content after 'end'");
  return HaarCascade(std::move(stages), resolution, rack);
}

HaarCascade LoadHaarCascade(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error("cannot open cascade file '" + path + "'");
  return ParseHaarCascade(in, path);
}

void WriteHaarCascade(std::ostream& out, const HaarCascade& cascade, const std::string& header_comment) {
  std::istringstream comment(header_comment);
  for (std::string line; std::getline(comment, line);) out << "# " << line << "\n";
  out << "rackdet-cascade 1\n";
  out << "rack " << (cascade.rack().empty() ? "unnamed" : cascade.rack()) << "\n";
  out << "window " << kWindowCols << " " << kWindowRows << "\n";
  out << std::setprecision(17);
  out << "resolution " << cascade.resolution() << "\n";
  out << "stages " << cascade.stage_count() << "\n";
  for (int s = 0; s < cascade.stage_count(); ++s) {
    const CascadeStage& stage = cascade.stages()[static_cast<std::size_t>(s)];
    out << "stage " << s << " " << stage.stumps.size() << " " << stage.threshold << "\n";
    for (const Stump& st : stage.stumps) {
      const HaarFeature& f = st.feature;
      out << "weak " << HaarTypeName(f.type) << " " << f.col << " " << f.row << " " << f.cell_w << " " << f.cell_h << " "
          << st.threshold << " " << st.left << " " << st.right << "\n";
    }
  }
  out << "end\n";
}

void SaveHaarCascade(const std::string& path, const HaarCascade& cascade, const std::string& header_comment) {
  std::ofstream out(path);
  if (!out) throw std::runtime_error("cannot write cascade file '" + path + "'");
  WriteHaarCascade(out, cascade, header_comment);
  out.flush();
  if (!out) throw std::runtime_error("error writing cascade file '" + path + "'");
}

}  // namespace rackdet
