// Where the tool finds its data files.
#pragma once

#include <string>

namespace rackdet::cli {

/// The rack models directory: $RACKDET_MODELS_DIR if set (and non-empty), else the source
/// tree's models/ when it exists (running from a build directory), else the installed
/// <datadir>/rackdet/models. The result may not exist; loading it reports that.
std::string DefaultModelsDir();

}  // namespace rackdet::cli
