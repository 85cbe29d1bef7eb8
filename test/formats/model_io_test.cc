#include "rackdet/formats/model_io.h"

#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>

#include <gtest/gtest.h>

namespace rackdet {
namespace {

namespace fs = std::filesystem;

RackModel Parse(const std::string& text) {
  std::istringstream in(text);
  return ParseRackModel(in, "mem.rack");
}

void ExpectLeg(const RackModel& m, RackLeg::Shape shape, double size, double x, double y) {
  for (const RackLeg& leg : m.legs) {
    if (std::fabs(leg.center.x() - x) < 1e-12 && std::fabs(leg.center.y() - y) < 1e-12) {
      EXPECT_EQ(leg.shape, shape) << m.name << " leg at (" << x << ", " << y << ")";
      EXPECT_DOUBLE_EQ(leg.size, size) << m.name << " leg at (" << x << ", " << y << ")";
      return;
    }
  }
  ADD_FAILURE() << m.name << ": no leg at (" << x << ", " << y << ")";
}

TEST(ModelIoTest, ShippedRackA) {
  const RackModel m = LoadRackModel(std::string(RACKDET_SOURCE_DIR) + "/models/rack-a.rack");
  EXPECT_EQ(m.name, "rack-a");
  EXPECT_EQ(m.symmetry, 2);
  EXPECT_DOUBLE_EQ(m.YawPeriod(), kPi);
  ASSERT_EQ(m.legs.size(), 4u);
  for (const double x : {0.55, -0.55}) {
    for (const double y : {0.45, -0.45}) ExpectLeg(m, RackLeg::Shape::kSquare, 0.050, x, y);
  }
  EXPECT_TRUE(m.panels.empty());
}

TEST(ModelIoTest, ShippedRackB) {
  const RackModel m = LoadRackModel(std::string(RACKDET_SOURCE_DIR) + "/models/rack-b.rack");
  EXPECT_EQ(m.name, "rack-b");
  EXPECT_EQ(m.symmetry, 2);
  ASSERT_EQ(m.legs.size(), 4u);
  for (const double x : {0.40, -0.40}) {
    for (const double y : {0.30, -0.30}) ExpectLeg(m, RackLeg::Shape::kRound, 0.040, x, y);
  }
}

TEST(ModelIoTest, ModelsDirLoadsAllSortedByName) {
  const auto models = LoadRackModelsDir(std::string(RACKDET_SOURCE_DIR) + "/models");
  ASSERT_GE(models.size(), 2u);
  for (std::size_t i = 1; i < models.size(); ++i) EXPECT_LT(models[i - 1].name, models[i].name);
  const RackModel* b = FindRackModel(models, "rack-b");
  ASSERT_NE(b, nullptr);
  EXPECT_EQ(b->legs.size(), 4u);
  EXPECT_EQ(FindRackModel(models, "rack-z"), nullptr);
}

TEST(ModelIoTest, ModelsDirRejectsDuplicateNamesAndIgnoresOtherFiles) {
  const fs::path dir = fs::path(::testing::TempDir()) / "rackdet_model_io_dup";
  fs::remove_all(dir);
  fs::create_directories(dir);
  const std::string body = "rackdet-rack 1\nname same\nleg round 0.1 0 0\n";
  std::ofstream(dir / "a.rack") << body;
  std::ofstream(dir / "notes.txt") << "not a model\n";
  EXPECT_EQ(LoadRackModelsDir(dir.string()).size(), 1u);
  std::ofstream(dir / "b.rack") << body;
  EXPECT_THROW(LoadRackModelsDir(dir.string()), std::runtime_error);
  EXPECT_THROW(LoadRackModelsDir((dir / "missing").string()), std::runtime_error);
}

TEST(ModelIoTest, ParsesAllRecordKinds) {
  const RackModel m = Parse(
      "# comment\n\nrackdet-rack 1\nname cart-4\nsymmetry 4\n"
      "leg round 0.03 0.5 0.5\nleg round 0.03 -0.5 0.5\nleg round 0.03 -0.5 -0.5\nleg round 0.03 0.5 -0.5\n"
      "panel 0.5 0.5 -0.5 0.5\npanel -0.5 0.5 -0.5 -0.5\npanel -0.5 -0.5 0.5 -0.5\npanel 0.5 -0.5 0.5 0.5\n");
  EXPECT_EQ(m.name, "cart-4");
  EXPECT_EQ(m.symmetry, 4);
  EXPECT_EQ(m.legs.size(), 4u);
  ASSERT_EQ(m.panels.size(), 4u);
  EXPECT_DOUBLE_EQ(m.panels[0].b.x(), -0.5);
}

TEST(ModelIoTest, SymmetryDefaultsToOne) {
  const RackModel m = Parse("rackdet-rack 1\nname lopsided\nleg square 0.05 0.3 0.1\nleg square 0.05 -0.2 0.1\n");
  EXPECT_EQ(m.symmetry, 1);
}

struct BadModel {
  const char* name;
  std::string text;
  std::uint64_t line;
  const char* what_part;
};

class ModelIoErrorTest : public ::testing::TestWithParam<BadModel> {};

TEST_P(ModelIoErrorTest, NamesLine) {
  const BadModel& b = GetParam();
  try {
    Parse(b.text);
    FAIL() << b.name << ": no error";
  } catch (const FormatError& e) {
    EXPECT_EQ(e.file(), "mem.rack");
    EXPECT_EQ(e.line(), b.line) << b.name << ": " << e.what();
    EXPECT_NE(std::string(e.what()).find(b.what_part), std::string::npos)
        << b.name << ": '" << e.what() << "' lacks '" << b.what_part << "'";
  }
}

const std::string kH = "rackdet-rack 1\nname r\n";
const std::string kLeg = "leg square 0.05 0.5 0.4\n";

INSTANTIATE_TEST_SUITE_P(
    Table, ModelIoErrorTest,
    ::testing::Values(
        BadModel{"empty", "", 1, "header"},
        BadModel{"no_header", "name r\n", 1, "header"},
        BadModel{"wrong_version", "rackdet-rack 3\n", 1, "version 3"},
        BadModel{"no_name", "rackdet-rack 1\n" + kLeg, 3, "no name"},
        BadModel{"two_names", kH + "name q\n", 3, "second name"},
        BadModel{"no_legs", kH + "symmetry 1\n", 4, "at least one leg"},
        BadModel{"unknown_keyword", kH + kLeg + "wheel 0.1 0 0\n", 4, "unknown keyword 'wheel'"},
        BadModel{"bad_shape", kH + "leg hexagon 0.05 0 0\n", 3, "square or round"},
        BadModel{"zero_size", kH + "leg square 0 0 0\n", 3, "> 0"},
        BadModel{"negative_size", kH + "leg round -0.04 0 0\n", 3, "> 0"},
        BadModel{"non_number", kH + "leg round 0.04 0.1x 0\n", 3, "'0.1x'"},
        BadModel{"nan", kH + "leg round 0.04 nan 0\n", 3, "finite"},
        BadModel{"missing_y", kH + "leg round 0.04 0.1\n", 3, "y"},
        BadModel{"extra_field", kH + "leg round 0.04 0.1 0 9\n", 3, "'9'"},
        BadModel{"symmetry_3", kH + "symmetry 3\n" + kLeg, 3, "1, 2 or 4"},
        BadModel{"symmetry_twice", kH + "symmetry 1\nsymmetry 1\n" + kLeg, 4, "second symmetry"},
        BadModel{"symmetry_false", kH + "symmetry 2\n" + kLeg + "leg square 0.05 -0.5 0.4\n", 3,
                 "no twin under a half turn"},
        BadModel{"symmetry_4_of_rectangle",
                 kH + "symmetry 4\nleg round 0.04 0.4 0.3\nleg round 0.04 -0.4 0.3\n"
                      "leg round 0.04 -0.4 -0.3\nleg round 0.04 0.4 -0.3\n",
                 3, "quarter turn"},
        BadModel{"symmetric_legs_asymmetric_panel",
                 kH + "symmetry 2\nleg round 0.04 0.4 0.3\nleg round 0.04 -0.4 -0.3\npanel 0 0.3 0.4 0.3\n", 3,
                 "panel of line 6"},
        BadModel{"degenerate_panel", kH + kLeg + "panel 1 1 1 1\n", 4, "distinct"},
        BadModel{"second_header", kH + "rackdet-rack 1\n", 3, "second header"}),
    [](const ::testing::TestParamInfo<BadModel>& info) { return std::string(info.param.name); });

TEST(ModelIoTest, MissingFileIsARuntimeError) {
  EXPECT_THROW(LoadRackModel("/nonexistent/x.rack"), std::runtime_error);
}

}  // namespace
}  // namespace rackdet
