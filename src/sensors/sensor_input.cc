// The daemon's scan inputs: replay of a recording paced by a timerfd, and the two TCP
// sensor protocols on a shared connection state machine (non-blocking connect, bounded
// buffers, staleness, reconnect with exponential backoff).
#include "rackdet/sensors/sensor_input.h"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netdb.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <sys/socket.h>
#include <sys/timerfd.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <ctime>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <string_view>

#include "rackdet/formats/scan_log.h"
#include "rackdet/sensors/cola_a.h"
#include "rackdet/sensors/scip2.h"
#include "rackdet/sensors/sensor_clock.h"

namespace rackdet {
namespace {

double ClockSeconds(clockid_t id) {
  timespec ts{};
  clock_gettime(id, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

std::string Seconds(double s) {
  std::ostringstream os;
  os.precision(3);
  os << s << " s";
  return os.str();
}

std::string ErrnoText(int err) { return std::strerror(err); }

// ---------------------------------------------------------------------------------------
// TCP: the connection life cycle shared by both protocols.

struct Endpoint {
  std::string host;
  int port = 0;
  sockaddr_storage addr{};
  socklen_t addr_len = 0;
};

class TcpSensorInput : public SensorInput {
 public:
  TcpSensorInput(std::string scheme, Endpoint endpoint, const SensorInputOptions& options,
                 SensorEvents events)
      : events_(std::move(events)),
        scheme_(std::move(scheme)),
        endpoint_(std::move(endpoint)),
        options_(options),
        delay_s_(options.reconnect_min_s) {}
  ~TcpSensorInput() override { CloseSocket(); }

  void Start(double now) override {
    if (state_ != State::kIdle) return;
    Connect(now);
  }
  int fd() const override { return fd_; }
  bool want_write() const override {
    return state_ == State::kConnecting || (state_ == State::kConnected && !out_.empty());
  }

  void OnReadable(double now) override {
    if (state_ != State::kConnected) return;
    char buf[16384];
    // Bounded per call so one chatty peer cannot hold the loop: the rest is read next time.
    for (int i = 0; i < 16 && state_ == State::kConnected; ++i) {
      const ssize_t n = recv(fd_, buf, sizeof buf, 0);
      if (n > 0) {
        OnBytes(std::string_view(buf, static_cast<std::size_t>(n)), now);
        continue;
      }
      if (n == 0) {
        Lose("connection closed by the sensor", now);
      } else if (errno != EAGAIN && errno != EWOULDBLOCK && errno != EINTR) {
        Lose("read: " + ErrnoText(errno), now);
      }
      return;
    }
  }

  void OnWritable(double now) override {
    if (state_ == State::kConnecting) {
      int err = 0;
      socklen_t len = sizeof err;
      if (getsockopt(fd_, SOL_SOCKET, SO_ERROR, &err, &len) != 0) err = errno;
      if (err != 0) {
        Lose("connect: " + ErrnoText(err), now);
        return;
      }
      Established(now);
      return;
    }
    if (state_ == State::kConnected) Flush(now);
  }

  void OnTick(double now) override {
    switch (state_) {
      case State::kWaiting:
        if (now >= retry_at_) Connect(now);
        break;
      case State::kConnecting:
        if (now - connect_started_ > options_.connect_timeout_s) {
          Lose("connect timed out after " + Seconds(options_.connect_timeout_s), now);
        }
        break;
      case State::kConnected: {
        // Before the first scan the handshake (and a laser spinning up) gets the connect
        // timeout on top of the staleness timeout.
        const double deadline =
            have_scan_ ? last_scan_ + options_.stale_timeout_s
                       : connected_at_ + options_.connect_timeout_s + options_.stale_timeout_s;
        if (now > deadline) {
          if (have_scan_ && events_.on_stale) events_.on_stale(now - last_scan_);
          Lose(have_scan_ ? "no scan for " + Seconds(now - last_scan_) + " (stale)"
                          : "no scan within " + Seconds(now - connected_at_) + " of connecting",
               now);
        }
        break;
      }
      case State::kIdle:
      case State::kStopped:
        break;
    }
  }

  void Stop() override {
    CloseSocket();
    state_ = State::kStopped;
  }

  std::string Describe() const override {
    const bool v6 = endpoint_.host.find(':') != std::string::npos;
    std::string s = scheme_ + "://" + (v6 ? "[" + endpoint_.host + "]" : endpoint_.host) + ":" +
                    std::to_string(endpoint_.port);
    const std::string device = DescribeDevice();
    if (!device.empty()) s += " (" + device + ")";
    return s;
  }

 protected:
  /// A new connection is up: reset the protocol and send the handshake's first command.
  virtual void OnConnected(double now) = 0;
  virtual void OnBytes(std::string_view bytes, double now) = 0;
  virtual std::string DescribeDevice() const = 0;

  bool connected() const { return state_ == State::kConnected; }

  void Send(std::string_view bytes, double now) {
    if (state_ != State::kConnected) return;
    if (out_.size() + bytes.size() > kMaxOutBytes) {
      Lose("sensor does not accept commands (send buffer full)", now);
      return;
    }
    out_.append(bytes);
    Flush(now);
  }

  /// Hands a scan to the daemon; a working stream resets the backoff and the stale timer.
  void Deliver(Scan&& scan, double now) {
    last_scan_ = now;
    if (!have_scan_) {
      have_scan_ = true;
      delay_s_ = options_.reconnect_min_s;
      if (events_.on_connection) events_.on_connection(true, "streaming: " + Describe());
    }
    if (state_ == State::kConnected && events_.on_scan) events_.on_scan(std::move(scan));
  }

  /// Host time [s] of the first beam, CLOCK_REALTIME, from the sensor counter. SensorClock
  /// gives "receive time with the least latency seen" on the monotonic clock; the data leave
  /// the sensor after the last beam, so the reported beams' sweep time is taken off.
  /// Realtime minus monotonic is re-read per scan but only taken when it moved by more than
  /// 1 ms (a clock step): reading two clocks jitters, and stamps must not go backwards.
  double FirstBeamStamp(SensorClock& clock, std::uint64_t counter, double receive_mono,
                        double sweep_s) {
    const double mono = clock.Map(counter, receive_mono) - sweep_s;
    const double realtime_minus_mono = ClockSeconds(CLOCK_REALTIME) - ClockSeconds(CLOCK_MONOTONIC);
    if (!have_realtime_offset_ || std::abs(realtime_minus_mono - realtime_minus_mono_) > 1e-3) {
      realtime_minus_mono_ = realtime_minus_mono;
      have_realtime_offset_ = true;
    }
    return mono + realtime_minus_mono_;
  }

  void InputError(const std::string& what) {
    if (state_ == State::kConnected && events_.on_input_error) {
      events_.on_input_error(Describe() + ": " + what);
    }
  }

  /// Drops the connection and schedules the next attempt with backoff.
  void Lose(const std::string& reason, double now) {
    if (state_ == State::kStopped) return;
    CloseSocket();
    state_ = State::kWaiting;
    retry_at_ = now + delay_s_;
    const double retry_in = delay_s_;
    delay_s_ = std::min(2.0 * delay_s_, options_.reconnect_max_s);
    if (events_.on_connection) {
      events_.on_connection(false,
                            Describe() + ": " + reason + "; retrying in " + Seconds(retry_in));
    }
  }

  SensorEvents events_;

 private:
  enum class State { kIdle, kConnecting, kConnected, kWaiting, kStopped };
  static constexpr std::size_t kMaxOutBytes = 64 * 1024;

  void Connect(double now) {
    connect_started_ = now;
    fd_ = socket(endpoint_.addr.ss_family, SOCK_STREAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
    if (fd_ < 0) {
      Lose("socket: " + ErrnoText(errno), now);
      return;
    }
    const int one = 1;
    setsockopt(fd_, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
    if (connect(fd_, reinterpret_cast<const sockaddr*>(&endpoint_.addr), endpoint_.addr_len) == 0) {
      Established(now);
    } else if (errno == EINPROGRESS) {
      state_ = State::kConnecting;
    } else {
      Lose("connect: " + ErrnoText(errno), now);
    }
  }

  void Established(double now) {
    state_ = State::kConnected;
    connected_at_ = now;
    have_scan_ = false;
    out_.clear();
    OnConnected(now);
  }

  void Flush(double now) {
    while (!out_.empty() && state_ == State::kConnected) {
      const ssize_t n = send(fd_, out_.data(), out_.size(), MSG_NOSIGNAL);
      if (n > 0) {
        out_.erase(0, static_cast<std::size_t>(n));
      } else if (n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK)) {
        return;  // want_write() is true until it drains
      } else if (n < 0 && errno == EINTR) {
        continue;
      } else {
        Lose("write: " + ErrnoText(errno), now);
        return;
      }
    }
  }

  void CloseSocket() {
    if (fd_ >= 0) close(fd_);
    fd_ = -1;
    out_.clear();
  }

  std::string scheme_;
  Endpoint endpoint_;
  SensorInputOptions options_;
  State state_ = State::kIdle;
  int fd_ = -1;
  std::string out_;
  double delay_s_;
  double retry_at_ = 0.0;
  double connect_started_ = 0.0;
  double connected_at_ = 0.0;
  double last_scan_ = 0.0;
  bool have_scan_ = false;
  bool have_realtime_offset_ = false;
  double realtime_minus_mono_ = 0.0;  // [s]
};

// ---------------------------------------------------------------------------------------
// SCIP 2.0: QT, VV, PP, BM, MD; then one "99" reply per scan.

class Scip2Input final : public TcpSensorInput {
 public:
  Scip2Input(Endpoint endpoint, const SensorInputOptions& options, SensorEvents events)
      : TcpSensorInput("scip2", std::move(endpoint), options, std::move(events)),
        clock_(scip2::kTimestampModulus, 1e-3) {}

 private:
  // Each step sends one command and waits for its echo.
  enum class Step { kQuit, kVersion, kParameters, kLaserOn, kStart, kStreaming };

  void OnConnected(double now) override {
    parser_.Reset();
    clock_.Reset();
    step_ = Step::kQuit;
    // QT first: the sensor may still stream from a session it has not noticed was lost.
    Send("QT\n", now);
  }

  void OnBytes(std::string_view bytes, double now) override {
    // Into buffers kept from reply to reply (ReplyParser::Recycle): a scan's way from the
    // socket to the consumer allocates nothing once they have grown.
    parser_.Feed(bytes, &parsed_);
    for (const auto& e : parsed_.errors) InputError(e);
    for (scip2::Reply& reply : parsed_.replies) {
      if (!connected()) break;
      OnReply(reply, now);
    }
    parser_.Recycle(&parsed_);
  }

  void OnReply(const scip2::Reply& reply, double now) {
    const std::string_view cmd = std::string_view(reply.echo).substr(0, 2);
    switch (step_) {
      case Step::kQuit:
        if (cmd != "QT") return;  // left-overs of an earlier stream
        step_ = Step::kVersion;
        Send("VV\n", now);
        return;
      case Step::kVersion:
        if (cmd != "VV") return;
        if (reply.status != "00") return Lose("VV status " + reply.status, now);
        version_ = scip2::ParseFields(reply);
        step_ = Step::kParameters;
        Send("PP\n", now);
        return;
      case Step::kParameters: {
        if (cmd != "PP") return;
        auto params = scip2::ParseParameters(reply);
        if (!params) return Lose(params.error, now);
        params_ = std::move(*params.value);
        step_ = Step::kLaserOn;
        Send("BM\n", now);
        return;
      }
      case Step::kLaserOn:
        if (cmd != "BM") return;
        // "02": the laser was already on (a captured URG-04LX reply shows it).
        if (reply.status != "00" && reply.status != "02")
          return Lose("BM status " + reply.status, now);
        step_ = Step::kStart;
        Send(scip2::MdCommand(params_.amin, params_.amax), now);
        return;
      case Step::kStart:
        if (cmd != "MD") return;
        if (reply.status == "00") {
          step_ = Step::kStreaming;
          return;
        }
        if (reply.status != "99") return Lose("MD status " + reply.status, now);
        step_ = Step::kStreaming;  // the acknowledgement was lost; data is what counts
        [[fallthrough]];
      case Step::kStreaming:
        if (cmd != "MD") return InputError("unexpected reply '" + reply.echo.substr(0, 24) + "'");
        if (reply.status != "99")
          return Lose("MD status " + reply.status + " while streaming", now);
        OnScanReply(reply, now);
        return;
    }
  }

  void OnScanReply(const scip2::Reply& reply, double now) {
    if (const std::string error = scip2::DecodeMeasurement(reply, &measurement_); !error.empty())
      return InputError(error);
    const scip2::Measurement& m = measurement_;
    // scan_ holds the buffers the consumer handed back for the last one (SensorEvents).
    scip2::ToScan(m, params_, &scan_);
    const double sweep = static_cast<double>(m.end_step - m.start_step + 1) / params_.ares *
                         params_.scan_period();
    scan_.stamp = FirstBeamStamp(clock_, m.timestamp, now, sweep);
    beams_ = scan_.ranges.size();
    Deliver(std::move(scan_), now);
  }

  std::string DescribeDevice() const override {
    std::string model = params_.model;
    if (const std::size_t paren = model.find('('); paren != std::string::npos) model.resize(paren);
    if (model.empty()) return {};
    return model + ", " +
           std::to_string(beams_ ? beams_ : static_cast<std::size_t>(params_.beam_count())) +
           " beams";
  }

  scip2::ReplyParser parser_;
  scip2::ParseResult parsed_;      // this chunk's replies, recycled after each
  scip2::Measurement measurement_;  // the last scan's, its buffer reused
  Scan scan_;                       // the scan delivered next (see OnScanReply)
  SensorClock clock_;
  Step step_ = Step::kQuit;
  std::vector<std::pair<std::string, std::string>> version_;
  scip2::SensorParameters params_;
  std::size_t beams_ = 0;
};

// ---------------------------------------------------------------------------------------
// CoLa-A: `sEN LMDscandata 1`, then one `sSN LMDscandata` telegram per scan.

class ColaAInput final : public TcpSensorInput {
 public:
  ColaAInput(Endpoint endpoint, const SensorInputOptions& options, SensorEvents events)
      : TcpSensorInput("cola-a", std::move(endpoint), options, std::move(events)),
        clock_(4294967296.0, 1e-6) {}

 private:
  void OnConnected(double now) override {
    parser_.Reset();
    clock_.Reset();
    Send(cola_a::Frame("sEN LMDscandata 1"), now);
  }

  void OnBytes(std::string_view bytes, double now) override {
    // Into buffers kept from telegram to telegram (TelegramParser::Recycle, and the members
    // below): a scan's way from the socket to the consumer allocates nothing once they
    // have grown.
    parser_.Feed(bytes, &framed_);
    for (const auto& e : framed_.errors) InputError(e);
    for (const std::string& body : framed_.telegrams) {
      if (!connected()) break;
      OnTelegram(body, now);
    }
    parser_.Recycle(&framed_);
  }

  void OnTelegram(const std::string& body, double now) {
    cola_a::Tokenize(body, &tokens_);
    if (tokens_.empty()) return InputError("empty telegram");
    if (tokens_[0] == "sFA") return Lose("sensor error '" + body.substr(0, 40) + "'", now);
    if (tokens_.size() >= 2 && tokens_[1] == "LMDscandata" &&
        (tokens_[0] == "sSN" || tokens_[0] == "sRA")) {
      if (std::string e = cola_a::DecodeScanData(body, &data_, &tokens_); !e.empty())
        return InputError(e);
      // scan_ holds the buffers the consumer handed back for the last one (SensorEvents).
      if (std::string e = cola_a::ToScan(data_, {}, &scan_); !e.empty()) return InputError(e);
      double sweep = 0.0;
      if (data_.scan_frequency > 0) {
        const double fov_deg =
            static_cast<double>(scan_.ranges.size()) * RadToDeg(scan_.angle_increment);
        sweep = fov_deg / 360.0 / (data_.scan_frequency * 1e-2);
      }
      scan_.stamp = FirstBeamStamp(clock_, data_.time_since_startup_us, now, sweep);
      beams_ = scan_.ranges.size();
      Deliver(std::move(scan_), now);
      return;
    }
    // sEA LMDscandata 1 (the acknowledgement) and anything else the sensor volunteers.
  }

  std::string DescribeDevice() const override {
    return beams_ ? std::to_string(beams_) + " beams" : std::string();
  }

  cola_a::TelegramParser parser_;
  cola_a::FrameResult framed_;             // this chunk's telegrams, recycled after each
  std::vector<std::string_view> tokens_;  // of the telegram at hand
  cola_a::ScanData data_;                 // the last scan's, its channels reused
  Scan scan_;                             // the scan delivered next (see OnTelegram)
  SensorClock clock_;
  std::size_t beams_ = 0;
};

// ---------------------------------------------------------------------------------------
// Replay: a recording paced by its stamps on a timerfd.

/// `rate=max`: every scan is due at once (the gaps divided by infinity).
constexpr double kMaxRate = std::numeric_limits<double>::infinity();

class ReplayInput final : public SensorInput {
 public:
  ReplayInput(std::string path, double rate, bool loop, SensorEvents events)
      : events_(std::move(events)), path_(std::move(path)), rate_(rate), loop_(loop) {
    source_ = Open();  // a missing or unknown file fails at start-up, not in the loop
  }
  ~ReplayInput() override { CloseTimer(); }

  void Start(double now) override {
    if (started_) return;
    started_ = true;
    timer_fd_ = timerfd_create(CLOCK_MONOTONIC, TFD_NONBLOCK | TFD_CLOEXEC);
    if (timer_fd_ < 0) throw std::runtime_error("timerfd_create: " + ErrnoText(errno));
    has_pending_ = Read(&pending_);
    due_ = now;
    if (events_.on_connection) events_.on_connection(true, "replaying " + Describe());
    Pump(now);
  }

  int fd() const override { return timer_fd_; }

  void OnReadable(double now) override {
    std::uint64_t expirations = 0;
    if (timer_fd_ >= 0 && read(timer_fd_, &expirations, sizeof expirations) < 0) {
      // EAGAIN: a spurious wake-up; nothing to clear.
    }
    Pump(now);
  }

  void OnTick(double now) override { Pump(now); }

  void Stop() override {
    CloseTimer();
    ended_ = true;
  }

  std::string Describe() const override {
    std::ostringstream os;
    os << "replay:" << path_;
    if (rate_ == kMaxRate) os << " at maximum speed";
    else if (rate_ != 1.0) os << " at " << rate_ << "x";
    if (loop_) os << ", looping";
    if (beams_) os << " (" << beams_ << " beams)";
    return os.str();
  }

 private:
  static constexpr double kMaxGapS = 2.0;     // [s] recorded pauses longer than this are cut
  static constexpr double kMaxBehindS = 1.0;  // [s] later than this: re-base instead of bursting
  static constexpr int kMaxScansPerCall = 64;

  std::unique_ptr<ScanSource> Open() const { return OpenAnyScanSource(path_); }

  // The next record into *record, reusing its buffers; false at the end (a malformed
  // record ends the pass, reported).
  bool Read(LogRecord* record) {
    try {
      return source_->Next(record);
    } catch (const std::exception& e) {
      if (events_.on_input_error) events_.on_input_error(e.what());
      return false;
    }
  }

  void Pump(double now) {
    if (ended_ || !started_) return;
    if (now - due_ > kMaxBehindS) due_ = now;  // the loop was held up: no burst of old scans
    for (int i = 0; i < kMaxScansPerCall && !ended_ && now >= due_; ++i) {
      if (!has_pending_) {
        if (!Rewind()) return;
        continue;
      }
      // At rate=max the consumer sets the pace: its next OnTick resumes. No timer is armed
      // meanwhile (the scan is due already, the timer would fire at once, again and again).
      if (rate_ == kMaxRate && events_.ready_for_scan && !events_.ready_for_scan()) return;
      // The two records trade places, buffers and all: the next is read into the one
      // delivered last, whose scan buffers the consumer handed back (SensorEvents::on_scan).
      std::swap(current_, pending_);
      has_pending_ = Read(&pending_);
      ++delivered_in_pass_;
      beams_ = current_.scan.ranges.size();
      if (has_pending_) {
        const double gap = std::clamp(pending_.scan.stamp - current_.scan.stamp, 0.0, kMaxGapS);
        due_ += gap / rate_;
      } else {
        last_period_ = ScanPeriod(current_);
        due_ += last_period_ / rate_;
      }
      if (events_.on_scan) events_.on_scan(std::move(current_.scan));
    }
    Arm();
  }

  // At the end of a pass: start over, or end.
  bool Rewind() {
    if (!loop_ || delivered_in_pass_ == 0) {
      ended_ = true;
      CloseTimer();
      if (delivered_in_pass_ == 0 && loop_ && events_.on_input_error) {
        events_.on_input_error("replay:" + path_ + ": no scans in a pass; stopping");
      }
      if (events_.on_end) events_.on_end();
      return false;
    }
    try {
      source_ = Open();
    } catch (const std::exception& e) {
      if (events_.on_input_error) events_.on_input_error(e.what());
      delivered_in_pass_ = 0;
      return Rewind();
    }
    delivered_in_pass_ = 0;
    has_pending_ = Read(&pending_);
    if (has_pending_ && events_.on_restart) events_.on_restart();
    return true;
  }

  double ScanPeriod(const LogRecord& record) const {
    for (const SensorSpec& s : source_->sensors()) {
      if (s.name == record.sensor && s.scan_period > 0.0) return s.scan_period;
    }
    const auto sensors = source_->sensors();
    if (!sensors.empty() && sensors.front().scan_period > 0.0) return sensors.front().scan_period;
    return 0.1;
  }

  void Arm() {
    if (timer_fd_ < 0 || ended_) return;
    itimerspec spec{};
    double due = std::max(due_, 1e-6);  // an all-zero it_value would disarm the timer
    spec.it_value.tv_sec = static_cast<time_t>(due);
    spec.it_value.tv_nsec = static_cast<long>((due - std::floor(due)) * 1e9);
    timerfd_settime(timer_fd_, TFD_TIMER_ABSTIME, &spec, nullptr);
  }

  void CloseTimer() {
    if (timer_fd_ >= 0) close(timer_fd_);
    timer_fd_ = -1;
  }

  SensorEvents events_;
  std::string path_;
  double rate_;
  bool loop_;
  std::unique_ptr<ScanSource> source_;
  LogRecord pending_;   // the next record to deliver, when has_pending_
  bool has_pending_ = false;
  LogRecord current_;   // the record being delivered (its buffers are reused)
  int timer_fd_ = -1;
  bool started_ = false;
  bool ended_ = false;
  double due_ = 0.0;  // [s] CLOCK_MONOTONIC time the pending scan is due
  double last_period_ = 0.1;
  std::uint64_t delivered_in_pass_ = 0;
  std::size_t beams_ = 0;
};

// ---------------------------------------------------------------------------------------
// URI parsing.

[[noreturn]] void Bad(const std::string& uri, const std::string& why) {
  throw std::invalid_argument("input '" + uri + "': " + why);
}

/// A DNS name (RFC 1123 labels: letters, digits, inner hyphens, 1-63 each, 253 in all) or
/// an IPv4 address: what may stand before ":PORT". Checked before the resolver is asked, so
/// that "not a host" is a bad URI rather than a lookup that may wait for a name server.
bool IsHostName(std::string_view host) {
  if (host.empty() || host.size() > 253) return false;
  std::size_t label = 0;
  for (std::size_t i = 0; i < host.size(); ++i) {
    const char c = host[i];
    if (c == '.') {
      if (label == 0 || host[i - 1] == '-') return false;
      label = 0;
      continue;
    }
    const bool alnum = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9');
    if (!alnum && !(c == '-' && label > 0)) return false;
    if (++label > 63) return false;
  }
  return label > 0 && host.back() != '-';
}

Endpoint ParseEndpoint(const std::string& uri, std::string_view rest, int default_port) {
  Endpoint ep;
  std::string_view host = rest, port;
  // A ':' after the host: then the port must follow it.
  bool port_given = false;
  if (!rest.empty() && rest.front() == '[') {  // [v6]:port
    const std::size_t close_bracket = rest.find(']');
    if (close_bracket == std::string_view::npos) Bad(uri, "unterminated '[' in the host");
    host = rest.substr(1, close_bracket - 1);
    const std::string_view after = rest.substr(close_bracket + 1);
    if (!after.empty()) {
      if (after.front() != ':') Bad(uri, "expected ':PORT' after the host");
      port = after.substr(1);
      port_given = true;
    }
    in6_addr v6{};
    if (inet_pton(AF_INET6, std::string(host).c_str(), &v6) != 1) {
      Bad(uri, "'" + std::string(host) + "' in [...] is not an IPv6 address");
    }
  } else {
    if (const std::size_t colon = rest.rfind(':'); colon != std::string_view::npos) {
      host = rest.substr(0, colon);
      port = rest.substr(colon + 1);
      port_given = true;
    }
    if (!host.empty() && !IsHostName(host)) {
      Bad(uri, "'" + std::string(host) +
                   "' is not a host name or IPv4 address (an IPv6 "
                   "address goes in brackets: [::1]:PORT)");
    }
  }
  if (host.empty()) Bad(uri, "no host");
  ep.host = std::string(host);
  ep.port = default_port;
  if (port_given && port.empty()) Bad(uri, "no port after ':'");
  if (port_given) {
    const bool digits =
        port.size() <= 5 && port.find_first_not_of("0123456789") == std::string_view::npos;
    if (!digits) Bad(uri, "port '" + std::string(port) + "' is not a number in 1-65535");
    ep.port = std::stoi(std::string(port));
  }
  if (ep.port <= 0 || ep.port > 65535)
    Bad(uri, "port " + std::to_string(ep.port) + " out of range (1-65535)");
  // Resolved once, here, at start-up: the loop never waits for a name server.
  addrinfo hints{};
  hints.ai_family = AF_UNSPEC;
  hints.ai_socktype = SOCK_STREAM;
  hints.ai_flags = AI_NUMERICSERV;
  addrinfo* found = nullptr;
  const int rc = getaddrinfo(ep.host.c_str(), std::to_string(ep.port).c_str(), &hints, &found);
  if (rc != 0 || found == nullptr)
    Bad(uri, "cannot resolve '" + ep.host + "': " + gai_strerror(rc));
  std::memcpy(&ep.addr, found->ai_addr, found->ai_addrlen);
  ep.addr_len = found->ai_addrlen;
  freeaddrinfo(found);
  return ep;
}

std::unique_ptr<SensorInput> MakeReplay(const std::string& uri, std::string_view rest,
                                        SensorEvents events) {
  std::string_view path = rest, query;
  if (const std::size_t q = rest.rfind('?'); q != std::string_view::npos) {
    path = rest.substr(0, q);
    query = rest.substr(q + 1);
  }
  if (path.rfind("//", 0) == 0) path.remove_prefix(2);  // replay:///abs/path
  if (path.empty()) Bad(uri, "no path");
  double rate = 1.0;
  bool loop = false;
  while (!query.empty()) {
    const std::size_t amp = query.find('&');
    const std::string_view item = query.substr(0, amp);
    query = amp == std::string_view::npos ? std::string_view() : query.substr(amp + 1);
    const std::size_t eq = item.find('=');
    const std::string key(item.substr(0, eq));
    const std::string value(eq == std::string_view::npos ? "" : item.substr(eq + 1));
    if (key == "rate") {
      if (value == "max") {
        rate = kMaxRate;
        continue;
      }
      char* end = nullptr;
      rate = std::strtod(value.c_str(), &end);
      if (value.empty() || *end != '\0' || !(rate > 0.0) || !std::isfinite(rate)) {
        Bad(uri, "rate must be a positive number or max, got '" + value + "'");
      }
    } else if (key == "loop") {
      if (value == "1" || value == "true" || value.empty()) {
        loop = true;
      } else if (value == "0" || value == "false") {
        loop = false;
      } else {
        Bad(uri, "loop must be 0 or 1, got '" + value + "'");
      }
    } else {
      Bad(uri, "unknown parameter '" + key + "' (expected rate, loop)");
    }
  }
  return std::make_unique<ReplayInput>(std::string(path), rate, loop, std::move(events));
}

}  // namespace

std::unique_ptr<SensorInput> MakeSensorInput(const std::string& uri,
                                             const SensorInputOptions& options,
                                             SensorEvents events) {
  if (!(options.reconnect_min_s > 0.0) || options.reconnect_max_s < options.reconnect_min_s ||
      !(options.stale_timeout_s > 0.0) || !(options.connect_timeout_s > 0.0)) {
    throw std::invalid_argument(
        "sensor input options: need reconnect_min_s > 0, reconnect_max_s >= reconnect_min_s, "
        "stale_timeout_s > 0, connect_timeout_s > 0");
  }
  const std::string_view u = uri;
  if (u.rfind("replay:", 0) == 0) return MakeReplay(uri, u.substr(7), std::move(events));
  if (u.rfind("scip2://", 0) == 0) {
    return std::make_unique<Scip2Input>(ParseEndpoint(uri, u.substr(8), scip2::kDefaultPort),
                                        options, std::move(events));
  }
  if (u.rfind("cola-a://", 0) == 0) {
    return std::make_unique<ColaAInput>(ParseEndpoint(uri, u.substr(9), cola_a::kDefaultPort),
                                        options, std::move(events));
  }
  Bad(uri, "unknown scheme (expected replay:PATH, scip2://HOST:PORT or cola-a://HOST:PORT)");
}

}  // namespace rackdet
