// The daemon's JSON reader/writer, its message encoders and request parser, and the
// per-client queue (socketpair, no daemon).
#include <cmath>
#include <random>
#include <string>
#include <sys/socket.h>
#include <unistd.h>

#include <gtest/gtest.h>

#include "daemon/client.h"
#include "daemon/log.h"
#include "rackdet/protocol/json.h"
#include "rackdet/protocol/protocol.h"

namespace rackdet::daemon {
namespace {

JsonValue MustParse(const std::string& text) {
  const JsonParseResult r = ParseJson(text);
  EXPECT_TRUE(r.value.has_value()) << text << ": " << r.error << " at " << r.offset;
  return r.value.value_or(JsonValue());
}

TEST(JsonTest, ParsesNestedValues) {
  const JsonValue v = MustParse(R"( {"a": 1.5, "b": [true, false, null], "c": {"d": "x\ny\u00e9\ud83d\ude00"}, "e": -0.0e+1} )");
  ASSERT_TRUE(v.is_object());
  EXPECT_EQ(v.Find("a")->as_number(), 1.5);
  ASSERT_EQ(v.Find("b")->as_array().size(), 3u);
  EXPECT_TRUE(v.Find("b")->as_array()[0].as_bool());
  EXPECT_TRUE(v.Find("b")->as_array()[2].is_null());
  EXPECT_EQ(v.Find("c")->Find("d")->as_string(), "x\ny\xc3\xa9\xf0\x9f\x98\x80");
  EXPECT_EQ(v.Find("e")->as_number(), 0.0);
  EXPECT_EQ(v.Find("missing"), nullptr);
}

TEST(JsonTest, RejectsWhatStrictJsonForbids) {
  for (const char* bad : {"", "{", "{\"a\":1,}", "[1,]", "{'a':1}", "{\"a\":01}", "{\"a\":1.}", "{\"a\":.5}",
                          "{\"a\":NaN}", "{\"a\":Infinity}", "{\"a\":1} x", "{\"a\":1,\"a\":2}", "\"tab\there\"",
                          "\"\\x\"", "\"\\ud800\"", "\"\\udc00\"", "{\"a\" 1}", "tru", "1e400", "-", "[1 2]",
                          "// c\n{}"}) {
    const JsonParseResult r = ParseJson(bad);
    EXPECT_FALSE(r.value.has_value()) << "accepted: " << bad;
    EXPECT_FALSE(r.error.empty()) << bad;
  }
  // A NUL byte after the value, alone, or in a string.
  for (const std::string& bad : {std::string("{\"a\":1}\0", 8), std::string("1\0 ", 3),
                                 std::string("\0", 1), std::string("\"a\0\"", 4)}) {
    const JsonParseResult r = ParseJson(bad);
    EXPECT_FALSE(r.value.has_value()) << "accepted a NUL at " << bad.find('\0');
    EXPECT_EQ(r.offset, bad.find('\0')) << r.error;
  }
}

TEST(JsonTest, DepthIsLimited) {
  std::string deep(40, '[');
  deep += std::string(40, ']');
  EXPECT_FALSE(ParseJson(deep, 32).value.has_value());
  EXPECT_TRUE(ParseJson(deep, 64).value.has_value());
}

TEST(JsonTest, ErrorOffsetPointsAtTheProblem) {
  const JsonParseResult r = ParseJson("{\"a\": [1, 2,, 3]}");
  ASSERT_FALSE(r.value);
  EXPECT_EQ(r.offset, 12u) << r.error;
}

TEST(JsonTest, RejectsIllFormedUtf8AndAByteOrderMark) {
  // Overlong '/', a surrogate, a truncated sequence, past U+10FFFF, a lone continuation
  // byte, a Latin-1 byte; then a key that is not UTF-8, and a BOM.
  for (const char* bad :
       {"\"\xC0\xAF\"", "\"\xED\xA0\x80\"", "\"\xE2\x82\"", "\"\xF4\x90\x80\x80\"", "\"\x80\"",
        "\"h\xF6rsaal\"", "{\"\xFF\":1}", "\xEF\xBB\xBF{}"}) {
    const JsonParseResult r = ParseJson(bad);
    EXPECT_FALSE(r.value.has_value()) << "accepted: " << bad;
    EXPECT_FALSE(r.error.empty()) << bad;
  }
  EXPECT_EQ(ParseJson("\"ab\xE2\x82\"").offset, 5u) << "the byte that breaks the sequence";
  EXPECT_EQ(MustParse("\"\xF4\x8F\xBF\xBF\"").as_string(), "\xF4\x8F\xBF\xBF");  // U+10FFFF
}

TEST(JsonTest, ErrorOffsetsOfDuplicateKeysDepthAndRange) {
  JsonParseResult r = ParseJson(R"({"b":1, "a\"":2, "a\"":3})");
  ASSERT_FALSE(r.value);
  EXPECT_EQ(r.offset, 17u) << "the second key: " << r.error;
  EXPECT_NE(r.error.find("duplicate key"), std::string::npos) << r.error;
  r = ParseJson("[[ [1]]]", 2);
  ASSERT_FALSE(r.value);
  EXPECT_EQ(r.offset, 3u) << "the bracket past the limit: " << r.error;
  r = ParseJson("[1, -1e400]");
  ASSERT_FALSE(r.value);
  EXPECT_EQ(r.offset, 4u) << r.error;
  r = ParseJson("[1 true]");
  ASSERT_FALSE(r.value);
  EXPECT_EQ(r.offset, 3u) << "the unexpected token's first byte: " << r.error;
  for (const char* text : {"", "{", "[1,", "\"abc", "-"}) {
    r = ParseJson(text);
    ASSERT_FALSE(r.value) << text;
    EXPECT_EQ(r.offset, std::string(text).size()) << "at the end: " << text << ": " << r.error;
  }
}

TEST(JsonTest, IntegersReadAsTheNearestDouble) {
  EXPECT_TRUE(std::signbit(MustParse("-0").as_number()));
  // 2^53 + 1 rounds to even.
  EXPECT_EQ(MustParse("-9007199254740993").as_number(), -9007199254740992.0);
  EXPECT_EQ(MustParse("18446744073709551615").as_number(), 18446744073709551616.0);
  EXPECT_EQ(MustParse("123456789012345678901234567890").as_number(), 1.2345678901234568e29);
}

TEST(JsonTest, DoublesRoundTripExactly) {
  std::mt19937_64 rng(42);
  std::uniform_real_distribution<double> mantissa(-1.0, 1.0);
  std::uniform_int_distribution<int> exponent(-300, 300);
  for (int i = 0; i < 2000; ++i) {
    const double d = std::ldexp(mantissa(rng), exponent(rng));
    std::string s;
    AppendJsonNumber(s, d);
    const JsonParseResult r = ParseJson(s);
    ASSERT_TRUE(r.value) << s;
    EXPECT_EQ(r.value->as_number(), d) << s;  // bit-exact, not just 1e-9
  }
  std::string s;
  AppendJsonNumber(s, 0.1);
  EXPECT_EQ(s, "0.1");  // shortest form
  s.clear();
  AppendJsonNumber(s, std::nan(""));
  EXPECT_EQ(s, "null");
}

TEST(JsonTest, WriterEscapesAndSeparates) {
  JsonWriter w;
  w.BeginObject().Key("s").String("a\"b\\c\n\x01").Key("n").Int(-3).Key("arr").BeginArray().Bool(true).Null()
      .BeginObject().EndObject().EndArray().EndObject();
  EXPECT_EQ(w.str(), R"({"s":"a\"b\\c\n\u0001","n":-3,"arr":[true,null,{}]})");
  const JsonValue v = MustParse(w.str());
  EXPECT_EQ(v.Find("s")->as_string(), "a\"b\\c\n\x01");
}

TEST(JsonTest, WriterSeparatesAtAnyDepth) {
  // The writer keeps its first 64 levels in a word and the deeper ones in a list: both
  // separate their elements, and the levels around them are left as they were.
  for (const int depth : {1, 63, 64, 65, 100}) {
    JsonWriter w;
    w.Reserve(16);
    std::string expected;
    for (int d = 0; d < depth; ++d) {
      w.BeginArray().Int(d);
      expected += "[" + std::to_string(d) + ",";
    }
    w.Int(-1);
    expected += "-1";
    for (int d = 0; d < depth; ++d) {
      w.EndArray();
      if (d + 1 < depth) w.Bool(true);
      expected += d + 1 < depth ? "],true" : "]";
    }
    EXPECT_EQ(w.str(), expected) << "depth " << depth;
    EXPECT_TRUE(ParseJson(w.str(), 128).value.has_value()) << "depth " << depth;
  }
}

TEST(JsonTest, WriterReplacesIllFormedUtf8) {
  struct Case {
    const char* in;
    const char* out;
  };
  const std::string r = "\xEF\xBF\xBD";  // U+FFFD
  for (const Case& c :
       {Case{"x\xC3\xA9\xF0\x9F\x98\x80", "x\xC3\xA9\xF0\x9F\x98\x80"},  // valid: unchanged
        Case{"h\xF6rsaal", "h\xEF\xBF\xBDrsaal"},                        // Latin-1
        Case{"a\xC3", "a\xEF\xBF\xBD"},                                  // truncated at the end
        Case{"\xE2\x82(", "\xEF\xBF\xBD("},            // one U+FFFD per maximal prefix
        Case{"\xC0\xAF", "\xEF\xBF\xBD\xEF\xBF\xBD"},  // overlong
        Case{"\xED\xA0\x80", "\xEF\xBF\xBD\xEF\xBF\xBD\xEF\xBF\xBD"},  // surrogate
        Case{"\xF4\x90\x80\x80", "\xEF\xBF\xBD\xEF\xBF\xBD\xEF\xBF\xBD\xEF\xBF\xBD"}}) {
    std::string s;
    AppendJsonString(s, c.in);
    EXPECT_EQ(s, "\"" + std::string(c.out) + "\"") << c.in;
    EXPECT_EQ(MustParse(s).as_string(), c.out) << "reads back";
  }
  JsonWriter w;
  w.BeginObject().Key("k\xFF").String("\xFFv").EndObject();
  EXPECT_EQ(w.str(), "{\"k" + r + "\":\"" + r + "v\"}");
}

TEST(ProtocolTest, MessagesAreUtf8WhateverTheirStrings) {
  // A replayed file's name in Latin-1, as the daemon once sent it raw.
  HelloInfo h;
  h.input = "replay /data/h\xF6rsaal-\xE9t\xE9.log";
  h.racks = {"rack-\xFF"};
  const std::string hello = EncodeHello(h);
  const JsonValue v = MustParse(hello);  // the reader rejects ill-formed UTF-8
  EXPECT_EQ(v.Find("sensor")->Find("input")->as_string(),
            "replay /data/h\xEF\xBF\xBDrsaal-\xEF\xBF\xBDt\xEF\xBF\xBD.log");
  const std::string status =
      EncodeStatus("input_end", [&](JsonWriter& w) { w.Key("input").String("/logs/\xC3(.bag"); });
  EXPECT_EQ(MustParse(status).Find("input")->as_string(), "/logs/\xEF\xBF\xBD(.bag");
  // nlohmann's error message quotes the byte that is not UTF-8.
  const RequestParse bad = ParseRequest("{\"request\":\"st\xE4ts\"}");
  ASSERT_FALSE(bad.request);
  EXPECT_TRUE(MustParse(EncodeErrorReply(bad.name, bad.id, bad.error)).is_object());
}

TEST(ProtocolTest, DetectionCarriesSensorBaseAndRobotInRackPoses) {
  Detection d;
  d.rack = "rack-a";
  d.T_sensor_rack = Pose2(2.0, 0.5, 0.3);
  d.score = 1.25;
  d.fit_error = 0.004;
  d.reference_name = "view-3";
  d.leg_fit = true;
  DetectionResult result;
  result.detections = {d};
  DetectionMessage m;
  m.seq = 7;
  m.stamp = 1700000000.123456789;
  m.latency_ms = 3.5;
  m.T_base_sensor = Pose2(0.3, -0.1, kPi / 2.0);
  m.result = &result;
  const std::string text = EncodeDetection(m);
  ASSERT_EQ(text.back(), '\n');
  EXPECT_EQ(text.find('\n'), text.size() - 1) << "one line per message";
  const JsonValue v = MustParse(text);
  EXPECT_EQ(v.Find("type")->as_string(), "detection");
  EXPECT_EQ(v.Find("seq")->as_number(), 7.0);
  EXPECT_EQ(v.Find("stamp")->as_number(), 1700000000.123456789);
  const auto& dets = v.Find("detections")->as_array();
  ASSERT_EQ(dets.size(), 1u);
  const JsonValue& e = dets[0];
  EXPECT_EQ(e.Find("rack")->as_string(), "rack-a");
  EXPECT_EQ(e.Find("x")->as_number(), 2.0);
  EXPECT_EQ(e.Find("yaw")->as_number(), 0.3);
  EXPECT_EQ(e.Find("score")->as_number(), 1.25);
  EXPECT_EQ(e.Find("fit_error")->as_number(), 0.004);
  EXPECT_TRUE(e.Find("leg_fit")->as_bool());
  // T_base_rack = T_base_sensor * T_sensor_rack: sensor rotated +90 deg at (0.3, -0.1).
  const JsonValue& base = *e.Find("base");
  EXPECT_NEAR(base.Find("x")->as_number(), 0.3 - 0.5, 1e-12);
  EXPECT_NEAR(base.Find("y")->as_number(), -0.1 + 2.0, 1e-12);
  EXPECT_NEAR(base.Find("yaw")->as_number(), kPi / 2.0 + 0.3, 1e-12);
  // robot_in_rack = T_rack_base: mapping the base origin through T_base_rack gives the rack
  // frame's coordinates of the robot.
  const Pose2 T_base_rack(base.Find("x")->as_number(), base.Find("y")->as_number(), base.Find("yaw")->as_number());
  const JsonValue& rir = *e.Find("robot_in_rack");
  const Pose2 T_rack_base(rir.Find("x")->as_number(), rir.Find("y")->as_number(), rir.Find("yaw")->as_number());
  const Pose2 identity = T_base_rack * T_rack_base;
  EXPECT_NEAR(identity.x, 0.0, 1e-12);
  EXPECT_NEAR(identity.y, 0.0, 1e-12);
  EXPECT_NEAR(identity.yaw, 0.0, 1e-12);
}

TEST(ProtocolTest, HelloAndReplies) {
  HelloInfo h;
  h.version = "1.2.3";
  h.racks = {"rack-a", "rack-b"};
  const JsonValue hello = MustParse(EncodeHello(h));
  EXPECT_EQ(hello.Find("type")->as_string(), "hello");
  EXPECT_EQ(hello.Find("protocol")->as_number(), kProtocolVersion);
  EXPECT_EQ(hello.Find("racks")->as_array().size(), 2u);

  const JsonValue ok = MustParse(EncodeReply("stats", JsonValue::Number(42), [](JsonWriter& w) { w.Key("n").Int(1); }));
  EXPECT_EQ(ok.Find("id")->as_number(), 42.0);
  EXPECT_TRUE(ok.Find("ok")->as_bool());
  const JsonValue err = MustParse(EncodeErrorReply("", JsonValue::String("q"), "bad \"thing\""));
  EXPECT_TRUE(err.Find("request")->is_null());
  EXPECT_EQ(err.Find("id")->as_string(), "q");
  EXPECT_FALSE(err.Find("ok")->as_bool());
  EXPECT_EQ(err.Find("error")->as_string(), "bad \"thing\"");
}

TEST(ProtocolTest, ParsesEveryRequest) {
  RequestParse p = ParseRequest(R"({"request":"subscribe","id":1,"types":["status"]})");
  ASSERT_TRUE(p.request) << p.error;
  EXPECT_EQ(p.request->type, RequestType::kSubscribe);
  EXPECT_EQ(p.request->subscribe, static_cast<unsigned>(kMessageStatus));
  EXPECT_EQ(p.request->id->as_number(), 1.0);

  p = ParseRequest(R"({"request":"set_target","rack":"rack-b","prior":{"x":1,"y":2,"yaw":0.5},"radius":0.3,"frame":"base"})");
  ASSERT_TRUE(p.request) << p.error;
  EXPECT_EQ(p.request->target.rack, "rack-b");
  ASSERT_TRUE(p.request->target.prior);
  EXPECT_EQ(p.request->target.prior->y, 2.0);
  EXPECT_TRUE(p.request->target.prior_in_base);
  EXPECT_EQ(p.request->target.radius, 0.3);
  EXPECT_EQ(p.request->target.yaw_window, SearchHint{}.yaw_window);

  for (const char* name : {"enable", "disable", "stats"}) {
    p = ParseRequest(std::string(R"({"request":")") + name + "\"}");
    ASSERT_TRUE(p.request) << name << ": " << p.error;
    EXPECT_EQ(p.request->name, name);
  }
}

TEST(ProtocolTest, RejectsBadRequestsWithReason) {
  struct Case {
    const char* line;
    const char* reason;
  };
  for (const Case& c : {Case{"{not json", "malformed JSON"}, Case{"[1]", "JSON object"},
                        Case{R"({"id":3})", "missing \"request\""}, Case{R"({"request":"fly","id":3})", "unknown request"},
                        Case{R"({"request":"stats","extra":1})", "unknown field"},
                        Case{R"({"request":"subscribe","types":["poses"]})", "unknown message type"},
                        Case{R"({"request":"set_target","prior":{"x":1}})", "needs numbers"},
                        Case{R"({"request":"set_target","radius":-1})", "> 0"},
                        Case{R"({"request":"set_target","frame":"map"})", "\"frame\""},
                        Case{R"({"request":"stats","id":{"a":1}})", "\"id\""}}) {
    const RequestParse p = ParseRequest(c.line);
    EXPECT_FALSE(p.request) << c.line;
    EXPECT_NE(p.error.find(c.reason), std::string::npos) << c.line << " -> " << p.error;
  }
  const RequestParse p = ParseRequest(R"({"request":"fly","id":"abc"})");
  ASSERT_TRUE(p.id);
  EXPECT_EQ(p.id->as_string(), "abc");  // the error reply can still carry the id
}

TEST(ProtocolTest, ParsesOdometryAsReceived) {
  RequestParse p = ParseRequest(
      R"({"request":"odometry","stamp":1718000000.125,"x":1.5,"y":-0.25,"yaw":7,"id":"o1"})");
  ASSERT_TRUE(p.request) << p.error;
  EXPECT_EQ(p.request->type, RequestType::kOdometry);
  EXPECT_EQ(p.request->name, "odometry");
  EXPECT_EQ(p.request->id->as_string(), "o1");
  EXPECT_EQ(p.request->odometry.stamp, 1718000000.125);
  EXPECT_EQ(p.request->odometry.T_odom_base.x, 1.5);
  EXPECT_EQ(p.request->odometry.T_odom_base.y, -0.25);
  EXPECT_EQ(p.request->odometry.T_odom_base.yaw, 7.0);  // not wrapped: the tracker judges it
  // Integers are numbers too; the id is optional.
  p = ParseRequest(R"({"request":"odometry","stamp":12,"x":0,"y":0,"yaw":0})");
  ASSERT_TRUE(p.request) << p.error;
  EXPECT_FALSE(p.request->id);
  EXPECT_EQ(p.request->odometry.stamp, 12.0);
}

TEST(ProtocolTest, RejectsOdometryWithAMissingWrongOrUnknownField) {
  struct Case {
    const char* line;
    const char* reason;
  };
  for (const Case& c :
       {Case{R"({"request":"odometry","x":1,"y":2,"yaw":0})", "\"stamp\" is missing"},
        Case{R"({"request":"odometry","stamp":1,"y":2,"yaw":0})", "\"x\" is missing"},
        Case{R"({"request":"odometry","stamp":1,"x":1,"y":2})", "\"yaw\" is missing"},
        Case{R"({"request":"odometry","stamp":1,"x":"1","y":2,"yaw":0})", "\"x\" is not a number"},
        Case{R"({"request":"odometry","stamp":null,"x":1,"y":2,"yaw":0})",
             "\"stamp\" is not a number"},
        Case{R"({"request":"odometry","stamp":1,"x":1,"y":[2],"yaw":0})", "\"y\" is not a number"},
        Case{R"({"request":"odometry","stamp":1,"x":1,"y":2,"yaw":true})",
             "\"yaw\" is not a number"},
        Case{R"({"request":"odometry","stamp":1,"x":1,"y":2,"yaw":0,"vx":0.5})",
             "unknown field \"vx\""},
        Case{R"({"request":"odometry","stamp":1,"x":1,"y":2,"yaw":0,"frame":"odom"})",
             "unknown field"}}) {
    const RequestParse p = ParseRequest(c.line);
    EXPECT_FALSE(p.request) << c.line;
    EXPECT_EQ(p.name, "odometry") << c.line;
    EXPECT_NE(p.error.find(c.reason), std::string::npos) << c.line << " -> " << p.error;
  }
  const RequestParse p = ParseRequest(R"({"request":"odometry","id":7,"stamp":1})");
  ASSERT_TRUE(p.id);
  EXPECT_EQ(p.id->as_number(), 7.0);  // the error reply carries the id
}

TEST(JsonTest, IsUtf8FollowsUnicodeTable3_7) {
  EXPECT_TRUE(IsUtf8(""));
  EXPECT_TRUE(IsUtf8("rack-a"));
  EXPECT_TRUE(IsUtf8("\xC3\xA9 \xE2\x82\xAC \xF0\x9F\x98\x80 \xF4\x8F\xBF\xBF"));  // e-acute, euro, emoji, U+10FFFF
  EXPECT_FALSE(IsUtf8("\xC0\x80"));          // overlong NUL
  EXPECT_FALSE(IsUtf8("\xE0\x80\xAF"));      // overlong '/'
  EXPECT_FALSE(IsUtf8("\xED\xA0\x80"));      // a surrogate
  EXPECT_FALSE(IsUtf8("\xF4\x90\x80\x80"));  // past U+10FFFF
  EXPECT_FALSE(IsUtf8("ok \xE2\x82"));        // cut short at the end
  EXPECT_FALSE(IsUtf8("\x80"));                // a lone continuation byte
  EXPECT_FALSE(IsUtf8("\xFF"));
}

class ClientQueueTest : public ::testing::Test {
 protected:
  void SetUp() override { ASSERT_EQ(::socketpair(AF_UNIX, SOCK_STREAM | SOCK_NONBLOCK, 0, fds_), 0); }
  void TearDown() override {
    if (fds_[1] >= 0) ::close(fds_[1]);
  }
  std::string Drain() {
    std::string out;
    char buf[65536];
    ssize_t n;
    while ((n = ::recv(fds_[1], buf, sizeof buf, MSG_DONTWAIT)) > 0) out.append(buf, static_cast<std::size_t>(n));
    return out;
  }
  int fds_[2] = {-1, -1};
};

TEST_F(ClientQueueTest, FullQueueDropsOldestAndCounts) {
  ClientConnection c(fds_[0], 1, 3, 1024);
  for (int i = 0; i < 5; ++i) c.Enqueue(std::make_shared<const std::string>("m" + std::to_string(i) + "\n"), true);
  EXPECT_EQ(c.queued(), 3u);
  EXPECT_EQ(c.dropped(), 2u);
  ASSERT_TRUE(c.Flush());
  EXPECT_EQ(Drain(), "m2\nm3\nm4\n");
  EXPECT_EQ(c.sent(), 3u);
}

TEST_F(ClientQueueTest, RepliesAreNeverDroppedBroadcastsMakeRoomForThem) {
  ClientConnection c(fds_[0], 1, 2, 1024);
  c.Enqueue(std::make_shared<const std::string>("b0\n"), true);
  c.Enqueue(std::make_shared<const std::string>("r0\n"), false);
  c.Enqueue(std::make_shared<const std::string>("r1\n"), false);  // drops b0
  c.Enqueue(std::make_shared<const std::string>("r2\n"), false);  // nothing droppable: over the limit
  c.Enqueue(std::make_shared<const std::string>("b1\n"), true);   // a full queue of replies drops the newcomer
  EXPECT_EQ(c.queued(), 3u);
  EXPECT_EQ(c.dropped(), 2u);
  EXPECT_EQ(c.queue_room(), 0u);
  ASSERT_TRUE(c.Flush());
  EXPECT_EQ(Drain(), "r0\nr1\nr2\n");
}

TEST_F(ClientQueueTest, HalfWrittenMessageIsNeverDropped) {
  int small = 4096;
  ASSERT_EQ(::setsockopt(fds_[0], SOL_SOCKET, SO_SNDBUF, &small, sizeof small), 0);
  ClientConnection c(fds_[0], 1, 2, 1024);
  const std::string big(1 << 20, 'x');
  c.Enqueue(std::make_shared<const std::string>(big + "\n"), true);
  ASSERT_TRUE(c.Flush());  // partially written: the socket is full
  ASSERT_TRUE(c.want_write());
  for (int i = 0; i < 4; ++i) c.Enqueue(std::make_shared<const std::string>("m" + std::to_string(i) + "\n"), true);
  std::string got;
  for (int round = 0; round < 10000 && c.want_write(); ++round) {
    got += Drain();
    ASSERT_TRUE(c.Flush());
  }
  got += Drain();
  EXPECT_EQ(got, big + "\nm3\n") << "the big message must arrive whole, then the newest";
  EXPECT_EQ(c.dropped(), 3u);
}

TEST_F(ClientQueueTest, SplitsLinesAndBoundsLongOnes) {
  ClientConnection c(fds_[0], 1, 8, 16);
  const std::string input = "{\"a\":1}\r\n" + std::string(40, 'z') + "\n{\"b\":" ;
  ASSERT_EQ(::send(fds_[1], input.data(), input.size(), 0), static_cast<ssize_t>(input.size()));
  std::vector<ClientConnection::Line> lines;
  ASSERT_TRUE(c.ReadLines(&lines, 100));
  ASSERT_EQ(lines.size(), 2u);
  EXPECT_EQ(lines[0].text, "{\"a\":1}");
  EXPECT_TRUE(lines[1].too_long);
  lines.clear();
  ASSERT_EQ(::send(fds_[1], "2}\n", 3, 0), 3);
  ASSERT_TRUE(c.ReadLines(&lines, 100));
  ASSERT_EQ(lines.size(), 1u);
  EXPECT_EQ(lines[0].text, "{\"b\":2}");
  ::close(fds_[1]);
  fds_[1] = -1;
  lines.clear();
  EXPECT_FALSE(c.ReadLines(&lines, 100)) << "peer closed";
}

TEST_F(ClientQueueTest, TakesAtMostTheLinesAskedForAndKeepsTheRest) {
  ClientConnection c(fds_[0], 1, 8, 64);
  const std::string input = "l1\nl2\nl3\nl4\nl5";
  ASSERT_EQ(::send(fds_[1], input.data(), input.size(), 0), static_cast<ssize_t>(input.size()));
  std::vector<ClientConnection::Line> lines;
  ASSERT_TRUE(c.ReadLines(&lines, 2));
  ASSERT_EQ(lines.size(), 2u);
  EXPECT_EQ(lines[0].text, "l1");
  EXPECT_EQ(lines[1].text, "l2");
  EXPECT_TRUE(c.has_buffered_input()) << "l3, l4 and the partial l5 must stay buffered";
  lines.clear();
  ASSERT_TRUE(c.ReadLines(&lines, 100));
  ASSERT_EQ(lines.size(), 2u) << "l3 and l4; l5 has no newline yet";
  EXPECT_EQ(lines[0].text, "l3");
  EXPECT_EQ(lines[1].text, "l4");
  lines.clear();
  ASSERT_EQ(::send(fds_[1], "\n", 1, 0), 1);
  ASSERT_TRUE(c.ReadLines(&lines, 100));
  ASSERT_EQ(lines.size(), 1u);
  EXPECT_EQ(lines[0].text, "l5");
}

}  // namespace
}  // namespace rackdet::daemon
