#include "daemon/listen_socket.h"

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <grp.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <unistd.h>

namespace rackdet::daemon {

namespace {

/// The socket's mode bits: never writable by others (writing is what connecting needs, so
/// o+w would let any local user command the detector).
mode_t SocketMode(const OutputConfig& out) { return static_cast<mode_t>(out.mode) & 0770; }

}  // namespace

int OpenListenSocket(const OutputConfig& out, const Logger& log, std::string* error) {
  const std::string& path = out.socket;
  sockaddr_un addr{};
  addr.sun_family = AF_UNIX;
  if (path.empty() || path.size() >= sizeof addr.sun_path) {
    *error = "socket path '" + path + "' is empty or too long";
    return -1;
  }
  std::memcpy(addr.sun_path, path.c_str(), path.size() + 1);
  struct stat st {};
  if (::lstat(path.c_str(), &st) == 0) {
    if (!S_ISSOCK(st.st_mode)) {
      *error = path + " exists and is not a socket; not touching it";
      return -1;
    }
    const int probe = ::socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
    const int rc = ::connect(probe, reinterpret_cast<const sockaddr*>(&addr), sizeof addr);
    const int err = errno;
    ::close(probe);
    if (rc == 0 || err == EAGAIN) {
      *error = "another daemon is already listening on " + path + "; refusing to start";
      return -1;
    }
    log.Info("replacing stale socket " + path + " (" + std::strerror(err) + ")");
    if (::unlink(path.c_str()) != 0 && errno != ENOENT) {
      *error = Errno("cannot remove stale socket " + path);
      return -1;
    }
  }
  const int fd = ::socket(AF_UNIX, SOCK_STREAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
  if (fd < 0) {
    *error = Errno("socket");
    return -1;
  }
  // Created owner-only, then opened up to the configured mode: never wider than asked.
  const mode_t old_umask = ::umask(0177);
  const int bound = ::bind(fd, reinterpret_cast<const sockaddr*>(&addr), sizeof addr);
  const int bind_errno = errno;
  ::umask(old_umask);
  if (bound != 0) {
    const std::size_t slash = path.rfind('/');
    const std::string dir = slash == std::string::npos ? "."
                            : slash == 0               ? "/"
                                                       : path.substr(0, slash);
    *error = "cannot create the socket " + path + ": " + std::strerror(bind_errno) +
             " (the directory " + dir +
             " must exist and be writable by the daemon; under systemd RuntimeDirectory= makes it)";
    ::close(fd);
    return -1;
  }
  if (::listen(fd, 64) != 0) {
    *error = Errno("listen " + path);
    ::close(fd);
    ::unlink(path.c_str());
    return -1;
  }
  return fd;
}

std::string ApplySocketPermissions(const OutputConfig& out, const Logger& log) {
  if (static_cast<mode_t>(out.mode) != SocketMode(out)) {
    char buf[64];
    std::snprintf(buf, sizeof buf, "%04o", static_cast<unsigned>(out.mode));
    std::string asked = buf;
    std::snprintf(buf, sizeof buf, "%04o", static_cast<unsigned>(SocketMode(out)));
    log.Warning("output.mode " + asked + " gives others access to the socket; using " + buf);
  }
  if (!out.group.empty()) {
    const group* g = ::getgrnam(out.group.c_str());
    if (!g) return "unknown group '" + out.group + "' for " + out.socket;
    if (::chown(out.socket.c_str(), static_cast<uid_t>(-1), g->gr_gid) != 0) {
      return Errno("chown " + out.socket + " to group " + out.group);
    }
  }
  if (::chmod(out.socket.c_str(), SocketMode(out)) != 0) return Errno("chmod " + out.socket);
  return "";
}

}  // namespace rackdet::daemon
