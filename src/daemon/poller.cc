#include "daemon/poller.h"

#include <stdexcept>
#include <unistd.h>

#include "daemon/log.h"

namespace rackdet::daemon {

namespace {

bool Control(int epoll_fd, int op, int fd, std::uint64_t tag, std::uint32_t events) {
  epoll_event ev{};
  ev.events = events;
  ev.data.u64 = tag;
  return ::epoll_ctl(epoll_fd, op, fd, &ev) == 0;
}

}  // namespace

Poller::~Poller() {
  if (fd_ >= 0) ::close(fd_);
}

bool Poller::Open() {
  fd_ = ::epoll_create1(EPOLL_CLOEXEC);
  return fd_ >= 0;
}

void Poller::Watch(int fd, std::uint64_t tag, std::uint32_t events) {
  if (!Add(fd, tag, events)) throw std::runtime_error(Errno("epoll_ctl add"));
}

bool Poller::Add(int fd, std::uint64_t tag, std::uint32_t events) {
  return Control(fd_, EPOLL_CTL_ADD, fd, tag, events);
}

bool Poller::Modify(int fd, std::uint64_t tag, std::uint32_t events) {
  return Control(fd_, EPOLL_CTL_MOD, fd, tag, events);
}

void Poller::Remove(int fd) { ::epoll_ctl(fd_, EPOLL_CTL_DEL, fd, nullptr); }

int Poller::Wait(epoll_event* events, int max_events, int timeout_ms) {
  return ::epoll_wait(fd_, events, max_events, timeout_ms);
}

}  // namespace rackdet::daemon
