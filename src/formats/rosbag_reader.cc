#include "rackdet/formats/rosbag_reader.h"

#include <algorithm>
#include <cstring>
#include <fstream>
#include <map>
#include <stdexcept>

#include <bzlib.h>
#include <lz4frame.h>

#include "formats/internal/ros_definition.h"

namespace rackdet {
namespace {

constexpr char kBagMagic[] = "#ROSBAG V2.0\n";
constexpr std::size_t kBagMagicSize = sizeof(kBagMagic) - 1;

constexpr std::uint8_t kOpMessageData = 0x02;
constexpr std::uint8_t kOpBagHeader = 0x03;
constexpr std::uint8_t kOpIndexData = 0x04;
constexpr std::uint8_t kOpChunk = 0x05;
constexpr std::uint8_t kOpChunkInfo = 0x06;
constexpr std::uint8_t kOpConnection = 0x07;

// Bounds that no sane bag exceeds; larger values mean a corrupt length field, and refusing
// them keeps a corrupt file from asking for gigabytes.
constexpr std::uint64_t kMaxHeaderBytes = 64u << 20;
constexpr std::uint64_t kMaxChunkBytes = 1u << 30;
constexpr std::size_t kMaxWarnings = 100;

// An index data entry (version 1) is time (uint32 sec, uint32 nsec) + uint32 offset.
constexpr std::uint64_t kIndexEntryBytes = 12;
// A chunk info entry is uint32 conn + uint32 count.
constexpr std::uint64_t kChunkInfoEntryBytes = 8;

std::uint32_t LoadU32(const std::uint8_t* p) {
  std::uint32_t v;
  std::memcpy(&v, p, sizeof v);  // bags are little-endian, as are amd64 and armhf
  return v;
}
std::uint64_t LoadU64(const std::uint8_t* p) {
  std::uint64_t v;
  std::memcpy(&v, p, sizeof v);
  return v;
}
float LoadF32(const std::uint8_t* p) {
  float v;
  std::memcpy(&v, p, sizeof v);
  return v;
}

using Fields = std::map<std::string, std::string>;

// A record header: a sequence of (uint32 length, "name=value") fields.
bool ParseFields(const std::uint8_t* p, std::size_t n, Fields* out) {
  out->clear();
  std::size_t i = 0;
  while (i < n) {
    if (n - i < 4) return false;
    const std::uint32_t len = LoadU32(p + i);
    i += 4;
    if (len > n - i) return false;
    const char* f = reinterpret_cast<const char*>(p + i);
    const void* eq = std::memchr(f, '=', len);
    if (eq == nullptr) return false;
    const std::size_t name_len = static_cast<std::size_t>(static_cast<const char*>(eq) - f);
    (*out)[std::string(f, name_len)] = std::string(f + name_len + 1, len - name_len - 1);
    i += len;
  }
  return true;
}

std::optional<std::uint32_t> FieldU32(const Fields& f, const std::string& name) {
  const auto it = f.find(name);
  if (it == f.end() || it->second.size() != 4) return std::nullopt;
  return LoadU32(reinterpret_cast<const std::uint8_t*>(it->second.data()));
}
std::optional<std::uint64_t> FieldU64(const Fields& f, const std::string& name) {
  const auto it = f.find(name);
  if (it == f.end() || it->second.size() != 8) return std::nullopt;
  return LoadU64(reinterpret_cast<const std::uint8_t*>(it->second.data()));
}
std::string FieldStr(const Fields& f, const std::string& name) {
  const auto it = f.find(name);
  return it == f.end() ? std::string() : it->second;
}

enum class RecordStatus { kOk, kEnd, kTruncated, kMalformed };

struct RecordHead {
  std::uint64_t pos = 0;       ///< offset of the record (its header length field)
  Fields fields;
  std::uint8_t op = 0;
  std::uint64_t data_pos = 0;  ///< offset of the data
  std::uint32_t data_len = 0;
  std::uint64_t end() const { return data_pos + data_len; }
};

// Parses a record head from `avail` bytes at `p` (the start of the record); `limit` is the
// number of bytes the container really has from there (file or chunk), which decides
// truncation. On kTruncated the head is filled as far as it could be read: a chunk whose
// data runs past the end still says where its data starts.
RecordStatus ParseHead(const std::uint8_t* p, std::uint64_t limit, std::uint64_t base,
                       RecordHead* head) {
  head->pos = base;
  if (limit == 0) return RecordStatus::kEnd;
  if (limit < 4) return RecordStatus::kTruncated;
  const std::uint32_t header_len = LoadU32(p);
  if (header_len > kMaxHeaderBytes) return RecordStatus::kMalformed;
  if (limit < 4ull + header_len + 4ull) return RecordStatus::kTruncated;
  if (!ParseFields(p + 4, header_len, &head->fields)) return RecordStatus::kMalformed;
  const auto op = head->fields.find("op");
  if (op == head->fields.end() || op->second.size() != 1) return RecordStatus::kMalformed;
  head->op = static_cast<std::uint8_t>(op->second[0]);
  head->data_len = LoadU32(p + 4 + header_len);
  head->data_pos = base + 4 + header_len + 4;
  if (limit < 4ull + header_len + 4ull + head->data_len) return RecordStatus::kTruncated;
  return RecordStatus::kOk;
}

struct Inflated {
  std::vector<std::uint8_t> data;
  bool complete = false;
  std::string error;  ///< why not complete
};

// The output buffer grows with what the stream really produces, up to the chunk's declared
// size: a header may declare up to kMaxChunkBytes, and zero-filling a gigabyte up front for
// a few bytes of garbage takes seconds and more memory than the i.MX6Q has (found by
// fuzzing; test/fuzz/regressions/rosbag_reader/).
std::size_t GrownSize(std::size_t current, std::size_t expected) {
  constexpr std::size_t kFirstBytes = 256 * 1024;
  return std::min(expected, std::max(kFirstBytes, 2 * current));
}

Inflated InflateBz2(const std::uint8_t* in, std::size_t n, std::size_t expected) {
  Inflated r;
  r.data.resize(GrownSize(0, expected));
  bz_stream s;
  std::memset(&s, 0, sizeof s);
  if (BZ2_bzDecompressInit(&s, 0, 0) != BZ_OK) {
    r.error = "bz2: cannot initialize";
    r.data.clear();
    return r;
  }
  s.next_in = const_cast<char*>(reinterpret_cast<const char*>(in));
  s.avail_in = static_cast<unsigned int>(n);
  s.next_out = reinterpret_cast<char*>(r.data.data());
  s.avail_out = static_cast<unsigned int>(r.data.size());
  int ret = BZ_OK;
  while (true) {
    ret = BZ2_bzDecompress(&s);
    if (ret == BZ_STREAM_END) break;
    if (ret != BZ_OK) {
      r.error = "bz2: corrupt data (code " + std::to_string(ret) + ")";
      break;
    }
    if (s.avail_out == 0 && r.data.size() < expected) {
      const std::size_t full = r.data.size();
      r.data.resize(GrownSize(full, expected));
      s.next_out = reinterpret_cast<char*>(r.data.data() + full);
      s.avail_out = static_cast<unsigned int>(r.data.size() - full);
      continue;
    }
    if (s.avail_in == 0) {
      r.error = "bz2: data ends before the stream does";
      break;
    }
    if (s.avail_out == 0) {
      r.error = "bz2: more data than the chunk's declared size";
      break;
    }
  }
  const std::size_t produced = r.data.size() - s.avail_out;
  BZ2_bzDecompressEnd(&s);
  r.data.resize(produced);
  if (ret == BZ_STREAM_END) {
    r.complete = produced == expected;
    if (!r.complete) r.error = "bz2: fewer bytes than the chunk's declared size";
  }
  return r;
}

// ROS's roslz4 writes the LZ4 frame format.
Inflated InflateLz4(const std::uint8_t* in, std::size_t n, std::size_t expected) {
  Inflated r;
  r.data.resize(GrownSize(0, expected));
  LZ4F_dctx* ctx = nullptr;
  if (LZ4F_isError(LZ4F_createDecompressionContext(&ctx, LZ4F_VERSION))) {
    r.error = "lz4: cannot initialize";
    r.data.clear();
    return r;
  }
  std::size_t consumed = 0, produced = 0;
  while (true) {
    if (produced == r.data.size() && r.data.size() < expected) {
      r.data.resize(GrownSize(r.data.size(), expected));
    }
    std::size_t dst = r.data.size() - produced;
    std::size_t src = n - consumed;
    const std::size_t ret =
        LZ4F_decompress(ctx, r.data.data() + produced, &dst, in + consumed, &src, nullptr);
    if (LZ4F_isError(ret)) {
      r.error = std::string("lz4: ") + LZ4F_getErrorName(ret);
      break;
    }
    produced += dst;
    consumed += src;
    if (ret == 0) {
      r.complete = produced == expected;
      if (!r.complete) r.error = "lz4: fewer bytes than the chunk's declared size";
      break;
    }
    if (consumed == n) {
      r.error = "lz4: data ends before the frame does";
      break;
    }
    if (dst == 0 && src == 0) {
      r.error = "lz4: more data than the chunk's declared size";
      break;
    }
  }
  LZ4F_freeDecompressionContext(ctx);
  r.data.resize(produced);
  return r;
}

}  // namespace

bool IsLaserScanDefinition(const std::string& definition) {
  const auto sections = internal::DefinitionSections(definition);
  const std::vector<std::string>& top = sections.front();
  static const char* const kFields[] = {
      "float32 angle_min", "float32 angle_max", "float32 angle_increment",
      "float32 time_increment", "float32 scan_time", "float32 range_min",
      "float32 range_max", "float32[] ranges", "float32[] intensities"};
  if (top.size() != 1 + std::size(kFields)) return false;
  if (top[0] != "Header header" && top[0] != "std_msgs/Header header") return false;
  for (std::size_t i = 0; i < std::size(kFields); ++i) {
    if (top[i + 1] != kFields[i]) return false;
  }
  // The embedded Header definition, if present (std_msgs/Header, or roslib/Header in old
  // bags), must be the one we decode.
  for (std::size_t s = 1; s < sections.size(); ++s) {
    const auto& sec = sections[s];
    if (sec.empty() || sec[0].rfind("MSG: ", 0) != 0) continue;
    const std::string name = sec[0].substr(5);
    if (name.size() < 7 || name.compare(name.size() - 7, 7, "/Header") != 0) continue;
    const std::vector<std::string> header(sec.begin() + 1, sec.end());
    if (header != std::vector<std::string>{"uint32 seq", "time stamp", "string frame_id"}) {
      return false;
    }
  }
  return true;
}

namespace {

// DecodeLaserScan, also giving the message's scan_time [s].
std::optional<Scan> DecodeLaserScanMessage(const std::uint8_t* data, std::size_t size,
                                           std::string* frame_id, double* scan_time) {
  std::size_t i = 0;
  const auto need = [&](std::size_t n) { return size - i >= n; };
  if (!need(16)) return std::nullopt;
  // std_msgs/Header: seq, stamp (sec, nsec), frame_id.
  const std::uint32_t sec = LoadU32(data + 4);
  const std::uint32_t nsec = LoadU32(data + 8);
  const std::uint32_t frame_len = LoadU32(data + 12);
  i = 16;
  if (!need(frame_len)) return std::nullopt;
  if (frame_id) frame_id->assign(reinterpret_cast<const char*>(data + i), frame_len);
  i += frame_len;
  if (!need(7 * 4 + 4)) return std::nullopt;
  float f[7];
  for (int k = 0; k < 7; ++k) f[k] = LoadF32(data + i + 4 * k);
  i += 28;
  Scan scan;
  scan.stamp = static_cast<double>(sec) + 1e-9 * static_cast<double>(nsec);
  scan.angle_min = f[0];
  scan.angle_increment = f[2];
  scan.range_min = f[5];
  scan.range_max = f[6];
  if (scan_time) *scan_time = f[4];
  const std::uint32_t n = LoadU32(data + i);
  i += 4;
  if (n > (size - i) / 4) return std::nullopt;
  scan.ranges.resize(n);
  for (std::uint32_t k = 0; k < n; ++k) scan.ranges[k] = LoadF32(data + i + 4 * k);
  i += std::size_t{4} * n;
  if (!need(4)) return std::nullopt;
  const std::uint32_t m = LoadU32(data + i);
  i += 4;
  if (m > (size - i) / 4) return std::nullopt;
  std::vector<float> intensities(m);
  for (std::uint32_t k = 0; k < m; ++k) intensities[k] = LoadF32(data + i + 4 * k);
  i += std::size_t{4} * m;
  if (i != size) return std::nullopt;  // trailing bytes: not this message type
  // Intensities are optional in LaserScan; a count that does not match the ranges cannot
  // be paired with beams, so it is dropped rather than misattributed.
  if (m == n) scan.intensities = std::move(intensities);
  return scan;
}

}  // namespace

std::optional<Scan> DecodeLaserScan(const std::uint8_t* data, std::size_t size,
                                    std::string* frame_id) {
  return DecodeLaserScanMessage(data, size, frame_id, nullptr);
}

namespace {

struct Connection {
  BagConnection info;
  std::uint64_t record_pos = 0;
  bool wanted = false;  ///< its messages are read (decoded, or counted as skipped)
  bool odom_wanted = false;  ///< an Odometry of the odom topic: read as odometry
};

struct IndexEntry {
  std::uint32_t sec = 0, nsec = 0;
  std::uint32_t chunk = 0;   ///< index into chunk_pos
  std::uint32_t offset = 0;  ///< into the uncompressed chunk
  std::uint32_t conn = 0;
};

}  // namespace

struct RosbagReader::Impl {
  std::string path;
  RosbagReaderConfig config;
  std::ifstream file;
  std::uint64_t file_size = 0;

  std::map<std::uint32_t, Connection> conns;
  std::vector<SensorSpec> sensors;
  std::map<std::string, std::size_t> sensor_of_topic;
  std::uint64_t skipped = 0;
  std::vector<std::string> warnings;
  std::vector<OdomSample> pending_odom;  // odometry read since the last scan
  std::uint64_t message_number = 0;
  bool indexed = false;
  std::string note;

  // Through the index.
  std::vector<std::uint64_t> chunk_pos;
  std::vector<IndexEntry> entries;
  std::size_t next_entry = 0;

  // The one decompressed chunk kept in memory.
  std::int64_t cached_chunk = -1;
  std::uint64_t cached_chunk_pos = 0;
  std::vector<std::uint8_t> chunk_data;

  // Sequential reading.
  std::uint64_t file_pos = 0;
  bool in_chunk = false;
  std::size_t chunk_cursor = 0;
  bool chunk_complete = true;
  bool done = false;

  void Warn(std::uint64_t pos, const std::string& what) {
    if (warnings.size() < kMaxWarnings) {
      warnings.push_back(path + ": record at byte " + std::to_string(pos) + ": " + what);
    }
  }
  void Skip(std::uint64_t pos, const std::string& what) {
    ++skipped;
    Warn(pos, what);
  }

  bool ReadAt(std::uint64_t pos, std::size_t n, std::uint8_t* dst) {
    if (pos > file_size || n > file_size - pos) return false;
    file.clear();
    file.seekg(static_cast<std::streamoff>(pos));
    file.read(reinterpret_cast<char*>(dst), static_cast<std::streamsize>(n));
    return static_cast<std::size_t>(file.gcount()) == n;
  }

  RecordStatus ReadHead(std::uint64_t pos, RecordHead* head) {
    head->pos = pos;
    if (pos >= file_size) return pos == file_size ? RecordStatus::kEnd : RecordStatus::kTruncated;
    const std::uint64_t limit = file_size - pos;
    std::uint8_t len_buf[4];
    if (limit < 4) return RecordStatus::kTruncated;
    if (!ReadAt(pos, 4, len_buf)) return RecordStatus::kTruncated;
    const std::uint32_t header_len = LoadU32(len_buf);
    if (header_len > kMaxHeaderBytes) return RecordStatus::kMalformed;
    const std::uint64_t head_bytes = std::min<std::uint64_t>(limit, 4ull + header_len + 4ull);
    std::vector<std::uint8_t> buf(static_cast<std::size_t>(head_bytes));
    if (!ReadAt(pos, buf.size(), buf.data())) return RecordStatus::kTruncated;
    // The data is not read here; ParseHead only needs to know how much the file has left.
    return ParseHead(buf.data(), limit, pos, head);
  }

  bool ReadData(const RecordHead& head, std::vector<std::uint8_t>* out) {
    const std::uint64_t avail =
        head.data_pos >= file_size ? 0 : std::min<std::uint64_t>(head.data_len, file_size - head.data_pos);
    out->resize(static_cast<std::size_t>(avail));
    return avail == 0 || ReadAt(head.data_pos, out->size(), out->data());
  }

  // Connection record: header has conn and topic; data is a header with type, md5sum,
  // message_definition.
  bool ParseConnection(const RecordHead& head, const std::vector<std::uint8_t>& data,
                       Connection* c) {
    const auto id = FieldU32(head.fields, "conn");
    Fields info;
    if (!id || !ParseFields(data.data(), data.size(), &info)) return false;
    c->record_pos = head.pos;
    c->info.id = *id;
    c->info.topic = FieldStr(head.fields, "topic");
    if (c->info.topic.empty()) c->info.topic = FieldStr(info, "topic");
    c->info.type = FieldStr(info, "type");
    c->info.md5sum = FieldStr(info, "md5sum");
    const auto def = info.find("message_definition");
    const std::string* definition = def == info.end() ? nullptr : &def->second;
    if (c->info.type == kLaserScanType) {
      c->info.laser_scan =
          DefinitionMatches(c->info.md5sum, definition, "LaserScan", kLaserScanType, kLaserScanMd5,
                            IsLaserScanDefinition, &c->info.rejected);
    } else if (c->info.type == kOdometryType) {
      c->info.odometry = DefinitionMatches(c->info.md5sum, definition, "Odometry", kOdometryType,
                                           kOdometryMd5, IsOdometryDefinition, &c->info.rejected);
    }
    const bool topic_ok = config.topic.empty() || c->info.topic == config.topic;
    c->wanted = c->info.type == kLaserScanType && topic_ok;
    c->odom_wanted = c->info.type == kOdometryType && IsOdomTopic(c->info.topic);
    return true;
  }

  bool IsOdomTopic(const std::string& topic) const {
    return !config.odom_topic.empty() && topic == config.odom_topic;
  }

  // A connection is decoded when its md5sum is ours and its definition, if it has one,
  // declares our fields; or when its md5sum is a wildcard and its definition does.
  static bool DefinitionMatches(const std::string& md5sum, const std::string* definition,
                                const char* what, const char* type, const char* md5,
                                bool (*is_definition)(const std::string&), std::string* rejected) {
    const bool md5_ok = md5sum == md5;
    const bool def_ok = definition != nullptr && is_definition(*definition);
    if ((md5_ok && (definition == nullptr || def_ok)) || (md5sum == "*" && def_ok)) return true;
    if (!md5_ok) {
      *rejected = std::string(what) + " definition differs: md5sum " + md5sum + ", expected " + md5;
    } else {
      *rejected = std::string(what) +
                  " definition differs: its message_definition does not declare " + type +
                  "'s fields";
    }
    return false;
  }

  void AddConnection(const Connection& c) {
    const auto [it, fresh] = conns.emplace(c.info.id, c);
    if (!fresh) return;
    if (!c.info.rejected.empty() && (c.wanted || c.odom_wanted)) {
      Warn(c.record_pos, "topic " + c.info.topic + ": " + c.info.rejected +
                             "; its messages are skipped");
    } else if (IsOdomTopic(c.info.topic) && !c.odom_wanted) {
      Warn(c.record_pos, "odom topic " + c.info.topic + " is " + c.info.type + ", not " +
                             kOdometryType + "; no odometry is read from it");
    }
  }

  std::vector<std::string> LaserTopics() const {
    std::vector<std::string> topics;
    for (const auto& [id, c] : conns) {
      if (c.info.type == kLaserScanType &&
          std::find(topics.begin(), topics.end(), c.info.topic) == topics.end()) {
        topics.push_back(c.info.topic);
      }
    }
    return topics;
  }

  std::string TopicList() const {
    const auto topics = LaserTopics();
    if (topics.empty()) return "none";
    std::string s;
    for (const auto& t : topics) s += (s.empty() ? "" : ", ") + t;
    return s;
  }

  // A message record's data on connection `conn_id`: a LogRecord, or nothing (not wanted,
  // or skipped and counted).
  std::optional<LogRecord> Decode(std::uint32_t conn_id, const RecordHead& head,
                                  const std::uint8_t* data, std::size_t size,
                                  std::uint64_t where, bool count) {
    const auto it = conns.find(conn_id);
    if (it == conns.end()) {
      if (count) Skip(where, "message on undeclared connection " + std::to_string(conn_id));
      return std::nullopt;
    }
    const Connection& c = it->second;
    if (c.odom_wanted) {
      if (count) DecodeOdom(c, head, data, size, where);
      return std::nullopt;
    }
    if (!c.wanted) return std::nullopt;
    if (!c.info.laser_scan) {
      if (count) {
        ++skipped;  // the reason was given once, when the connection was declared
      }
      return std::nullopt;
    }
    double scan_time = 0.0;
    std::optional<Scan> scan = DecodeLaserScanMessage(data, size, nullptr, &scan_time);
    if (!scan) {
      if (count) Skip(where, "malformed sensor_msgs/LaserScan on " + c.info.topic);
      return std::nullopt;
    }
    if (scan->stamp == 0.0) {
      if (const auto t = FieldU64(head.fields, "time")) scan->stamp = RecordTime(*t);
    }
    if (!sensor_of_topic.count(c.info.topic)) {
      SensorSpec spec;
      spec.name = c.info.topic;
      spec.angle_min = scan->angle_min;
      spec.angle_increment = scan->angle_increment;
      spec.beam_count = static_cast<int>(scan->ranges.size());
      spec.range_min = scan->range_min;
      spec.range_max = scan->range_max;
      spec.scan_period = scan_time;
      sensor_of_topic[c.info.topic] = sensors.size();
      sensors.push_back(spec);
    }
    LogRecord rec;
    rec.sensor = c.info.topic;
    rec.scan = std::move(*scan);
    if (count) {
      rec.line = ++message_number;
      rec.odom = std::move(pending_odom);
      pending_odom.clear();
    }
    return rec;
  }

  // An Odometry message of the odom topic, kept for the next scan's record.
  void DecodeOdom(const Connection& c, const RecordHead& head, const std::uint8_t* data,
                  std::size_t size, std::uint64_t where) {
    if (!c.info.odometry) {
      ++skipped;  // the reason was given once, when the connection was declared
      return;
    }
    std::optional<OdomSample> odom = DecodeOdometry(data, size);
    if (!odom) {
      Skip(where, "malformed nav_msgs/Odometry on " + c.info.topic);
      return;
    }
    if (odom->stamp == 0.0) {
      if (const auto t = FieldU64(head.fields, "time")) odom->stamp = RecordTime(*t);
    }
    pending_odom.push_back(*odom);
  }

  // A record's `time` field: uint32 sec, then uint32 nsec.
  static double RecordTime(std::uint64_t t) {
    return static_cast<double>(t & 0xffffffffu) + 1e-9 * static_cast<double>(t >> 32);
  }

  // --- Through the index ---------------------------------------------------------------

  bool LoadIndex(std::uint64_t index_pos, std::uint32_t conn_count, std::uint32_t chunk_count,
                 std::string* why) {
    const auto fail = [&](std::uint64_t pos, const std::string& what) {
      *why = "broken index (record at byte " + std::to_string(pos) + ": " + what + ")";
      return false;
    };
    if (index_pos == 0) {
      *why = "the bag has no index (index_pos is 0: the recording was not closed)";
      return false;
    }
    if (index_pos >= file_size) {
      return fail(index_pos, "index_pos is past the end of the file, " +
                                 std::to_string(file_size) + " bytes");
    }
    std::map<std::uint32_t, Connection> found;
    std::uint64_t pos = index_pos;
    std::vector<std::uint8_t> data;
    for (std::uint32_t i = 0; i < conn_count; ++i) {
      RecordHead head;
      if (ReadHead(pos, &head) != RecordStatus::kOk || head.op != kOpConnection) {
        return fail(pos, "expected connection record " + std::to_string(i + 1) + " of " +
                             std::to_string(conn_count));
      }
      Connection c;
      if (!ReadData(head, &data) || !ParseConnection(head, data, &c)) {
        return fail(pos, "unreadable connection record");
      }
      found.emplace(c.info.id, c);
      pos = head.end();
    }
    struct ChunkInfo {
      std::uint64_t pos;
      std::map<std::uint32_t, std::uint32_t> counts;
    };
    std::vector<ChunkInfo> infos;
    for (std::uint32_t i = 0; i < chunk_count; ++i) {
      RecordHead head;
      if (ReadHead(pos, &head) != RecordStatus::kOk || head.op != kOpChunkInfo) {
        return fail(pos, "expected chunk info record " + std::to_string(i + 1) + " of " +
                             std::to_string(chunk_count));
      }
      const auto ver = FieldU32(head.fields, "ver");
      const auto cpos = FieldU64(head.fields, "chunk_pos");
      const auto count = FieldU32(head.fields, "count");
      if (!ver || *ver != 1 || !cpos || !count ||
          static_cast<std::uint64_t>(*count) * kChunkInfoEntryBytes > head.data_len ||
          !ReadData(head, &data)) {
        return fail(pos, "unreadable chunk info record");
      }
      ChunkInfo info{*cpos, {}};
      for (std::uint32_t k = 0; k < *count; ++k) {
        info.counts[LoadU32(data.data() + 8 * k)] = LoadU32(data.data() + 8 * k + 4);
      }
      infos.push_back(std::move(info));
      pos = head.end();
    }

    std::vector<IndexEntry> found_entries;
    std::vector<std::uint64_t> positions;
    for (std::size_t ci = 0; ci < infos.size(); ++ci) {
      RecordHead chunk;
      if (ReadHead(infos[ci].pos, &chunk) != RecordStatus::kOk || chunk.op != kOpChunk) {
        return fail(infos[ci].pos, "chunk_pos does not point at a chunk");
      }
      const auto size = FieldU32(chunk.fields, "size");
      if (!size) return fail(chunk.pos, "chunk without size");
      // The chunk's index data records follow it, one per connection it holds.
      std::uint64_t ipos = chunk.end();
      for (std::size_t k = 0; k < infos[ci].counts.size(); ++k) {
        RecordHead idx;
        if (ReadHead(ipos, &idx) == RecordStatus::kMalformed || idx.op != kOpIndexData) {
          return fail(ipos, "expected the chunk's index data record");
        }
        const auto ver = FieldU32(idx.fields, "ver");
        const auto conn = FieldU32(idx.fields, "conn");
        const auto count = FieldU32(idx.fields, "count");
        if (!ver || *ver != 1 || !conn || !count) return fail(ipos, "unreadable index data");
        const auto expected = infos[ci].counts.find(*conn);
        if (expected == infos[ci].counts.end() || expected->second != *count) {
          return fail(ipos, "index data disagrees with the chunk info");
        }
        // Entries are 12 bytes each. Old rosbag writers put count * 20 in data_len while
        // writing 12-byte entries; like rosbag itself, trust the count.
        const std::uint64_t bytes = kIndexEntryBytes * *count;
        if (idx.data_pos + bytes > file_size) return fail(ipos, "index data past the end");
        data.resize(static_cast<std::size_t>(bytes));
        if (!ReadAt(idx.data_pos, data.size(), data.data())) return fail(ipos, "read error");
        const auto c = found.find(*conn);
        const bool wanted = c != found.end() && (c->second.wanted || c->second.odom_wanted);
        for (std::uint32_t e = 0; e < *count && wanted; ++e) {
          IndexEntry entry;
          entry.sec = LoadU32(data.data() + 12 * e);
          entry.nsec = LoadU32(data.data() + 12 * e + 4);
          entry.offset = LoadU32(data.data() + 12 * e + 8);
          entry.chunk = static_cast<std::uint32_t>(ci);
          entry.conn = *conn;
          if (entry.offset >= *size) return fail(ipos, "index offset outside its chunk");
          found_entries.push_back(entry);
        }
        ipos = idx.data_pos + bytes;
      }
      positions.push_back(infos[ci].pos);
    }
    // Time order, as rosbag plays a bag; ties keep file order.
    std::stable_sort(found_entries.begin(), found_entries.end(),
                     [](const IndexEntry& a, const IndexEntry& b) {
                       if (a.sec != b.sec) return a.sec < b.sec;
                       if (a.nsec != b.nsec) return a.nsec < b.nsec;
                       if (a.chunk != b.chunk) return a.chunk < b.chunk;
                       return a.offset < b.offset;
                     });
    for (const auto& [id, c] : found) AddConnection(c);
    chunk_pos = std::move(positions);
    entries = std::move(found_entries);
    return true;
  }

  // Reads and decompresses a chunk; whatever part of it could be recovered stays in
  // chunk_data (a truncated chunk still yields its complete records).
  bool LoadChunk(std::uint64_t pos, const RecordHead* known_head, std::string* error) {
    RecordHead head;
    RecordStatus st = RecordStatus::kOk;
    if (known_head) {
      head = *known_head;
    } else {
      st = ReadHead(pos, &head);
      if (st == RecordStatus::kMalformed || st == RecordStatus::kEnd || head.op != kOpChunk) {
        *error = "not a chunk record";
        chunk_data.clear();
        return false;
      }
    }
    const auto size = FieldU32(head.fields, "size");
    const std::string compression = FieldStr(head.fields, "compression");
    if (!size || *size > kMaxChunkBytes) {
      *error = "chunk without a plausible size";
      chunk_data.clear();
      return false;
    }
    std::vector<std::uint8_t> raw;
    if (!ReadData(head, &raw)) {
      *error = "read error";
      chunk_data.clear();
      return false;
    }
    const bool truncated = raw.size() < head.data_len;
    bool ok = true;
    if (compression == "none") {
      chunk_data = std::move(raw);
      if (truncated || chunk_data.size() != *size) {
        *error = "chunk truncated: " + std::to_string(chunk_data.size()) + " of " +
                 std::to_string(*size) + " bytes";
        ok = false;
      }
    } else if (compression == "bz2" || compression == "lz4") {
      Inflated inf = compression == "bz2" ? InflateBz2(raw.data(), raw.size(), *size)
                                          : InflateLz4(raw.data(), raw.size(), *size);
      chunk_data = std::move(inf.data);
      if (!inf.complete) {
        *error = (truncated ? "chunk truncated, " : "") + inf.error;
        ok = false;
      }
    } else {
      *error = "unknown chunk compression '" + compression + "'";
      chunk_data.clear();
      ok = false;
    }
    return ok;
  }

  std::optional<LogRecord> NextIndexed() {
    while (next_entry < entries.size()) {
      const IndexEntry e = entries[next_entry++];
      if (auto rec = ReadEntry(e, true)) return rec;
    }
    return std::nullopt;
  }

  std::optional<LogRecord> ReadEntry(const IndexEntry& e, bool count) {
    if (cached_chunk != static_cast<std::int64_t>(e.chunk)) {
      std::string error;
      cached_chunk = e.chunk;
      cached_chunk_pos = chunk_pos[e.chunk];
      if (!LoadChunk(chunk_pos[e.chunk], nullptr, &error)) Warn(chunk_pos[e.chunk], error);
    }
    const std::uint64_t where = cached_chunk_pos;
    RecordHead head;
    const std::uint64_t avail = e.offset < chunk_data.size() ? chunk_data.size() - e.offset : 0;
    const RecordStatus st =
        avail == 0 ? RecordStatus::kTruncated
                   : ParseHead(chunk_data.data() + e.offset, avail, e.offset, &head);
    const auto conn = FieldU32(head.fields, "conn");
    if (st != RecordStatus::kOk || head.op != kOpMessageData || !conn || *conn != e.conn) {
      if (count) {
        Skip(where, "message at chunk offset " + std::to_string(e.offset) +
                        " is missing or unreadable");
      }
      return std::nullopt;
    }
    return Decode(e.conn, head, chunk_data.data() + head.data_pos, head.data_len, where, count);
  }

  // --- Sequentially --------------------------------------------------------------------

  std::optional<LogRecord> NextSequential() {
    std::vector<std::uint8_t> data;
    while (true) {
      if (in_chunk) {
        if (chunk_cursor >= chunk_data.size()) {
          in_chunk = false;
          continue;
        }
        RecordHead head;
        const RecordStatus st = ParseHead(chunk_data.data() + chunk_cursor,
                                          chunk_data.size() - chunk_cursor, chunk_cursor, &head);
        if (st != RecordStatus::kOk) {
          // A truncated chunk's lost tail was counted when it was loaded.
          if (chunk_complete) Skip(cached_chunk_pos, "malformed record inside the chunk");
          in_chunk = false;
          continue;
        }
        chunk_cursor = static_cast<std::size_t>(head.end());
        const std::uint8_t* d = chunk_data.data() + head.data_pos;
        if (head.op == kOpConnection) {
          Connection c;
          data.assign(d, d + head.data_len);
          if (ParseConnection(head, data, &c)) {
            c.record_pos = cached_chunk_pos;
            AddConnection(c);
          } else {
            Skip(cached_chunk_pos, "unreadable connection record inside the chunk");
          }
        } else if (head.op == kOpMessageData) {
          const auto conn = FieldU32(head.fields, "conn");
          if (!conn) {
            Skip(cached_chunk_pos, "message without a connection");
          } else if (auto rec = Decode(*conn, head, d, head.data_len, cached_chunk_pos, true)) {
            return rec;
          }
        }
        continue;
      }
      if (done) return std::nullopt;
      RecordHead head;
      const RecordStatus st = ReadHead(file_pos, &head);
      if (st == RecordStatus::kEnd) {
        done = true;
        continue;
      }
      if (st == RecordStatus::kMalformed) {
        // Record boundaries are lost; nothing after this point can be trusted.
        Skip(file_pos, "malformed record header; the rest of the file is not read");
        done = true;
        continue;
      }
      if (st == RecordStatus::kTruncated && head.op == kOpIndexData &&
          IndexDataEnd(head) <= file_size) {
        // An old writer's oversized data_len (see LoadIndex), not a truncation.
      } else if (st == RecordStatus::kTruncated) {
        done = true;
        if (head.op != kOpChunk || head.data_pos == 0) {
          Skip(file_pos, "the file ends inside a record (truncated bag)");
          continue;
        }
      }
      const std::uint64_t next =
          head.op == kOpIndexData ? IndexDataEnd(head) : head.end();
      if (head.op == kOpChunk) {
        std::string error;
        cached_chunk = -1;  // sequential chunks are not cached by index
        cached_chunk_pos = head.pos;
        chunk_complete = LoadChunk(head.pos, &head, &error);
        if (!chunk_complete) Skip(head.pos, error);
        in_chunk = !chunk_data.empty();
        chunk_cursor = 0;
      } else if (head.op == kOpConnection) {
        Connection c;
        if (ReadData(head, &data) && ParseConnection(head, data, &c)) {
          AddConnection(c);
        } else {
          Skip(head.pos, "unreadable connection record");
        }
      } else if (head.op == kOpMessageData) {
        const auto conn = FieldU32(head.fields, "conn");
        if (conn && ReadData(head, &data)) {
          file_pos = next;
          if (auto rec = Decode(*conn, head, data.data(), data.size(), head.pos, true)) {
            return rec;
          }
          continue;
        }
        Skip(head.pos, "unreadable message record");
      }
      file_pos = next;
    }
  }

  // Index data entries are 12 bytes whatever data_len says (see LoadIndex).
  static std::uint64_t IndexDataEnd(const RecordHead& head) {
    const auto count = FieldU32(head.fields, "count");
    return count ? head.data_pos + kIndexEntryBytes * *count : head.end();
  }
};

RosbagReader::RosbagReader(const std::string& path, const RosbagReaderConfig& config)
    : impl_(std::make_unique<Impl>()) {
  Impl& m = *impl_;
  m.path = path;
  m.config = config;
  m.file.open(path, std::ios::binary);
  if (!m.file) throw std::runtime_error(path + ": cannot open");
  m.file.seekg(0, std::ios::end);
  m.file_size = static_cast<std::uint64_t>(m.file.tellg());
  char magic[kBagMagicSize] = {};
  if (!m.ReadAt(0, kBagMagicSize, reinterpret_cast<std::uint8_t*>(magic)) ||
      std::memcmp(magic, kBagMagic, kBagMagicSize) != 0) {
    throw FormatError(path, 0, "not a ROS bag v2.0 (no '#ROSBAG V2.0' line)");
  }
  RecordHead head;
  const RecordStatus st = m.ReadHead(kBagMagicSize, &head);
  if (st != RecordStatus::kOk || head.op != kOpBagHeader) {
    throw FormatError(path, kBagMagicSize,
                      st == RecordStatus::kTruncated || st == RecordStatus::kEnd
                          ? "bag header record truncated"
                          : "expected the bag header record (op 0x03)");
  }
  const auto index_pos = FieldU64(head.fields, "index_pos");
  const auto conn_count = FieldU32(head.fields, "conn_count");
  const auto chunk_count = FieldU32(head.fields, "chunk_count");
  if (!index_pos || !conn_count || !chunk_count) {
    throw FormatError(path, kBagMagicSize,
                      "bag header without index_pos, conn_count and chunk_count");
  }
  m.file_pos = head.end();
  if (!config.use_index) {
    m.note = "sequential reading requested";
  } else if (m.LoadIndex(*index_pos, *conn_count, *chunk_count, &m.note)) {
    m.indexed = true;
  } else {
    m.conns.clear();
    m.Warn(*index_pos, m.note + "; reading sequentially");
  }
  if (m.indexed) {
    if (!config.topic.empty()) {
      const Connection* chosen = nullptr;
      for (const auto& [id, c] : m.conns) {
        if (c.info.topic == config.topic) chosen = &c;
      }
      if (!chosen) {
        throw std::runtime_error(path + ": no topic " + config.topic +
                                 " (LaserScan topics: " + m.TopicList() + ")");
      }
      if (chosen->info.type != kLaserScanType) {
        throw std::runtime_error(path + ": topic " + config.topic + " is " +
                                 chosen->info.type + ", not " + kLaserScanType +
                                 " (LaserScan topics: " + m.TopicList() + ")");
      }
      if (!chosen->info.laser_scan) {
        throw FormatError(path, chosen->record_pos,
                          "topic " + config.topic + ": " + chosen->info.rejected);
      }
    }
    // Each topic's first message gives its sensor geometry up front.
    std::map<std::string, bool> seen;
    for (const IndexEntry& e : m.entries) {
      const std::string& topic = m.conns[e.conn].info.topic;
      if (seen[topic] || !m.conns[e.conn].info.laser_scan) continue;
      seen[topic] = m.ReadEntry(e, false).has_value();
    }
  }
}

RosbagReader::~RosbagReader() = default;

std::optional<LogRecord> RosbagReader::Next() {
  Impl& m = *impl_;
  if (m.indexed) return m.NextIndexed();
  auto rec = m.NextSequential();
  if (!rec && !m.config.topic.empty() && !m.sensor_of_topic.count(m.config.topic)) {
    bool declared = false;
    for (const auto& [id, c] : m.conns) declared |= c.info.topic == m.config.topic && c.wanted;
    if (!declared) {
      throw std::runtime_error(m.path + ": no LaserScan topic " + m.config.topic +
                               " (LaserScan topics: " + m.TopicList() + ")");
    }
  }
  return rec;
}

std::vector<SensorSpec> RosbagReader::sensors() const { return impl_->sensors; }
std::uint64_t RosbagReader::skipped() const { return impl_->skipped; }
const std::string& RosbagReader::path() const { return impl_->path; }
bool RosbagReader::indexed() const { return impl_->indexed; }
const std::string& RosbagReader::note() const { return impl_->note; }
const std::vector<std::string>& RosbagReader::warnings() const { return impl_->warnings; }

std::vector<BagConnection> RosbagReader::connections() const {
  std::vector<BagConnection> out;
  for (const auto& [id, c] : impl_->conns) out.push_back(c.info);
  return out;
}

}  // namespace rackdet
