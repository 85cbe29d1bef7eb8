#include "daemon/daemon.h"

#include <algorithm>
#include <cerrno>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <grp.h>
#include <map>
#include <stdexcept>
#include <sys/epoll.h>
#include <sys/signalfd.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/timerfd.h>
#include <sys/un.h>
#include <unistd.h>
#include <vector>

#include "daemon/client.h"
#include "daemon/notify.h"
#include "daemon/protocol.h"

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
    errno = bind_errno;
    *error = Errno("bind " + path);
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

/// Applies mode and group to the socket file; returns an empty string or the problem.
std::string ApplySocketPermissions(const OutputConfig& out) {
  if (!out.group.empty()) {
    const group* g = ::getgrnam(out.group.c_str());
    if (!g) return "unknown group '" + out.group + "' for " + out.socket;
    if (::chown(out.socket.c_str(), static_cast<uid_t>(-1), g->gr_gid) != 0) {
      return Errno("chown " + out.socket + " to group " + out.group);
    }
  }
  if (::chmod(out.socket.c_str(), static_cast<mode_t>(out.mode)) != 0) return Errno("chmod " + out.socket);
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
  bool StartInput(std::string* error);
  void Watch(int fd, std::uint64_t tag, std::uint32_t events);
  void SyncSensorFd();

  // --- events
  void OnSignal();
  void OnTimer();
  void OnWorker();
  void OnAccept();
  void OnClient(std::uint64_t id, std::uint32_t events);
  void OnSensor(std::uint32_t events);
  void AfterEvents();

  // --- input callbacks
  void HandleScan(Scan&& scan);
  void HandleConnection(bool connected, const std::string& detail);
  void HandleInputError(const std::string& error);

  // --- clients
  void HandleRequest(ClientConnection& client, const ClientConnection::Line& line);
  void Send(ClientConnection& client, SharedMessage message);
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
  std::uint64_t next_client_id_ = 1;

  bool detection_enabled_ = true;
  bool sensor_connected_ = false;
  SearchHint target_;
  bool target_set_ = false;
  bool input_ended_ = false;
  bool input_end_reported_ = false;
  bool input_restart_ = false;

  enum class Phase { kRunning, kFinishing, kFlushing, kDone };
  Phase phase_ = Phase::kRunning;
  std::string shutdown_reason_;
  double flush_deadline_ = 0.0;

  double started_ = 0.0, last_notify_ = 0.0, last_counters_ = 0.0;
  std::uint64_t scans_received_ = 0, scans_processed_ = 0, scans_dropped_ = 0, scans_skipped_ = 0;
  std::uint64_t detections_sent_ = 0, input_errors_ = 0, processor_errors_ = 0;
  std::uint64_t connections_ = 0, clients_refused_ = 0, departed_client_drops_ = 0, reloads_ = 0;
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

bool Daemon::StartInput(std::string* error) {
  if (config_.input.uri.empty()) {
    *error = "no input: set [input] uri in the configuration or pass --input URI";
    return false;
  }
  SensorEvents events;
  events.on_scan = [this](Scan&& scan) { HandleScan(std::move(scan)); };
  events.on_connection = [this](bool connected, const std::string& detail) { HandleConnection(connected, detail); };
  events.on_input_error = [this](const std::string& e) { HandleInputError(e); };
  events.on_end = [this] { input_ended_ = true; };
  try {
    input_ = setup_.make_input(config_.input.uri, config_.input.options, std::move(events));
  } catch (const std::exception& e) {
    *error = "input '" + config_.input.uri + "': " + e.what();
    return false;
  }
  input_ended_ = false;
  input_end_reported_ = false;
  input_->Start(MonotonicNow());
  input_description_ = input_->Describe();
  SyncSensorFd();
  log_.Info("input: " + input_description_);
  return true;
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
  if (const std::string why = ApplySocketPermissions(config_.output); !why.empty()) {
    log_.Error(why);
    return 1;
  }
  Watch(listen_fd_, kTagListen, EPOLLIN);

  if (!StartInput(&error)) {
    log_.Error(error);
    return kExitConfig;
  }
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
    const int n = ::epoll_wait(epoll_fd_, events, 64, -1);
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
  RemoveFailedClients();
  if (input_restart_ && phase_ == Phase::kRunning) {
    input_restart_ = false;
    if (input_) input_->Stop();
    input_.reset();
    SyncSensorFd();
    sensor_connected_ = false;
    std::string error;
    if (!StartInput(&error)) log_.Error(error + "; running without input until the next reload");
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
  if (!detection_enabled_) {
    ++scans_skipped_;  // disabled: no detection work at all
    return;
  }
  ScanJob job;
  job.seq = scans_received_;
  job.scan = std::move(scan);
  job.hint = target_;
  job.received = MonotonicNow();
  if (worker_->Submit(std::move(job))) ++scans_dropped_;  // the newest scan wins
}

void Daemon::HandleConnection(bool connected, const std::string& detail) {
  sensor_connected_ = connected;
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
      if (errno != EAGAIN && errno != EWOULDBLOCK) log_.Warning(Errno("accept"));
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
    Watch(fd, kTagClientBase + id, EPOLLIN | EPOLLRDHUP);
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
    UpdateInterest(c);
  }
  if (events & (EPOLLIN | EPOLLRDHUP | EPOLLHUP | EPOLLERR)) {
    std::vector<ClientConnection::Line> lines;
    const bool open = c.ReadLines(&lines);
    for (const auto& line : lines) HandleRequest(c, line);
    if (!open) failed_clients_.push_back(id);
  }
}

void Daemon::Send(ClientConnection& client, SharedMessage message) {
  client.Enqueue(std::move(message));
  if (!client.Flush()) {
    failed_clients_.push_back(client.id());
    return;
  }
  UpdateInterest(client);
}

void Daemon::UpdateInterest(ClientConnection& c) {
  if (c.want_write() == c.epoll_out) return;
  epoll_event ev{};
  ev.events = EPOLLIN | EPOLLRDHUP | (c.want_write() ? static_cast<std::uint32_t>(EPOLLOUT) : 0u);
  ev.data.u64 = kTagClientBase + c.id();
  if (::epoll_ctl(epoll_fd_, EPOLL_CTL_MOD, c.fd(), &ev) == 0) c.epoll_out = c.want_write();
}

void Daemon::Broadcast(const std::string& message, unsigned type) {
  const auto shared = std::make_shared<const std::string>(message);
  for (auto& [id, c] : clients_) {
    if (c->subscription & type) Send(*c, shared);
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
  w.Key("input_errors").Uint(input_errors_);
  w.Key("detection_errors").Uint(processor_errors_);
  w.Key("clients").Uint(clients_.size());
  w.Key("connections").Uint(connections_);
  w.Key("clients_refused").Uint(clients_refused_);
  w.Key("client_messages_dropped").Uint(client_drops);
  w.Key("reloads").Uint(reloads_);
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
  if (line.too_long) {
    Send(client, std::make_shared<const std::string>(EncodeErrorReply(
                     "", std::nullopt,
                     "request line longer than " + std::to_string(config_.output.max_request_bytes) +
                         " bytes; discarded")));
    return;
  }
  if (line.text.find_first_not_of(" \t\r") == std::string::npos) return;  // blank lines are ignored
  const RequestParse parsed = ParseRequest(line.text);
  if (!parsed.request) {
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
  DaemonConfig next;
  try {
    next = LoadDaemonConfig(setup_.config_path);
  } catch (const std::exception& e) {
    log_.Error(std::string("SIGHUP: new configuration rejected, keeping the running one: ") + e.what());
    Broadcast(EncodeStatus("reload", [&](JsonWriter& w) { w.Key("ok").Bool(false).Key("error").String(e.what()); }),
              kMessageStatus);
    notifier_.Ready(StatusLine());
    return;
  }
  ApplyOverrides(setup_.overrides, &next);
  std::vector<std::string> changes;
  if (!SameDetector(next.detector, config_.detector)) {
    try {
      std::shared_ptr<ScanProcessor> p = setup_.make_processor(next);
      racks_ = p->rack_names();
      processor_ = p;
      worker_->SetProcessor(std::move(p));
      changes.push_back("detector");
      if (!target_.rack.empty() && std::find(racks_.begin(), racks_.end(), target_.rack) == racks_.end()) {
        target_ = SearchHint{};
        target_set_ = false;
      }
    } catch (const std::exception& e) {
      log_.Error(std::string("SIGHUP: cannot load the new detector, keeping the running configuration: ") +
                 e.what());
      Broadcast(EncodeStatus("reload", [&](JsonWriter& w) { w.Key("ok").Bool(false).Key("error").String(e.what()); }),
                kMessageStatus);
      notifier_.Ready(StatusLine());
      return;
    }
  }
  if (!SameInput(next.input, config_.input)) {
    input_restart_ = true;  // done after this event, outside any input callback
    changes.push_back("input");
  }
  if (next.output.socket != socket_path_) {
    log_.Warning("SIGHUP: output.socket changed to " + next.output.socket + "; the socket stays at " +
                 socket_path_ + " until a restart");
    next.output.socket = socket_path_;
  }
  if (next.output.mode != config_.output.mode || next.output.group != config_.output.group) {
    if (const std::string why = ApplySocketPermissions(next.output); !why.empty()) log_.Warning("SIGHUP: " + why);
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
