// Where the tool finds its data files.
#pragma once

#include <string>

namespace rackdet::cli {

/// The rack models directory: $RACKDET_MODELS_DIR if set (and non-empty); else, for a
/// program running from its build tree, the checkout's models/; else the installed models
/// beside the program (<bindir>/../share/rackdet/models, so an installed tree can be moved);
/// else the configured <datadir>/rackdet/models. The result may not exist; loading it
/// reports that.
std::string DefaultModelsDir();

/// The --help text of a --models option whose default is DefaultModelsDir().
inline constexpr const char* kModelsDirHelp =
    "rack models directory (default: $RACKDET_MODELS_DIR, else the source tree's models/ for a "
    "program in its build tree, else the installed ones)";

}  // namespace rackdet::cli
