// The event loop's epoll set. Each descriptor is registered with a tag (epoll_data.u64)
// that says whose it is, so that the loop hands each event to its owner.
//
// Contract: owned by the event loop and used on its thread only; the client hub borrows it
// to register the listening socket and the clients. The destructor closes the epoll
// descriptor (registrations go with it); the registered descriptors stay their owners'.
#pragma once

#include <cstdint>
#include <sys/epoll.h>

namespace rackdet::daemon {

inline constexpr std::uint64_t kTagSignal = 1, kTagTimer = 2, kTagWorker = 3, kTagListen = 4,
                               kTagSensor = 5;
/// Client `id` is registered as kTagClientBase + id.
inline constexpr std::uint64_t kTagClientBase = 16;

class Poller {
 public:
  Poller() = default;
  ~Poller();
  Poller(const Poller&) = delete;
  Poller& operator=(const Poller&) = delete;

  /// Creates the epoll descriptor; false (errno set) when it cannot.
  bool Open();
  /// Registers `fd`; throws std::runtime_error when it cannot (the loop's own descriptors,
  /// without which it cannot run).
  void Watch(int fd, std::uint64_t tag, std::uint32_t events);
  /// EPOLL_CTL_ADD / EPOLL_CTL_MOD; false (errno set) when it fails.
  bool Add(int fd, std::uint64_t tag, std::uint32_t events);
  bool Modify(int fd, std::uint64_t tag, std::uint32_t events);
  /// Unregisters `fd`; fails harmlessly when it is not registered or already closed.
  void Remove(int fd);
  /// epoll_wait(2): the number of events, or -1 with errno set.
  int Wait(epoll_event* events, int max_events, int timeout_ms);

 private:
  int fd_ = -1;
};

}  // namespace rackdet::daemon
