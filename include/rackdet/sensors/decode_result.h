// The outcome of decoding one unit of a sensor protocol (a reply, a telegram): the value, or
// the reason there is none. Per-frame outcomes are values, never exceptions.
#pragma once

#include <optional>
#include <string>
#include <utility>

namespace rackdet {

template <typename T>
struct DecodeResult {
  std::optional<T> value;
  std::string error;  ///< why `value` is empty; empty when it is set

  static DecodeResult Ok(T v) { return {std::move(v), {}}; }
  static DecodeResult Fail(std::string why) { return {std::nullopt, std::move(why)}; }
  explicit operator bool() const { return value.has_value(); }
};

}  // namespace rackdet
