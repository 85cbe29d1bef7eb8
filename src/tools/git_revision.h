// The git commit the executables were built from, for --version.
#pragma once

namespace rackdet {

/// "<12 hex digits>" of HEAD, with "-dirty" appended when tracked files differed from it;
/// "unknown" outside a git checkout. Generated at build time (cmake/GitRevision.cmake) into
/// rackdet_revision, which only the executables link: a new commit relinks them, nothing else.
const char* GitRevision();

}  // namespace rackdet
