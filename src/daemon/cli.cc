// rackdetd's command line, kept in the library so that the real executable and the test
// executable (fake detector) share it.
#include <cstdio>
#include <cstring>
#include <string>

#include "daemon/daemon.h"
#include "daemon/startup_check.h"

namespace rackdet::daemon {

namespace {

void Usage(std::FILE* out) {
  std::fprintf(out,
               "usage: rackdetd [--config FILE] [--input URI] [--socket PATH] [--log-level LEVEL]\n"
               "       rackdetd --check-config FILE\n"
               "       rackdetd --version\n\n"
               "  --config FILE        TOML configuration (see config/rackdetd.toml); SIGHUP reloads it\n"
               "  --input URI          replay:PATH[?rate=R|max][&loop=1] | scip2://HOST:PORT | cola-a://HOST:PORT\n"
               "  --socket PATH        UNIX socket the poses are published on\n"
               "  --log-level LEVEL    error | warning | info | debug\n"
               "  --check-config FILE  validate FILE and exit (0 valid, %d invalid)\n",
               kExitConfig);
}

}  // namespace

int DaemonMain(int argc, char** argv, const ProcessorFactory& make_processor, const InputFactory& make_input,
               const std::string& version) {
  std::string config_path, check_path;
  CommandLineOverrides overrides;
  for (int i = 1; i < argc; ++i) {
    std::string a = argv[i];
    std::string value;
    bool has_value = false;
    if (const auto eq = a.find('='); a.compare(0, 2, "--") == 0 && eq != std::string::npos) {
      value = a.substr(eq + 1);
      a = a.substr(0, eq);
      has_value = true;
    }
    const auto need_value = [&]() -> bool {
      if (has_value) return true;
      if (i + 1 >= argc) {
        std::fprintf(stderr, "rackdetd: %s needs a value\n", a.c_str());
        return false;
      }
      value = argv[++i];
      return true;
    };
    if (a == "--help" || a == "-h") {
      Usage(stdout);
      return 0;
    } else if (a == "--version") {
      std::printf("rackdetd %s (protocol %d)\n", version.c_str(), 1);
      return 0;
    } else if (a == "--config") {
      if (!need_value()) return 2;
      config_path = value;
    } else if (a == "--check-config") {
      if (!need_value()) return 2;
      check_path = value;
    } else if (a == "--input") {
      if (!need_value()) return 2;
      overrides.input = value;
    } else if (a == "--socket") {
      if (!need_value()) return 2;
      overrides.socket = value;
    } else if (a == "--log-level") {
      if (!need_value()) return 2;
      overrides.log_level = ParseLogLevel(value);
      if (!overrides.log_level) {
        std::fprintf(stderr, "rackdetd: --log-level expects error, warning, info or debug, got '%s'\n", value.c_str());
        return 2;
      }
    } else {
      std::fprintf(stderr, "rackdetd: unknown argument '%s'\n", argv[i]);
      Usage(stderr);
      return 2;
    }
  }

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
