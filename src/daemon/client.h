// One connected client of the daemon's socket: a bounded outgoing queue (oldest dropped and
// counted, so a client that never reads cannot stall anyone) and a bounded request reader.
// Requests are read in batches that fit the queue's free room: a client that sends requests
// faster than it reads the replies is slowed to its own pace (the loop stops reading it while
// its queue is full) instead of losing replies or holding up the loop.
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
  /// Appends up to `max_lines` complete lines: first from bytes read earlier, then from the
  /// socket until it has no more. Bytes past the last line taken stay buffered (see
  /// has_buffered_input). False when the peer closed or the connection failed (the caller
  /// then drops the client; a partial line is discarded).
  bool ReadLines(std::vector<Line>* lines, std::size_t max_lines);
  /// Bytes read from the socket but not yet scanned for lines: the loop must come back
  /// without waiting for the descriptor.
  bool has_buffered_input() const { return raw_pos_ < raw_.size(); }
  /// Messages the queue takes before it drops one.
  std::size_t queue_room() const { return queue_.size() < queue_limit_ ? queue_limit_ - queue_.size() : 0; }

  /// Queues a message. A full queue drops its oldest droppable message (a broadcast) that is
  /// not half written, or else a droppable newcomer. Replies and the hello are never dropped:
  /// they may exceed the limit, which flow control bounds (requests are read only while
  /// there is room, see queue_room).
  void Enqueue(SharedMessage message, bool droppable);
  /// Writes as much as the socket takes (MSG_NOSIGNAL). False on a fatal error.
  bool Flush();
  bool want_write() const { return !queue_.empty(); }

  void set_queue_limit(std::size_t limit) { queue_limit_ = limit; }
  void set_max_line_bytes(std::size_t bytes) { max_line_bytes_ = bytes; }
  std::size_t queued() const { return queue_.size(); }
  std::uint64_t dropped() const { return dropped_; }
  std::uint64_t sent() const { return sent_; }

  unsigned subscription = ~0u;  ///< MessageType bits the client receives

  /// The epoll events it is registered for (the loop's bookkeeping).
  std::uint32_t epoll_events = 0;

 private:
  int fd_;
  std::uint64_t id_;
  std::size_t queue_limit_;
  std::size_t max_line_bytes_;
  struct Queued {
    SharedMessage message;
    bool droppable;
  };
  std::deque<Queued> queue_;
  std::size_t front_offset_ = 0;  ///< bytes of queue_.front() already written
  std::string raw_;               ///< bytes received, scanned up to raw_pos_
  std::size_t raw_pos_ = 0;
  std::string in_;                ///< partial request line
  bool discarding_ = false;       ///< inside an over-long line
  std::uint64_t dropped_ = 0;
  std::uint64_t sent_ = 0;
};

}  // namespace rackdet::daemon
