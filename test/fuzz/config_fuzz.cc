// libFuzzer target: the daemon's TOML configuration loader (ParseDaemonConfig: toml++ and
// then the section readers and their validation). Expected errors are ConfigError.
#include <cstddef>
#include <cstdint>
#include <exception>

#include "fuzz_util.h"
#include "rackdet/config/config.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  try {
    const rackdet::DaemonConfig config =
        rackdet::ParseDaemonConfig(rackdet::fuzz::AsText(data, size), "fuzz.toml", "/etc/rackdet");
    volatile std::size_t sink = config.input.uri.size() + config.detector.models_dir.size() +
                                config.detector.racks.size() +
                                static_cast<std::size_t>(config.log.level);
    (void)sink;
  } catch (const std::exception&) {
    // ConfigError ("file:line:column: reason"): the expected outcome for a bad file.
  }
  return 0;
}
