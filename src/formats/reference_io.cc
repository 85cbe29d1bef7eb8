// Reference view files (see reference_io.h).
#include "rackdet/formats/reference_io.h"

#include "formats/internal/line_tokens.h"

#include <cmath>
#include <fstream>
#include <iomanip>
#include <istream>
#include <ostream>
#include <set>
#include <sstream>
#include <stdexcept>
#include <system_error>

namespace rackdet {
namespace {

constexpr double kNormalTolerance = 1e-3;  // [-] how far |n| may be from 1

using Tokens = internal::LineTokens;

}  // namespace

void WriteReferences(std::ostream& out, const ReferenceSet& set, const std::string& comment) {
  if (!comment.empty()) {
    std::istringstream lines(comment);
    std::string line;
    while (std::getline(lines, line)) out << "# " << line << "\n";
  }
  out << "rackdet-refs 1\n";
  out << "rack " << set.rack << "\n";
  // Micrometres and 1e-6 normals: far below the range noise, and the file stays small.
  out << std::fixed;
  for (const ReferenceView& view : set.views) {
    const bool normals = view.normals_rack.size() == view.points_rack.size();
    out << std::setprecision(6) << "view " << view.name << " " << view.T_rack_viewpoint.x << " "
        << view.T_rack_viewpoint.y << " " << view.T_rack_viewpoint.yaw << " "
        << view.points_rack.size() << "\n";
    for (std::size_t i = 0; i < view.points_rack.size(); ++i) {
      const Point2& p = view.points_rack[i];
      out << "p " << p.x() << " " << p.y();
      if (normals) out << " " << view.normals_rack[i].x() << " " << view.normals_rack[i].y();
      out << "\n";
    }
  }
}

void SaveReferences(const std::string& path, const ReferenceSet& set, const std::string& comment) {
  std::ofstream out(path);
  if (!out) throw std::runtime_error("cannot write " + path);
  WriteReferences(out, set, comment);
  out.flush();
  if (!out) throw std::runtime_error("error writing " + path);
}

ReferenceSet ParseReferences(std::istream& in, const std::string& source) {
  ReferenceSet set;
  std::string text;
  std::uint64_t line = 0;
  bool header = false, have_rack = false;
  long expected = 0;  // points still owed by the current view
  std::uint64_t view_line = 0;
  std::set<std::string> names;
  const auto owed_error = [&](std::uint64_t at) {
    throw FormatError(source, at,
                      "view '" + set.views.back().name + "' (line " + std::to_string(view_line) +
                          ") declares " + std::to_string(set.views.back().points_rack.size() + expected) +
                          " points but has " + std::to_string(set.views.back().points_rack.size()));
  };
  while (std::getline(in, text)) {
    ++line;
    if (!text.empty() && text.back() == '\r') text.pop_back();
    const std::size_t first = text.find_first_not_of(" \t");
    if (first == std::string::npos || text[first] == '#') continue;
    Tokens t(source, line, text);
    // Only other white space ("\r ", "\f": no tokens) is a blank line too, as in the rack
    // model and cascade readers (found by fuzzing: keyword() of no tokens was undefined).
    if (t.empty() || t.keyword()[0] == '#') continue;
    if (!header) {
      if (t.keyword() != "rackdet-refs") {
        t.Fail("expected the header 'rackdet-refs 1', got '" + t.keyword() + "'");
      }
      const std::string& version = t.Word("the format version");
      if (version != "1") t.Fail("unsupported rackdet-refs version '" + version + "' (expected 1)");
      t.End();
      header = true;
      continue;
    }
    const std::string& key = t.keyword();
    if (key == "p") {
      if (expected <= 0) {
        t.Fail(set.views.empty() ? "a point before any 'view' line"
                                 : "more points than view '" + set.views.back().name + "' declares");
      }
      ReferenceView& view = set.views.back();
      const double x = t.Number("x [m]");
      const double y = t.Number("y [m]");
      const bool with_normal = t.size() > 3;
      if (!view.points_rack.empty() && with_normal != !view.normals_rack.empty()) {
        t.Fail("normals must be given for all points of view '" + view.name + "' or for none");
      }
      if (with_normal) {
        const double nx = t.Number("normal x");  // one statement each: fields in order
        const double ny = t.Number("normal y");
        const Point2 n(nx, ny);
        if (std::abs(n.norm() - 1.0) > kNormalTolerance) {
          t.Fail("the normal must have unit length, got |n| = " + std::to_string(n.norm()));
        }
        view.normals_rack.push_back(n.normalized());
      }
      t.End();
      view.points_rack.emplace_back(x, y);
      --expected;
      continue;
    }
    if (expected > 0) owed_error(line);
    if (key == "rack") {
      if (have_rack) t.Fail("a second 'rack' line");
      if (!set.views.empty()) t.Fail("the 'rack' line must come before the views");
      set.rack = t.Word("the rack type name");
      t.End();
      have_rack = true;
    } else if (key == "view") {
      if (!have_rack) t.Fail("a 'view' before the 'rack' line");
      ReferenceView view;
      view.name = t.Word("the view name");
      if (!names.insert(view.name).second) t.Fail("a second view named '" + view.name + "'");
      const double x = t.Number("the viewpoint x [m]");
      const double y = t.Number("the viewpoint y [m]");
      const double yaw = t.Number("the viewpoint yaw [rad]");
      view.T_rack_viewpoint = Pose2(x, y, yaw);
      expected = t.Count("the point count");
      t.End();
      view_line = line;
      set.views.push_back(std::move(view));
    } else {
      t.Fail("unknown record '" + key + "' (expected rack, view or p)");
    }
  }
  if (in.bad()) throw FormatError(source, line, "read error");
  if (!header) throw FormatError(source, line, "empty file: expected the header 'rackdet-refs 1'");
  if (expected > 0) owed_error(line);
  if (set.views.empty()) throw FormatError(source, line, "no 'view' in the file");
  return set;
}

ReferenceSet LoadReferences(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error("cannot open reference file " + path);
  return ParseReferences(in, path);
}

}  // namespace rackdet
