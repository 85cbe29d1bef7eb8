#include "daemon/startup_check.h"

#include <grp.h>

#include <cstdio>

namespace rackdet::daemon {

namespace {

/// "detector.racks[1]" -> "detector.racks": the key as the file's errors name it.
std::string KeyName(const std::string& key) { return key.substr(0, key.find('[')); }

/// The factories' "input 'URI': reason" without its prefix (the error names the URI).
std::string InputReason(const std::string& uri, const std::string& message) {
  const std::string prefix = "input '" + uri + "': ";
  return message.compare(0, prefix.size(), prefix) == 0 ? message.substr(prefix.size()) : message;
}

}  // namespace

StartupError ErrorAtKey(const DaemonConfig& config, const CommandLineOverrides& overrides,
                        const std::string& key, const std::string& reason) {
  if (key == "input.uri" && overrides.input) {
    return StartupError("--input '" + *overrides.input + "': " + reason);
  }
  const std::string name = KeyName(key);
  if (config.origin.file.empty()) {
    return StartupError(name + " (the default; no --config file): " + reason);
  }
  const bool set_in_file = config.origin.places.count(key) > 0;
  return StartupError(
      config.origin
          .ErrorAt(key, name + (set_in_file ? "" : " (not set: the default)") + ": " + reason)
          .what());
}

void CheckConfigFacts(const DaemonConfig& config, const CommandLineOverrides& overrides) {
  const std::string& group = config.output.group;
  if (!group.empty() && ::getgrnam(group.c_str()) == nullptr) {
    throw ErrorAtKey(config, overrides, "output.group",
                     "no group '" + group + "' on this system (getgrnam)");
  }
}

std::unique_ptr<SensorInput> MakeCheckedInput(const DaemonConfig& config,
                                              const CommandLineOverrides& overrides,
                                              const InputFactory& make_input, SensorEvents events) {
  const std::string& uri = config.input.uri;
  if (uri.empty()) {
    throw ErrorAtKey(config, overrides, "input.uri",
                     "no input: set [input] uri in the configuration or pass --input URI");
  }
  try {
    return make_input(uri, config.input.options, std::move(events));
  } catch (const std::exception& e) {
    // From the file, the URI is quoted after the key; from --input, ErrorAtKey quotes it.
    const std::string reason = InputReason(uri, e.what());
    throw ErrorAtKey(config, overrides, "input.uri",
                     overrides.input ? reason : "'" + uri + "': " + reason);
  }
}

std::unique_ptr<ScanProcessor> MakeCheckedProcessor(const DaemonConfig& config,
                                                    const ProcessorFactory& make_processor) {
  try {
    return make_processor(config);
  } catch (const ConfigValueError& e) {
    throw ErrorAtKey(config, {}, e.key(), e.what());
  } catch (const std::exception& e) {
    throw ErrorAtKey(config, {}, "detector.models_dir",
                     std::string("cannot load the detector: ") + e.what());
  }
}

StartupParts CheckStartup(const DaemonConfig& config, const CommandLineOverrides& overrides,
                          const ProcessorFactory& make_processor, const InputFactory& make_input,
                          SensorEvents events) {
  CheckConfigFacts(config, overrides);
  StartupParts parts;
  parts.input = MakeCheckedInput(config, overrides, make_input, std::move(events));
  parts.processor = MakeCheckedProcessor(config, make_processor);
  return parts;
}

int CheckConfigCommand(const std::string& path, const CommandLineOverrides& overrides,
                       const ProcessorFactory& make_processor, const InputFactory& make_input) {
  try {
    DaemonConfig config = LoadDaemonConfig(path);
    ApplyOverrides(overrides, &config);
    const StartupParts parts = CheckStartup(config, overrides, make_processor, make_input, {});
    std::string racks;
    for (const auto& r : parts.processor->rack_names()) racks += (racks.empty() ? "" : ", ") + r;
    std::printf("%s: valid (input %s, socket %s, racks %s, %d detector threads)\n", path.c_str(),
                parts.input->Describe().c_str(), config.output.socket.c_str(), racks.c_str(),
                config.detector.threads);
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s\n", e.what());
    return kExitConfig;
  }
}

}  // namespace rackdet::daemon
