// The daemon integration tests' harness, shared by daemon_test and daemon_fault_test: a
// temporary directory, the daemon as a child process (through RACKDET_TEST_EMULATOR when
// cross-built), and a protocol client with bounded waits. Every wait bounds a failure only;
// none is a pass criterion. Test-only: included by one test source per executable.
#pragma once

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <spawn.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <memory>
#include <optional>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

#include "rackdet/protocol/json.h"

extern char** environ;

namespace rackdet::testing {

namespace fs = std::filesystem;
using daemon::JsonValue;

// Under qemu everything is 10-30x slower; these bound failures only, never success.
constexpr double kWaitS = 20.0;

double Now() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

std::string ReadFile(const std::string& path) {
  std::ifstream in(path);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

void WriteFile(const std::string& path, const std::string& text) {
  std::ofstream out(path);
  out << text;
}

class TempDir {
 public:
  TempDir() {
    char tmpl[] = "/tmp/rackdetd-test-XXXXXX";
    path_ = ::mkdtemp(tmpl);
  }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(path_, ec);
  }
  const std::string& path() const { return path_; }
  std::string operator/(const std::string& name) const { return path_ + "/" + name; }

 private:
  std::string path_;
};

/// A daemon child process; killed (SIGKILL) by the destructor if still running.
class DaemonProcess {
 public:
  /// `launcher`: a host program put before the (emulator and) binary, e.g. prlimit and its
  /// options.
  DaemonProcess(const std::string& binary, const std::vector<std::string>& args, const std::string& log_path,
                const std::vector<std::string>& extra_env = {}, const std::vector<std::string>& launcher = {}) {
    std::vector<std::string> argv_s = launcher;
    const std::string emulator = RACKDET_TEST_EMULATOR;
    if (!emulator.empty()) argv_s.push_back(emulator);
    argv_s.push_back(binary);
    argv_s.insert(argv_s.end(), args.begin(), args.end());
    std::vector<char*> argv;
    for (auto& a : argv_s) argv.push_back(a.data());
    argv.push_back(nullptr);
    std::vector<std::string> env_s;
    for (char** e = environ; *e; ++e) {
      if (std::strncmp(*e, "NOTIFY_SOCKET=", 14) && std::strncmp(*e, "RACKDET_FAKE_", 13)) env_s.push_back(*e);
    }
    env_s.insert(env_s.end(), extra_env.begin(), extra_env.end());
    std::vector<char*> envp;
    for (auto& e : env_s) envp.push_back(e.data());
    envp.push_back(nullptr);
    posix_spawn_file_actions_t actions;
    posix_spawn_file_actions_init(&actions);
    posix_spawn_file_actions_addopen(&actions, 1, log_path.c_str(), O_WRONLY | O_CREAT | O_APPEND, 0644);
    posix_spawn_file_actions_addopen(&actions, 2, log_path.c_str(), O_WRONLY | O_CREAT | O_APPEND, 0644);
    // The test runner may block signals; the child starts with a clean mask.
    posix_spawnattr_t attr;
    posix_spawnattr_init(&attr);
    sigset_t empty;
    sigemptyset(&empty);
    posix_spawnattr_setsigmask(&attr, &empty);
    posix_spawnattr_setflags(&attr, POSIX_SPAWN_SETSIGMASK);
    const std::string exe = argv_s[0];
    if (posix_spawn(&pid_, exe.c_str(), &actions, &attr, argv.data(), envp.data()) != 0) pid_ = -1;
    posix_spawn_file_actions_destroy(&actions);
    posix_spawnattr_destroy(&attr);
  }
  ~DaemonProcess() {
    if (pid_ > 0 && !exited_) {
      ::kill(pid_, SIGKILL);
      int status = 0;
      ::waitpid(pid_, &status, 0);
    }
  }
  bool started() const { return pid_ > 0; }
  void Signal(int sig) { ::kill(pid_, sig); }
  /// The exit code, or nullopt if still running after `timeout_s` (or killed by a signal: -sig).
  std::optional<int> WaitExit(double timeout_s = kWaitS) {
    const double end = Now() + timeout_s;
    while (Now() < end) {
      int status = 0;
      const pid_t r = ::waitpid(pid_, &status, WNOHANG);
      if (r == pid_) {
        exited_ = true;
        return WIFEXITED(status) ? WEXITSTATUS(status) : -WTERMSIG(status);
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
    return std::nullopt;
  }

 private:
  pid_t pid_ = -1;
  bool exited_ = false;
};

/// A protocol client: line reader with bounded waits.
class Client {
 public:
  /// Connects, retrying until the daemon listens (or the deadline).
  explicit Client(const std::string& socket_path, double timeout_s = kWaitS) {
    const double end = Now() + timeout_s;
    sockaddr_un addr{};
    addr.sun_family = AF_UNIX;
    std::strncpy(addr.sun_path, socket_path.c_str(), sizeof addr.sun_path - 1);
    while (Now() < end) {
      fd_ = ::socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
      if (::connect(fd_, reinterpret_cast<sockaddr*>(&addr), sizeof addr) == 0) return;
      ::close(fd_);
      fd_ = -1;
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
  }
  ~Client() {
    if (fd_ >= 0) ::close(fd_);
  }
  bool connected() const { return fd_ >= 0; }
  int fd() const { return fd_; }

  void Send(const std::string& line) {
    const std::string s = line + "\n";
    std::size_t off = 0;
    while (off < s.size()) {
      const ssize_t n = ::send(fd_, s.data() + off, s.size() - off, MSG_NOSIGNAL);
      if (n <= 0) return;
      off += static_cast<std::size_t>(n);
    }
  }

  /// The next line, or nullopt on timeout or end of stream.
  std::optional<std::string> ReadLine(double timeout_s = kWaitS) {
    const double end = Now() + timeout_s;
    for (;;) {
      if (const auto nl = buf_.find('\n'); nl != std::string::npos) {
        std::string line = buf_.substr(0, nl);
        buf_.erase(0, nl + 1);
        return line;
      }
      const double left = end - Now();
      if (left <= 0 || eof_) return std::nullopt;
      pollfd p{fd_, POLLIN, 0};
      if (::poll(&p, 1, static_cast<int>(left * 1000) + 1) <= 0) continue;
      char tmp[65536];
      const ssize_t n = ::recv(fd_, tmp, sizeof tmp, 0);
      if (n <= 0) {
        eof_ = true;
        continue;
      }
      buf_.append(tmp, static_cast<std::size_t>(n));
    }
  }

  /// The next message (parsed), or nullopt.
  std::optional<JsonValue> Read(double timeout_s = kWaitS) {
    const auto line = ReadLine(timeout_s);
    if (!line) return std::nullopt;
    auto parsed = daemon::ParseJson(*line);
    EXPECT_TRUE(parsed.value) << "not JSON: " << *line << " (" << parsed.error << ")";
    return parsed.value;
  }

  /// Reads until a message satisfies `pred`; other messages go to `skipped` if given.
  std::optional<JsonValue> ReadUntil(const std::function<bool(const JsonValue&)>& pred, double timeout_s = kWaitS,
                                     std::vector<JsonValue>* skipped = nullptr) {
    const double end = Now() + timeout_s;
    while (Now() < end) {
      auto m = Read(end - Now());
      if (!m) return std::nullopt;
      if (pred(*m)) return m;
      if (skipped) skipped->push_back(*m);
    }
    return std::nullopt;
  }

  std::optional<JsonValue> Reply(const std::string& id, double timeout_s = kWaitS) {
    return ReadUntil(
        [&](const JsonValue& m) {
          const JsonValue* t = m.Find("type");
          const JsonValue* i = m.Find("id");
          return t && t->as_string() == "reply" && i && i->is_string() && i->as_string() == id;
        },
        timeout_s);
  }

 private:
  int fd_ = -1;
  std::string buf_;
  bool eof_ = false;
};

std::string Type(const JsonValue& m) {
  const JsonValue* t = m.Find("type");
  return t && t->is_string() ? t->as_string() : "";
}
bool IsDetection(const JsonValue& m) { return Type(m) == "detection"; }
bool IsStatus(const JsonValue& m, const std::string& event) {
  const JsonValue* e = m.Find("event");
  return Type(m) == "status" && e && e->as_string() == event;
}
double Num(const JsonValue& m, const std::string& key) {
  const JsonValue* v = m.Find(key);
  return v && v->is_number() ? v->as_number() : std::nan("");
}

/// The test environment: a temp dir with a socket path, a config file and a log file.
class DaemonFixture : public ::testing::Test {
 protected:
  void SetUp() override {
    socket_ = dir_ / "d.sock";
    config_ = dir_ / "rackdetd.toml";
    log_ = dir_ / "daemon.log";
  }
  void TearDown() override {
    if (HasFailure()) std::fprintf(stderr, "--- daemon log:\n%s---\n", ReadFile(log_).c_str());
  }

  std::string ConfigText(const std::string& input, const std::string& extra = "") const {
    return "[input]\nuri = \"" + input + "\"\n[output]\nsocket = \"" + socket_ +
           "\"\nstatus_interval_s = 0\n" + extra;
  }

  std::unique_ptr<DaemonProcess> Start(const std::string& config_text, const std::vector<std::string>& env = {},
                                       const std::vector<std::string>& extra_args = {}) {
    WriteFile(config_, config_text);
    std::vector<std::string> args = {"--config", config_};
    args.insert(args.end(), extra_args.begin(), extra_args.end());
    auto d = std::make_unique<DaemonProcess>(RACKDET_FAKE_DAEMON_BINARY, args, log_, env);
    EXPECT_TRUE(d->started());
    return d;
  }

  TempDir dir_;
  std::string socket_, config_, log_;
};

}  // namespace rackdet::testing
