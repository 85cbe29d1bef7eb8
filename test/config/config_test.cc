// The daemon's TOML configuration: defaults, every key, and errors at file:line:column.
#include <string>

#include <gtest/gtest.h>

#include "rackdet/config/config.h"

namespace rackdet {
namespace {

ConfigError ExpectError(const std::string& text) {
  try {
    ParseDaemonConfig(text, "test.toml");
  } catch (const ConfigError& e) {
    return e;
  }
  ADD_FAILURE() << "accepted:\n" << text;
  return ConfigError("", 0, 0, "");
}

TEST(ConfigTest, EmptyFileGivesTheStructDefaults) {
  const DaemonConfig c = ParseDaemonConfig("", "empty.toml");
  const DaemonConfig d;
  EXPECT_EQ(c.output.socket, d.output.socket);
  EXPECT_EQ(c.output.mode, 0660u);
  EXPECT_EQ(c.output.client_queue, d.output.client_queue);
  EXPECT_EQ(c.detector.threads, 1);
  EXPECT_FALSE(c.detector.stages.raster_resolution);
  EXPECT_EQ(c.log.level, LogLevel::kInfo);
  EXPECT_EQ(c.input.options.stale_timeout_s, SensorInputOptions{}.stale_timeout_s);
}

TEST(ConfigTest, ReadsEveryKey) {
  const DaemonConfig c = ParseDaemonConfig(R"(
[input]
uri = "replay:logs/a.scanlog?rate=2"
reconnect_min_s = 0.5
reconnect_max_s = 8
stale_timeout_s = 2.5
connect_timeout_s = 1.5
exit_on_end = true

[output]
socket = "/tmp/x.sock"
mode = "0640"
group = "dialout"
client_queue = 32
max_clients = 5
max_request_bytes = 4096
status_interval_s = 0

[detector]
models_dir = "m"
racks = ["rack-a"]
threads = 4
[detector.raster]
resolution = 0.05
[detector.matcher]
heading_step_deg = 3

[mounting]
x = 0.25
y = -0.1
yaw = 3.14159

[log]
level = "debug"
)", "full.toml", "/etc/rackdet");
  EXPECT_EQ(c.input.uri, "replay:/etc/rackdet/logs/a.scanlog?rate=2");
  EXPECT_EQ(c.input.options.reconnect_min_s, 0.5);
  EXPECT_EQ(c.input.options.reconnect_max_s, 8.0);
  EXPECT_EQ(c.input.options.stale_timeout_s, 2.5);
  EXPECT_EQ(c.input.options.connect_timeout_s, 1.5);
  EXPECT_TRUE(c.input.exit_on_end);
  EXPECT_EQ(c.output.socket, "/tmp/x.sock");
  EXPECT_EQ(c.output.mode, 0640u);
  EXPECT_EQ(c.output.group, "dialout");
  EXPECT_EQ(c.output.client_queue, 32);
  EXPECT_EQ(c.output.max_clients, 5);
  EXPECT_EQ(c.output.max_request_bytes, 4096);
  EXPECT_EQ(c.output.status_interval_s, 0.0);
  EXPECT_EQ(c.detector.models_dir, "/etc/rackdet/m");
  EXPECT_EQ(c.detector.racks, std::vector<std::string>{"rack-a"});
  EXPECT_EQ(c.detector.threads, 4);
  EXPECT_EQ(c.detector.stages.raster_resolution.value_or(-1), 0.05);
  EXPECT_EQ(c.detector.stages.heading_step_deg.value_or(-1), 3.0);
  EXPECT_EQ(c.mounting.T_base_sensor.x, 0.25);
  EXPECT_EQ(c.mounting.T_base_sensor.y, -0.1);
  EXPECT_NEAR(c.mounting.T_base_sensor.yaw, 3.14159, 1e-12);
  EXPECT_EQ(c.log.level, LogLevel::kDebug);
}

TEST(ConfigTest, OctalIntegerModeAndAbsolutePathsStay) {
  const DaemonConfig c = ParseDaemonConfig("[output]\nmode = 0o600\n[input]\nuri = \"replay:/abs/x.log\"\n"
                                           "[detector]\nmodels_dir = \"/opt/m\"\n",
                                           "t.toml", "/etc");
  EXPECT_EQ(c.output.mode, 0600u);
  EXPECT_EQ(c.input.uri, "replay:/abs/x.log");
  EXPECT_EQ(c.detector.models_dir, "/opt/m");
}

TEST(ConfigTest, UnknownKeyNamesLineAndColumn) {
  const ConfigError e = ExpectError("[input]\nuri = \"replay:x\"\n  retry_s = 3\n");
  EXPECT_EQ(e.line(), 3);
  EXPECT_EQ(e.column(), 3);
  EXPECT_NE(std::string(e.what()).find("test.toml:3:3: unknown key 'input.retry_s'"), std::string::npos) << e.what();
}

TEST(ConfigTest, UnknownTableAndNestedKey) {
  EXPECT_EQ(ExpectError("[inputs]\nuri = \"x\"\n").line(), 1);
  const ConfigError e = ExpectError("[detector.raster]\nresolution = 0.05\nsize = 3\n");
  EXPECT_EQ(e.line(), 3);
  EXPECT_NE(e.reason().find("detector.raster.size"), std::string::npos) << e.what();
}

TEST(ConfigTest, WrongTypeNamesTheValue) {
  const ConfigError e = ExpectError("[detector]\nthreads = \"four\"\n");
  EXPECT_EQ(e.line(), 2);
  EXPECT_EQ(e.column(), 11);
  EXPECT_NE(e.reason().find("expected an integer"), std::string::npos) << e.what();
  EXPECT_NE(ExpectError("[detector]\nracks = \"rack-a\"\n").reason().find("array of strings"), std::string::npos);
  EXPECT_NE(ExpectError("[input]\nexit_on_end = 1\n").reason().find("true or false"), std::string::npos);
  EXPECT_NE(ExpectError("input = 3\n").reason().find("expected a table"), std::string::npos);
}

TEST(ConfigTest, ImpossibleValues) {
  struct Case {
    const char* text;
    const char* reason;
  };
  for (const Case& c : {Case{"[detector]\nthreads = 0\n", "must be in [1, 64]"},
                        Case{"[input]\nreconnect_min_s = -1\n", "must be > 0"},
                        Case{"[input]\nreconnect_min_s = 2\nreconnect_max_s = 1\n", ">= reconnect_min_s"},
                        Case{"[output]\nmode = 660\n", "within 0o777"},
                        Case{"[output]\nmode = \"rw-rw----\"\n", "octal digits"},
                        Case{"[output]\nmode = \"0060\"\n", "owner needs"},
                        Case{"[output]\nsocket = \"\"\n", "must not be empty"},
                        Case{"[output]\nclient_queue = 0\n", "must be in"},
                        Case{"[detector]\nracks = [\"a\", \"a\"]\n", "listed twice"},
                        Case{"[detector.raster]\nresolution = 0\n", "(0, 1]"},
                        Case{"[mounting]\nyaw = 90\n", "radians"},
                        Case{"[mounting]\nx = nan\n", "finite"},
                        Case{"[log]\nlevel = \"loud\"\n", "expected error, warning"}}) {
    const ConfigError e = ExpectError(c.text);
    EXPECT_NE(e.reason().find(c.reason), std::string::npos) << c.text << " -> " << e.what();
    EXPECT_GT(e.line(), 0) << c.text;
  }
}

TEST(ConfigTest, TomlSyntaxErrorHasPosition) {
  const ConfigError e = ExpectError("[input]\nuri = \"unterminated\n");
  EXPECT_EQ(e.line(), 2);
  EXPECT_GT(e.column(), 0);
  EXPECT_EQ(std::string(e.what()).rfind("test.toml:2:", 0), 0u) << e.what();
}

TEST(ConfigTest, ShippedExampleIsValid) {
  const std::string path = std::string(RACKDET_SOURCE_DIR) + "/config/rackdetd.toml";
  DaemonConfig c;
  ASSERT_NO_THROW(c = LoadDaemonConfig(path)) << path;
  EXPECT_FALSE(c.input.uri.empty());
  EXPECT_EQ(c.output.mode, 0660u);
}

TEST(ConfigTest, MissingFileIsAConfigError) {
  EXPECT_THROW(LoadDaemonConfig("/nonexistent/rackdetd.toml"), ConfigError);
}

}  // namespace
}  // namespace rackdet
