// ParseJson on nlohmann-json's SAX parser. The library does the lexing and the grammar
// (RFC 8259, UTF-8 validated, no comments); this file adds what the protocol asks beyond
// it: a depth limit, duplicate keys rejected, no byte order mark, and byte offsets for
// every error. Values are built straight into JsonValue (no nlohmann::json in between).
#include <cstddef>
#include <iterator>
#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "rackdet/protocol/json.h"

namespace rackdet::daemon {

namespace {

using Json = nlohmann::json;

/// A byte iterator that counts what the lexer has fetched: the SAX callbacks learn where
/// the parser is from it (nlohmann 3.11 tells a position only to parse_error).
class CountingIterator {
 public:
  using iterator_category = std::forward_iterator_tag;
  using value_type = char;
  using difference_type = std::ptrdiff_t;
  using pointer = const char*;
  using reference = const char&;

  CountingIterator(const char* p, std::size_t* fetched) : p_(p), fetched_(fetched) {}
  reference operator*() const { return *p_; }
  CountingIterator& operator++() {
    ++p_;
    ++*fetched_;
    return *this;
  }
  CountingIterator operator++(int) {
    CountingIterator before = *this;
    ++*this;
    return before;
  }
  bool operator==(const CountingIterator& o) const { return p_ == o.p_; }
  bool operator!=(const CountingIterator& o) const { return p_ != o.p_; }

 private:
  const char* p_;
  std::size_t* fetched_;  ///< bytes handed to the lexer so far
};

/// nlohmann's messages read "[json.exception.parse_error.101] parse error at line 1,
/// column 5: syntax error while parsing value - ..."; the offset is reported apart, so
/// only the part after the position is kept.
std::string DescribeError(const Json::exception& ex) {
  std::string_view what = ex.what();
  if (const std::size_t tag = what.find("] "); tag != std::string_view::npos)
    what.remove_prefix(tag + 2);
  if (what.substr(0, 11) == "parse error") {
    if (const std::size_t colon = what.find(": "); colon != std::string_view::npos)
      what.remove_prefix(colon + 2);
  }
  return std::string(what);
}

/// The SAX handler: a stack of open containers; a finished value goes into the innermost.
class TreeBuilder {
 public:
  TreeBuilder(std::string_view text, const std::size_t* fetched, int max_depth)
      : text_(text), fetched_(fetched), max_depth_(max_depth) {
    open_.reserve(8);  // requests nest two deep
  }

  bool null() { return Add(JsonValue::Null()); }
  bool boolean(bool b) { return Add(JsonValue::Bool(b)); }
  // The lexer gives negative integers here; "-0" is the only one that is 0.
  bool number_integer(Json::number_integer_t i) {
    return Add(JsonValue::Number(i == 0 ? -0.0 : static_cast<double>(i)));
  }
  bool number_unsigned(Json::number_unsigned_t u) {
    return Add(JsonValue::Number(static_cast<double>(u)));
  }
  // Overflow (1e400) never gets here: nlohmann's parser reports non-finite numbers.
  bool number_float(Json::number_float_t d, const std::string& /*text*/) {
    return Add(JsonValue::Number(d));
  }
  bool string(std::string& s) { return Add(JsonValue::String(std::move(s))); }
  bool binary(Json::binary_t& /*bytes*/) { return false; }  // only in binary formats

  bool start_object(std::size_t /*size*/) { return Open(true); }
  bool start_array(std::size_t /*size*/) { return Open(false); }
  bool end_object() { return Close(JsonValue::Object(std::move(open_.back().members))); }
  bool end_array() { return Close(JsonValue::Array(std::move(open_.back().items))); }

  bool key(std::string& k) {
    // The member is made now, its value filled in when it is read: one lookup per key.
    const auto [it, added] = open_.back().members.try_emplace(std::move(k));
    if (!added) {
      return Fail(OpeningQuote(*fetched_ - 1),
                  "duplicate key \"" + it->first + "\" (keys must be unique)");
    }
    open_.back().member = &it->second;
    return true;
  }

  bool parse_error(std::size_t position, const std::string& /*last_token*/,
                   const Json::exception& ex) {
    // `position` counts the bytes the lexer read, the end of the input as one more. A token
    // it could not read ("...; last read: '...'") is reported at its offending byte, the
    // last one read; a valid token out of place, or a number out of range, at its first.
    std::string message = DescribeError(ex);
    std::size_t offset = position > 0 ? position - 1 : 0;
    if (position > 0 && position <= text_.size() &&
        message.find("; last read: '") == std::string::npos) {
      offset = TokenStart(position);
    }
    return Fail(offset, std::move(message));
  }

  /// Records the first error only: the later ones follow from it.
  bool Fail(std::size_t offset, std::string message) {
    if (error_.empty()) {
      error_ = std::move(message);
      error_offset_ = offset;
    }
    return false;
  }

  JsonParseResult Result(bool ok) {
    JsonParseResult r;
    if (ok && error_.empty()) {
      r.value = std::move(root_);
    } else {
      r.error = error_.empty() ? std::string("a JSON value") : std::move(error_);
      r.offset = error_offset_ > text_.size() ? text_.size() : error_offset_;
    }
    return r;
  }

 private:
  struct Frame {
    bool is_object = false;
    JsonValue* member = nullptr;               ///< objects: where the value to come goes
    std::map<std::string, JsonValue> members;  ///< objects
    std::vector<JsonValue> items;              ///< arrays
  };

  bool Open(bool is_object) {
    // The lexer has just fetched the '{' or '['.
    if (static_cast<int>(open_.size()) >= max_depth_) {
      return Fail(*fetched_ - 1, "nesting deeper than the limit of " + std::to_string(max_depth_));
    }
    open_.emplace_back();
    open_.back().is_object = is_object;
    return true;
  }

  bool Close(JsonValue v) {
    open_.pop_back();
    return Add(std::move(v));
  }

  bool Add(JsonValue v) {
    if (open_.empty()) {
      root_ = std::move(v);
    } else if (Frame& f = open_.back(); f.is_object) {
      *f.member = std::move(v);
    } else {
      f.items.push_back(std::move(v));
    }
    return true;
  }

  /// The opening quote of the string whose closing quote is at `close`: inside a valid
  /// string a '"' is always preceded by an odd run of '\\'.
  std::size_t OpeningQuote(std::size_t close) const {
    for (std::size_t i = close; i > 0;) {
      --i;
      if (text_[i] != '"') continue;
      std::size_t slashes = 0;
      while (slashes < i && text_[i - 1 - slashes] == '\\') ++slashes;
      if (slashes % 2 == 0) return i;
    }
    return 0;
  }

  /// First byte of the valid token that ends before `end`: a string, a number, a literal
  /// (true, false, null) or one structural character.
  std::size_t TokenStart(std::size_t end) const {
    const auto in_word = [](char c) {
      return (c >= '0' && c <= '9') || (c >= 'a' && c <= 'z') || c == 'E' || c == '+' || c == '-' ||
             c == '.';
    };
    std::size_t i = end - 1;
    if (text_[i] == '"') return OpeningQuote(i);
    while (i > 0 && in_word(text_[i]) && in_word(text_[i - 1])) --i;
    return i;
  }

  std::string_view text_;
  const std::size_t* fetched_;
  int max_depth_;
  std::vector<Frame> open_;
  JsonValue root_;
  std::string error_;
  std::size_t error_offset_ = 0;
};

}  // namespace

JsonParseResult ParseJson(std::string_view text, int max_depth) {
  std::size_t fetched = 0;
  TreeBuilder builder(text, &fetched, max_depth);
  // nlohmann skips a byte order mark; RFC 8259 lets a parser reject it, and the protocol's
  // lines never carry one.
  if (text.substr(0, 3) == "\xEF\xBB\xBF") {
    builder.Fail(0, "a byte order mark (JSON text starts with its value)");
    return builder.Result(false);
  }
  const CountingIterator begin(text.data(), &fetched);
  const CountingIterator end(text.data() + text.size(), &fetched);
  const bool ok =
      Json::sax_parse(begin, end, &builder, nlohmann::json::input_format_t::json, /*strict=*/true,
                      /*ignore_comments=*/false);
  // nlohmann's lexer takes a NUL byte for the end of the input, so "{}\0..." would pass. No
  // valid JSON text holds one (outside strings it is no token, inside one a control
  // character): a text accepted with one ended at it.
  if (ok) {
    if (const std::size_t nul = text.find('\0'); nul != std::string_view::npos) {
      builder.Fail(nul, "end of input after the value, not a NUL byte");
    }
  }
  return builder.Result(ok);
}

}  // namespace rackdet::daemon
