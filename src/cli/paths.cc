#include "cli/paths.h"

#include <cstdlib>
#include <filesystem>
#include <system_error>

#ifndef RACKDET_SOURCE_DIR
#define RACKDET_SOURCE_DIR ""
#endif
#ifndef RACKDET_INSTALL_DATADIR
#define RACKDET_INSTALL_DATADIR "/usr/local/share/rackdet"
#endif

namespace rackdet::cli {

std::string DefaultModelsDir() {
  if (const char* env = std::getenv("RACKDET_MODELS_DIR"); env != nullptr && *env != '\0') {
    return env;
  }
  const std::string source = std::string(RACKDET_SOURCE_DIR) + "/models";
  std::error_code ec;
  if (std::string(RACKDET_SOURCE_DIR).size() > 0 && std::filesystem::is_directory(source, ec)) {
    return source;
  }
  return std::string(RACKDET_INSTALL_DATADIR) + "/models";
}

}  // namespace rackdet::cli
