#include "daemon/event_loop.h"

#include <algorithm>
#include <cerrno>
#include <sys/resource.h>
#include <sys/signalfd.h>
#include <sys/timerfd.h>
#include <unistd.h>

#include "daemon/startup_check.h"
#include "rackdet/protocol/protocol.h"

namespace rackdet::daemon {

namespace {

constexpr double kTickS = 0.025;         // the input contract asks for a tick at least every 50 ms
constexpr double kNotifyStatusS = 1.0;   // STATUS= refresh for `systemctl status`
constexpr double kShutdownFlushS = 2.0;  // clients get this long to read the last messages
constexpr int kMaxEvents = 64;

}  // namespace

EventLoop::EventLoop(DaemonSetup setup, Logger& log)
    : setup_(std::move(setup)),
      config_(setup_.config),
      log_(log),
      hub_(poller_, config_, stats_, log_,
           [this](std::uint64_t id) { return Hello(id); },
           [this](ClientConnection& c, const ClientConnection::Line& line) {
             requests_.Handle(c, line);
           }),
      pipeline_(config_, stats_, hub_, log_),
      requests_(config_, stats_, hub_, pipeline_, [this] { return Live(); }),
      reloader_(Reloader::Parts{
          setup_, config_, stats_, hub_, pipeline_, notifier_, log_,
          [this](const DaemonConfig& config) {
            return MakeCheckedInput(config, setup_.overrides, setup_.make_input, InputEvents());
          },
          [this](std::unique_ptr<SensorInput> input) { next_input_ = std::move(input); },
          [this] { return Live(); }}) {
  hub_.set_on_departure([this](std::uint64_t id) { pipeline_.ClientGone(id); });
}

EventLoop::~EventLoop() {
  hub_.DisconnectAll();
  if (input_) input_->Stop();
  pipeline_.Stop();
  for (int fd : {timer_fd_, signal_fd_}) {
    if (fd >= 0) ::close(fd);
  }
  // The hub closes the listening socket and removes its file, the poller the epoll set.
}

int EventLoop::Run() {
  if (const int rc = Start(); rc != 0) return rc;
  epoll_event events[kMaxEvents];
  while (phase_ != Phase::kDone) {
    // Requests already read and not yet served: look at the descriptors without waiting.
    const int n = poller_.Wait(events, kMaxEvents, hub_.has_buffered_requests() ? 0 : -1);
    if (n < 0) {
      if (errno == EINTR) continue;
      log_.Error(Errno("epoll_wait"));
      return 1;
    }
    for (int i = 0; i < n; ++i) Dispatch(events[i]);
    AfterEvents();
  }
  log_.FlushSuppressed(MonotonicNow(), /*force=*/true);
  log_.Info("stopped (" + shutdown_reason_ + "): " + StatusLine());
  return 0;
}

int EventLoop::Start() {
  started_ = MonotonicNow();
  log_.set_rate_limit(config_.log.burst, config_.log.interval_s);
  last_notify_ = last_counters_ = started_;
  sigset_t signals;
  PrepareProcess(&signals);
  // The checks of --check-config, all before the socket exists: a configuration error
  // stops start-up with kExitConfig, which systemd does not restart.
  StartupParts parts;
  try {
    parts = CheckStartup(config_, setup_.overrides, setup_.make_processor, setup_.make_input,
                         InputEvents());
  } catch (const StartupError& e) {
    log_.Error(e.what());
    return kExitConfig;
  }
  pipeline_.Start(std::move(parts.processor));
  if (!OpenLoopDescriptors(signals)) {
    log_.Error(Errno("epoll/signalfd/timerfd"));
    return 1;
  }
  if (const std::string error = hub_.Listen(config_.output); !error.empty()) {
    log_.Error(error);
    return 1;
  }
  StartInput(std::move(parts.input));
  std::string racks;
  for (const auto& r : pipeline_.racks()) racks += (racks.empty() ? "" : ", ") + r;
  log_.Info("rackdetd " + setup_.version + " listening on " + hub_.socket_path() + " (racks: " +
            racks + ", " + std::to_string(config_.detector.threads) + " detector threads)");
  notifier_.Ready(StatusLine());
  return 0;
}

void EventLoop::PrepareProcess(sigset_t* signals) {
  // Signals become events on the loop; SIGPIPE is ignored (sends use MSG_NOSIGNAL too).
  // SIGUSR1 and SIGUSR2, whose default is to terminate, are taken too: an operator's or a
  // script's stray kill -USR1 must not stop the robot's detector (README, "Signals").
  sigemptyset(signals);
  for (const int sig : {SIGTERM, SIGINT, SIGHUP, SIGUSR1, SIGUSR2}) sigaddset(signals, sig);
  ::pthread_sigmask(SIG_BLOCK, signals, nullptr);
  std::signal(SIGPIPE, SIG_IGN);
  // Every client is a descriptor: make room for max_clients if the hard limit allows it.
  rlimit files{};
  const rlim_t want_files = static_cast<rlim_t>(config_.output.max_clients) + 64;
  if (::getrlimit(RLIMIT_NOFILE, &files) == 0 && files.rlim_cur != RLIM_INFINITY &&
      files.rlim_cur < want_files) {
    files.rlim_cur =
        files.rlim_max == RLIM_INFINITY ? want_files : std::min(want_files, files.rlim_max);
    if (::setrlimit(RLIMIT_NOFILE, &files) != 0 || files.rlim_cur < want_files) {
      log_.Warning("the descriptor limit (" + std::to_string(files.rlim_cur) +
                   ") is below max_clients + 64 (" + std::to_string(want_files) +
                   "): raise LimitNOFILE=; connections beyond it wait");
    }
  }
}

bool EventLoop::OpenLoopDescriptors(const sigset_t& signals) {
  const bool poller_open = poller_.Open();
  signal_fd_ = ::signalfd(-1, &signals, SFD_NONBLOCK | SFD_CLOEXEC);
  timer_fd_ = ::timerfd_create(CLOCK_MONOTONIC, TFD_NONBLOCK | TFD_CLOEXEC);
  if (!poller_open || signal_fd_ < 0 || timer_fd_ < 0) return false;
  itimerspec its{};
  its.it_interval.tv_nsec = static_cast<long>(kTickS * 1e9);
  its.it_value = its.it_interval;
  ::timerfd_settime(timer_fd_, 0, &its, nullptr);
  poller_.Watch(signal_fd_, kTagSignal, EPOLLIN);
  poller_.Watch(timer_fd_, kTagTimer, EPOLLIN);
  poller_.Watch(pipeline_.event_fd(), kTagWorker, EPOLLIN);
  return true;
}

SensorEvents EventLoop::InputEvents() {
  SensorEvents events;
  events.on_scan = [this](Scan&& scan) { HandleScan(std::move(scan)); };
  events.on_connection = [this](bool connected, const std::string& detail) {
    HandleConnection(connected, detail);
  };
  events.on_input_error = [this](const std::string& e) { HandleInputError(e); };
  events.on_end = [this] { input_ended_ = true; };
  events.on_restart = [this] { pipeline_.RestartStampOrder(); };
  events.on_stale = [this](double) { ++stats_.sensor_stale; };
  events.ready_for_scan = [this] {
    const bool ready = phase_ != Phase::kRunning || pipeline_.ready_for_scan();
    input_waiting_ = input_waiting_ || !ready;
    return ready;
  };
  return events;
}

void EventLoop::StartInput(std::unique_ptr<SensorInput> input) {
  input_ = std::move(input);
  input_ended_ = false;
  input_end_reported_ = false;
  pipeline_.RestartStampOrder();
  input_->Start(MonotonicNow());
  input_description_ = input_->Describe();
  SyncSensorFd();
  log_.Info("input: " + input_description_);
}

void EventLoop::SyncSensorFd() {
  // The input may have closed and reopened its descriptor (possibly under the same number)
  // in any call, so the registration is refreshed after each one.
  const int fd = input_ && phase_ == Phase::kRunning ? input_->fd() : -1;
  if (sensor_fd_ >= 0 && sensor_fd_ != fd) {
    poller_.Remove(sensor_fd_);  // fails harmlessly if closed
    sensor_fd_ = -1;
  }
  if (fd < 0) return;
  const std::uint32_t events =
      EPOLLIN | (input_->want_write() ? static_cast<std::uint32_t>(EPOLLOUT) : 0u);
  if (!poller_.Modify(fd, kTagSensor, events)) {
    if (errno != ENOENT || !poller_.Add(fd, kTagSensor, events)) {
      log_.Error(Errno("cannot watch the sensor descriptor"));
      return;
    }
  }
  sensor_fd_ = fd;
}

void EventLoop::Dispatch(const epoll_event& event) {
  const std::uint64_t tag = event.data.u64;
  if (tag == kTagSignal) OnSignal();
  else if (tag == kTagTimer) OnTimer();
  else if (tag == kTagWorker) OnWorker();
  else if (tag == kTagListen) hub_.OnAccept();
  else if (tag == kTagSensor) OnSensor(event.events);
  else if (tag >= kTagClientBase) hub_.OnClient(tag - kTagClientBase, event.events);
}

void EventLoop::OnSignal() {
  signalfd_siginfo si{};
  while (::read(signal_fd_, &si, sizeof si) == static_cast<ssize_t>(sizeof si)) {
    if (si.ssi_signo == SIGHUP) {
      reloader_.Reload();
    } else if (si.ssi_signo == SIGUSR1) {
      log_.Log(LogKind::kSignal, LogLevel::kInfo, "SIGUSR1: " + StatusLine(), MonotonicNow());
    } else if (si.ssi_signo == SIGUSR2) {
      log_.Log(LogKind::kSignal, LogLevel::kInfo,
               "SIGUSR2: ignored (reserved; the logs go to stderr, there is nothing to reopen)",
               MonotonicNow());
    } else {
      BeginShutdown(si.ssi_signo == SIGTERM ? "SIGTERM" : "SIGINT");
    }
  }
}

void EventLoop::OnTimer() {
  std::uint64_t expirations = 0;
  if (::read(timer_fd_, &expirations, sizeof expirations) < 0) return;
  const double now = MonotonicNow();
  if (input_ && phase_ == Phase::kRunning) {
    input_->OnTick(now);
    SyncSensorFd();
  }
  notifier_.MaybeWatchdog(now);
  log_.FlushSuppressed(now);
  hub_.OnTick(now);
  if (now - last_notify_ >= kNotifyStatusS) {
    last_notify_ = now;
    notifier_.Status(StatusLine());
  }
  if (config_.output.status_interval_s > 0.0 &&
      now - last_counters_ >= config_.output.status_interval_s && phase_ == Phase::kRunning) {
    last_counters_ = now;
    hub_.Broadcast(
        EncodeStatus("counters", [this](JsonWriter& w) { stats_.WriteJson(w, Live()); }),
        kMessageStatus);
  }
}

void EventLoop::OnWorker() {
  pipeline_.PublishResults();
  // A replay at rate=max waits for the worker: the scan it holds is taken now.
  if (input_waiting_ && input_ && phase_ == Phase::kRunning) {
    input_waiting_ = false;
    input_->OnTick(MonotonicNow());
    SyncSensorFd();
  }
}

void EventLoop::OnSensor(std::uint32_t events) {
  if (!input_ || phase_ != Phase::kRunning) return;
  const double now = MonotonicNow();
  if ((events & EPOLLOUT) || ((events & (EPOLLERR | EPOLLHUP)) && input_->want_write())) {
    input_->OnWritable(now);
  } else {
    input_->OnReadable(now);
  }
  SyncSensorFd();
}

void EventLoop::AfterEvents() {
  hub_.AfterEvents();
  SwitchInputIfDue();
  ReportInputEnd();
  if (input_ended_ && phase_ == Phase::kRunning && config_.input.exit_on_end &&
      pipeline_.idle()) {
    BeginShutdown("input ended");
  }
  AdvanceShutdown();
}

void EventLoop::SwitchInputIfDue() {
  if (!next_input_ || phase_ != Phase::kRunning) return;
  if (input_) input_->Stop();
  input_.reset();
  SyncSensorFd();
  sensor_connected_ = false;
  StartInput(std::move(next_input_));  // made and checked by the reload
}

void EventLoop::ReportInputEnd() {
  if (!input_ended_ || input_end_reported_) return;
  input_end_reported_ = true;
  log_.Info("input ended: " + input_description_ +
            (config_.input.exit_on_end ? "; stopping" : "; serving clients without scans"));
  hub_.Broadcast(EncodeStatus("input_end",
                              [this](JsonWriter& w) {
                                w.Key("input").String(input_description_);
                              }),
                 kMessageStatus);
}

void EventLoop::AdvanceShutdown() {
  if (phase_ == Phase::kFinishing && pipeline_.idle()) {
    // The scan in hand has been published; tell the clients and give them a moment.
    hub_.Broadcast(EncodeStatus("shutdown",
                                [this](JsonWriter& w) {
                                  w.Key("reason").String(shutdown_reason_);
                                }),
                   kMessageAll);
    phase_ = Phase::kFlushing;
    flush_deadline_ = MonotonicNow() + kShutdownFlushS;
  }
  if (phase_ == Phase::kFlushing) {
    if (hub_.AllSent() || MonotonicNow() >= flush_deadline_) phase_ = Phase::kDone;
  }
}

void EventLoop::HandleScan(Scan&& scan) {
  ++stats_.scans_received;
  if (phase_ != Phase::kRunning) return;
  pipeline_.TakeScan(std::move(scan));
}

void EventLoop::HandleConnection(bool connected, const std::string& detail) {
  sensor_connected_ = connected;
  if (connected) {
    ++stats_.sensor_connects;
    pipeline_.RestartStampOrder();  // a new session: the sensor's clock is mapped afresh
  } else {
    ++stats_.sensor_losses;
  }
  if (connected) {
    log_.Log(LogKind::kSensorConnection, LogLevel::kInfo, "sensor connected: " + detail,
             MonotonicNow());
  } else {
    log_.Log(LogKind::kSensorConnection, LogLevel::kWarning, "sensor lost: " + detail,
             MonotonicNow());
  }
  if (input_) input_description_ = input_->Describe();
  hub_.Broadcast(EncodeStatus("sensor",
                              [&](JsonWriter& w) {
                                w.Key("connected").Bool(connected);
                                w.Key("detail").String(detail);
                                w.Key("input").String(input_description_);
                              }),
                 kMessageStatus);
}

void EventLoop::HandleInputError(const std::string& error) {
  ++stats_.input_errors;
  log_.Log(LogKind::kInputError, LogLevel::kWarning, "input error: " + error, MonotonicNow());
}

void EventLoop::BeginShutdown(const std::string& reason) {
  if (phase_ != Phase::kRunning) return;
  log_.Info("shutting down (" + reason + "): finishing the scan in hand");
  notifier_.Stopping();
  shutdown_reason_ = reason;
  phase_ = Phase::kFinishing;
  if (input_) input_->Stop();
  SyncSensorFd();
  if (pipeline_.CancelPending()) ++stats_.scans_dropped;
  hub_.StopListening();  // no new clients from here on
}

std::string EventLoop::Hello(std::uint64_t client_id) const {
  HelloInfo h;
  h.version = setup_.version;
  h.racks = pipeline_.racks();
  h.detection_enabled = pipeline_.detection_enabled();
  h.sensor_connected = sensor_connected_;
  h.input = input_description_;
  h.T_base_sensor = config_.mounting.T_base_sensor;
  h.client_id = client_id;
  return EncodeHello(h);
}

LiveState EventLoop::Live() const {
  LiveState live;
  live.uptime_s = MonotonicNow() - started_;
  live.detection = pipeline_.detection_enabled();
  live.sensor_connected = sensor_connected_;
  live.input = input_description_;
  live.clients = hub_.size();
  live.client_messages_dropped = hub_.messages_dropped();
  return live;
}

}  // namespace rackdet::daemon
