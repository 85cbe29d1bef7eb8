// libFuzzer target: the socket request parser. Each line of the input is a request, as the
// daemon reads them (ParseRequest, then the reply it would send, which must be valid JSON
// that reads back); the whole input also goes to ParseJson, and a parsed value must write
// out and read back to the same text. The whole input is also written as a string, which
// must read back (the writer replaces what is not UTF-8, the reader rejects it) and, read
// back, write out the same. ParseRequest and ParseJson report errors as values, so any
// exception is a finding too (the daemon's loop does not expect one).
#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>

#include "fuzz_util.h"
#include "rackdet/protocol/json.h"
#include "rackdet/protocol/protocol.h"

namespace proto = rackdet::daemon;

namespace {

void CheckMessage(const std::string& message) {
  if (message.empty() || message.back() != '\n') rackdet::fuzz::Finding("protocol: a message without its newline");
  const proto::JsonParseResult back = proto::ParseJson(std::string_view(message).substr(0, message.size() - 1));
  if (!back.value) rackdet::fuzz::Finding("protocol: a reply that is not valid JSON");
}

void ParseLine(std::string_view line) {
  const proto::RequestParse parse = proto::ParseRequest(line);
  if (parse.request) {
    CheckMessage(proto::EncodeReply(parse.request->name, parse.request->id));
  } else {
    CheckMessage(proto::EncodeErrorReply(parse.name, parse.id, parse.error));
  }
}

std::string Write(const proto::JsonValue& v) {
  proto::JsonWriter w;
  w.Value(v);
  return w.Take();
}

/// The input as a message string: the writer must make UTF-8 of any bytes, and leave
/// what already is (so what it wrote writes again unchanged).
void CheckString(std::string_view text) {
  std::string once;
  proto::AppendJsonString(once, text);
  const proto::JsonParseResult back = proto::ParseJson(once);
  if (!back.value || !back.value->is_string())
    rackdet::fuzz::Finding("json: a written string that does not read back");
  std::string again;
  proto::AppendJsonString(again, back.value->as_string());
  if (again != once) rackdet::fuzz::Finding("json: a written string changes when written again");
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text = rackdet::fuzz::AsText(data, size);
  for (std::size_t begin = 0; begin <= text.size();) {
    const std::size_t end = std::min(text.find('\n', begin), text.size());
    ParseLine(text.substr(begin, end - begin));
    begin = end + 1;
  }
  CheckString(text);
  const proto::JsonParseResult parsed = proto::ParseJson(text);
  if (parsed.value) {
    const std::string once = Write(*parsed.value);
    const proto::JsonParseResult again = proto::ParseJson(once);
    if (!again.value) rackdet::fuzz::Finding("json: written value does not read back");
    if (Write(*again.value) != once) rackdet::fuzz::Finding("json: write/read round trip is not exact");
  } else if (parsed.offset > text.size()) {
    rackdet::fuzz::Finding("json: error offset past the end of the text");
  }
  return 0;
}
