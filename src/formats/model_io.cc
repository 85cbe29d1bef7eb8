#include "rackdet/formats/model_io.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <istream>
#include <sstream>
#include <stdexcept>
#include <string_view>
#include <system_error>

#include "formats/internal/line_tokens.h"

namespace rackdet {
namespace {

constexpr double kSymmetryTolerance = 1e-3;  // [m] how far a rotated leg may be from its twin

using LineParser = internal::LineTokens;

bool Near(const Point2& a, const Point2& b) { return (a - b).norm() <= kSymmetryTolerance; }

/// The index of a leg without a twin under a turn by 2*pi/n, or -1 when the model is symmetric.
int FindAsymmetricLeg(const RackModel& m, int n) {
  const Pose2 turn(0.0, 0.0, 2.0 * kPi / n);
  for (std::size_t i = 0; i < m.legs.size(); ++i) {
    const Point2 c = turn * m.legs[i].center;
    const bool found = std::any_of(m.legs.begin(), m.legs.end(), [&](const RackLeg& o) {
      return o.shape == m.legs[i].shape && std::fabs(o.size - m.legs[i].size) <= kSymmetryTolerance &&
             Near(o.center, c);
    });
    if (!found) return static_cast<int>(i);
  }
  return -1;
}

int FindAsymmetricPanel(const RackModel& m, int n) {
  const Pose2 turn(0.0, 0.0, 2.0 * kPi / n);
  for (std::size_t i = 0; i < m.panels.size(); ++i) {
    const Point2 a = turn * m.panels[i].a, b = turn * m.panels[i].b;
    const bool found = std::any_of(m.panels.begin(), m.panels.end(), [&](const RackPanel& o) {
      return (Near(o.a, a) && Near(o.b, b)) || (Near(o.a, b) && Near(o.b, a));
    });
    if (!found) return static_cast<int>(i);
  }
  return -1;
}

}  // namespace

RackModel ParseRackModel(std::istream& in, const std::string& source) {
  RackModel model;
  std::uint64_t number = 0, symmetry_line = 0;
  std::vector<std::uint64_t> leg_lines, panel_lines;
  bool header = false, named = false;
  std::string text;
  while (std::getline(in, text)) {
    ++number;
    LineParser p(source, number, text);
    if (p.empty() || p.keyword()[0] == '#') continue;
    const std::string_view k = p.keyword();
    if (!header) {
      if (k != "rackdet-rack") {
        p.Fail("expected the header 'rackdet-rack 1', got '" + std::string(k) + "'");
      }
      const std::string_view v = p.Word("a format version");
      if (v != "1") {
        p.Fail("unsupported rackdet-rack version " + std::string(v) +
               " (this reader knows version 1)");
      }
      p.End();
      header = true;
    } else if (k == "name") {
      if (named) p.Fail("a second name line");
      model.name = p.Word("the rack name");
      p.End();
      named = true;
    } else if (k == "symmetry") {
      if (symmetry_line != 0) p.Fail("a second symmetry line");
      const std::string_view v = p.Word("the symmetry order (1, 2 or 4)");
      if (v != "1" && v != "2" && v != "4") {
        p.Fail("symmetry must be 1, 2 or 4, got '" + std::string(v) + "'");
      }
      model.symmetry = v[0] - '0';
      p.End();
      symmetry_line = number;
    } else if (k == "leg") {
      RackLeg leg;
      const std::string_view shape = p.Word("the leg shape (square or round)");
      if (shape == "square") {
        leg.shape = RackLeg::Shape::kSquare;
        leg.size = p.Positive("the leg side [m]");
      } else if (shape == "round") {
        leg.shape = RackLeg::Shape::kRound;
        leg.size = p.Positive("the leg diameter [m]");
      } else {
        p.Fail("expected the leg shape (square or round), got '" + std::string(shape) + "'");
      }
      const double x = p.Number("the leg's x [m]");
      const double y = p.Number("the leg's y [m]");
      leg.center = Point2(x, y);
      p.End();
      model.legs.push_back(leg);
      leg_lines.push_back(number);
    } else if (k == "panel") {
      RackPanel panel;
      const double x1 = p.Number("x1 [m]");
      const double y1 = p.Number("y1 [m]");
      const double x2 = p.Number("x2 [m]");
      const double y2 = p.Number("y2 [m]");
      panel.a = Point2(x1, y1);
      panel.b = Point2(x2, y2);
      p.End();
      if (Near(panel.a, panel.b)) p.Fail("a panel needs two distinct end points");
      model.panels.push_back(panel);
      panel_lines.push_back(number);
    } else if (k == "rackdet-rack") {
      p.Fail("a second header line");
    } else {
      p.Fail("unknown keyword '" + std::string(k) + "' (expected name, symmetry, leg or panel)");
    }
  }
  if (in.bad()) throw FormatError(source, number + 1, "read error");
  if (!header) throw FormatError(source, number + 1, "expected the header 'rackdet-rack 1', got the end of the file");
  if (!named) throw FormatError(source, number + 1, "no name line (every rack model needs 'name <rack-name>')");
  if (model.legs.empty()) throw FormatError(source, number + 1, "no leg lines (a rack model needs at least one leg)");
  if (model.symmetry > 1) {
    const std::string turn = model.symmetry == 2 ? "a half turn" : "a quarter turn";
    if (const int i = FindAsymmetricLeg(model, model.symmetry); i >= 0) {
      throw FormatError(source, symmetry_line,
                        "symmetry " + std::to_string(model.symmetry) + " declared, but the leg of line " +
                            std::to_string(leg_lines[static_cast<std::size_t>(i)]) +
                            " has no twin under " + turn);
    }
    if (const int i = FindAsymmetricPanel(model, model.symmetry); i >= 0) {
      throw FormatError(source, symmetry_line,
                        "symmetry " + std::to_string(model.symmetry) + " declared, but the panel of line " +
                            std::to_string(panel_lines[static_cast<std::size_t>(i)]) +
                            " has no twin under " + turn);
    }
  }
  return model;
}

RackModel LoadRackModel(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error(path + ": cannot open rack model");
  return ParseRackModel(in, path);
}

std::vector<RackModel> LoadRackModelsDir(const std::string& dir) {
  namespace fs = std::filesystem;
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) throw std::runtime_error(dir + ": not a directory of rack models");
  std::vector<std::string> files;
  for (fs::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) {
    if (it->path().extension() == ".rack" && it->is_regular_file(ec)) files.push_back(it->path().string());
  }
  if (ec) throw std::runtime_error(dir + ": cannot list: " + ec.message());
  std::sort(files.begin(), files.end());  // the listing order of a directory is arbitrary
  std::vector<RackModel> models;
  std::vector<std::string> origin;
  for (const std::string& f : files) {
    RackModel m = LoadRackModel(f);
    for (std::size_t i = 0; i < models.size(); ++i) {
      if (models[i].name == m.name) {
        throw std::runtime_error(f + ": rack name '" + m.name + "' is already defined by " + origin[i]);
      }
    }
    models.push_back(std::move(m));
    origin.push_back(f);
  }
  std::sort(models.begin(), models.end(),
            [](const RackModel& a, const RackModel& b) { return a.name < b.name; });
  return models;
}

const RackModel* FindRackModel(const std::vector<RackModel>& models, const std::string& name) {
  for (const RackModel& m : models) {
    if (m.name == name) return &m;
  }
  return nullptr;
}

}  // namespace rackdet
