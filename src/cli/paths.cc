#include "cli/paths.h"

#include <cstdlib>
#include <filesystem>
#include <system_error>

#ifndef RACKDET_SOURCE_DIR
#define RACKDET_SOURCE_DIR ""
#endif
#ifndef RACKDET_BUILD_BINDIR
#define RACKDET_BUILD_BINDIR ""
#endif
#ifndef RACKDET_INSTALL_DATADIR
#define RACKDET_INSTALL_DATADIR "/usr/local/share/rackdet"
#endif
#ifndef RACKDET_DATADIR_FROM_BINDIR
#define RACKDET_DATADIR_FROM_BINDIR "../share/rackdet"
#endif

namespace rackdet::cli {

namespace fs = std::filesystem;

namespace {

// True when `path` is `dir` or lies below it (both made absolute and normal).
bool IsWithin(const fs::path& path, const fs::path& dir) {
  const fs::path p = path.lexically_normal();
  const fs::path d = dir.lexically_normal();
  auto pi = p.begin();
  for (auto di = d.begin(); di != d.end(); ++di, ++pi) {
    if (di->empty()) continue;  // a trailing separator
    if (pi == p.end() || *pi != *di) return false;
  }
  return true;
}

}  // namespace

std::string DefaultModelsDir() {
  if (const char* env = std::getenv("RACKDET_MODELS_DIR"); env != nullptr && *env != '\0') {
    return env;
  }
  std::error_code ec;
  // /proc/self/exe is the program itself, also under qemu-user (which emulates it).
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  if (!ec) {
    const std::string build_dir = RACKDET_BUILD_BINDIR;
    const fs::path source_models = fs::path(RACKDET_SOURCE_DIR) / "models";
    if (!build_dir.empty() && IsWithin(exe, build_dir) && fs::is_directory(source_models, ec)) {
      return source_models.string();  // run from its build tree: the checkout's models
    }
    const fs::path installed = exe.parent_path() / RACKDET_DATADIR_FROM_BINDIR / "models";
    if (fs::is_directory(installed, ec)) return installed.lexically_normal().string();
  }
  return std::string(RACKDET_INSTALL_DATADIR) + "/models";
}

}  // namespace rackdet::cli
