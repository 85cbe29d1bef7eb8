// The daemon's listening UNIX socket: creating it safely and setting who may connect.
//
// Contract: free functions, called on the loop's thread at start-up and on SIGHUP. The
// caller owns the descriptor OpenListenSocket returns, and the socket file.
#pragma once

#include <string>

#include "daemon/log.h"
#include "rackdet/config/config.h"

namespace rackdet::daemon {

/// Binds and listens on `out.socket` (non-blocking, owner-only until
/// ApplySocketPermissions). A stale socket file (nobody accepts) is replaced; a live daemon
/// there, or a file that is not a socket, is an error. Returns the descriptor, or -1 with
/// the reason in `error`.
int OpenListenSocket(const OutputConfig& out, const Logger& log, std::string* error);

/// Applies `out.mode` (never writable by others: o+w is dropped with a warning) and
/// `out.group` to the socket file; returns an empty string or the problem.
std::string ApplySocketPermissions(const OutputConfig& out, const Logger& log);

}  // namespace rackdet::daemon
