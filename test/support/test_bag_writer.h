// A tiny ROS 1 bag v2.0 writer for tests only: LaserScan, Odometry (or any) messages in
// chunks stored uncompressed, bz2 or lz4 (compressed here with libbz2 / liblz4's frame API),
// with or without the index. Just enough of the format to build the cases the reader must handle.
#pragma once

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <iterator>
#include <map>
#include <stdexcept>
#include <string>
#include <vector>

#include <bzlib.h>
#include <lz4frame.h>

namespace rackdet::testing {

inline std::string U32(std::uint32_t v) { return std::string(reinterpret_cast<char*>(&v), 4); }
inline std::string U64(std::uint64_t v) { return std::string(reinterpret_cast<char*>(&v), 8); }
inline std::string F32(float v) { return std::string(reinterpret_cast<char*>(&v), 4); }
inline std::string F64(double v) { return std::string(reinterpret_cast<char*>(&v), 8); }
inline std::string Time(std::uint32_t sec, std::uint32_t nsec) { return U32(sec) + U32(nsec); }

inline std::string Field(const std::string& name, const std::string& value) {
  return U32(static_cast<std::uint32_t>(name.size() + 1 + value.size())) + name + "=" + value;
}
inline std::string Record(const std::string& header, const std::string& data) {
  return U32(static_cast<std::uint32_t>(header.size())) + header +
         U32(static_cast<std::uint32_t>(data.size())) + data;
}

/// sensor_msgs/LaserScan as ROS 1 serializes it.
struct TestScan {
  std::uint32_t seq = 0, sec = 100, nsec = 0;
  std::string frame = "laser";
  float angle_min = -1.5f, angle_max = 1.5f, angle_increment = 0.5f;
  float time_increment = 0.0f, scan_time = 0.1f, range_min = 0.05f, range_max = 10.0f;
  std::vector<float> ranges = {1, 2, 3, 4, 5, 6, 7};
  std::vector<float> intensities;

  std::string Serialize() const {
    std::string s = U32(seq) + Time(sec, nsec) + U32(static_cast<std::uint32_t>(frame.size())) + frame;
    for (float f : {angle_min, angle_max, angle_increment, time_increment, scan_time, range_min,
                    range_max}) {
      s += F32(f);
    }
    s += U32(static_cast<std::uint32_t>(ranges.size()));
    for (float r : ranges) s += F32(r);
    s += U32(static_cast<std::uint32_t>(intensities.size()));
    for (float i : intensities) s += F32(i);
    return s;
  }
};

inline const char* TestLaserScanDefinition() {
  return "# Single scan from a planar laser range-finder\n"
         "Header header\n"
         "float32 angle_min        # start angle of the scan [rad]\n"
         "float32 angle_max\nfloat32 angle_increment\nfloat32 time_increment\n"
         "float32 scan_time\nfloat32 range_min\nfloat32 range_max\n"
         "float32[] ranges\nfloat32[] intensities\n"
         "================================================================================\n"
         "MSG: std_msgs/Header\nuint32 seq\ntime stamp\nstring frame_id\n";
}

/// nav_msgs/Odometry as ROS 1 serializes it; the covariances and the twist are filled with
/// recognizable values that a reader must skip.
struct TestOdometry {
  std::uint32_t seq = 0, sec = 100, nsec = 0;
  std::string frame = "odom", child_frame = "base_link";
  double x = 0.0, y = 0.0, z = 0.0;
  double qx = 0.0, qy = 0.0, qz = 0.0, qw = 1.0;

  std::string Serialize() const {
    std::string s = U32(seq) + Time(sec, nsec) + U32(static_cast<std::uint32_t>(frame.size())) +
                    frame + U32(static_cast<std::uint32_t>(child_frame.size())) + child_frame;
    for (double v : {x, y, z, qx, qy, qz, qw}) s += F64(v);
    for (int i = 0; i < 36; ++i) s += F64(1000.0 + i);  // pose covariance
    for (int i = 0; i < 6; ++i) s += F64(-7.0 - i);     // twist
    for (int i = 0; i < 36; ++i) s += F64(2000.0 + i);  // twist covariance
    return s;
  }
};

/// nav_msgs/Odometry's message_definition as a ROS 1 recorder stores it (the comments cut).
inline const char* TestOdometryDefinition() {
  return "# This represents an estimate of a position and velocity in free space.\n"
         "Header header\nstring child_frame_id\ngeometry_msgs/PoseWithCovariance pose\n"
         "geometry_msgs/TwistWithCovariance twist\n"
         "================================================================================\n"
         "MSG: std_msgs/Header\nuint32 seq\ntime stamp\nstring frame_id\n"
         "================================================================================\n"
         "MSG: geometry_msgs/PoseWithCovariance\nPose pose\nfloat64[36] covariance\n"
         "================================================================================\n"
         "MSG: geometry_msgs/Pose\nPoint position\nQuaternion orientation\n"
         "================================================================================\n"
         "MSG: geometry_msgs/Point\nfloat64 x\nfloat64 y\nfloat64 z\n"
         "================================================================================\n"
         "MSG: geometry_msgs/Quaternion\nfloat64 x\nfloat64 y\nfloat64 z\nfloat64 w\n"
         "================================================================================\n"
         "MSG: geometry_msgs/TwistWithCovariance\nTwist twist\nfloat64[36] covariance\n"
         "================================================================================\n"
         "MSG: geometry_msgs/Twist\nVector3  linear\nVector3  angular\n"
         "================================================================================\n"
         "MSG: geometry_msgs/Vector3\nfloat64 x\nfloat64 y\nfloat64 z\n";
}

struct TestConnection {
  std::uint32_t id = 0;
  std::string topic = "/scan";
  std::string type = "sensor_msgs/LaserScan";
  std::string md5sum = "90c7ef2dc6895d81024acba2ac42f369";
  std::string definition = TestLaserScanDefinition();
};

struct TestMessage {
  std::uint32_t conn = 0;
  std::uint32_t sec = 0, nsec = 0;  ///< record time
  std::string data;
};

inline std::string CompressBz2(const std::string& in) {
  std::string out(in.size() + in.size() / 100 + 600, '\0');
  unsigned int len = static_cast<unsigned int>(out.size());
  if (BZ2_bzBuffToBuffCompress(out.data(), &len, const_cast<char*>(in.data()),
                               static_cast<unsigned int>(in.size()), 9, 0, 0) != BZ_OK) {
    throw std::runtime_error("bz2 compression failed");
  }
  out.resize(len);
  return out;
}

inline std::string CompressLz4(const std::string& in) {
  std::string out(LZ4F_compressFrameBound(in.size(), nullptr), '\0');
  const std::size_t len = LZ4F_compressFrame(out.data(), out.size(), in.data(), in.size(), nullptr);
  if (LZ4F_isError(len)) throw std::runtime_error("lz4 compression failed");
  out.resize(len);
  return out;
}

struct TestBagOptions {
  std::string compression = "none";  ///< none, bz2, lz4
  std::size_t messages_per_chunk = 1000;
  bool write_index = true;  ///< false: index_pos 0, as a bag that was never closed
};

/// Builds a bag's bytes: the connections, then chunks of messages in the given order.
inline std::string BuildBag(const std::vector<TestConnection>& conns,
                            const std::vector<TestMessage>& msgs, const TestBagOptions& opt = {}) {
  const auto conn_header = [](const TestConnection& c) {
    return Field("op", std::string(1, '\x07')) + Field("conn", U32(c.id)) + Field("topic", c.topic);
  };
  const auto conn_data = [](const TestConnection& c) {
    return Field("topic", c.topic) + Field("type", c.type) + Field("md5sum", c.md5sum) +
           Field("message_definition", c.definition);
  };
  std::string body;  // everything after the bag header record
  const std::uint64_t header_record_size = 4 + 69 + 4 + 4027;  // as rosbag pads it
  const std::uint64_t body_start = 13 + header_record_size;
  struct ChunkInfo {
    std::uint64_t pos;
    std::map<std::uint32_t, std::uint32_t> counts;
    std::uint64_t start, end;
  };
  std::vector<ChunkInfo> infos;
  std::map<std::uint32_t, bool> declared;
  for (std::size_t first = 0; first < msgs.size(); first += opt.messages_per_chunk) {
    std::string chunk;
    std::map<std::uint32_t, std::vector<std::pair<std::uint64_t, std::uint32_t>>> index;
    ChunkInfo info{body_start + body.size(), {}, ~0ull, 0};
    for (std::size_t i = first; i < msgs.size() && i < first + opt.messages_per_chunk; ++i) {
      const TestMessage& m = msgs[i];
      if (!declared[m.conn]) {
        for (const auto& c : conns) {
          if (c.id == m.conn) chunk += Record(conn_header(c), conn_data(c));
        }
        declared[m.conn] = true;
      }
      const std::uint64_t t = (static_cast<std::uint64_t>(m.nsec) << 32) | m.sec;
      index[m.conn].emplace_back(t, static_cast<std::uint32_t>(chunk.size()));
      chunk += Record(Field("op", std::string(1, '\x02')) + Field("conn", U32(m.conn)) +
                          Field("time", Time(m.sec, m.nsec)),
                      m.data);
      ++info.counts[m.conn];
      const std::uint64_t key = (static_cast<std::uint64_t>(m.sec) << 32) | m.nsec;
      info.start = std::min(info.start, key);
      info.end = std::max(info.end, key);
    }
    std::string stored = opt.compression == "bz2"   ? CompressBz2(chunk)
                         : opt.compression == "lz4" ? CompressLz4(chunk)
                                                    : chunk;
    body += Record(Field("op", std::string(1, '\x05')) + Field("compression", opt.compression) +
                       Field("size", U32(static_cast<std::uint32_t>(chunk.size()))),
                   stored);
    for (const auto& [conn, entries] : index) {
      std::string data;
      for (const auto& [t, off] : entries) data += U64(t) + U32(off);
      body += Record(Field("op", std::string(1, '\x04')) + Field("ver", U32(1)) +
                         Field("conn", U32(conn)) +
                         Field("count", U32(static_cast<std::uint32_t>(entries.size()))),
                     data);
    }
    infos.push_back(info);
  }
  const std::uint64_t index_pos = opt.write_index ? body_start + body.size() : 0;
  if (opt.write_index) {
    for (const auto& c : conns) body += Record(conn_header(c), conn_data(c));
    for (const auto& info : infos) {
      std::string data;
      for (const auto& [conn, n] : info.counts) data += U32(conn) + U32(n);
      const auto to_time = [](std::uint64_t key) {
        return Time(static_cast<std::uint32_t>(key >> 32), static_cast<std::uint32_t>(key));
      };
      body += Record(Field("op", std::string(1, '\x06')) + Field("ver", U32(1)) +
                         Field("chunk_pos", U64(info.pos)) + Field("start_time", to_time(info.start)) +
                         Field("end_time", to_time(info.end)) +
                         Field("count", U32(static_cast<std::uint32_t>(info.counts.size()))),
                     data);
    }
  }
  const std::string header = Field("chunk_count", U32(static_cast<std::uint32_t>(infos.size()))) +
                             Field("conn_count", U32(static_cast<std::uint32_t>(conns.size()))) +
                             Field("index_pos", U64(index_pos)) + Field("op", std::string(1, '\x03'));
  std::string bag = "#ROSBAG V2.0\n" + Record(header, std::string(4027, ' '));
  if (bag.size() != body_start) throw std::logic_error("bag header size");
  return bag + body;
}

inline void WriteFile(const std::string& path, const std::string& bytes) {
  std::ofstream f(path, std::ios::binary | std::ios::trunc);
  f.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  if (!f) throw std::runtime_error("cannot write " + path);
}

inline std::string ReadFile(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(f), std::istreambuf_iterator<char>());
}

}  // namespace rackdet::testing
