// Reference view files (reference_io.h): the binary form against the text form, the fast
// text reader against a slow obvious one, and bad binary files (truncated, corrupt, wrong
// version, malformed) failing with the file named. The text form's own error messages are
// tested in test/train/reference_views_test.cc.
#include "rackdet/formats/reference_io.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "rackdet/formats/model_io.h"
#include "rackdet/train/reference_views.h"

namespace rackdet {
namespace {

/// Views of random full-precision doubles: normals unit, one view without normals.
ReferenceSet RandomSet(std::uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> coord(-3.0, 3.0), angle(-kPi, kPi);
  std::uniform_int_distribution<int> count(1, 40);
  ReferenceSet set{"rack-x", {}};
  for (const char* name : {"front", "under", "back-left", "outline"}) {
    ReferenceView v;
    v.name = name;
    v.T_rack_viewpoint = Pose2(coord(rng), coord(rng), angle(rng));
    const int n = count(rng);
    for (int i = 0; i < n; ++i) {
      v.points_rack.emplace_back(coord(rng), coord(rng));
      const double a = angle(rng);
      if (v.name != "outline") v.normals_rack.emplace_back(std::cos(a), std::sin(a));
    }
    set.views.push_back(v);
  }
  set.views[0].points_rack[0] = Point2(-0.0, 5e-324);  // signs and subnormals survive
  return set;
}

bool SameBits(double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; }

/// Fails the test unless the two sets hold the same names and bit-identical doubles.
void ExpectIdentical(const ReferenceSet& a, const ReferenceSet& b) {
  EXPECT_EQ(a.rack, b.rack);
  ASSERT_EQ(a.views.size(), b.views.size());
  for (std::size_t v = 0; v < a.views.size(); ++v) {
    const ReferenceView &x = a.views[v], &y = b.views[v];
    EXPECT_EQ(x.name, y.name);
    EXPECT_TRUE(SameBits(x.T_rack_viewpoint.x, y.T_rack_viewpoint.x)) << x.name;
    EXPECT_TRUE(SameBits(x.T_rack_viewpoint.y, y.T_rack_viewpoint.y)) << x.name;
    EXPECT_TRUE(SameBits(x.T_rack_viewpoint.yaw, y.T_rack_viewpoint.yaw)) << x.name;
    ASSERT_EQ(x.points_rack.size(), y.points_rack.size()) << x.name;
    ASSERT_EQ(x.normals_rack.size(), y.normals_rack.size()) << x.name;
    for (std::size_t i = 0; i < x.points_rack.size(); ++i) {
      ASSERT_TRUE(SameBits(x.points_rack[i].x(), y.points_rack[i].x())) << x.name << " " << i;
      ASSERT_TRUE(SameBits(x.points_rack[i].y(), y.points_rack[i].y())) << x.name << " " << i;
    }
    for (std::size_t i = 0; i < x.normals_rack.size(); ++i) {
      ASSERT_TRUE(SameBits(x.normals_rack[i].x(), y.normals_rack[i].x())) << x.name << " " << i;
      ASSERT_TRUE(SameBits(x.normals_rack[i].y(), y.normals_rack[i].y())) << x.name << " " << i;
    }
  }
}

std::string Binary(const ReferenceSet& set, const std::string& comment = "") {
  std::ostringstream out;
  WriteBinaryReferences(out, set, comment);
  return out.str();
}
std::string Text(const ReferenceSet& set) {
  std::ostringstream out;
  WriteReferences(out, set, "a comment");
  return out.str();
}

std::string TempPath(const std::string& name) {
  return (std::filesystem::temp_directory_path() /
          ("rackdet-reference-io-" + std::to_string(::getpid()) + "-" + name))
      .string();
}

// --- The binary form ----------------------------------------------------------------------

TEST(BinaryReferences, RoundTripIsBitExact) {
  for (std::uint32_t seed : {1u, 2u, 3u}) {
    const ReferenceSet set = RandomSet(seed);
    const std::string file = Binary(set, "first line\nsecond line");
    EXPECT_EQ(file.compare(0, 8, kBinaryReferenceMagic), 0);
    ExpectIdentical(ParseReferences(file, "memory"), set);
    std::istringstream in(file);
    ExpectIdentical(ParseReferences(in, "stream"), set);
  }
}

TEST(BinaryReferences, BothFormsOnDiskLoadTheSameDoubles) {
  const ReferenceSet set = RandomSet(7);
  const std::string text_path = TempPath("text.refs"), binary_path = TempPath("binary.refs");
  SaveReferences(text_path, set, "made by a test", ReferenceEncoding::kText);
  SaveReferences(binary_path, set, "made by a test", ReferenceEncoding::kBinary);
  const ReferenceSet text = LoadReferences(text_path), binary = LoadReferences(binary_path);
  ExpectIdentical(binary, text);
  ExpectIdentical(RoundToTextPrecision(set), text);
  std::ifstream head(binary_path, std::ios::binary);
  std::string magic(8, '\0');
  head.read(magic.data(), 8);
  EXPECT_EQ(magic, std::string(kBinaryReferenceMagic, 8));
  std::filesystem::remove(text_path);
  std::filesystem::remove(binary_path);
}

TEST(BinaryReferences, ChecksumIsTheDocumentedHash) {
  EXPECT_EQ(BinaryReferenceChecksum(""), 0xcbf29ce484222325u);
  const auto rotl29 = [](std::uint64_t v) { return (v << 29) | (v >> 35); };
  std::uint64_t h = rotl29(0xcbf29ce484222325u ^ 0x0807060504030201u) * 0x9e3779b97f4a7c15u;
  h = rotl29(h ^ 0x0000000000000a09u) * 0x9e3779b97f4a7c15u;
  EXPECT_EQ(BinaryReferenceChecksum(std::string("\x01\x02\x03\x04\x05\x06\x07\x08\x09\x0a", 10)),
            h);
}

// The shipped models/*.refs are the binary form (fast start-up) of exactly the doubles their
// text form (`rackdet reference --text`) gives, which is what the detector loaded before.
TEST(BinaryReferences, ShippedFilesAreBinaryAndEqualTheirTextForm) {
  for (const std::string name : {"rack-a", "rack-b"}) {
    const std::string dir = std::string(RACKDET_SOURCE_DIR) + "/models/";
    const RackModel rack = LoadRackModel(dir + name + ".rack");
    ReferenceSet made{rack.name, BuildReferenceViews(rack, {})};
    made.views.push_back(BuildOutlineReference(rack));
    const ReferenceSet text = ParseReferences(Text(made), "text form");
    std::ifstream in(dir + name + ".refs", std::ios::binary);
    std::string magic(8, '\0');
    in.read(magic.data(), 8);
    EXPECT_EQ(magic, std::string(kBinaryReferenceMagic, 8)) << name;
    ExpectIdentical(LoadReferences(dir + name + ".refs"), text);
  }
}

// --- The text form: the fast reader against a slow obvious one -----------------------------

/// The text form read with a string stream per line and strtod: slow, obviously right.
ReferenceSet SlowParse(const std::string& text) {
  ReferenceSet set;
  std::istringstream lines(text);
  for (std::string line; std::getline(lines, line);) {
    std::istringstream ss(line);
    std::vector<std::string> t;
    for (std::string tok; ss >> tok;) t.push_back(tok);
    const auto num = [&t](std::size_t i) { return std::strtod(t.at(i).c_str(), nullptr); };
    if (t.empty() || t[0][0] == '#' || t[0] == "rackdet-refs") continue;
    if (t[0] == "rack") set.rack = t.at(1);
    if (t[0] == "view") {
      set.views.push_back({t.at(1), Pose2(num(2), num(3), num(4)), {}, {}});
    } else if (t[0] == "p") {
      set.views.back().points_rack.emplace_back(num(1), num(2));
      ReferenceView& view = set.views.back();
      if (t.size() == 5) view.normals_rack.push_back(Point2(num(3), num(4)).normalized());
    }
  }
  return set;
}

TEST(TextReferences, FastReaderMatchesTheSlowOne) {
  const RackModel rack = LoadRackModel(std::string(RACKDET_SOURCE_DIR) + "/models/rack-b.rack");
  ReferenceSet made{rack.name, BuildReferenceViews(rack, {})};
  made.views.push_back(BuildOutlineReference(rack));
  made.views.back().normals_rack.clear();
  for (const ReferenceSet& set : {made, RandomSet(11)}) {
    const std::string text = Text(set);
    ExpectIdentical(ParseReferences(text, "fast"), SlowParse(text));
  }
}

TEST(TextReferences, CrlfAndNoFinalNewline) {
  const ReferenceSet set =
      ParseReferences("rackdet-refs 1\r\nrack r\r\nview a 1 2 3 2\r\np 1 2\r\np +3 4", "crlf.refs");
  ASSERT_EQ(set.views.size(), 1u);
  EXPECT_EQ(set.views[0].name, "a");
  ASSERT_EQ(set.views[0].points_rack.size(), 2u);
  EXPECT_EQ(set.views[0].points_rack[1], Point2(3, 4));
}

TEST(TextReferences, TextFilesStillLoad) {
  const ReferenceSet set = RandomSet(5);
  const std::string path = TempPath("plain.refs");
  SaveReferences(path, set);  // the text form by default
  ExpectIdentical(LoadReferences(path), RoundToTextPrecision(set));
  std::filesystem::remove(path);
}

// --- Bad binary files ----------------------------------------------------------------------

/// Parses `data` and returns the FormatError's message (fails the test if none is thrown).
std::string ErrorOf(const std::string& data) {
  try {
    ParseReferences(data, "bad.refs");
  } catch (const FormatError& e) {
    EXPECT_EQ(e.file(), "bad.refs");
    EXPECT_EQ(std::string(e.what()).rfind("bad.refs:", 0), 0u) << e.what();
    return e.what();
  }
  ADD_FAILURE() << "no FormatError for " << data.size() << " bytes";
  return "";
}

void PutU32(std::string* file, std::size_t at, std::uint32_t v) {
  for (int i = 0; i < 4; ++i) (*file)[at + i] = static_cast<char>((v >> (8 * i)) & 0xffu);
}
void PutU64(std::string* file, std::size_t at, std::uint64_t v) {
  for (int i = 0; i < 8; ++i) (*file)[at + i] = static_cast<char>((v >> (8 * i)) & 0xffu);
}
/// A new payload size and checksum, so only the payload's structure is wrong.
std::string Reseal(std::string file) {
  PutU64(&file, 16, file.size() - kBinaryReferenceHeaderSize);
  PutU64(&file, 24,
         BinaryReferenceChecksum(std::string_view(file).substr(kBinaryReferenceHeaderSize)));
  return file;
}

/// One view "a" of two points with normals, rack "r", no comment. Its layout: header 0-31,
/// comment 32-35, rack 36-40, view count 41-44, name 45-49, pose 50-73, point count 74-77,
/// normals flag 78-81, points 82-113, normals 114-145.
ReferenceSet Small() {
  ReferenceSet set{"r", {}};
  set.views.push_back({"a", Pose2(1, 2, 0.5), {{0.1, 0.2}, {0.3, 0.4}}, {{1, 0}, {0, -1}}});
  return set;
}

TEST(BinaryReferences, TruncatedAtAnyLengthNamesTheFile) {
  const std::string file = Binary(Small());
  ASSERT_EQ(file.size(), 146u);
  for (std::size_t n = 1; n < file.size(); ++n) {
    EXPECT_NE(ErrorOf(file.substr(0, n)).find("truncated"), std::string::npos) << n;
  }
  // Cut and resealed: the payload's own sizes catch it.
  EXPECT_NE(
      ErrorOf(Reseal(file.substr(0, 120))).find("the normals of view 'a' needs 32 bytes, 6 remain"),
      std::string::npos);
}

TEST(BinaryReferences, AnyCorruptByteIsAnError) {
  const std::string file = Binary(Small(), "comment");
  for (std::size_t i = 0; i < file.size(); ++i) {
    std::string bad = file;
    bad[i] = static_cast<char>(bad[i] ^ 0x10);
    const std::string what = ErrorOf(bad);
    if (i >= kBinaryReferenceHeaderSize) {
      EXPECT_NE(what.find("checksum mismatch"), std::string::npos) << i;
    }
  }
}

TEST(BinaryReferences, WrongVersionOrHeader) {
  std::string file = Binary(Small());
  PutU32(&file, 8, 2);
  EXPECT_NE(ErrorOf(file).find("bad.refs:8: unsupported version 2 (this build reads version 1)"),
            std::string::npos);
  file = Binary(Small());
  PutU32(&file, 12, 1);
  EXPECT_NE(ErrorOf(file).find("reserved"), std::string::npos);
  EXPECT_NE(ErrorOf(Binary(Small()) + "x").find("trailing bytes"), std::string::npos);
  EXPECT_NE(ErrorOf(Reseal(Binary(Small()) + "x")).find("unexpected bytes after the last view"),
            std::string::npos);
}

TEST(BinaryReferences, MalformedContentsAreNamed) {
  const auto with = [](auto change) {
    ReferenceSet set = Small();
    change(&set);
    return ErrorOf(Binary(set));
  };
  EXPECT_NE(with([](ReferenceSet* s) { s->views.clear(); }).find("no view in the file"),
            std::string::npos);
  EXPECT_NE(with([](ReferenceSet* s) { s->rack = ""; }).find("expected the rack name (non-empty"),
            std::string::npos);
  EXPECT_NE(with([](ReferenceSet* s) { s->views[0].name = "a b"; }).find("got 'a b'"),
            std::string::npos);
  EXPECT_NE(with([](ReferenceSet* s) {
              s->views.push_back(s->views[0]);
            }).find("a second view named 'a'"),
            std::string::npos);
  EXPECT_NE(with([](ReferenceSet* s) {
              s->views[0].points_rack.clear();
              s->views[0].normals_rack.clear();
            }).find("view 'a' has no points"),
            std::string::npos);
  EXPECT_NE(with([](ReferenceSet* s) {
              s->views[0].points_rack[1].y() = std::nan("");
            }).find("the points of view 'a': point 1 is not finite"),
            std::string::npos);
  EXPECT_NE(with([](ReferenceSet* s) {
              s->views[0].T_rack_viewpoint.yaw = HUGE_VAL;
            }).find("the viewpoint yaw [rad] (a finite number)"),
            std::string::npos);
  EXPECT_NE(with([](ReferenceSet* s) {
              s->views[0].normals_rack[0] = Point2(1, 1e-4);
            }).find("normal 0 is not of unit length"),
            std::string::npos);
  std::string file = Binary(Small());
  PutU32(&file, 78, 2);
  EXPECT_NE(ErrorOf(Reseal(file)).find("bad.refs:78: the normals flag must be 0 or 1"),
            std::string::npos);
  // A count far beyond the file is refused before anything is allocated for it.
  file = Binary(Small());
  PutU32(&file, 74, 0xffffffffu);
  EXPECT_NE(ErrorOf(Reseal(file))
                .find("bad.refs:82: truncated: the points of view 'a' needs "
                      "68719476720 bytes, 64 remain"),
            std::string::npos);
  file = Binary(Small());
  PutU32(&file, 41, 0xffffffffu);  // 4 billion views: the second one is cut short
  EXPECT_NE(
      ErrorOf(Reseal(file)).find("bad.refs:146: truncated: a view name needs 4 bytes, 0 remain"),
      std::string::npos);
}

TEST(BinaryReferences, AStartOfTheMagicIsATruncatedBinaryFile) {
  EXPECT_NE(ErrorOf("\x89RD").find("truncated: 3 bytes"), std::string::npos);
  EXPECT_NE(ErrorOf("\x89X").find("expected the header 'rackdet-refs 1'"), std::string::npos);
}

TEST(BinaryReferences, MissingFileIsARuntimeErrorNamingIt) {
  try {
    LoadReferences("/nonexistent/rack.refs");
    FAIL() << "no exception";
  } catch (const FormatError&) {
    FAIL() << "a missing file is not a format error";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/rack.refs"), std::string::npos);
  }
}

}  // namespace
}  // namespace rackdet
