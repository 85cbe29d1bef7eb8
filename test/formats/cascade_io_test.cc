// The cascade reader's numbers (cascade_io.h): std::from_chars where it reads a token whole,
// strtod / strtol otherwise. Tested against strtod and strtol, the slow obvious reading the
// format was defined by. File structure and its errors: test/detect/haar_cascade_test.cc.
#include "rackdet/formats/cascade_io.h"

#include <gtest/gtest.h>

#include <cfloat>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <random>
#include <sstream>
#include <string>

namespace rackdet {
namespace {

/// A one-stage cascade: `threshold` the stage's threshold, `left` and `t` its stump's left
/// value and integer threshold.
std::string Cascade(const std::string& threshold, const std::string& left = "0.5",
                    const std::string& t = "1") {
  return "rackdet-cascade 1\nrack r\nwindow 25 21\nresolution 0.05\nstages 1\n"
         "stage 0 1 " +
         threshold + "\nweak edge_x 0 0 2 3 " + t + " " + left + " 0.5\nend\n";
}

HaarCascade Parse(const std::string& text) {
  std::istringstream in(text);
  return ParseHaarCascade(in, "test.cascade");
}

bool SameBits(double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; }

TEST(CascadeNumbers, FastReadingEqualsStrtod) {
  std::mt19937_64 rng(42);
  std::uniform_real_distribution<double> mantissa(-1.0, 1.0);
  std::uniform_int_distribution<int> exponent(-300, 300), digits(1, 17);
  for (int i = 0; i < 2000; ++i) {
    const double v = std::ldexp(mantissa(rng), i < 1000 ? exponent(rng) / 100 : exponent(rng));
    char token[40];
    std::snprintf(token, sizeof token, "%.*g", digits(rng), v);
    const double expected = std::strtod(token, nullptr);
    const HaarCascade c = Parse(Cascade(token));
    ASSERT_TRUE(SameBits(c.stages()[0].threshold, expected)) << token;
  }
}

TEST(CascadeNumbers, TokensFromCharsDeclinesAreReadAsStrtodReadsThem) {
  EXPECT_EQ(Parse(Cascade("+0.25")).stages()[0].threshold, 0.25);
  EXPECT_EQ(Parse(Cascade("0x1p-2")).stages()[0].threshold, 0.25);  // strtod reads hex
  EXPECT_EQ(Parse(Cascade("0", "0.5", "+3")).stages()[0].stumps[0].threshold, 3);
  EXPECT_TRUE(std::signbit(Parse(Cascade("-0")).stages()[0].threshold));
  EXPECT_EQ(Parse(Cascade("2.2250738585072014e-308")).stages()[0].threshold, DBL_MIN);
  // Out of range, as strtod's ERANGE says: underflow (also to a subnormal) and overflow.
  for (const char* bad : {"1e-400", "1e-310", "1e400", "inf", "nan", "1e", "0.5x", "--1"}) {
    EXPECT_THROW(Parse(Cascade(bad)), FormatError) << bad;
  }
  EXPECT_THROW(Parse(Cascade("0", "0.5", "1000001")), FormatError);
  EXPECT_THROW(Parse(Cascade("0", "0.5", "99999999999999999999")), FormatError);
  EXPECT_EQ(Parse(Cascade("0", "0.5", "-1000000")).stages()[0].stumps[0].threshold, -1000000);
}

}  // namespace
}  // namespace rackdet
