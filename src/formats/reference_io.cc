// Reference view files (see reference_io.h).
#include "rackdet/formats/reference_io.h"

#include <cmath>
#include <fstream>
#include <iomanip>
#include <istream>
#include <limits>
#include <memory>
#include <ostream>
#include <set>
#include <sstream>
#include <stdexcept>
#include <string_view>

#include "formats/internal/line_tokens.h"
#include "formats/internal/reference_rules.h"

namespace rackdet {
namespace {

using Tokens = internal::LineTokens;

/// The bytes of a file, read at once into a buffer of its size (not zero-filled first: the
/// largest start-up cost after the parse itself was filling and copying buffers).
class FileBytes {
 public:
  explicit FileBytes(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    if (!in) throw std::runtime_error("cannot open reference file " + path);
    std::streamoff size = -1;
    if (in.seekg(0, std::ios::end)) size = in.tellg();
    in.clear();
    if (size > 0 && static_cast<std::uint64_t>(size) <= std::numeric_limits<std::size_t>::max() &&
        in.seekg(0, std::ios::beg)) {
      const auto n = static_cast<std::size_t>(size);
      bytes_.reset(new char[n]);
      in.read(bytes_.get(), static_cast<std::streamsize>(n));
      size_ = static_cast<std::size_t>(in.gcount());
      if (size_ == n) in.peek();  // at the end unless the file grew meanwhile
    }
    if (!in.eof()) {  // no size (a pipe), or more than it said: read the rest
      in.clear();
      if (bytes_) rest_.assign(bytes_.get(), size_);
      internal::ReadAll(in, &rest_);
      bytes_.reset();
    }
    if (in.bad()) throw FormatError(path, 0, "read error");
  }
  std::string_view view() const {
    return bytes_ ? std::string_view(bytes_.get(), size_) : std::string_view(rest_);
  }

 private:
  std::unique_ptr<char[]> bytes_;
  std::size_t size_ = 0;
  std::string rest_;
};

ReferenceSet ParseTextReferences(std::string_view text, const std::string& source);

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

ReferenceSet RoundToTextPrecision(const ReferenceSet& set) {
  std::stringstream text;
  WriteReferences(text, set);
  return ParseTextReferences(text.str(), "the text form of the references");
}

void SaveReferences(const std::string& path, const ReferenceSet& set, const std::string& comment,
                    ReferenceEncoding encoding) {
  std::ofstream out(path, std::ios::binary);
  if (!out) throw std::runtime_error("cannot write " + path);
  if (encoding == ReferenceEncoding::kText) {
    WriteReferences(out, set, comment);
  } else {
    WriteBinaryReferences(out, RoundToTextPrecision(set), comment);
  }
  out.flush();
  if (!out) throw std::runtime_error("error writing " + path);
}

ReferenceSet ParseReferences(std::string_view data, const std::string& source) {
  if (internal::LooksBinary(data)) return internal::ParseBinaryReferences(data, source);
  return ParseTextReferences(data, source);
}

namespace {

ReferenceSet ParseTextReferences(std::string_view text, const std::string& source) {
  ReferenceSet set;
  internal::Lines lines(text);
  std::string_view line_text;
  bool header = false, have_rack = false;
  long expected = 0;  // points still owed by the current view
  std::uint64_t view_line = 0;
  std::set<std::string> names;
  const auto owed_error = [&](std::uint64_t at) {
    const ReferenceView& view = set.views.back();
    throw FormatError(
        source, at,
        "view '" + view.name + "' (line " + std::to_string(view_line) + ") declares " +
            std::to_string(view.points_rack.size() + static_cast<std::size_t>(expected)) +
            " points but has " + std::to_string(view.points_rack.size()));
  };
  while (lines.Next(&line_text)) {
    const std::uint64_t line = lines.number();
    // Only white space (also "\r ", "\f": no tokens) is a blank line too, as in the rack
    // model and cascade readers (found by fuzzing: keyword() of no tokens was undefined).
    Tokens t(source, line, line_text);
    if (t.empty() || t.keyword()[0] == '#') continue;
    const std::string_view key = t.keyword();
    if (!header) {
      if (key != "rackdet-refs") {
        t.Fail("expected the header 'rackdet-refs 1', got '" + std::string(key) + "'");
      }
      const std::string_view version = t.Word("the format version");
      if (version != "1") {
        t.Fail("unsupported rackdet-refs version '" + std::string(version) + "' (expected 1)");
      }
      t.End();
      header = true;
      continue;
    }
    if (key == "p") {
      if (expected <= 0) {
        t.Fail(set.views.empty() ? "a point before any 'view' line"
                                 : "more points than view '" + set.views.back().name + "' declares");
      }
      ReferenceView& view = set.views.back();
      const double x = t.Number("x [m]");
      const double y = t.Number("y [m]");
      const bool with_normal = t.HasMore();
      if (!view.points_rack.empty() && with_normal != !view.normals_rack.empty()) {
        t.Fail("normals must be given for all points of view '" + view.name + "' or for none");
      }
      if (with_normal) {
        const double nx = t.Number("normal x");  // one statement each: fields in order
        const double ny = t.Number("normal y");
        const Point2 n(nx, ny);
        if (std::abs(n.norm() - 1.0) > internal::kTextNormalTolerance) {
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
      set.rack = std::string(t.Word("the rack type name"));
      t.End();
      have_rack = true;
    } else if (key == "view") {
      if (!have_rack) t.Fail("a 'view' before the 'rack' line");
      ReferenceView view;
      view.name = std::string(t.Word("the view name"));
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
      t.Fail("unknown record '" + std::string(key) + "' (expected rack, view or p)");
    }
  }
  const std::uint64_t line = lines.number();
  if (!header) throw FormatError(source, line, "empty file: expected the header 'rackdet-refs 1'");
  if (expected > 0) owed_error(line);
  if (set.views.empty()) throw FormatError(source, line, "no 'view' in the file");
  return set;
}

}  // namespace

ReferenceSet ParseReferences(std::istream& in, const std::string& source) {
  std::string data;
  internal::ReadAll(in, &data);
  if (in.bad()) throw FormatError(source, 0, "read error");
  return ParseReferences(data, source);
}

ReferenceSet LoadReferences(const std::string& path) {
  return ParseReferences(FileBytes(path).view(), path);
}

}  // namespace rackdet
