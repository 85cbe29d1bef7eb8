// OpenAnyScanSource: the one entry point every command uses to read a recording.
#include "rackdet/formats/scan_source.h"

#include <cstring>
#include <fstream>
#include <sstream>
#include <stdexcept>

#include <zlib.h>

#include "rackdet/formats/carmen_reader.h"
#include "rackdet/formats/rosbag_reader.h"
#include "rackdet/formats/scan_log.h"

namespace rackdet {
namespace {

// Enough to get past a long comment header; only the first record's name is looked at.
constexpr int kSniffBytes = 1 << 16;

std::string ReadStart(const std::string& path, bool* gzip) {
  std::ifstream raw(path, std::ios::binary);
  if (!raw) throw std::runtime_error(path + ": cannot open");
  char magic[2] = {};
  raw.read(magic, 2);
  *gzip = raw.gcount() == 2 && static_cast<unsigned char>(magic[0]) == 0x1f &&
          static_cast<unsigned char>(magic[1]) == 0x8b;
  raw.close();
  // zlib reads a plain file as it is, and a gzip file decompressed.
  gzFile f = gzopen(path.c_str(), "rb");
  if (f == nullptr) throw std::runtime_error(path + ": cannot open");
  std::string buf(kSniffBytes, '\0');
  const int n = gzread(f, buf.data(), kSniffBytes);
  gzclose(f);
  buf.resize(n > 0 ? static_cast<std::size_t>(n) : 0);
  return buf;
}

bool StartsWith(const std::string& s, const char* prefix) {
  return s.compare(0, std::strlen(prefix), prefix) == 0;
}

}  // namespace

const char* ScanFormatName(ScanFormat format) {
  switch (format) {
    case ScanFormat::kNative: return "rackdet-scanlog";
    case ScanFormat::kRosbag: return "ROS bag";
    case ScanFormat::kCarmen: return "CARMEN log";
    case ScanFormat::kUnknown: break;
  }
  return "unknown";
}

ScanFormat DetectScanFormat(const std::string& path, std::string* detail) {
  std::string why;
  bool gzip = false;
  const std::string start = ReadStart(path, &gzip);
  ScanFormat format = ScanFormat::kUnknown;
  if (StartsWith(start, "#ROSBAG V2.0\n")) {
    if (gzip) {
      why = "a gzip-compressed ROS bag: decompress it first (gunzip)";
    } else {
      format = ScanFormat::kRosbag;
    }
  } else if (StartsWith(start, "#ROSBAG V")) {
    why = "ROS bag version " + start.substr(9, start.find('\n') - 9) +
          " is not supported (only 2.0; `rosbag fix` converts older bags)";
  } else if (start.empty()) {
    why = "the file is empty";
  } else if (start.find('\0') != std::string::npos) {
    why = "binary content that is not a ROS bag";
  } else {
    std::istringstream lines(start);
    std::string line;
    bool carmen_comment = false;
    while (format == ScanFormat::kUnknown && std::getline(lines, line)) {
      std::istringstream words(line);
      std::string word;
      if (!(words >> word)) continue;
      if (word[0] == '#') {
        carmen_comment |= line.find("message formats defined") != std::string::npos;
        continue;
      }
      if (word == "rackdet-scanlog") {
        format = ScanFormat::kNative;
      } else if (IsCarmenRecordName(word)) {
        format = ScanFormat::kCarmen;
      } else {
        why = "first record '" + word.substr(0, 40) +
              "' is neither 'rackdet-scanlog' nor a CARMEN record";
        break;
      }
    }
    if (format == ScanFormat::kUnknown && why.empty()) {
      if (carmen_comment) {
        format = ScanFormat::kCarmen;
      } else {
        why = "only comments, no record";
      }
    }
  }
  if (detail) *detail = why;
  return format;
}

std::unique_ptr<ScanSource> OpenAnyScanSource(const std::string& path, const std::string& topic,
                                              const std::string& odom_topic) {
  std::string why;
  switch (DetectScanFormat(path, &why)) {
    case ScanFormat::kRosbag: {
      RosbagReaderConfig config;
      config.topic = topic;
      config.odom_topic = odom_topic;
      return std::make_unique<RosbagReader>(path, config);
    }
    case ScanFormat::kCarmen: {
      CarmenReaderConfig config;
      config.sensor = topic;
      auto reader = std::make_unique<CarmenReader>(path, config);
      if (!topic.empty() && reader->sensors().empty()) {
        throw std::runtime_error(path + ": no CARMEN laser records of type " + topic +
                                 " (types: FLASER, RLASER, RAWLASER1-4, ROBOTLASER1-2)");
      }
      return reader;
    }
    case ScanFormat::kNative: {
      auto source = OpenScanLog(path);
      if (!topic.empty()) {
        const auto sensors = source->sensors();
        if (sensors.empty() || sensors.front().name != topic) {
          throw std::runtime_error(path + ": a rackdet scan log of sensor '" +
                                   (sensors.empty() ? "" : sensors.front().name) +
                                   "' has no topic " + topic);
        }
      }
      return source;
    }
    case ScanFormat::kUnknown: break;
  }
  throw std::runtime_error(path + ": not a recognized scan recording (" + why +
                           "); expected a rackdet scan log, a ROS 1 bag v2.0 or a CARMEN log");
}

}  // namespace rackdet
