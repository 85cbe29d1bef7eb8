#include "daemon/daemon.h"

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <grp.h>
#include <map>
#include <stdexcept>
#include <string_view>
#include <sys/epoll.h>
#include <sys/resource.h>
#include <sys/signalfd.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/timerfd.h>
#include <sys/un.h>
#include <unistd.h>
#include <vector>

#include "daemon/client.h"
#include "daemon/notify.h"
#include "rackdet/protocol/protocol.h"

namespace rackdet::daemon {

void ApplyOverrides(const CommandLineOverrides& o, DaemonConfig* config) {
  if (o.input) config->input.uri = *o.input;
  if (o.socket) config->output.socket = *o.socket;
  if (o.log_level) config->log.level = *o.log_level;
}

namespace {

constexpr std::uint64_t kTagSignal = 1, kTagTimer = 2, kTagWorker = 3, kTagListen = 4, kTagSensor = 5;
constexpr std::uint64_t kTagClientBase = 16;
constexpr double kTickS = 0.025;        // the input contract asks for a tick at least every 50 ms
constexpr double kNotifyStatusS = 1.0;  // STATUS= refresh for `systemctl status`
constexpr double kShutdownFlushS = 2.0; // clients get this long to read the last messages
constexpr std::size_t kLatencyWindow = 1024;
// Requests taken from one client per turn of the loop: a client pipelining thousands of
// requests is served in slices, between the other clients and the sensor.
constexpr std::size_t kRequestsPerTurn = 32;
// Scans whose stamp goes back are not published, but a run this long is a new time base
// (the sensor's or the host's clock stepped back): then it is taken.
constexpr int kOutOfOrderRebase = 10;
constexpr double kAcceptPauseS = 0.2;  // accept() out of descriptors: retry after this

std::string Errno(const std::string& what) { return what + ": " + std::strerror(errno); }

std::string Fixed(double v, int digits = 1) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*f", digits, v);
  return buf;
}

double Percentile(std::vector<double> v, double q) {
  if (v.empty()) return 0.0;
  const std::size_t k = static_cast<std::size_t>(q * static_cast<double>(v.size() - 1) + 0.5);
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(k), v.end());
  return v[k];
}

/// Why a scan cannot be published at all (nothing in it can be trusted), or empty.
std::string MalformedScan(const Scan& s) {
  if (s.ranges.empty()) return "no beams";
  if (!std::isfinite(s.stamp)) return "a non-finite stamp";
  if (!std::isfinite(s.angle_min) || !std::isfinite(s.angle_increment) || s.angle_increment == 0.0) {
    return "a non-finite or zero angle";
  }
  if (!std::isfinite(s.range_min) || !std::isfinite(s.range_max) || !(s.range_max > s.range_min)) {
    return "impossible range limits";
  }
  if (!s.intensities.empty() && s.intensities.size() != s.ranges.size()) return "intensities not matching the beams";
  return "";
}

/// Well-formed UTF-8 (no overlong forms, surrogates or code points past U+10FFFF). The
/// protocol is UTF-8 both ways and a reply may quote its request, so a request that is not
/// is refused before it is parsed.
bool IsUtf8(std::string_view s) {
  for (std::size_t i = 0; i < s.size();) {
    const auto b0 = static_cast<unsigned char>(s[i]);
    if (b0 < 0x80) {
      ++i;
      continue;
    }
    // The lead byte: how many continuation bytes follow, its payload, the least code point
    // that needs this many bytes (anything smaller is an overlong form).
    std::size_t n = 0;
    std::uint32_t cp = 0, min = 0;
    if ((b0 & 0xE0) == 0xC0) {
      n = 1, cp = b0 & 0x1Fu, min = 0x80;
    } else if ((b0 & 0xF0) == 0xE0) {
      n = 2, cp = b0 & 0x0Fu, min = 0x800;
    } else if ((b0 & 0xF8) == 0xF0) {
      n = 3, cp = b0 & 0x07u, min = 0x10000;
    } else {
      return false;
    }
    if (i + n >= s.size()) return false;  // cut short
    for (std::size_t k = 1; k <= n; ++k) {
      const auto b = static_cast<unsigned char>(s[i + k]);
      if ((b & 0xC0) != 0x80) return false;
      cp = (cp << 6) | (b & 0x3Fu);
    }
    if (cp < min || cp > 0x10FFFF || (cp >= 0xD800 && cp <= 0xDFFF)) return false;
    i += n + 1;
  }
  return true;
}

bool AnyValidBeam(const Scan& s) {
  for (std::size_t i = 0; i < s.ranges.size(); ++i) {
    if (s.IsValid(i)) return true;
  }
  return false;
}

bool SameDetector(const DetectorSection& a, const DetectorSection& b) {
  return a.models_dir == b.models_dir && a.racks == b.racks && a.threads == b.threads &&
         a.stages.raster_resolution == b.stages.raster_resolution &&
         a.stages.heading_step_deg == b.stages.heading_step_deg;
}

bool SameInput(const InputConfig& a, const InputConfig& b) {
  return a.uri == b.uri && a.options.reconnect_min_s == b.options.reconnect_min_s &&
         a.options.reconnect_max_s == b.options.reconnect_max_s &&
         a.options.stale_timeout_s == b.options.stale_timeout_s &&
         a.options.connect_timeout_s == b.options.connect_timeout_s;
}

/// Binds the listening socket. A stale socket file (nobody accepts) is replaced; a live
/// daemon there, or a file that is not a socket, is an error.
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
    const std::string dir = slash == std::string::npos ? "." : slash == 0 ? "/" : path.substr(0, slash);
    *error = "cannot create the socket " + path + ": " + std::strerror(bind_errno) + " (the directory " + dir +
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

/// The socket's mode bits: never writable by others (writing is what connecting needs, so
/// o+w would let any local user command the detector).
mode_t SocketMode(const OutputConfig& out) { return static_cast<mode_t>(out.mode) & 0770; }

/// Applies mode and group to the socket file; returns an empty string or the problem.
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

class Daemon {
 public:
  Daemon(DaemonSetup setup, Logger& log) : setup_(std::move(setup)), config_(setup_.config), log_(log) {}

  ~Daemon() {
    clients_.clear();
    if (input_) input_->Stop();
    worker_.reset();
    for (int fd : {listen_fd_, timer_fd_, signal_fd_, epoll_fd_}) {
      if (fd >= 0) ::close(fd);
    }
    if (socket_created_) ::unlink(socket_path_.c_str());
  }

  int Run();

 private:
  // --- set-up
  int Start();
  /// The input for a configuration, not started (nothing happens until StartInput), or
  /// null with the reason.
  std::unique_ptr<SensorInput> MakeInput(const InputConfig& input, std::string* error);
  void StartInput(std::unique_ptr<SensorInput> input);
  void Watch(int fd, std::uint64_t tag, std::uint32_t events);
  void SyncSensorFd();

  // --- events
  void OnSignal();
  void OnTimer();
  void OnWorker();
  void OnAccept();
  void OnClient(std::uint64_t id, std::uint32_t events);
  void ServeRequests(ClientConnection& client);
  void ServeBufferedRequests();
  void PauseAccepting(double now);
  void OnSensor(std::uint32_t events);
  void AfterEvents();

  // --- input callbacks
  void HandleScan(Scan&& scan);
  void HandleConnection(bool connected, const std::string& detail);
  void HandleInputError(const std::string& error);
  void RestartStampOrder();

  // --- clients
  void HandleRequest(ClientConnection& client, const ClientConnection::Line& line);
  /// `droppable`: a broadcast, which a full queue may drop; replies and the hello are not.
  void Send(ClientConnection& client, SharedMessage message, bool droppable = false);
  void Broadcast(const std::string& message, unsigned type);
  void UpdateInterest(ClientConnection& client);
  void RemoveClient(std::uint64_t id, const std::string& why);
  void RemoveFailedClients();
  std::string Hello(std::uint64_t client_id) const;

  // --- state changes
  void SetDetection(bool enabled);
  void BeginShutdown(const std::string& reason);
  void Reload();
  void WriteCounters(JsonWriter& w) const;
  void WriteTarget(JsonWriter& w) const;
  std::string StatusLine() const;

  DaemonSetup setup_;
  DaemonConfig config_;
  Logger& log_;
  SystemdNotifier notifier_;
  RepeatedLog input_error_log_;
  RepeatedLog scan_reject_log_;
  RepeatedLog accept_error_log_;

  int epoll_fd_ = -1, signal_fd_ = -1, timer_fd_ = -1, listen_fd_ = -1;
  std::string socket_path_;
  bool socket_created_ = false;

  std::unique_ptr<SensorInput> input_;
  int sensor_fd_ = -1;
  std::string input_description_;
  std::shared_ptr<ScanProcessor> processor_;
  std::unique_ptr<DetectionWorker> worker_;
  std::vector<std::string> racks_;

  std::map<std::uint64_t, std::unique_ptr<ClientConnection>> clients_;
  std::vector<std::uint64_t> failed_clients_;
  std::vector<std::uint64_t> buffered_clients_;  ///< requests read but not served yet
  bool accept_paused_ = false;
  double accept_resume_at_ = 0.0;
  std::uint64_t next_client_id_ = 1;

  bool detection_enabled_ = true;
  bool sensor_connected_ = false;
  SearchHint target_;
  bool target_set_ = false;
  bool input_ended_ = false;
  bool input_end_reported_ = false;
  bool input_restart_ = false;
  std::unique_ptr<SensorInput> next_input_;  ///< made by Reload, started after the event
  bool have_last_stamp_ = false;
  double last_stamp_ = 0.0;  ///< [s] of the last scan taken
  int out_of_order_run_ = 0;

  enum class Phase { kRunning, kFinishing, kFlushing, kDone };
  Phase phase_ = Phase::kRunning;
  std::string shutdown_reason_;
  double flush_deadline_ = 0.0;

  double started_ = 0.0, last_notify_ = 0.0, last_counters_ = 0.0;
  std::uint64_t scans_received_ = 0, scans_processed_ = 0, scans_dropped_ = 0, scans_skipped_ = 0;
  std::uint64_t detections_sent_ = 0, input_errors_ = 0, processor_errors_ = 0;
  std::uint64_t connections_ = 0, clients_refused_ = 0, departed_client_drops_ = 0, reloads_ = 0;
  std::uint64_t scans_malformed_ = 0, scans_out_of_order_ = 0, scans_no_valid_beam_ = 0;
  std::uint64_t sensor_connects_ = 0, sensor_losses_ = 0, sensor_stale_ = 0;
  std::uint64_t reloads_failed_ = 0, requests_ = 0, request_errors_ = 0;
  std::vector<double> latencies_ms_;  ///< ring of the last kLatencyWindow
  std::size_t latency_next_ = 0;
  double latency_last_ = 0.0, latency_max_ = 0.0, latency_sum_ = 0.0;
  double processing_sum_ = 0.0, processing_max_ = 0.0;
};

void Daemon::Watch(int fd, std::uint64_t tag, std::uint32_t events) {
  epoll_event ev{};
  ev.events = events;
  ev.data.u64 = tag;
  if (::epoll_ctl(epoll_fd_, EPOLL_CTL_ADD, fd, &ev) != 0) throw std::runtime_error(Errno("epoll_ctl add"));
}

void Daemon::SyncSensorFd() {
  // The input may have closed and reopened its descriptor (possibly under the same number)
  // in any call, so the registration is refreshed after each one.
  const int fd = input_ && phase_ == Phase::kRunning ? input_->fd() : -1;
  if (sensor_fd_ >= 0 && sensor_fd_ != fd) {
    ::epoll_ctl(epoll_fd_, EPOLL_CTL_DEL, sensor_fd_, nullptr);  // fails harmlessly if closed
    sensor_fd_ = -1;
  }
  if (fd < 0) return;
  epoll_event ev{};
  ev.events = EPOLLIN | (input_->want_write() ? static_cast<std::uint32_t>(EPOLLOUT) : 0u);
  ev.data.u64 = kTagSensor;
  if (::epoll_ctl(epoll_fd_, EPOLL_CTL_MOD, fd, &ev) != 0) {
    if (errno != ENOENT || ::epoll_ctl(epoll_fd_, EPOLL_CTL_ADD, fd, &ev) != 0) {
      log_.Error(Errno("cannot watch the sensor descriptor"));
      return;
    }
  }
  sensor_fd_ = fd;
}

std::unique_ptr<SensorInput> Daemon::MakeInput(const InputConfig& input, std::string* error) {
  if (input.uri.empty()) {
    *error = "no input: set [input] uri in the configuration or pass --input URI";
    return nullptr;
  }
  SensorEvents events;
  events.on_scan = [this](Scan&& scan) { HandleScan(std::move(scan)); };
  events.on_connection = [this](bool connected, const std::string& detail) { HandleConnection(connected, detail); };
  events.on_input_error = [this](const std::string& e) { HandleInputError(e); };
  events.on_end = [this] { input_ended_ = true; };
  events.on_restart = [this] { RestartStampOrder(); };
  events.on_stale = [this](double) { ++sensor_stale_; };
  try {
    return setup_.make_input(input.uri, input.options, std::move(events));
  } catch (const std::exception& e) {
    *error = "input '" + input.uri + "': " + e.what();
    return nullptr;
  }
}

void Daemon::StartInput(std::unique_ptr<SensorInput> input) {
  input_ = std::move(input);
  input_ended_ = false;
  input_end_reported_ = false;
  RestartStampOrder();
  input_->Start(MonotonicNow());
  input_description_ = input_->Describe();
  SyncSensorFd();
  log_.Info("input: " + input_description_);
}

int Daemon::Start() {
  started_ = MonotonicNow();
  last_notify_ = last_counters_ = started_;
  latencies_ms_.reserve(kLatencyWindow);
  // Signals become events on the loop; SIGPIPE is ignored (sends use MSG_NOSIGNAL too).
  sigset_t mask;
  sigemptyset(&mask);
  sigaddset(&mask, SIGTERM);
  sigaddset(&mask, SIGINT);
  sigaddset(&mask, SIGHUP);
  ::pthread_sigmask(SIG_BLOCK, &mask, nullptr);
  std::signal(SIGPIPE, SIG_IGN);
  // Every client is a descriptor: make room for max_clients if the hard limit allows it.
  rlimit files{};
  const rlim_t want_files = static_cast<rlim_t>(config_.output.max_clients) + 64;
  if (::getrlimit(RLIMIT_NOFILE, &files) == 0 && files.rlim_cur != RLIM_INFINITY && files.rlim_cur < want_files) {
    files.rlim_cur = files.rlim_max == RLIM_INFINITY ? want_files : std::min(want_files, files.rlim_max);
    if (::setrlimit(RLIMIT_NOFILE, &files) != 0 || files.rlim_cur < want_files) {
      log_.Warning("the descriptor limit (" + std::to_string(files.rlim_cur) + ") is below max_clients + 64 (" +
                   std::to_string(want_files) + "): raise LimitNOFILE=; connections beyond it wait");
    }
  }

  try {
    processor_ = setup_.make_processor(config_);
  } catch (const std::exception& e) {
    log_.Error(std::string("cannot load the detector: ") + e.what());
    return 1;
  }
  racks_ = processor_->rack_names();
  worker_ = std::make_unique<DetectionWorker>(processor_);

  epoll_fd_ = ::epoll_create1(EPOLL_CLOEXEC);
  signal_fd_ = ::signalfd(-1, &mask, SFD_NONBLOCK | SFD_CLOEXEC);
  timer_fd_ = ::timerfd_create(CLOCK_MONOTONIC, TFD_NONBLOCK | TFD_CLOEXEC);
  if (epoll_fd_ < 0 || signal_fd_ < 0 || timer_fd_ < 0) {
    log_.Error(Errno("epoll/signalfd/timerfd"));
    return 1;
  }
  itimerspec its{};
  its.it_interval.tv_nsec = static_cast<long>(kTickS * 1e9);
  its.it_value = its.it_interval;
  ::timerfd_settime(timer_fd_, 0, &its, nullptr);
  Watch(signal_fd_, kTagSignal, EPOLLIN);
  Watch(timer_fd_, kTagTimer, EPOLLIN);
  Watch(worker_->event_fd(), kTagWorker, EPOLLIN);

  std::string error;
  socket_path_ = config_.output.socket;
  listen_fd_ = OpenListenSocket(config_.output, log_, &error);
  if (listen_fd_ < 0) {
    log_.Error(error);
    return 1;
  }
  socket_created_ = true;
  if (const std::string why = ApplySocketPermissions(config_.output, log_); !why.empty()) {
    log_.Error(why);
    return 1;
  }
  Watch(listen_fd_, kTagListen, EPOLLIN);

  std::unique_ptr<SensorInput> input = MakeInput(config_.input, &error);
  if (!input) {
    log_.Error(error);
    return kExitConfig;
  }
  StartInput(std::move(input));
  std::string racks;
  for (const auto& r : racks_) racks += (racks.empty() ? "" : ", ") + r;
  log_.Info("rackdetd " + setup_.version + " listening on " + socket_path_ + " (racks: " + racks + ", " +
            std::to_string(config_.detector.threads) + " detector threads)");
  notifier_.Ready(StatusLine());
  return 0;
}

int Daemon::Run() {
  if (const int rc = Start(); rc != 0) return rc;
  epoll_event events[64];
  while (phase_ != Phase::kDone) {
    // Requests already read and not yet served: look at the descriptors without waiting.
    const int n = ::epoll_wait(epoll_fd_, events, 64, buffered_clients_.empty() ? -1 : 0);
    if (n < 0) {
      if (errno == EINTR) continue;
      log_.Error(Errno("epoll_wait"));
      return 1;
    }
    for (int i = 0; i < n; ++i) {
      const std::uint64_t tag = events[i].data.u64;
      const std::uint32_t ev = events[i].events;
      if (tag == kTagSignal) OnSignal();
      else if (tag == kTagTimer) OnTimer();
      else if (tag == kTagWorker) OnWorker();
      else if (tag == kTagListen) OnAccept();
      else if (tag == kTagSensor) OnSensor(ev);
      else if (tag >= kTagClientBase) OnClient(tag - kTagClientBase, ev);
    }
    AfterEvents();
  }
  log_.Info("stopped (" + shutdown_reason_ + "): " + StatusLine());
  return 0;
}

void Daemon::AfterEvents() {
  ServeBufferedRequests();
  RemoveFailedClients();
  if (input_restart_ && phase_ == Phase::kRunning) {
    input_restart_ = false;
    if (input_) input_->Stop();
    input_.reset();
    SyncSensorFd();
    sensor_connected_ = false;
    StartInput(std::move(next_input_));  // made and checked by Reload()
  }
  if (input_ended_ && !input_end_reported_) {
    input_end_reported_ = true;
    log_.Info("input ended: " + input_description_ +
              (config_.input.exit_on_end ? "; stopping" : "; serving clients without scans"));
    Broadcast(EncodeStatus("input_end", [this](JsonWriter& w) { w.Key("input").String(input_description_); }),
              kMessageStatus);
  }
  if (input_ended_ && phase_ == Phase::kRunning && config_.input.exit_on_end && worker_->idle()) {
    BeginShutdown("input ended");
  }
  if (phase_ == Phase::kFinishing && worker_->idle()) {
    // The scan in hand has been published; tell the clients and give them a moment.
    Broadcast(EncodeStatus("shutdown", [this](JsonWriter& w) { w.Key("reason").String(shutdown_reason_); }),
              kMessageAll);
    phase_ = Phase::kFlushing;
    flush_deadline_ = MonotonicNow() + kShutdownFlushS;
  }
  if (phase_ == Phase::kFlushing) {
    const bool all_sent = std::all_of(clients_.begin(), clients_.end(),
                                      [](const auto& c) { return !c.second->want_write(); });
    if (all_sent || MonotonicNow() >= flush_deadline_) phase_ = Phase::kDone;
  }
}

void Daemon::OnSignal() {
  signalfd_siginfo si{};
  while (::read(signal_fd_, &si, sizeof si) == static_cast<ssize_t>(sizeof si)) {
    if (si.ssi_signo == SIGHUP) {
      Reload();
    } else {
      BeginShutdown(si.ssi_signo == SIGTERM ? "SIGTERM" : "SIGINT");
    }
  }
}

void Daemon::OnTimer() {
  std::uint64_t expirations = 0;
  if (::read(timer_fd_, &expirations, sizeof expirations) < 0) return;
  const double now = MonotonicNow();
  if (input_ && phase_ == Phase::kRunning) {
    input_->OnTick(now);
    SyncSensorFd();
  }
  notifier_.MaybeWatchdog(now);
  input_error_log_.Flush(log_, now);
  scan_reject_log_.Flush(log_, now);
  accept_error_log_.Flush(log_, now);
  if (accept_paused_ && now >= accept_resume_at_ && listen_fd_ >= 0) {
    accept_paused_ = false;
    Watch(listen_fd_, kTagListen, EPOLLIN);
  }
  if (now - last_notify_ >= kNotifyStatusS) {
    last_notify_ = now;
    notifier_.Status(StatusLine());
  }
  if (config_.output.status_interval_s > 0.0 && now - last_counters_ >= config_.output.status_interval_s &&
      phase_ == Phase::kRunning) {
    last_counters_ = now;
    Broadcast(EncodeStatus("counters", [this](JsonWriter& w) { WriteCounters(w); }), kMessageStatus);
  }
}

void Daemon::OnWorker() {
  for (ScanDone& done : worker_->TakeResults()) {
    ++scans_processed_;
    if (!done.error.empty()) {
      ++processor_errors_;
      log_.Error("detection failed on scan " + std::to_string(done.seq) + ": " + done.error);
    }
    DetectionMessage m;
    m.seq = done.seq;
    m.stamp = done.stamp;
    m.processing_ms = done.processing_ms;
    m.T_base_sensor = config_.mounting.T_base_sensor;
    m.result = &done.result;
    // Latency: scan received -> message handed to the sockets (sent right below).
    m.latency_ms = (MonotonicNow() - done.received) * 1e3;
    latency_last_ = m.latency_ms;
    latency_max_ = std::max(latency_max_, m.latency_ms);
    latency_sum_ += m.latency_ms;
    processing_sum_ += m.processing_ms;
    processing_max_ = std::max(processing_max_, m.processing_ms);
    if (latencies_ms_.size() < kLatencyWindow) latencies_ms_.push_back(m.latency_ms);
    else latencies_ms_[latency_next_] = m.latency_ms;
    latency_next_ = (latency_next_ + 1) % kLatencyWindow;
    ++detections_sent_;
    Broadcast(EncodeDetection(m), kMessageDetection);
  }
}

void Daemon::OnSensor(std::uint32_t events) {
  if (!input_ || phase_ != Phase::kRunning) return;
  const double now = MonotonicNow();
  if ((events & EPOLLOUT) || ((events & (EPOLLERR | EPOLLHUP)) && input_->want_write())) {
    input_->OnWritable(now);
  } else {
    input_->OnReadable(now);
  }
  SyncSensorFd();
}

void Daemon::HandleScan(Scan&& scan) {
  ++scans_received_;
  if (phase_ != Phase::kRunning) return;
  const double now = MonotonicNow();
  if (const std::string why = MalformedScan(scan); !why.empty()) {
    ++scans_malformed_;
    scan_reject_log_.Report(log_, LogLevel::kWarning, "scan not published: " + why, now);
    return;
  }
  if (have_last_stamp_ && scan.stamp < last_stamp_) {
    if (++out_of_order_run_ < kOutOfOrderRebase) {
      ++scans_out_of_order_;
      scan_reject_log_.Report(log_, LogLevel::kWarning, "scan not published: its stamp is before the previous scan's",
                              now);
      return;
    }
    log_.Warning("the input's stamps went back by " + Fixed(last_stamp_ - scan.stamp, 3) + " s for " +
                 std::to_string(kOutOfOrderRebase) + " scans in a row: taking them as the new time base");
  }
  out_of_order_run_ = 0;
  have_last_stamp_ = true;
  last_stamp_ = scan.stamp;
  if (!detection_enabled_) {
    ++scans_skipped_;  // disabled: no detection work at all
    return;
  }
  ScanJob job;
  job.seq = scans_received_;
  job.scan = std::move(scan);
  job.hint = target_;
  job.received = now;
  job.no_valid_beam = !AnyValidBeam(job.scan);
  if (job.no_valid_beam) ++scans_no_valid_beam_;
  if (worker_->Submit(std::move(job))) ++scans_dropped_;  // the newest scan wins
}

void Daemon::RestartStampOrder() {
  have_last_stamp_ = false;
  out_of_order_run_ = 0;
}

void Daemon::HandleConnection(bool connected, const std::string& detail) {
  sensor_connected_ = connected;
  if (connected) {
    ++sensor_connects_;
    RestartStampOrder();  // a new session: the sensor's clock is mapped afresh
  } else {
    ++sensor_losses_;
  }
  if (connected) log_.Info("sensor connected: " + detail);
  else log_.Warning("sensor lost: " + detail);
  if (input_) input_description_ = input_->Describe();
  Broadcast(EncodeStatus("sensor",
                         [&](JsonWriter& w) {
                           w.Key("connected").Bool(connected);
                           w.Key("detail").String(detail);
                           w.Key("input").String(input_description_);
                         }),
            kMessageStatus);
}

void Daemon::HandleInputError(const std::string& error) {
  ++input_errors_;
  input_error_log_.Report(log_, LogLevel::kWarning, "input error: " + error, MonotonicNow());
}

std::string Daemon::Hello(std::uint64_t client_id) const {
  HelloInfo h;
  h.version = setup_.version;
  h.racks = racks_;
  h.detection_enabled = detection_enabled_;
  h.sensor_connected = sensor_connected_;
  h.input = input_description_;
  h.T_base_sensor = config_.mounting.T_base_sensor;
  h.client_id = client_id;
  return EncodeHello(h);
}

void Daemon::OnAccept() {
  for (;;) {
    const int fd = ::accept4(listen_fd_, nullptr, nullptr, SOCK_NONBLOCK | SOCK_CLOEXEC);
    if (fd < 0) {
      if (errno == EINTR) continue;
      if (errno == EMFILE || errno == ENFILE || errno == ENOBUFS || errno == ENOMEM) {
        // The connection waits in the backlog; the listening socket stays readable, so it is
        // left alone for a moment instead of spinning on it.
        accept_error_log_.Report(log_, LogLevel::kWarning, Errno("accept") + "; pausing new connections",
                                 MonotonicNow());
        PauseAccepting(MonotonicNow());
      } else if (errno != EAGAIN && errno != EWOULDBLOCK) {
        log_.Warning(Errno("accept"));
      }
      return;
    }
    if (phase_ != Phase::kRunning ||
        clients_.size() >= static_cast<std::size_t>(config_.output.max_clients)) {
      ++clients_refused_;
      const std::string why = phase_ != Phase::kRunning ? "shutting down" : "too many clients";
      const std::string m = EncodeStatus("refused", [&](JsonWriter& w) { w.Key("reason").String(why); });
      (void)::send(fd, m.data(), m.size(), MSG_NOSIGNAL | MSG_DONTWAIT);
      ::close(fd);
      log_.Warning("refused a client: " + why);
      continue;
    }
    const std::uint64_t id = next_client_id_++;
    ++connections_;
    auto client = std::make_unique<ClientConnection>(fd, id, static_cast<std::size_t>(config_.output.client_queue),
                                                     static_cast<std::size_t>(config_.output.max_request_bytes));
    epoll_event ev{};
    ev.events = EPOLLIN | EPOLLRDHUP;
    ev.data.u64 = kTagClientBase + id;
    if (::epoll_ctl(epoll_fd_, EPOLL_CTL_ADD, fd, &ev) != 0) {
      log_.Warning(Errno("cannot watch a new client"));
      continue;  // the client's destructor closes it
    }
    client->epoll_events = ev.events;
    ClientConnection& c = *client;
    clients_.emplace(id, std::move(client));
    log_.Debug("client " + std::to_string(id) + " connected (" + std::to_string(clients_.size()) + " now)");
    Send(c, std::make_shared<const std::string>(Hello(id)));
  }
}

void Daemon::OnClient(std::uint64_t id, std::uint32_t events) {
  const auto it = clients_.find(id);
  if (it == clients_.end()) return;
  ClientConnection& c = *it->second;
  if (events & EPOLLOUT) {
    if (!c.Flush()) {
      failed_clients_.push_back(id);
      return;
    }
  }
  if ((events & (EPOLLHUP | EPOLLERR)) && c.queue_room() == 0) {
    // Gone (or broken) while its reading was paused: nobody is left to read the replies.
    failed_clients_.push_back(id);
    return;
  }
  if (events & (EPOLLIN | EPOLLRDHUP | EPOLLHUP | EPOLLERR)) ServeRequests(c);
  UpdateInterest(c);
}

void Daemon::ServeRequests(ClientConnection& c) {
  // Never more requests than the queue has room for replies: a client that does not read
  // its replies is not read either (its own sends block), and loses none of them.
  const std::size_t budget = std::min(kRequestsPerTurn, c.queue_room());
  if (budget == 0) return;
  std::vector<ClientConnection::Line> lines;
  const bool open = c.ReadLines(&lines, budget);
  for (const auto& line : lines) HandleRequest(c, line);
  if (!open) {
    (void)c.Flush();  // what it can still take, e.g. after shutdown(SHUT_WR)
    failed_clients_.push_back(c.id());
  } else if (c.has_buffered_input()) {
    buffered_clients_.push_back(c.id());
  }
}

void Daemon::ServeBufferedRequests() {
  std::vector<std::uint64_t> ids;
  ids.swap(buffered_clients_);
  std::sort(ids.begin(), ids.end());
  ids.erase(std::unique(ids.begin(), ids.end()), ids.end());
  for (const std::uint64_t id : ids) {
    const auto it = clients_.find(id);
    if (it == clients_.end()) continue;
    ClientConnection& c = *it->second;
    if (c.queue_room() == 0) continue;  // resumed from OnClient once its queue drains
    ServeRequests(c);
    UpdateInterest(c);
  }
}

void Daemon::PauseAccepting(double now) {
  if (accept_paused_ || listen_fd_ < 0) return;
  ::epoll_ctl(epoll_fd_, EPOLL_CTL_DEL, listen_fd_, nullptr);
  accept_paused_ = true;
  accept_resume_at_ = now + kAcceptPauseS;
}

void Daemon::Send(ClientConnection& client, SharedMessage message, bool droppable) {
  client.Enqueue(std::move(message), droppable);
  if (!client.Flush()) {
    failed_clients_.push_back(client.id());
    return;
  }
  UpdateInterest(client);
}

void Daemon::UpdateInterest(ClientConnection& c) {
  // Reading pauses while the queue is full (see ServeRequests); requests already buffered
  // are served from buffered_clients_ once it drains.
  const bool reading = c.queue_room() > 0;
  const std::uint32_t events = (reading ? static_cast<std::uint32_t>(EPOLLIN | EPOLLRDHUP) : 0u) |
                               (c.want_write() ? static_cast<std::uint32_t>(EPOLLOUT) : 0u);
  if (reading && c.has_buffered_input() && !(c.epoll_events & EPOLLIN)) buffered_clients_.push_back(c.id());
  if (events == c.epoll_events) return;
  epoll_event ev{};
  ev.events = events;
  ev.data.u64 = kTagClientBase + c.id();
  if (::epoll_ctl(epoll_fd_, EPOLL_CTL_MOD, c.fd(), &ev) == 0) c.epoll_events = events;
}

void Daemon::Broadcast(const std::string& message, unsigned type) {
  const auto shared = std::make_shared<const std::string>(message);
  for (auto& [id, c] : clients_) {
    if (c->subscription & type) Send(*c, shared, /*droppable=*/true);
  }
}

void Daemon::RemoveClient(std::uint64_t id, const std::string& why) {
  const auto it = clients_.find(id);
  if (it == clients_.end()) return;
  departed_client_drops_ += it->second->dropped();
  ::epoll_ctl(epoll_fd_, EPOLL_CTL_DEL, it->second->fd(), nullptr);
  clients_.erase(it);
  log_.Debug("client " + std::to_string(id) + " " + why + " (" + std::to_string(clients_.size()) + " left)");
}

void Daemon::RemoveFailedClients() {
  for (const std::uint64_t id : failed_clients_) RemoveClient(id, "disconnected");
  failed_clients_.clear();
}

void Daemon::WriteTarget(JsonWriter& w) const {
  if (!target_set_) {
    w.Null();
    return;
  }
  w.BeginObject();
  w.Key("rack");
  if (target_.rack.empty()) w.Null();
  else w.String(target_.rack);
  w.Key("prior");
  if (target_.T_sensor_rack) {
    w.BeginObject()
        .Key("x").Number(target_.T_sensor_rack->x)
        .Key("y").Number(target_.T_sensor_rack->y)
        .Key("yaw").Number(target_.T_sensor_rack->yaw)
        .EndObject();
  } else {
    w.Null();
  }
  w.Key("radius").Number(target_.radius);
  w.Key("yaw_window").Number(target_.yaw_window);
  w.EndObject();
}

void Daemon::WriteCounters(JsonWriter& w) const {
  std::uint64_t client_drops = departed_client_drops_;
  for (const auto& [id, c] : clients_) client_drops += c->dropped();
  const double processed = static_cast<double>(std::max<std::uint64_t>(scans_processed_, 1));
  w.Key("uptime_s").Number(MonotonicNow() - started_);
  w.Key("detection").Bool(detection_enabled_);
  w.Key("sensor_connected").Bool(sensor_connected_);
  w.Key("input").String(input_description_);
  w.Key("scans_received").Uint(scans_received_);
  w.Key("scans_processed").Uint(scans_processed_);
  w.Key("scans_dropped").Uint(scans_dropped_);
  w.Key("scans_skipped").Uint(scans_skipped_);
  w.Key("scans_malformed").Uint(scans_malformed_);
  w.Key("scans_out_of_order").Uint(scans_out_of_order_);
  w.Key("scans_no_valid_beam").Uint(scans_no_valid_beam_);
  w.Key("input_errors").Uint(input_errors_);
  w.Key("sensor_connects").Uint(sensor_connects_);
  w.Key("sensor_losses").Uint(sensor_losses_);
  w.Key("sensor_stale").Uint(sensor_stale_);
  w.Key("detection_errors").Uint(processor_errors_);
  w.Key("clients").Uint(clients_.size());
  w.Key("connections").Uint(connections_);
  w.Key("clients_refused").Uint(clients_refused_);
  w.Key("client_messages_dropped").Uint(client_drops);
  w.Key("requests").Uint(requests_);
  w.Key("request_errors").Uint(request_errors_);
  w.Key("reloads").Uint(reloads_);
  w.Key("reloads_failed").Uint(reloads_failed_);
  w.Key("latency_ms").BeginObject();
  w.Key("last").Number(latency_last_);
  w.Key("mean").Number(latency_sum_ / processed);
  w.Key("p50").Number(Percentile(latencies_ms_, 0.50));
  w.Key("p99").Number(Percentile(latencies_ms_, 0.99));
  w.Key("max").Number(latency_max_);
  w.EndObject();
  w.Key("processing_ms").BeginObject();
  w.Key("mean").Number(processing_sum_ / processed);
  w.Key("max").Number(processing_max_);
  w.EndObject();
}

std::string Daemon::StatusLine() const {
  std::string s = "scans " + std::to_string(scans_received_) + ", processed " + std::to_string(scans_processed_) +
                  ", dropped " + std::to_string(scans_dropped_) + "; " + std::to_string(clients_.size()) +
                  " clients; sensor " + (sensor_connected_ ? "connected" : "not connected") + "; detection " +
                  (detection_enabled_ ? "on" : "off");
  if (!latencies_ms_.empty()) {
    s += "; latency p50 " + Fixed(Percentile(latencies_ms_, 0.5)) + " ms, p99 " +
         Fixed(Percentile(latencies_ms_, 0.99)) + " ms";
  }
  return s;
}

void Daemon::SetDetection(bool enabled) {
  if (enabled == detection_enabled_) return;
  detection_enabled_ = enabled;
  if (!enabled && worker_->CancelPending()) ++scans_skipped_;
  log_.Info(std::string("detection ") + (enabled ? "enabled" : "disabled") + " by a client");
  Broadcast(EncodeStatus("detection", [&](JsonWriter& w) { w.Key("enabled").Bool(enabled); }), kMessageStatus);
}

void Daemon::HandleRequest(ClientConnection& client, const ClientConnection::Line& line) {
  if (!line.too_long && line.text.find_first_not_of(" \t\r") == std::string::npos) return;  // blank: ignored
  ++requests_;
  if (line.too_long) {
    ++request_errors_;
    Send(client, std::make_shared<const std::string>(EncodeErrorReply(
                     "", std::nullopt,
                     "request line longer than " + std::to_string(config_.output.max_request_bytes) +
                         " bytes; discarded")));
    return;
  }
  if (!IsUtf8(line.text)) {
    ++request_errors_;
    Send(client, std::make_shared<const std::string>(
                     EncodeErrorReply("", std::nullopt, "request is not valid UTF-8; discarded")));
    return;
  }
  const RequestParse parsed = ParseRequest(line.text);
  if (!parsed.request) {
    ++request_errors_;
    Send(client, std::make_shared<const std::string>(EncodeErrorReply(parsed.name, parsed.id, parsed.error)));
    return;
  }
  const Request& r = *parsed.request;
  std::string reply;
  switch (r.type) {
    case RequestType::kSubscribe:
      client.subscription = r.subscribe;
      reply = EncodeReply(r.name, r.id, [&](JsonWriter& w) {
        w.Key("types").BeginArray();
        if (r.subscribe & kMessageDetection) w.String("detection");
        if (r.subscribe & kMessageStatus) w.String("status");
        w.EndArray();
      });
      break;
    case RequestType::kSetTarget: {
      if (!r.target.rack.empty() && std::find(racks_.begin(), racks_.end(), r.target.rack) == racks_.end()) {
        std::string known;
        for (const auto& k : racks_) known += (known.empty() ? "" : ", ") + k;
        ++request_errors_;
        reply = EncodeErrorReply(r.name, r.id, "unknown rack type '" + r.target.rack + "' (known: " + known + ")");
        break;
      }
      SearchHint hint;
      hint.rack = r.target.rack;
      if (r.target.prior) {
        // A prior in the base frame: T_sensor_rack = T_sensor_base * T_base_rack.
        hint.T_sensor_rack = r.target.prior_in_base
                                 ? config_.mounting.T_base_sensor.Inverse() * *r.target.prior
                                 : *r.target.prior;
      }
      hint.radius = r.target.radius;
      hint.yaw_window = r.target.yaw_window;
      target_ = hint;
      target_set_ = !hint.rack.empty() || hint.T_sensor_rack.has_value();
      if (!target_set_) target_ = SearchHint{};
      if (worker_->CancelPending()) ++scans_dropped_;  // the waiting scan had the old hint
      // Results already finished with the old hint go out before the reply, so that after it
      // at most one detection (the scan in hand) still has the old hint.
      OnWorker();
      reply = EncodeReply(r.name, r.id, [&](JsonWriter& w) {
        w.Key("target");
        WriteTarget(w);
      });
      Broadcast(EncodeStatus("target", [&](JsonWriter& w) {
                  w.Key("target");
                  WriteTarget(w);
                }),
                kMessageStatus);
      break;
    }
    case RequestType::kEnable:
    case RequestType::kDisable:
      SetDetection(r.type == RequestType::kEnable);
      reply = EncodeReply(r.name, r.id, [&](JsonWriter& w) { w.Key("detection").Bool(detection_enabled_); });
      break;
    case RequestType::kStats:
      reply = EncodeReply(r.name, r.id, [&](JsonWriter& w) {
        WriteCounters(w);
        w.Key("target");
        WriteTarget(w);
        w.Key("T_base_sensor")
            .BeginObject()
            .Key("x").Number(config_.mounting.T_base_sensor.x)
            .Key("y").Number(config_.mounting.T_base_sensor.y)
            .Key("yaw").Number(config_.mounting.T_base_sensor.yaw)
            .EndObject();
        w.Key("you").BeginObject();
        w.Key("client").Uint(client.id());
        w.Key("queued").Uint(client.queued());
        w.Key("sent").Uint(client.sent());
        w.Key("dropped").Uint(client.dropped());
        w.EndObject();
        w.Key("per_client").BeginArray();
        for (const auto& [id, c] : clients_) {
          w.BeginObject().Key("client").Uint(id).Key("queued").Uint(c->queued()).Key("sent").Uint(c->sent())
              .Key("dropped").Uint(c->dropped()).EndObject();
        }
        w.EndArray();
      });
      break;
  }
  Send(client, std::make_shared<const std::string>(std::move(reply)));
}

void Daemon::BeginShutdown(const std::string& reason) {
  if (phase_ != Phase::kRunning) return;
  log_.Info("shutting down (" + reason + "): finishing the scan in hand");
  notifier_.Stopping();
  shutdown_reason_ = reason;
  phase_ = Phase::kFinishing;
  if (input_) input_->Stop();
  SyncSensorFd();
  if (worker_->CancelPending()) ++scans_dropped_;
  ::epoll_ctl(epoll_fd_, EPOLL_CTL_DEL, listen_fd_, nullptr);
  ::close(listen_fd_);
  listen_fd_ = -1;
  ::unlink(socket_path_.c_str());  // no new clients from here on
  socket_created_ = false;
}

void Daemon::Reload() {
  if (setup_.config_path.empty()) {
    log_.Warning("SIGHUP: started without --config, nothing to reload");
    return;
  }
  notifier_.Reloading();
  // Anything wrong with the new configuration rejects all of it: the running one is kept.
  const auto reject = [&](const std::string& why) {
    ++reloads_failed_;
    log_.Error("SIGHUP: new configuration rejected, keeping the running one: " + why);
    Broadcast(EncodeStatus("reload", [&](JsonWriter& w) { w.Key("ok").Bool(false).Key("error").String(why); }),
              kMessageStatus);
    notifier_.Ready(StatusLine());
  };
  DaemonConfig next;
  try {
    next = LoadDaemonConfig(setup_.config_path);
  } catch (const std::exception& e) {
    reject(e.what());
    return;
  }
  ApplyOverrides(setup_.overrides, &next);
  std::vector<std::string> changes;
  // The new input is made (its URI checked, a replay file opened) before anything changes.
  std::unique_ptr<SensorInput> next_input;
  if (!SameInput(next.input, config_.input)) {
    std::string error;
    next_input = MakeInput(next.input, &error);
    if (!next_input) {
      reject(error);
      return;
    }
  }
  if (!SameDetector(next.detector, config_.detector)) {
    std::shared_ptr<ScanProcessor> p;
    try {
      p = setup_.make_processor(next);
    } catch (const std::exception& e) {
      reject(std::string("cannot load the new detector: ") + e.what());
      return;
    }
    racks_ = p->rack_names();
    processor_ = p;
    worker_->SetProcessor(std::move(p));
    changes.push_back("detector");
    if (!target_.rack.empty() && std::find(racks_.begin(), racks_.end(), target_.rack) == racks_.end()) {
      target_ = SearchHint{};
      target_set_ = false;
    }
  }
  if (next_input) {
    next_input_ = std::move(next_input);
    input_restart_ = true;  // done after this event, outside any input callback
    changes.push_back("input");
  }
  if (next.output.socket != socket_path_) {
    log_.Warning("SIGHUP: output.socket changed to " + next.output.socket + "; the socket stays at " +
                 socket_path_ + " until a restart");
    next.output.socket = socket_path_;
  }
  if (next.output.mode != config_.output.mode || next.output.group != config_.output.group) {
    if (const std::string why = ApplySocketPermissions(next.output, log_); !why.empty()) {
      log_.Warning("SIGHUP: " + why);
    }
    changes.push_back("socket permissions");
  }
  if (next.output.client_queue != config_.output.client_queue ||
      next.output.max_request_bytes != config_.output.max_request_bytes) {
    for (auto& [id, c] : clients_) {
      c->set_queue_limit(static_cast<std::size_t>(next.output.client_queue));
      c->set_max_line_bytes(static_cast<std::size_t>(next.output.max_request_bytes));
    }
    changes.push_back("client limits");
  }
  if (next.mounting.T_base_sensor.x != config_.mounting.T_base_sensor.x ||
      next.mounting.T_base_sensor.y != config_.mounting.T_base_sensor.y ||
      next.mounting.T_base_sensor.yaw != config_.mounting.T_base_sensor.yaw) {
    changes.push_back("mounting");
  }
  if (next.log.level != config_.log.level) {
    log_.set_level(next.log.level);
    changes.push_back(std::string("log level ") + LogLevelName(next.log.level));
  }
  if (next.output.status_interval_s != config_.output.status_interval_s ||
      next.output.max_clients != config_.output.max_clients || next.input.exit_on_end != config_.input.exit_on_end) {
    changes.push_back("output/input settings");
  }
  config_ = next;
  ++reloads_;
  std::string list;
  for (const auto& c : changes) list += (list.empty() ? "" : ", ") + c;
  log_.Info("SIGHUP: configuration reloaded from " + setup_.config_path + " (" +
            (list.empty() ? std::string("no changes") : "changed: " + list) + ")");
  Broadcast(EncodeStatus("reload",
                         [&](JsonWriter& w) {
                           w.Key("ok").Bool(true);
                           w.Key("changed").BeginArray();
                           for (const auto& c : changes) w.String(c);
                           w.EndArray();
                         }),
            kMessageStatus);
  notifier_.Ready(StatusLine());
}

}  // namespace

int RunDaemon(DaemonSetup setup, Logger& log) {
  Daemon daemon(std::move(setup), log);
  return daemon.Run();
}

}  // namespace rackdet::daemon
