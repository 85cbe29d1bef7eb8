// Minimal rackdetd client in C++17 with POSIX sockets only: prints the first detection of
// each scan. The protocol is newline-delimited JSON (docs/protocol.md); this example pulls
// the few fields it needs out of each line without a JSON library, which is enough because
// the daemon writes a fixed, compact layout. A real client should use a JSON parser.
//
//   g++ -std=c++17 -O2 docs/examples/client.cc -o rackdet-client
//   ./rackdet-client /run/rackdet/rackdetd.sock
#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>

namespace {

/// The number after "key": at or after `from` in `line`, or NaN.
double NumberAfter(const std::string& line, const std::string& key, std::size_t from = 0) {
  const std::string pattern = "\"" + key + "\":";
  const std::size_t at = line.find(pattern, from);
  if (at == std::string::npos) return std::strtod("nan", nullptr);
  return std::strtod(line.c_str() + at + pattern.size(), nullptr);
}

}  // namespace

int main(int argc, char** argv) {
  const char* path = argc > 1 ? argv[1] : "/run/rackdet/rackdetd.sock";
  const int fd = socket(AF_UNIX, SOCK_STREAM, 0);
  sockaddr_un addr{};
  addr.sun_family = AF_UNIX;
  std::strncpy(addr.sun_path, path, sizeof addr.sun_path - 1);
  if (fd < 0 || connect(fd, reinterpret_cast<sockaddr*>(&addr), sizeof addr) != 0) {
    std::perror(path);
    return 1;
  }
  // Only detections, please (the reply and the hello still come).
  const char* subscribe = "{\"request\":\"subscribe\",\"types\":[\"detection\",\"status\"],\"id\":1}\n";
  if (send(fd, subscribe, std::strlen(subscribe), MSG_NOSIGNAL) < 0) return 1;

  std::string buffer;
  char chunk[4096];
  for (;;) {
    const ssize_t n = recv(fd, chunk, sizeof chunk, 0);
    if (n <= 0) break;  // the daemon closed the connection
    buffer.append(chunk, static_cast<std::size_t>(n));
    for (std::size_t nl; (nl = buffer.find('\n')) != std::string::npos;) {
      const std::string line = buffer.substr(0, nl);
      buffer.erase(0, nl + 1);
      if (line.find("\"type\":\"hello\"") != std::string::npos) {
        std::printf("hello: %s\n", line.c_str());
      } else if (line.find("\"type\":\"detection\"") != std::string::npos) {
        const double seq = NumberAfter(line, "seq");
        const std::size_t first = line.find("\"rack\":");
        if (first == std::string::npos) {
          std::printf("seq %.0f: no rack\n", seq);
          continue;
        }
        const std::size_t rir = line.find("\"robot_in_rack\":", first);
        std::printf("seq %.0f: rack at x=%.3f y=%.3f yaw=%.3f rad; robot in rack x=%.3f y=%.3f yaw=%.3f rad\n", seq,
                    NumberAfter(line, "x", first), NumberAfter(line, "y", first), NumberAfter(line, "yaw", first),
                    NumberAfter(line, "x", rir), NumberAfter(line, "y", rir), NumberAfter(line, "yaw", rir));
      } else if (line.find("\"event\":\"shutdown\"") != std::string::npos) {
        std::printf("daemon stopping\n");
      }
    }
  }
  close(fd);
  return 0;
}
