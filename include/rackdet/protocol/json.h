// A strict JSON reader (RFC 8259) for the daemon's requests, and a writer for its
// messages. Requests are small flat objects, so values are plain trees; numbers are doubles.
// The reader is nlohmann-json's parser (an implementation detail: this header does not
// include it); the writer is our own, for its number format (README, "Socket JSON").
//
// Contract: stateless apart from the values themselves; safe to use from any thread.
#pragma once

#include <cstddef>
#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace rackdet::daemon {

/// One JSON value. Objects keep their keys sorted (duplicates are a parse error).
class JsonValue {
 public:
  enum class Type { kNull, kBool, kNumber, kString, kArray, kObject };

  JsonValue() = default;
  static JsonValue Null() { return {}; }
  static JsonValue Bool(bool b);
  static JsonValue Number(double d);
  static JsonValue String(std::string s);
  static JsonValue Array(std::vector<JsonValue> items);
  static JsonValue Object(std::map<std::string, JsonValue> members);

  Type type() const { return type_; }
  bool is_null() const { return type_ == Type::kNull; }
  bool is_bool() const { return type_ == Type::kBool; }
  bool is_number() const { return type_ == Type::kNumber; }
  bool is_string() const { return type_ == Type::kString; }
  bool is_array() const { return type_ == Type::kArray; }
  bool is_object() const { return type_ == Type::kObject; }

  bool as_bool() const { return bool_; }
  double as_number() const { return number_; }
  const std::string& as_string() const { return string_; }
  const std::vector<JsonValue>& as_array() const { return array_; }
  const std::map<std::string, JsonValue>& as_object() const { return object_; }

  /// Member of an object, or nullptr (also for a non-object).
  const JsonValue* Find(const std::string& key) const;

 private:
  Type type_ = Type::kNull;
  bool bool_ = false;
  double number_ = 0.0;
  std::string string_;
  std::vector<JsonValue> array_;
  std::map<std::string, JsonValue> object_;
};

struct JsonParseResult {
  std::optional<JsonValue> value;  ///< set on success
  std::string error;               ///< on failure: what was expected
  std::size_t offset = 0;          ///< on failure: byte offset of the error
};

/// Parses exactly one JSON value (surrounding whitespace allowed, nothing else). Strict:
/// no comments, no trailing commas, no NaN/Infinity, no numbers beyond double range, no
/// duplicate keys, no control characters in strings, valid UTF-16 escapes, well-formed
/// UTF-8, no byte order mark. Nesting deeper than `max_depth` is an error. On an error,
/// `offset` is the byte where the text stopped being valid (at most text.size()).
JsonParseResult ParseJson(std::string_view text, int max_depth = 32);

/// Builds one JSON text. Commas are placed automatically; the caller balances Begin/End.
/// Strings (and keys) are written as AppendJsonString does.
/// Doubles are written in the shortest form that reads back to the same value (so a
/// client's parse agrees bit for bit); non-finite doubles are written as null.
class JsonWriter {
 public:
  JsonWriter& BeginObject();
  JsonWriter& EndObject();
  JsonWriter& BeginArray();
  JsonWriter& EndArray();
  JsonWriter& Key(std::string_view key);
  JsonWriter& String(std::string_view s);
  JsonWriter& Number(double d);
  JsonWriter& Int(std::int64_t i);
  JsonWriter& Uint(std::uint64_t u);
  JsonWriter& Bool(bool b);
  JsonWriter& Null();
  /// Writes a parsed value back out (e.g. a request's "id").
  JsonWriter& Value(const JsonValue& v);

  /// Room for `bytes` of output: a writer of a message of about known size then allocates
  /// once (nesting up to 64 deep takes no memory of its own).
  void Reserve(std::size_t bytes) { out_.reserve(bytes); }
  const std::string& str() const { return out_; }
  std::string Take() { return std::move(out_); }

 private:
  static constexpr int kInlineDepth = 64;
  void Separate();
  void Open(char c);
  void Close(char c);

  std::string out_;
  /// Per open container, whether no element is written in it yet: bit d - 1 for the
  /// container at depth d <= 64, deeper_ beyond.
  std::uint64_t first_bits_ = 0;
  int depth_ = 0;
  std::vector<bool> deeper_;
  bool after_key_ = false;
};

/// Appends `s` as a quoted, escaped JSON string. Bytes that are not well-formed UTF-8 are
/// replaced, each maximal ill-formed sequence by one U+FFFD: every message stays UTF-8.
void AppendJsonString(std::string& out, std::string_view s);
/// Whether `s` is well-formed UTF-8 (Unicode table 3-7: no overlong forms, no surrogates,
/// nothing past U+10FFFF), the rule AppendJsonString repairs by.
bool IsUtf8(std::string_view s);
/// Appends the shortest round-trip representation of a finite double, or null.
void AppendJsonNumber(std::string& out, double d);

}  // namespace rackdet::daemon
