// The tokens of one line of a keyword-per-line text format (rack models, reference views,
// cascades): typed reads that fail with FormatError naming the file, the line and what was
// expected. Tokens are views into the line, split lazily: no allocation per line, so the
// ~7000-line reference files parse in a few instructions per byte.
#pragma once

#include <charconv>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <istream>
#include <string>
#include <string_view>
#include <system_error>

#include "rackdet/formats/scan_log.h"  // FormatError

namespace rackdet::internal {

/// The white space of the "C" locale, which `istream >> std::string` splits on.
/// (' ' and '\t' '\n' '\v' '\f' '\r', which are consecutive: two compares, not six.)
constexpr bool IsBlank(char c) {
  return c == ' ' || static_cast<unsigned char>(c - '\t') <= '\r' - '\t';
}
static_assert('\n' == '\t' + 1 && '\v' == '\t' + 2 && '\f' == '\t' + 3 && '\r' == '\t' + 4);

/// Appends the rest of `in` to `text`.
inline void ReadAll(std::istream& in, std::string* text) {
  char chunk[1 << 14];
  while (in) {
    in.read(chunk, sizeof chunk);
    text->append(chunk, static_cast<std::size_t>(in.gcount()));
  }
}

/// The lines of a text, as std::getline gives them: split at '\n', the last one kept if it
/// does not end in '\n'; a trailing '\r' (CRLF files) is dropped.
class Lines {
 public:
  explicit Lines(std::string_view text) : text_(text) {}
  bool Next(std::string_view* line) {
    if (pos_ >= text_.size()) return false;
    const std::size_t nl = text_.find('\n', pos_);
    const std::size_t end = nl == std::string_view::npos ? text_.size() : nl;
    *line = text_.substr(pos_, end - pos_);
    pos_ = nl == std::string_view::npos ? text_.size() : nl + 1;
    if (!line->empty() && line->back() == '\r') line->remove_suffix(1);
    ++number_;
    return true;
  }
  std::uint64_t number() const { return number_; }  ///< 1-based, of the last line returned

 private:
  std::string_view text_;
  std::size_t pos_ = 0;
  std::uint64_t number_ = 0;
};

class LineTokens {
 public:
  /// `source` and the text `line` views must outlive this object.
  LineTokens(const std::string& source, std::uint64_t line, std::string_view text)
      : source_(source), line_(line), rest_(text) {
    keyword_ = Take();
  }

  [[noreturn]] void Fail(const std::string& what) const { throw FormatError(source_, line_, what); }

  bool empty() const { return keyword_.empty(); }
  /// True if tokens remain after those read so far.
  bool HasMore() const { return !Peek().empty(); }
  std::string_view keyword() const { return keyword_; }

  std::string_view Word(const char* what) {
    const std::string_view tok = Take();
    if (tok.empty()) Fail(std::string("expected ") + what + ", got the end of the line");
    last_ = tok;
    return tok;
  }
  double Number(const char* what) {
    const std::string_view tok = Word(what);
    const char* first = tok.data();
    const char* last = tok.data() + tok.size();
    if (first < last && *first == '+') ++first;
    double v = 0.0;
    const auto [ptr, ec] = std::from_chars(first, last, v);
    if (ec != std::errc() || ptr != last || !std::isfinite(v)) {
      Fail(std::string("expected ") + what + " (a finite number), got '" + std::string(tok) + "'");
    }
    return v;
  }
  double Positive(const char* what) {
    const double v = Number(what);
    if (v <= 0.0) Fail(std::string(what) + " must be > 0, got " + std::string(last_));
    return v;
  }
  long Count(const char* what) {
    const std::string_view tok = Word(what);
    long v = 0;
    const auto [ptr, ec] = std::from_chars(tok.data(), tok.data() + tok.size(), v);
    if (ec != std::errc() || ptr != tok.data() + tok.size() || v < 1) {
      Fail(std::string("expected ") + what + " (an integer >= 1), got '" + std::string(tok) + "'");
    }
    return v;
  }
  /// Fails if anything follows the fields read so far.
  void End() {
    const std::string_view next = Peek();
    if (!next.empty()) {
      Fail("unexpected '" + std::string(next) + "' after the last field of the " +
           std::string(keyword_) + " line");
    }
  }

 private:
  /// The next token of rest_ without consuming it (empty at the end of the line).
  std::string_view Peek() const {
    std::size_t b = 0;
    while (b < rest_.size() && IsBlank(rest_[b])) ++b;
    std::size_t e = b;
    while (e < rest_.size() && !IsBlank(rest_[e])) ++e;
    return rest_.substr(b, e - b);
  }
  std::string_view Take() {
    const std::string_view tok = Peek();
    rest_.remove_prefix(static_cast<std::size_t>(tok.data() + tok.size() - rest_.data()));
    return tok;
  }

  const std::string& source_;
  std::uint64_t line_;
  std::string_view rest_;     // the line after the tokens read so far
  std::string_view keyword_;  // the first token (empty: a blank line)
  std::string_view last_;     // the token read last
};

}  // namespace rackdet::internal
