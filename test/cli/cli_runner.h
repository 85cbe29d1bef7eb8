// Runs the built `rackdet` binary for the end-to-end tests (test/cli/): its exit code,
// stdout and stderr, and a fresh directory per test. RACKDET_CLI_BINARY is the binary.
//
// To add a case: build inputs in TestDir(), call RunCli({"command", args...}) and assert on
// the CliResult. RunCli never goes through a shell, so arguments need no quoting.
#pragma once

#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <fcntl.h>
#include <filesystem>
#include <fstream>
#include <map>
#include <ostream>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>

extern char** environ;

namespace rackdet::testing {

namespace fs = std::filesystem;

struct CliResult {
  int exit_code = -1;  ///< the process's exit status; 128 + N when killed by signal N
  std::string out, err;
};

inline std::ostream& operator<<(std::ostream& os, const CliResult& r) {
  return os << "exit " << r.exit_code << "\n--- stdout\n" << r.out << "--- stderr\n" << r.err;
}

inline std::string Slurp(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  std::ostringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

/// A fresh directory for the current test.
inline fs::path TestDir() {
  const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
  const fs::path dir = fs::path(::testing::TempDir()) / "rackdet_cli_test" /
                       (std::string(info->test_suite_name()) + "." + info->name());
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

/// How to start the binary: directly, or through qemu when this test is an ARM build run
/// under qemu-user on another machine (no binfmt_misc registration is assumed there).
inline std::vector<std::string> Launcher() {
  if (const char* emu = std::getenv("RACKDET_CLI_EMULATOR"); emu != nullptr && *emu != '\0') return {emu};
#if defined(__arm__) || defined(__aarch64__)
  for (const char* q : {"/usr/bin/qemu-arm-static", "/usr/bin/qemu-arm"}) {
    if (::access(q, X_OK) == 0) return {q};
  }
#endif
  return {};
}

/// Runs `rackdet args...` with extra environment variables (an empty value unsets one),
/// capturing stdout and stderr through files.
inline CliResult RunCli(const std::vector<std::string>& args, const std::map<std::string, std::string>& env = {}) {
  const fs::path dir = fs::path(::testing::TempDir()) / "rackdet_cli_test";
  fs::create_directories(dir);
  const std::string out_path = (dir / ("stdout." + std::to_string(::getpid()))).string();
  const std::string err_path = (dir / ("stderr." + std::to_string(::getpid()))).string();

  std::vector<std::string> argv_s = Launcher();
  argv_s.push_back(RACKDET_CLI_BINARY);
  argv_s.insert(argv_s.end(), args.begin(), args.end());
  std::vector<char*> argv;
  for (std::string& a : argv_s) argv.push_back(a.data());
  argv.push_back(nullptr);

  std::vector<std::string> env_s;
  for (char** e = environ; *e != nullptr; ++e) {
    const std::string kv = *e;
    if (!env.count(kv.substr(0, kv.find('=')))) env_s.push_back(kv);
  }
  for (const auto& [k, v] : env) {
    if (!v.empty()) env_s.push_back(k + "=" + v);
  }
  std::vector<char*> envp;
  for (std::string& e : env_s) envp.push_back(e.data());
  envp.push_back(nullptr);

  CliResult r;
  const pid_t pid = ::fork();
  if (pid < 0) {
    r.err = std::string("fork failed: ") + std::strerror(errno);
    return r;
  }
  if (pid == 0) {
    const int o = ::open(out_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    const int e = ::open(err_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    if (o < 0 || e < 0) ::_exit(126);
    ::dup2(o, 1);
    ::dup2(e, 2);
    ::execve(argv[0], argv.data(), envp.data());
    ::_exit(127);  // exec failed
  }
  int status = 0;
  while (::waitpid(pid, &status, 0) < 0 && errno == EINTR) {
  }
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
  r.out = Slurp(out_path);
  r.err = Slurp(err_path);
  return r;
}

inline bool Contains(const std::string& s, const std::string& part) { return s.find(part) != std::string::npos; }

}  // namespace rackdet::testing
