// rackdetd's event loop (see daemon.h): one epoll set over a timerfd, a signalfd, the sensor
// connection, the listening socket, the clients and the detection worker's eventfd. Nothing
// on the loop blocks; detection runs on the worker and the newest scan wins. The loop owns
// every part of the running daemon and wires them together:
//   DaemonStats     the counters, which every part counts in
//   ClientHub       the socket and the clients
//   ScanPipeline    scans to the detection worker, its results to the clients
//   RequestHandler  the clients' requests
//   Reloader        SIGHUP
// and handles the sensor input, the signals, the timer and the phases of a shutdown itself.
//
// Contract: constructed and run on one thread, which Run() owns until shutdown; no part is
// used from another thread (the worker's thread runs the processor only). The parts are
// members, constructed in the order they reference each other, never moved or copied.
#pragma once

#include <csignal>
#include <memory>
#include <string>

#include "daemon/client_hub.h"
#include "daemon/daemon.h"
#include "daemon/log.h"
#include "daemon/notify.h"
#include "daemon/poller.h"
#include "daemon/reload.h"
#include "daemon/requests.h"
#include "daemon/scan_pipeline.h"
#include "daemon/stats.h"
#include "rackdet/config/config.h"
#include "rackdet/sensors/sensor_input.h"

namespace rackdet::daemon {

class EventLoop {
 public:
  EventLoop(DaemonSetup setup, Logger& log);
  ~EventLoop();
  EventLoop(const EventLoop&) = delete;
  EventLoop& operator=(const EventLoop&) = delete;

  /// Starts, then serves until the shutdown has flushed the clients; the exit code.
  int Run();

 private:
  // --- set-up
  int Start();
  /// Signals (TERM, INT, HUP, USR1, USR2) become events, SIGPIPE is ignored, the
  /// descriptor limit raised for max_clients.
  void PrepareProcess(sigset_t* signals);
  /// The epoll set, the signalfd for `signals`, the timer, the worker's eventfd.
  bool OpenLoopDescriptors(const sigset_t& signals);
  /// The callbacks of an input, bound to this loop (the input is made by the checks of
  /// startup_check.h, not started: nothing happens until StartInput).
  SensorEvents InputEvents();
  void StartInput(std::unique_ptr<SensorInput> input);
  void SyncSensorFd();

  // --- events
  void Dispatch(const epoll_event& event);
  void OnSignal();
  void OnTimer();
  /// Results are ready: publish them, and resume an input waiting for the worker.
  void OnWorker();
  void OnSensor(std::uint32_t events);
  void AfterEvents();
  /// A new input from Reload replaces the running one (outside any input callback).
  void SwitchInputIfDue();
  void ReportInputEnd();
  void AdvanceShutdown();

  // --- input callbacks
  void HandleScan(Scan&& scan);
  void HandleConnection(bool connected, const std::string& detail);
  void HandleInputError(const std::string& error);

  void BeginShutdown(const std::string& reason);
  std::string Hello(std::uint64_t client_id) const;
  LiveState Live() const;
  std::string StatusLine() const { return stats_.StatusLine(Live()); }

  DaemonSetup setup_;
  DaemonConfig config_;  ///< the running configuration (replaced by a reload)
  Logger& log_;
  SystemdNotifier notifier_;
  DaemonStats stats_;

  Poller poller_;
  int signal_fd_ = -1, timer_fd_ = -1;
  ClientHub hub_;
  ScanPipeline pipeline_;
  RequestHandler requests_;
  Reloader reloader_;

  std::unique_ptr<SensorInput> input_;
  int sensor_fd_ = -1;
  std::string input_description_;
  bool sensor_connected_ = false;
  bool input_ended_ = false;
  bool input_end_reported_ = false;
  bool input_waiting_ = false;               ///< the input holds a scan until the worker is ready
  std::unique_ptr<SensorInput> next_input_;  ///< made by Reload, started after the event

  enum class Phase { kRunning, kFinishing, kFlushing, kDone };
  Phase phase_ = Phase::kRunning;
  std::string shutdown_reason_;
  double flush_deadline_ = 0.0;  ///< [s] CLOCK_MONOTONIC
  double started_ = 0.0, last_notify_ = 0.0, last_counters_ = 0.0;  ///< [s] CLOCK_MONOTONIC
};

}  // namespace rackdet::daemon
