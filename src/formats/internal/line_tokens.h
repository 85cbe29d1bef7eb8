// The tokens of one line of a keyword-per-line text format (rack models, reference views):
// typed reads that fail with FormatError naming the file, the line and what was expected.
#pragma once

#include <charconv>
#include <cmath>
#include <cstdint>
#include <sstream>
#include <string>
#include <system_error>
#include <vector>

#include "rackdet/formats/scan_log.h"  // FormatError

namespace rackdet::internal {

class LineTokens {
 public:
  /// `source` must outlive this object.
  LineTokens(const std::string& source, std::uint64_t line, const std::string& text)
      : source_(source), line_(line) {
    std::istringstream ss(text);
    std::string tok;
    while (ss >> tok) tokens_.push_back(tok);
  }

  [[noreturn]] void Fail(const std::string& what) const { throw FormatError(source_, line_, what); }

  bool empty() const { return tokens_.empty(); }
  std::size_t size() const { return tokens_.size(); }
  const std::string& keyword() const { return tokens_.front(); }

  const std::string& Word(const char* what) {
    if (next_ >= tokens_.size()) Fail(std::string("expected ") + what + ", got the end of the line");
    return tokens_[next_++];
  }
  double Number(const char* what) {
    const std::string& tok = Word(what);
    const char* first = tok.data();
    const char* last = tok.data() + tok.size();
    if (first < last && *first == '+') ++first;
    double v = 0.0;
    const auto [ptr, ec] = std::from_chars(first, last, v);
    if (ec != std::errc() || ptr != last || !std::isfinite(v)) {
      Fail(std::string("expected ") + what + " (a finite number), got '" + tok + "'");
    }
    return v;
  }
  double Positive(const char* what) {
    const double v = Number(what);
    if (v <= 0.0) Fail(std::string(what) + " must be > 0, got " + tokens_[next_ - 1]);
    return v;
  }
  long Count(const char* what) {
    const std::string& tok = Word(what);
    long v = 0;
    const auto [ptr, ec] = std::from_chars(tok.data(), tok.data() + tok.size(), v);
    if (ec != std::errc() || ptr != tok.data() + tok.size() || v < 1) {
      Fail(std::string("expected ") + what + " (an integer >= 1), got '" + tok + "'");
    }
    return v;
  }
  /// Fails if anything follows the fields read so far.
  void End() {
    if (next_ < tokens_.size()) {
      Fail("unexpected '" + tokens_[next_] + "' after the last field of the " + keyword() + " line");
    }
  }

 private:
  const std::string& source_;
  std::uint64_t line_;
  std::vector<std::string> tokens_;
  std::size_t next_ = 1;  // tokens_[0] is the keyword
};

}  // namespace rackdet::internal
