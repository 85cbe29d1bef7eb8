// rackdetd's command line, kept in the library so that the real executable and the test
// executable (fake detector) share it.
#include <cstdio>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include "daemon/daemon.h"
#include "daemon/startup_check.h"

namespace rackdet::daemon {

namespace {

/// Exit code of a command-line usage error (unknown option, missing or bad value); the unit
/// restarts on it, as on any failure but a bad configuration (kExitConfig).
constexpr int kExitUsage = 2;

struct DaemonOptions {
  std::string config_path;
  std::string check_path;
  CommandLineOverrides overrides;
};

void AddOptions(CLI::App& app, DaemonOptions* o) {
  const DaemonConfig defaults;
  std::vector<std::string> levels;
  for (LogLevel l : {LogLevel::kError, LogLevel::kWarning, LogLevel::kInfo, LogLevel::kDebug}) {
    levels.push_back(LogLevelName(l));
  }
  // The last of a repeated option wins, as it always did.
  app.option_defaults()->multi_option_policy(CLI::MultiOptionPolicy::TakeLast);
  app.get_formatter()->column_width(26);
  app.footer(
      "rackdetd [--config FILE] [--input URI] [--socket PATH] [--log-level LEVEL] runs until\n"
      "SIGTERM or SIGINT; --input, --socket and --log-level win over the file's, also after a\n"
      "SIGHUP reload. rackdetd --check-config FILE only validates FILE.");
  app.add_option("--config", o->config_path,
                 "TOML configuration (see config/rackdetd.toml); SIGHUP reloads it")
      ->type_name("FILE");
  app.add_option("--input", o->overrides.input,
                 "replay:PATH[?rate=R|max][&loop=1] | scip2://HOST:PORT | cola-a://HOST:PORT")
      ->type_name("URI");
  app.add_option("--socket", o->overrides.socket,
                 "UNIX socket the poses are published on (default: the file's, else " +
                     defaults.output.socket + ")")
      ->type_name("PATH");
  app.add_option_function<std::string>(
         "--log-level",
         [o](const std::string& level) { o->overrides.log_level = ParseLogLevel(level); },
         "the least severe messages logged (default: the file's, else " +
             std::string(LogLevelName(defaults.log.level)) + ")")
      ->type_name("LEVEL")
      ->check(CLI::IsMember(levels));
  app.add_option("--check-config", o->check_path,
                 "validate FILE and exit (0 valid, " + std::to_string(kExitConfig) + " invalid)")
      ->type_name("FILE");
}

}  // namespace

int DaemonMain(int argc, char** argv, const ProcessorFactory& make_processor,
               const InputFactory& make_input, const std::string& version,
               const std::string& revision) {
  CLI::App app("rackdetd: the rack-detection daemon; poses as JSON Lines on a UNIX socket.",
               "rackdetd");
  app.set_version_flag("--version", "rackdetd " + version + " (" +
                                        (revision.empty() ? "" : "git " + revision + ", ") +
                                        "protocol 1)");
  DaemonOptions options;
  AddOptions(app, &options);
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp&) {
    std::fputs(app.help().c_str(), stdout);
    return 0;
  } catch (const CLI::CallForVersion& e) {
    std::printf("%s\n", e.what());
    return 0;
  } catch (const CLI::ParseError& e) {
    std::fprintf(stderr, "rackdetd: %s\nrackdetd --help lists the options.\n", e.what());
    return kExitUsage;
  }
  const std::string& config_path = options.config_path;
  const std::string& check_path = options.check_path;
  const CommandLineOverrides& overrides = options.overrides;

  if (!check_path.empty())
    return CheckConfigCommand(check_path, overrides, make_processor, make_input);

  DaemonSetup setup;
  if (!config_path.empty()) {
    try {
      setup.config = LoadDaemonConfig(config_path);
    } catch (const std::exception& e) {
      std::fprintf(stderr, "rackdetd: %s\n", e.what());
      return kExitConfig;
    }
  }
  ApplyOverrides(overrides, &setup.config);
  setup.config_path = config_path;
  setup.overrides = overrides;
  setup.make_processor = make_processor;
  setup.make_input = make_input;
  setup.version = version;
  Logger log = Logger::ForStderr(setup.config.log.level);
  try {
    return RunDaemon(std::move(setup), log);
  } catch (const std::exception& e) {
    log.Error(e.what());
    return 1;
  }
}

}  // namespace rackdet::daemon
