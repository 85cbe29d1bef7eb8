#include "rackdet/formats/cascade_io.h"

#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <iomanip>
#include <sstream>
#include <stdexcept>
#include <utility>
#include <vector>

namespace rackdet {
namespace {

/// Reads meaningful lines (no comments, no blanks) split into tokens, counting lines.
class LineReader {
 public:
  LineReader(std::istream& in, std::string source) : in_(in), source_(std::move(source)) {}

  /// Next meaningful line's tokens; throws at the end of input naming what was expected.
  std::vector<std::string> Next(const std::string& expected) {
    std::string line;
    while (std::getline(in_, line)) {
      ++line_;
      std::istringstream ss(line);
      std::vector<std::string> tokens;
      for (std::string t; ss >> t;) tokens.push_back(t);
      if (tokens.empty() || tokens[0][0] == '#') continue;
      return tokens;
    }
    ++line_;
    Fail("unexpected end of file (truncated?), expected " + expected);
  }

  /// True if only comments and blanks remain.
  bool AtEnd() {
    std::string line;
    while (std::getline(in_, line)) {
      ++line_;
      std::istringstream ss(line);
      std::string t;
      if (!(ss >> t) || t[0] == '#') continue;
      return false;
    }
    return true;
  }

  [[noreturn]] void Fail(const std::string& what) const { throw FormatError(source_, line_, what); }

  void Expect(const std::vector<std::string>& tokens, const std::string& keyword, std::size_t count,
              const std::string& form) const {
    if (tokens[0] != keyword) Fail("expected '" + form + "', got '" + tokens[0] + "'");
    if (tokens.size() != count) {
      Fail("expected '" + form + "' (" + std::to_string(count) + " fields), got " + std::to_string(tokens.size()) +
           " fields");
    }
  }

  double Double(const std::string& token, const std::string& what) const {
    errno = 0;
    char* end = nullptr;
    const double v = std::strtod(token.c_str(), &end);
    if (token.empty() || *end != '\0' || errno == ERANGE || !std::isfinite(v)) {
      Fail("expected a finite number for " + what + ", got '" + token + "'");
    }
    return v;
  }

  long Int(const std::string& token, const std::string& what) const {
    errno = 0;
    char* end = nullptr;
    const long v = std::strtol(token.c_str(), &end, 10);
    if (token.empty() || *end != '\0' || errno == ERANGE || v < -1000000 || v > 1000000) {
      Fail("expected an integer for " + what + ", got '" + token + "'");
    }
    return v;
  }

 private:
  std::istream& in_;
  std::string source_;
  std::uint64_t line_ = 0;
};

}  // namespace

HaarCascade ParseHaarCascade(std::istream& in, const std::string& source) {
  LineReader r(in, source);
  auto t = r.Next("'rackdet-cascade 1'");
  if (t[0] != "rackdet-cascade") r.Fail("expected 'rackdet-cascade 1' (not a cascade file?), got '" + t[0] + "'");
  r.Expect(t, "rackdet-cascade", 2, "rackdet-cascade <version>");
  if (t[1] != "1") r.Fail("unsupported cascade format version '" + t[1] + "', this build reads version 1");

  t = r.Next("'rack <name>'");
  r.Expect(t, "rack", 2, "rack <name>");
  const std::string rack = t[1];

  t = r.Next("'window 25 21'");
  r.Expect(t, "window", 3, "window <cols> <rows>");
  if (r.Int(t[1], "window columns") != kWindowCols || r.Int(t[2], "window rows") != kWindowRows) {
    r.Fail("window " + t[1] + " " + t[2] + " is not supported, this build uses window " +
           std::to_string(kWindowCols) + " " + std::to_string(kWindowRows));
  }

  t = r.Next("'resolution <m_per_cell>'");
  r.Expect(t, "resolution", 2, "resolution <m_per_cell>");
  const double resolution = r.Double(t[1], "resolution");
  if (!(resolution > 0.0)) r.Fail("resolution must be > 0, got " + t[1]);

  t = r.Next("'stages <count>'");
  r.Expect(t, "stages", 2, "stages <count>");
  const long stage_count = r.Int(t[1], "stage count");
  if (stage_count < 0 || stage_count > 1000) r.Fail("stage count must be in [0, 1000], got " + t[1]);

  std::vector<CascadeStage> stages;
  for (long s = 0; s < stage_count; ++s) {
    const std::string stage_form = "stage " + std::to_string(s) + " <weak_count> <threshold>";
    t = r.Next("'" + stage_form + "' (" + std::to_string(stage_count - s) + " more stages)");
    r.Expect(t, "stage", 4, stage_form);
    if (r.Int(t[1], "stage index") != s) r.Fail("expected stage index " + std::to_string(s) + ", got " + t[1]);
    const long weak_count = r.Int(t[2], "weak count");
    if (weak_count < 1 || weak_count > 100000) r.Fail("weak count must be in [1, 100000], got " + t[2]);
    CascadeStage stage;
    stage.threshold = r.Double(t[3], "stage threshold");
    for (long i = 0; i < weak_count; ++i) {
      const std::string weak_form = "weak <type> <col> <row> <cell_w> <cell_h> <threshold> <left> <right>";
      t = r.Next("'" + weak_form + "' (" + std::to_string(weak_count - i) + " more weak classifiers of stage " +
                 std::to_string(s) + ")");
      r.Expect(t, "weak", 9, weak_form);
      Stump stump;
      if (!ParseHaarType(t[1], &stump.feature.type)) {
        r.Fail("unknown feature type '" + t[1] + "' (expected edge_x, edge_y, line_x, line_y, checker or center_surround)");
      }
      stump.feature.col = static_cast<int>(r.Int(t[2], "feature col"));
      stump.feature.row = static_cast<int>(r.Int(t[3], "feature row"));
      stump.feature.cell_w = static_cast<int>(r.Int(t[4], "feature cell_w"));
      stump.feature.cell_h = static_cast<int>(r.Int(t[5], "feature cell_h"));
      if (!stump.feature.Valid()) {
        r.Fail("feature " + t[1] + " at (" + t[2] + ", " + t[3] + ") of unit " + t[4] + "x" + t[5] +
               " does not fit in the " + std::to_string(kWindowCols) + "x" + std::to_string(kWindowRows) + " window");
      }
      stump.threshold = static_cast<std::int32_t>(r.Int(t[6], "stump threshold"));
      stump.left = r.Double(t[7], "left value");
      stump.right = r.Double(t[8], "right value");
      stage.stumps.push_back(stump);
    }
    stages.push_back(std::move(stage));
  }
  t = r.Next("'end'");
  if (t[0] != "end" || t.size() != 1) {
    r.Fail("expected 'end' after " + std::to_string(stage_count) + " stages, got '" + t[0] + "'");
  }
  if (!r.AtEnd()) r.Fail("unexpected content after 'end'");
  return HaarCascade(std::move(stages), resolution, rack);
}

HaarCascade LoadHaarCascade(const std::string& path) {
  std::ifstream in(path);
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
