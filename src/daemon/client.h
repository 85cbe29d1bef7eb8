// One connected client of the daemon's socket: a bounded outgoing queue (oldest dropped and
// counted, so a client that never reads cannot stall anyone) and a bounded request reader.
//
// Contract: owned and used by the loop's thread only; the descriptor is non-blocking and is
// closed by the destructor. Messages are shared between clients (one string per broadcast).
#pragma once

#include <cstddef>
#include <cstdint>
#include <deque>
#include <memory>
#include <string>
#include <vector>

namespace rackdet::daemon {

using SharedMessage = std::shared_ptr<const std::string>;

class ClientConnection {
 public:
  ClientConnection(int fd, std::uint64_t id, std::size_t queue_limit, std::size_t max_line_bytes);
  ~ClientConnection();
  ClientConnection(const ClientConnection&) = delete;
  ClientConnection& operator=(const ClientConnection&) = delete;

  int fd() const { return fd_; }
  std::uint64_t id() const { return id_; }

  /// One complete request line, or an over-long one (reported once, its bytes discarded up
  /// to the next newline).
  struct Line {
    std::string text;
    bool too_long = false;
  };
  /// Reads what the socket has; appends complete lines. False when the peer closed or the
  /// connection failed (the caller then drops the client).
  bool ReadLines(std::vector<Line>* lines);

  /// Queues a message. A full queue drops its oldest message that is not half written.
  void Enqueue(SharedMessage message);
  /// Writes as much as the socket takes (MSG_NOSIGNAL). False on a fatal error.
  bool Flush();
  bool want_write() const { return !queue_.empty(); }

  void set_queue_limit(std::size_t limit) { queue_limit_ = limit; }
  void set_max_line_bytes(std::size_t bytes) { max_line_bytes_ = bytes; }
  std::size_t queued() const { return queue_.size(); }
  std::uint64_t dropped() const { return dropped_; }
  std::uint64_t sent() const { return sent_; }

  unsigned subscription = ~0u;  ///< MessageType bits the client receives

  /// Set while registered for EPOLLOUT (the loop's bookkeeping).
  bool epoll_out = false;

 private:
  int fd_;
  std::uint64_t id_;
  std::size_t queue_limit_;
  std::size_t max_line_bytes_;
  std::deque<SharedMessage> queue_;
  std::size_t front_offset_ = 0;  ///< bytes of queue_.front() already written
  std::string in_;                ///< partial request line
  bool discarding_ = false;       ///< inside an over-long line
  std::uint64_t dropped_ = 0;
  std::uint64_t sent_ = 0;
};

}  // namespace rackdet::daemon
