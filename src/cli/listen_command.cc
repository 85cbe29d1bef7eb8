// rackdet listen: connects to rackdetd's socket and prints the poses as they arrive, one
// human-readable line per scan (or the raw JSON lines with --json).
#include <poll.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <memory>
#include <optional>
#include <ostream>
#include <string>

#include "cli/commands.h"
#include "cli/options.h"
#include "rackdet/core/types.h"
#include "rackdet/protocol/json.h"

namespace rackdet::cli {

namespace {

using daemon::JsonValue;

constexpr const char* kDefaultSocket = "/run/rackdet/rackdetd.sock";

double Num(const JsonValue* obj, const char* key) {
  const JsonValue* v = obj ? obj->Find(key) : nullptr;
  return v && v->is_number() ? v->as_number() : std::nan("");
}

std::string Str(const JsonValue* obj, const char* key) {
  const JsonValue* v = obj ? obj->Find(key) : nullptr;
  return v && v->is_string() ? v->as_string() : "";
}

std::string Format(const char* fmt, double a, double b, double c) {
  char buf[128];
  std::snprintf(buf, sizeof buf, fmt, a, b, c);
  return buf;
}

std::string Pretty(const JsonValue& m) {
  const std::string type = Str(&m, "type");
  if (type == "hello") {
    std::string racks;
    if (const JsonValue* r = m.Find("racks"); r && r->is_array()) {
      for (const auto& x : r->as_array()) racks += " " + (x.is_string() ? x.as_string() : "?");
    }
    return "connected to rackdetd " + Str(&m, "version") + " (protocol " +
           std::to_string(static_cast<int>(Num(&m, "protocol"))) + "), racks:" + racks;
  }
  if (type == "detection") {
    char head[128];
    std::snprintf(head, sizeof head, "seq %.0f  stamp %.3f  latency %.1f ms:", Num(&m, "seq"), Num(&m, "stamp"),
                  Num(&m, "latency_ms"));
    std::string line = head;
    const JsonValue* dets = m.Find("detections");
    if (!dets || !dets->is_array() || dets->as_array().empty()) return line + "  no rack";
    for (const JsonValue& d : dets->as_array()) {
      line += "  " + Str(&d, "rack") +
              Format(" x %.3f y %.3f yaw %.1f deg", Num(&d, "x"), Num(&d, "y"), RadToDeg(Num(&d, "yaw"))) +
              Format(" score %.2f fit %.4f m", Num(&d, "score"), Num(&d, "fit_error"), 0.0);
      const JsonValue* rr = d.Find("robot_in_rack");
      line += Format(" | robot in rack x %.3f y %.3f yaw %.1f deg", Num(rr, "x"), Num(rr, "y"), RadToDeg(Num(rr, "yaw")));
    }
    return line;
  }
  if (type == "status") {
    const std::string event = Str(&m, "event");
    if (event == "sensor") {
      const JsonValue* c = m.Find("connected");
      return std::string("[sensor ") + (c && c->is_bool() && c->as_bool() ? "connected" : "lost") + "] " +
             Str(&m, "detail");
    }
    if (event == "shutdown") return "[daemon shutting down: " + Str(&m, "reason") + "]";
    if (event == "detection") {
      const JsonValue* e = m.Find("enabled");
      return std::string("[detection ") + (e && e->is_bool() && e->as_bool() ? "enabled" : "disabled") + "]";
    }
  }
  daemon::JsonWriter w;
  w.Value(m);
  return "[" + type + "] " + w.str();
}

struct ListenOptions {
  std::string socket = kDefaultSocket;
  long count = 0;  ///< detection messages before exiting; 0: until the daemon stops
  bool json = false;
  std::optional<double> timeout;  ///< [s] without a message before failing; none: forever
};

void AddOptions(CLI::App& app, ListenOptions* o) {
  app.add_option("--socket", o->socket, "rackdetd's socket")
      ->type_name("PATH")
      ->capture_default_str();
  AddNumber(app, "--count", &o->count, "exit after N detection messages, 0: until the daemon stops")
      ->type_name("N")
      ->check(AtLeast(0));
  app.add_flag("--json", o->json, "print the raw JSON lines (every message type)");
  AddNumber(app, "--timeout", &o->timeout,
            "fail if nothing arrives for S seconds (default: wait forever)")
      ->type_name("S");
}

int Listen(const ListenOptions& o, std::ostream& out, std::ostream& err) {
  const std::string& path = o.socket;
  const long count = o.count;
  const double timeout_s = o.timeout.value_or(-1.0);
  const bool json = o.json;

  sockaddr_un addr{};
  addr.sun_family = AF_UNIX;
  if (path.size() >= sizeof addr.sun_path) throw UsageError("--socket path is too long");
  std::memcpy(addr.sun_path, path.c_str(), path.size() + 1);
  const int fd = ::socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
  if (fd < 0 || ::connect(fd, reinterpret_cast<const sockaddr*>(&addr), sizeof addr) != 0) {
    err << "rackdet listen: cannot connect to " << path << ": " << std::strerror(errno)
        << " (is rackdetd running? --socket PATH)\n";
    if (fd >= 0) ::close(fd);
    return 1;
  }
  std::string buf;
  long detections = 0;
  bool shutdown = false;
  int rc = 0;
  for (;;) {
    pollfd p{fd, POLLIN, 0};
    const int ready = ::poll(&p, 1, timeout_s < 0 ? -1 : static_cast<int>(timeout_s * 1000.0));
    if (ready == 0) {
      err << "rackdet listen: nothing from the daemon for " << timeout_s << " s\n";
      rc = 1;
      break;
    }
    if (ready < 0) {
      if (errno == EINTR) continue;
      rc = 1;
      break;
    }
    char chunk[65536];
    const ssize_t n = ::recv(fd, chunk, sizeof chunk, 0);
    if (n <= 0) {
      if (!shutdown) {
        err << "rackdet listen: the daemon closed the connection\n";
        rc = 1;
      }
      break;
    }
    buf.append(chunk, static_cast<std::size_t>(n));
    bool done = false;
    for (std::size_t nl; !done && (nl = buf.find('\n')) != std::string::npos;) {
      const std::string line = buf.substr(0, nl);
      buf.erase(0, nl + 1);
      const auto parsed = daemon::ParseJson(line);
      if (!parsed.value) {
        err << "rackdet listen: not JSON from the daemon: " << parsed.error << "\n";
        continue;
      }
      const JsonValue& m = *parsed.value;
      const std::string type = Str(&m, "type");
      if (type == "status" && Str(&m, "event") == "shutdown") shutdown = true;
      out << (json ? line : Pretty(m)) << "\n";
      out.flush();
      if (type == "detection" && count > 0 && ++detections >= count) done = true;
    }
    if (done) break;
  }
  ::close(fd);
  return rc;
}

}  // namespace

Run AddListen(CLI::App& app) {
  auto o = std::make_shared<ListenOptions>();
  AddOptions(app, o.get());
  return [o](const Args&, std::ostream& out, std::ostream& err) { return Listen(*o, out, err); };
}

}  // namespace rackdet::cli
