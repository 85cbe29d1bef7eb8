// Test doubles for the daemon: a deterministic fake detector and a fake timed input, shared
// by the test executable rackdetd_fake and by daemon_test (which recomputes the expected
// poses in-process from the same functions).
#pragma once

#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include <sys/timerfd.h>
#include <unistd.h>

#include "daemon/worker.h"
#include "rackdet/sensors/sensor_input.h"

namespace rackdet::testing {

/// Scan k of the fake input: 181 beams over a half turn, ranges varying with k and i.
inline Scan FakeScan(std::uint64_t k) {
  Scan s;
  s.stamp = 1000.0 + 0.025 * static_cast<double>(k);
  s.angle_min = -kPi / 2.0;
  s.angle_increment = kPi / 180.0;
  s.range_min = 0.05;
  s.range_max = 30.0;
  for (int i = 0; i < 181; ++i) {
    s.ranges.push_back(static_cast<float>(2.0 + 0.5 * std::sin(0.1 * i + 0.37 * static_cast<double>(k))));
  }
  return s;
}

/// A deterministic "detector": per rack type (or only the hint's) one detection whose pose is
/// a function of the scan's ranges and stamp, or of the hint's prior. Full double precision,
/// so the 1e-9 comparison is meaningful.
class FakeProcessor : public daemon::ScanProcessor {
 public:
  FakeProcessor(std::vector<std::string> racks, int delay_ms, int copies)
      : racks_(std::move(racks)), delay_ms_(delay_ms), copies_(copies < 1 ? 1 : copies) {}

  DetectionResult Process(const Scan& scan, const SearchHint& hint) override {
    if (delay_ms_ > 0) std::this_thread::sleep_for(std::chrono::milliseconds(delay_ms_));
    DetectionResult r;
    double sum = 0.0;
    int n = 0;
    for (std::size_t i = 0; i < scan.ranges.size(); ++i) {
      if (scan.IsValid(i)) {
        sum += scan.ranges[i];
        ++n;
      }
    }
    const double mean = n > 0 ? sum / n : 0.0;
    for (std::size_t j = 0; j < racks_.size(); ++j) {
      if (!hint.rack.empty() && hint.rack != racks_[j]) continue;
      for (int c = 0; c < copies_; ++c) {
        Detection d;
        d.rack = racks_[j];
        if (hint.T_sensor_rack) {
          d.T_sensor_rack = Pose2(hint.T_sensor_rack->x + 0.01, hint.T_sensor_rack->y, hint.T_sensor_rack->yaw);
        } else {
          d.T_sensor_rack = Pose2(mean + static_cast<double>(j) + 0.1 * c, std::sin(scan.stamp),
                                  WrapAngle(0.1 * scan.stamp + static_cast<double>(j)));
        }
        d.score = 1.0 + 0.5 * static_cast<double>(j) + (scan.ranges.empty() ? 0.0 : scan.ranges[0]);
        d.match_score = 0.5;
        d.fit_error = 0.001 * static_cast<double>(j + 1) * mean;
        d.reference = 0;
        d.reference_name = "fake";
        d.converged = true;
        r.detections.push_back(d);
      }
    }
    r.candidates = static_cast<int>(r.detections.size());
    r.accepted = r.candidates;
    return r;
  }
  std::vector<std::string> rack_names() const override { return racks_; }

 private:
  std::vector<std::string> racks_;
  int delay_ms_;
  int copies_;
};

/// FakeScan(k) made malformed, in turn: no beams, a NaN stamp, a zero angle step.
inline Scan MalformedFakeScan(std::uint64_t k, std::uint64_t turn) {
  Scan s = FakeScan(k);
  switch (turn % 3) {
    case 0: s.ranges.clear(); break;
    case 1: s.stamp = std::nan(""); break;
    default: s.angle_increment = 0.0; break;
  }
  return s;
}

/// `fake:RATE[:COUNT]`: FakeScan(0), FakeScan(1), ... at RATE Hz from a timerfd, COUNT scans
/// (0: forever), then on_end. With `malformed_every` N > 0, scan k with k % N == N - 1 is
/// MalformedFakeScan instead.
class FakeTimedInput : public SensorInput {
 public:
  FakeTimedInput(double rate, std::uint64_t count, SensorEvents events, std::uint64_t malformed_every = 0)
      : rate_(rate), count_(count), events_(std::move(events)), malformed_every_(malformed_every) {}
  ~FakeTimedInput() override { Stop(); }

  void Start(double) override {
    fd_ = ::timerfd_create(CLOCK_MONOTONIC, TFD_NONBLOCK | TFD_CLOEXEC);
    itimerspec its{};
    const auto ns = static_cast<long>(1e9 / rate_);
    its.it_interval.tv_sec = ns / 1000000000L;
    its.it_interval.tv_nsec = ns % 1000000000L;
    its.it_value = its.it_interval;
    ::timerfd_settime(fd_, 0, &its, nullptr);
    if (events_.on_connection) events_.on_connection(true, "fake input started");
  }
  int fd() const override { return fd_; }
  void OnReadable(double) override {
    std::uint64_t expirations = 0;
    if (::read(fd_, &expirations, sizeof expirations) != sizeof expirations) return;
    for (std::uint64_t e = 0; e < expirations && fd_ >= 0; ++e) {
      if (count_ > 0 && next_ >= count_) {
        Stop();
        if (events_.on_end) events_.on_end();
        return;
      }
      const std::uint64_t k = next_++;
      const bool malformed = malformed_every_ > 0 && k % malformed_every_ == malformed_every_ - 1;
      if (events_.on_scan) events_.on_scan(malformed ? MalformedFakeScan(k, k / malformed_every_) : FakeScan(k));
    }
  }
  void OnTick(double) override {}
  void Stop() override {
    if (fd_ >= 0) ::close(fd_);
    fd_ = -1;
  }
  std::string Describe() const override { return "fake input at " + std::to_string(rate_) + " Hz"; }

 private:
  double rate_;
  std::uint64_t count_;
  SensorEvents events_;
  std::uint64_t malformed_every_;
  int fd_ = -1;
  std::uint64_t next_ = 0;
};

inline std::vector<std::string> FakeRacks(const std::vector<std::string>& configured) {
  return configured.empty() ? std::vector<std::string>{"rack-a", "rack-b"} : configured;
}

}  // namespace rackdet::testing
