#include "daemon/client.h"

#include <cerrno>
#include <sys/socket.h>
#include <unistd.h>

namespace rackdet::daemon {

ClientConnection::ClientConnection(int fd, std::uint64_t id, std::size_t queue_limit, std::size_t max_line_bytes)
    : fd_(fd), id_(id), queue_limit_(queue_limit < 1 ? 1 : queue_limit), max_line_bytes_(max_line_bytes) {}

ClientConnection::~ClientConnection() {
  if (fd_ >= 0) ::close(fd_);
}

bool ClientConnection::ReadLines(std::vector<Line>* lines, std::size_t max_lines) {
  constexpr std::size_t kReadBytes = 16384;
  std::size_t taken = 0;
  for (;;) {
    while (raw_pos_ < raw_.size() && taken < max_lines) {
      const char c = raw_[raw_pos_++];
      if (c == '\n') {
        if (!discarding_) {
          if (!in_.empty() && in_.back() == '\r') in_.pop_back();
          lines->push_back({std::move(in_), false});
          ++taken;
        }
        in_.clear();
        discarding_ = false;
        continue;
      }
      if (discarding_) continue;
      if (in_.size() >= max_line_bytes_) {
        // Reported once; the rest of the line is thrown away so memory stays bounded.
        lines->push_back({std::string(), true});
        ++taken;
        in_.clear();
        discarding_ = true;
        continue;
      }
      in_ += c;
    }
    if (taken >= max_lines) return true;  // the rest waits for the next batch
    raw_.resize(kReadBytes);
    raw_pos_ = 0;
    const ssize_t n = ::recv(fd_, raw_.data(), raw_.size(), 0);
    raw_.resize(n > 0 ? static_cast<std::size_t>(n) : 0);
    if (n == 0) return false;
    if (n < 0) {
      if (errno == EINTR) continue;
      return errno == EAGAIN || errno == EWOULDBLOCK;
    }
  }
}

void ClientConnection::Enqueue(SharedMessage message, bool droppable) {
  while (queue_.size() >= queue_limit_) {
    // Never drop a half-written message (that would corrupt the stream), nor a reply.
    auto victim = queue_.begin() + (front_offset_ > 0 ? 1 : 0);
    while (victim != queue_.end() && !victim->droppable) ++victim;
    if (victim == queue_.end()) {
      if (droppable) {
        ++dropped_;
        return;
      }
      break;
    }
    queue_.erase(victim);
    ++dropped_;
  }
  queue_.push_back({std::move(message), droppable});
}

bool ClientConnection::Flush() {
  while (!queue_.empty()) {
    const std::string& m = *queue_.front().message;
    const ssize_t n = ::send(fd_, m.data() + front_offset_, m.size() - front_offset_, MSG_NOSIGNAL | MSG_DONTWAIT);
    if (n < 0) {
      if (errno == EINTR) continue;
      if (errno == EAGAIN || errno == EWOULDBLOCK) return true;
      return false;
    }
    front_offset_ += static_cast<std::size_t>(n);
    if (front_offset_ == m.size()) {
      queue_.pop_front();
      front_offset_ = 0;
      ++sent_;
    }
  }
  return true;
}

}  // namespace rackdet::daemon
