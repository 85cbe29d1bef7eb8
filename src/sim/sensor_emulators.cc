#include "rackdet/sim/sensor_emulators.h"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <sys/eventfd.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstring>
#include <deque>
#include <mutex>
#include <random>
#include <stdexcept>
#include <string>
#include <string_view>
#include <thread>
#include <utility>
#include <vector>

#include "rackdet/sensors/cola_a.h"
#include "rackdet/sensors/scip2.h"

namespace rackdet {
namespace {

constexpr std::size_t kMaxCommandBytes = 4096;  // a client sending more without LF/ETX is cut off

// SCIP code for a beam without a distance: Hokuyo sends small error codes (below DMIN) for
// invalid beams and large values for "no echo".
std::uint32_t ScipRangeMm(float r, const scip2::SensorParameters& p) {
  if (std::isnan(r)) return 1;
  if (std::isinf(r)) return static_cast<std::uint32_t>(std::max(p.dmax + 1, 65533));
  const long mm = std::lround(static_cast<double>(r) * 1e3);
  return static_cast<std::uint32_t>(std::clamp(mm, 0L, (1L << 18) - 1));
}

bool ParseDigits(std::string_view s, int* out) {
  if (s.empty()) return false;
  int v = 0;
  for (const char c : s) {
    if (c < '0' || c > '9') return false;
    v = v * 10 + (c - '0');
  }
  *out = v;
  return true;
}

std::string TwoDigits(int v) {
  v = std::clamp(v, 0, 99);
  return std::string(1, static_cast<char>('0' + v / 10)) + static_cast<char>('0' + v % 10);
}

}  // namespace

struct SensorEmulator::Impl {
  EmulatorOptions options;

  // Shared with the public methods, under `mu`.
  mutable std::mutex mu;
  std::deque<EmulatorFault> faults;
  std::optional<std::pair<SensorSpec, ScanFeed>> replacement;
  EmulatorStats stats;

  // The server thread's own.
  SensorSpec spec;
  ScanFeed feed;
  scip2::SensorParameters params;
  int listen_fd = -1;
  int wake_fd = -1;
  int client_fd = -1;
  int port = 0;
  std::atomic<bool> stopping{false};
  std::thread thread;
  std::chrono::steady_clock::time_point started = std::chrono::steady_clock::now();
  std::mt19937 rng{20240613u};  // garbage bytes: fixed seed

  // Per connection.
  std::string in, out;
  bool close_after_flush = false;
  bool stalled = false;
  bool streaming = false;
  bool laser_on = false;
  int md_start = 0, md_end = 0, md_cluster = 1, md_skip = 0;
  int md_remaining = 0;   // scans left, 0 = unlimited
  std::string md_prefix;  // "MDsssseeeeccs"
  double next_scan_s = 0.0;
  std::uint32_t telegram_counter = 0;
  std::uint32_t scan_counter = 0;
  bool drop_mid_frame = false, bad_checksum = false, garbage = false, stamp_back = false;

  double Now() const {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
  }
  double Period() const {
    if (options.rate_hz > 0.0) return 1.0 / options.rate_hz;
    return spec.scan_period > 0.0 ? spec.scan_period : 1.0 / 40.0;
  }
  std::uint64_t SensorCounter() const {
    const double ticks_per_s = options.protocol == SensorProtocol::kScip2 ? 1e3 : 1e6;
    const auto t = options.clock_start + static_cast<std::uint64_t>(Now() * ticks_per_s);
    return options.protocol == SensorProtocol::kScip2 ? t % scip2::kTimestampModulus
                                                      : t % (1ull << 32);
  }
  /// The counter for the scan being sent: 1 s early once after kStampBack.
  std::uint64_t ScanCounter() const {
    if (!stamp_back) return SensorCounter();
    const bool scip = options.protocol == SensorProtocol::kScip2;
    const std::uint64_t modulus = scip ? scip2::kTimestampModulus : (1ull << 32);
    const std::uint64_t one_second = scip ? 1000u : 1000000u;
    return (SensorCounter() + modulus - one_second) % modulus;
  }

  void Listen(int requested_port) {
    listen_fd = socket(AF_INET, SOCK_STREAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
    if (listen_fd < 0)
      throw std::runtime_error(std::string("emulator socket: ") + std::strerror(errno));
    const int one = 1;
    setsockopt(listen_fd, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);
    sockaddr_in addr{};
    addr.sin_family = AF_INET;
    addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    addr.sin_port = htons(static_cast<std::uint16_t>(requested_port));
    if (bind(listen_fd, reinterpret_cast<sockaddr*>(&addr), sizeof addr) != 0 ||
        listen(listen_fd, 4) != 0) {
      const std::string why = std::strerror(errno);
      close(listen_fd);
      throw std::runtime_error(
          "emulator cannot listen on 127.0.0.1:" + std::to_string(requested_port) + ": " + why);
    }
    socklen_t len = sizeof addr;
    getsockname(listen_fd, reinterpret_cast<sockaddr*>(&addr), &len);
    port = ntohs(addr.sin_port);
    wake_fd = eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC);
  }

  void CloseClient() {
    if (client_fd >= 0) close(client_fd);
    client_fd = -1;
    in.clear();
    out.clear();
    close_after_flush = false;
    streaming = false;
    std::lock_guard<std::mutex> lock(mu);
    stats.client_connected = false;
  }

  void Accept() {
    const int fd = accept4(listen_fd, nullptr, nullptr, SOCK_NONBLOCK | SOCK_CLOEXEC);
    if (fd < 0) return;
    CloseClient();
    client_fd = fd;
    const int one = 1;
    setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
    stalled = false;
    laser_on = false;
    md_remaining = 0;
    drop_mid_frame = bad_checksum = garbage = stamp_back = false;
    std::lock_guard<std::mutex> lock(mu);
    if (replacement) {
      spec = std::move(replacement->first);
      feed = std::move(replacement->second);
      params = scip2::ParametersForSpec(spec);
      replacement.reset();
    }
    ++stats.connections;
    stats.client_connected = true;
  }

  void TakeFaults() {
    std::deque<EmulatorFault> taken;
    {
      std::lock_guard<std::mutex> lock(mu);
      taken.swap(faults);
    }
    for (const EmulatorFault f : taken) {
      switch (f) {
        case EmulatorFault::kDropMidFrame:
          drop_mid_frame = true;
          break;
        case EmulatorFault::kBadChecksum:
          bad_checksum = true;
          break;
        case EmulatorFault::kGarbage:
          garbage = true;
          break;
        case EmulatorFault::kStall:
          stalled = true;
          break;
        case EmulatorFault::kDisconnect:
          CloseClient();
          break;
        case EmulatorFault::kStampBack:
          stamp_back = true;
          break;
      }
    }
  }

  void Reply(std::string bytes) { out += bytes; }

  // ---- SCIP 2.0 commands

  void HandleScipInput() {
    std::size_t lf;
    while ((lf = in.find('\n')) != std::string::npos) {
      std::string cmd = in.substr(0, lf);
      in.erase(0, lf + 1);
      if (!cmd.empty() && cmd.back() == '\r') cmd.pop_back();
      if (cmd.empty()) continue;
      {
        std::lock_guard<std::mutex> lock(mu);
        ++stats.commands;
      }
      HandleScipCommand(cmd);
    }
    if (in.size() > kMaxCommandBytes) in.clear();
  }

  void HandleScipCommand(const std::string& cmd) {
    const std::string name = cmd.substr(0, 2);
    if (name == "QT" || name == "RS" || name == "RT") {
      streaming = false;
      laser_on = false;
      Reply(scip2::EncodeReply(cmd, "00"));
    } else if (name == "VV") {
      Reply(scip2::EncodeFieldsReply(cmd,
                                     {{"VEND", "rackdet"},
                                      {"PROD", "SCIP 2.0 loopback emulator (" + params.model + ")"},
                                      {"FIRM", "1.0.0"},
                                      {"PROT", "SCIP 2.0"},
                                      {"SERI", "EMU00001"}}));
    } else if (name == "PP") {
      std::string reply = scip2::EncodeParametersReply(params);
      reply.replace(0, 2, cmd);  // echo exactly what was sent
      Reply(reply);
    } else if (name == "BM") {
      Reply(scip2::EncodeReply(cmd, laser_on ? "02" : "00"));
      laser_on = true;
    } else if (name == "TM") {
      if (cmd == "TM1") {
        Reply(scip2::EncodeReply(
            cmd, "00", {scip2::EncodeValue(static_cast<std::uint32_t>(SensorCounter()), 4)}));
      } else {
        Reply(scip2::EncodeReply(cmd, cmd == "TM0" || cmd == "TM2" ? "00" : "0E"));
      }
    } else if (name == "MD" || name == "GD") {
      HandleMeasurementCommand(cmd, name == "MD");
    } else {
      Reply(scip2::EncodeReply(cmd, "0E"));  // unknown command
    }
  }

  void HandleMeasurementCommand(const std::string& cmd, bool md) {
    int start = 0, end = 0, cluster = 0, skip = 0, count = 0;
    const std::size_t need = md ? 15 : 12;
    if (cmd.size() != need || !ParseDigits(std::string_view(cmd).substr(2, 4), &start) ||
        !ParseDigits(std::string_view(cmd).substr(6, 4), &end) ||
        !ParseDigits(std::string_view(cmd).substr(10, 2), &cluster) ||
        (md && (!ParseDigits(std::string_view(cmd).substr(12, 1), &skip) ||
                !ParseDigits(std::string_view(cmd).substr(13, 2), &count)))) {
      Reply(scip2::EncodeReply(cmd, "0C"));  // malformed parameters
      return;
    }
    if (cluster == 0) cluster = 1;
    if (start < params.amin || start > params.amax) return Reply(scip2::EncodeReply(cmd, "01"));
    if (end < start || end > params.amax) return Reply(scip2::EncodeReply(cmd, "02"));
    md_start = start;
    md_end = end;
    md_cluster = cluster;
    md_skip = skip;
    laser_on = true;  // MD/GD switch the laser on by themselves
    if (!md) {
      std::optional<Scan> scan = NextScan();
      if (!scan) return Reply(scip2::EncodeReply(cmd, "0E"));
      Reply(scip2::EncodeMeasurementReply(cmd, "00", static_cast<std::uint32_t>(SensorCounter()),
                                          ScipRanges(*scan)));
      return;
    }
    md_prefix = cmd.substr(0, 13);
    md_remaining = count;
    Reply(scip2::EncodeReply(cmd, "00"));
    streaming = true;
    next_scan_s = Now();
  }

  std::vector<std::uint32_t> ScipRanges(const Scan& scan) const {
    const auto dmin = static_cast<std::uint32_t>(params.dmin);
    std::vector<std::uint32_t> out_mm;
    for (int s = md_start; s <= md_end; s += md_cluster) {
      // A cluster reports its nearest distance (an error code if it has none), as the
      // sensors do.
      std::uint32_t best = 0;
      for (int k = s; k < s + md_cluster && k <= md_end; ++k) {
        const std::size_t i = static_cast<std::size_t>(k - params.amin);
        const std::uint32_t mm =
            ScipRangeMm(i < scan.ranges.size() ? scan.ranges[i] : std::nanf(""), params);
        const bool better = k == s || (mm >= dmin && (best < dmin || mm < best));
        if (better) best = mm;
      }
      out_mm.push_back(best);
    }
    return out_mm;
  }

  // ---- CoLa-A commands

  void HandleColaInput() {
    std::size_t stx;
    while ((stx = in.find(cola_a::kStx)) != std::string::npos) {
      const std::size_t etx = in.find(cola_a::kEtx, stx);
      if (etx == std::string::npos) {
        in.erase(0, stx);
        break;
      }
      const std::string body = in.substr(stx + 1, etx - stx - 1);
      in.erase(0, etx + 1);
      {
        std::lock_guard<std::mutex> lock(mu);
        ++stats.commands;
      }
      HandleColaCommand(body);
    }
    if (in.find(cola_a::kStx) == std::string::npos) in.clear();
    if (in.size() > kMaxCommandBytes) in.clear();
  }

  void HandleColaCommand(const std::string& body) {
    const auto t = cola_a::Tokenize(body);
    auto is = [&](std::initializer_list<std::string_view> words) {
      if (t.size() < words.size()) return false;
      std::size_t i = 0;
      for (const auto w : words) {
        if (t[i++] != w) return false;
      }
      return true;
    };
    if (is({"sEN", "LMDscandata"})) {
      const bool on = t.size() >= 3 && t[2] == "1";
      Reply(cola_a::Frame(std::string("sEA LMDscandata ") + (on ? "1" : "0")));
      if (on && !streaming) next_scan_s = Now();
      streaming = on;
    } else if (is({"sRN", "LMDscandata"})) {
      std::optional<Scan> scan = NextScan();
      if (!scan) return Reply(cola_a::Frame("sFA 1"));
      Reply(cola_a::Frame(ColaBody(*scan, "sRA")));
    } else if (is({"sMN", "SetAccessMode"})) {
      Reply(cola_a::Frame("sAN SetAccessMode 1"));
    } else if (is({"sMN", "LMCstartmeas"}) || is({"sMN", "LMCstopmeas"})) {
      Reply(cola_a::Frame("sAN " + std::string(t[1]) + " 0"));
    } else if (is({"sMN", "Run"})) {
      Reply(cola_a::Frame("sAN Run 1"));
    } else if (is({"sRN", "DeviceIdent"})) {
      Reply(cola_a::Frame("sRA DeviceIdent F rackdet-emulator 5 V1.00"));
    } else {
      Reply(cola_a::Frame("sFA 1"));
    }
  }

  std::string ColaBody(const Scan& scan, const char* type) {
    cola_a::ScanData d = cola_a::ScanDataFromScan(scan);
    d.type = type;
    d.serial_number = 0x107375C;
    d.telegram_counter = ++telegram_counter;
    d.scan_counter = ++scan_counter;
    d.time_since_startup_us = static_cast<std::uint32_t>(ScanCounter());
    d.time_of_transmission_us = d.time_since_startup_us;
    d.scan_frequency = static_cast<std::uint32_t>(std::lround(100.0 / Period()));
    d.measurement_frequency = static_cast<std::uint32_t>(
        std::lround(static_cast<double>(scan.ranges.size()) / Period() / 100.0));
    return cola_a::EncodeScanData(d);
  }

  // ---- Scans

  std::optional<Scan> NextScan() {
    if (!feed) return std::nullopt;
    std::optional<Scan> scan = feed();
    if (!scan) {
      std::lock_guard<std::mutex> lock(mu);
      stats.feed_ended = true;
      return std::nullopt;
    }
    // Serve the announced geometry whatever the feed holds.
    scan->ranges.resize(static_cast<std::size_t>(spec.beam_count), std::nanf(""));
    if (!scan->intensities.empty()) scan->intensities.resize(scan->ranges.size(), 0.0f);
    scan->angle_min = spec.angle_min;
    scan->angle_increment = spec.angle_increment;
    scan->range_min = spec.range_min;
    scan->range_max = spec.range_max;
    return scan;
  }

  void SendScan() {
    if (out.size() > options.max_pending_bytes) return;  // a client that does not read
    std::optional<Scan> scan = NextScan();
    if (!scan) return;
    std::string frame;
    if (options.protocol == SensorProtocol::kScip2) {
      if (md_remaining > 0 && --md_remaining == 0) streaming = false;
      frame = scip2::EncodeMeasurementReply(md_prefix + TwoDigits(md_remaining), "99",
                                            static_cast<std::uint32_t>(ScanCounter()),
                                            ScipRanges(*scan));
      if (bad_checksum) {
        // The last data line's checksum sits just before the final "\n\n".
        const std::size_t pos = frame.size() - 3;
        frame[pos] = frame[pos] == '0' ? '1' : '0';
      }
    } else {
      std::string body = ColaBody(*scan, "sSN");
      if (bad_checksum) {
        // CoLa-A has no checksum: corrupt a number of the DIST1 header instead.
        const std::size_t pos = body.find("DIST1");
        body[pos + 8] = 'Z';
      }
      frame = cola_a::Frame(body);
    }
    bad_checksum = false;
    stamp_back = false;
    if (garbage) {
      std::string junk(64, '\0');
      for (char& c : junk) c = static_cast<char>(rng() & 0xFFu);
      // Ends like a line / outside a telegram so that the frame after it is intact.
      if (options.protocol == SensorProtocol::kScip2) {
        junk += "\n\n";
      } else {
        for (char& c : junk) {
          if (c == cola_a::kStx) c = '?';
        }
      }
      out += junk;
      garbage = false;
    }
    if (drop_mid_frame) {
      out += frame.substr(0, frame.size() / 2);
      close_after_flush = true;
      drop_mid_frame = false;
      return;
    }
    out += frame;
    std::lock_guard<std::mutex> lock(mu);
    ++stats.scans_sent;
  }

  // ---- The thread

  void ReadClient() {
    char buf[4096];
    for (;;) {
      const ssize_t n = recv(client_fd, buf, sizeof buf, 0);
      if (n > 0) {
        in.append(buf, static_cast<std::size_t>(n));
        continue;
      }
      if (n == 0 || (errno != EAGAIN && errno != EWOULDBLOCK && errno != EINTR)) CloseClient();
      break;
    }
    if (client_fd < 0) return;
    if (options.protocol == SensorProtocol::kScip2) {
      HandleScipInput();
    } else {
      HandleColaInput();
    }
  }

  void FlushClient() {
    while (client_fd >= 0 && !out.empty()) {
      const ssize_t n = send(client_fd, out.data(), out.size(), MSG_NOSIGNAL);
      if (n > 0) {
        out.erase(0, static_cast<std::size_t>(n));
      } else if (n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK)) {
        return;
      } else if (!(n < 0 && errno == EINTR)) {
        CloseClient();
        return;
      }
    }
    if (client_fd >= 0 && out.empty() && close_after_flush) CloseClient();
  }

  void Run() {
    while (!stopping.load()) {
      const bool scans_due = client_fd >= 0 && streaming && !stalled && !close_after_flush;
      int timeout_ms = 50;
      if (scans_due) {
        timeout_ms = std::clamp(static_cast<int>(std::ceil((next_scan_s - Now()) * 1e3)), 0, 50);
      }
      pollfd fds[3] = {{wake_fd, POLLIN, 0}, {listen_fd, POLLIN, 0}, {client_fd, POLLIN, 0}};
      if (client_fd >= 0 && !out.empty()) fds[2].events |= POLLOUT;
      const nfds_t n = client_fd >= 0 ? 3 : 2;
      if (poll(fds, n, timeout_ms) < 0 && errno != EINTR) break;
      if (fds[0].revents & POLLIN) {
        std::uint64_t v;
        if (read(wake_fd, &v, sizeof v) < 0) { /* spurious */
        }
      }
      if (stopping.load()) break;
      if (fds[1].revents & POLLIN) Accept();
      if (client_fd >= 0 && n == 3 && fds[2].fd == client_fd &&
          (fds[2].revents & (POLLIN | POLLHUP | POLLERR))) {
        ReadClient();
      }
      TakeFaults();
      if (client_fd >= 0 && streaming && !stalled && !close_after_flush) {
        const double now = Now();
        if (now >= next_scan_s) {
          SendScan();
          next_scan_s += Period();
          if (now - next_scan_s > Period()) next_scan_s = now + Period();  // fell behind: no burst
        }
      }
      FlushClient();
    }
    CloseClient();
  }
};

SensorEmulator::SensorEmulator(const EmulatorOptions& options, const SensorSpec& spec,
                               ScanFeed feed)
    : impl_(std::make_unique<Impl>()) {
  if (spec.beam_count <= 0 || !(spec.angle_increment > 0.0)) {
    throw std::invalid_argument(
        "emulator: sensor spec needs beam_count > 0 and angle_increment > 0");
  }
  impl_->options = options;
  impl_->spec = spec;
  impl_->feed = std::move(feed);
  impl_->params = scip2::ParametersForSpec(spec);
  impl_->Listen(options.port);
  impl_->thread = std::thread([impl = impl_.get()] { impl->Run(); });
}

SensorEmulator::~SensorEmulator() { Stop(); }

void SensorEmulator::Stop() {
  if (!impl_ || !impl_->thread.joinable()) return;
  impl_->stopping.store(true);
  const std::uint64_t one = 1;
  if (write(impl_->wake_fd, &one, sizeof one) < 0) { /* the 50 ms poll timeout wakes it */
  }
  impl_->thread.join();
  close(impl_->listen_fd);
  close(impl_->wake_fd);
  impl_->listen_fd = impl_->wake_fd = -1;
}

int SensorEmulator::port() const { return impl_->port; }

void SensorEmulator::InjectFault(EmulatorFault fault) {
  {
    std::lock_guard<std::mutex> lock(impl_->mu);
    impl_->faults.push_back(fault);
  }
  const std::uint64_t one = 1;
  if (write(impl_->wake_fd, &one, sizeof one) < 0) { /* picked up at the next poll timeout */
  }
}

void SensorEmulator::ReplaceOnReconnect(const SensorSpec& spec, ScanFeed feed) {
  std::lock_guard<std::mutex> lock(impl_->mu);
  impl_->replacement.emplace(spec, std::move(feed));
}

EmulatorStats SensorEmulator::stats() const {
  std::lock_guard<std::mutex> lock(impl_->mu);
  return impl_->stats;
}

ScanFeed CyclingFeed(std::vector<Scan> scans) {
  if (scans.empty()) throw std::invalid_argument("CyclingFeed: no scans");
  return [scans = std::move(scans), i = std::size_t{0}]() mutable -> std::optional<Scan> {
    return scans[i++ % scans.size()];
  };
}

Scan SyntheticScan(const SensorSpec& spec, std::uint64_t index) {
  Scan scan;
  scan.angle_min = spec.angle_min;
  scan.angle_increment = spec.angle_increment;
  scan.range_min = spec.range_min;
  scan.range_max = spec.range_max;
  scan.ranges.resize(static_cast<std::size_t>(spec.beam_count));
  const double shift = 1e-3 * static_cast<double>(index % 1000);
  for (std::size_t i = 0; i < scan.ranges.size(); ++i) {
    const double a = scan.Angle(i);
    // A 6 m x 4 m room around the sensor, with a post every 30 degrees.
    const double c = std::abs(std::cos(a)), s = std::abs(std::sin(a));
    double r = std::min(c > 1e-9 ? 3.0 / c : 1e9, s > 1e-9 ? 2.0 / s : 1e9);
    if (std::fmod(std::abs(RadToDeg(a)) + 1.0, 30.0) < 2.0) r = 1.0;
    r = std::clamp(r + shift, spec.range_min + 0.01, spec.range_max - 0.01);
    scan.ranges[i] = i % 97 == 96 ? std::nanf("") : static_cast<float>(r);
  }
  return scan;
}

}  // namespace rackdet
