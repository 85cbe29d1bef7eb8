// The daemon's socket side: the listening socket and the connected clients. It accepts
// (refusing beyond output.max_clients, and everyone once shutting down), reads requests in
// flow-controlled batches and hands each line to the request handler, queues replies and
// broadcasts on the clients' bounded queues (client.h), and removes the clients that fail.
//
// Contract: owned by the event loop and used on its thread only. It borrows the loop's
// Poller, configuration (read at each use, so a reload's limits apply from the next accept),
// counters and logger, which all outlive it. A client that fails is only marked; it is
// removed after the turn's events (AfterEvents), so a ClientConnection& handed to a callback
// stays valid for the whole turn. The destructor closes every descriptor it holds and
// removes the socket file it created.
#pragma once

#include <cstddef>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "daemon/client.h"
#include "daemon/log.h"
#include "daemon/poller.h"
#include "daemon/stats.h"
#include "rackdet/config/config.h"
#include "rackdet/protocol/json.h"

namespace rackdet::daemon {

class ClientHub {
 public:
  /// The hello for a new client.
  using HelloFn = std::function<std::string(std::uint64_t client_id)>;
  /// A client has gone (disconnected or failed), after it was removed; not at shutdown.
  using DepartureFn = std::function<void(std::uint64_t client_id)>;
  /// One request line of `client`, in the order received.
  using RequestFn =
      std::function<void(ClientConnection& client, const ClientConnection::Line& line)>;

  ClientHub(Poller& poller, const DaemonConfig& config, DaemonStats& stats, const Logger& log,
            HelloFn hello, RequestFn on_request);
  ~ClientHub();
  ClientHub(const ClientHub&) = delete;
  ClientHub& operator=(const ClientHub&) = delete;

  void set_on_departure(DepartureFn on_departure) { on_departure_ = std::move(on_departure); }

  /// Creates the socket of `out` with its permissions; an empty string or the reason. Once
  /// created, watches it (throws std::runtime_error if it cannot).
  std::string Listen(const OutputConfig& out);
  /// Closes the listening socket and removes its file: no new clients from here on.
  void StopListening();
  /// Where it listens (fixed until a restart).
  const std::string& socket_path() const { return socket_path_; }

  // --- the loop's events
  void OnAccept();
  void OnClient(std::uint64_t id, std::uint32_t events);
  /// Periodic: accepting again after a pause.
  void OnTick(double now);
  /// After the turn's events: serves the requests read but not served yet, then removes
  /// the clients that failed.
  void AfterEvents();
  /// Requests are waiting to be served: the loop must not block in epoll_wait.
  bool has_buffered_requests() const { return !buffered_clients_.empty(); }

  // --- sending
  /// `droppable`: a broadcast, which a full queue may drop; replies and the hello are not.
  void Send(ClientConnection& client, SharedMessage message, bool droppable = false);
  /// To every client subscribed to `type` (MessageType bits), droppable. The message is
  /// shared by their queues (moved in, not copied); with no such client it is dropped.
  void Broadcast(std::string message, unsigned type);

  /// New queue and request-line limits for the connected clients too.
  void SetClientLimits(std::size_t queue_limit, std::size_t max_line_bytes);
  /// Closes every client (shutdown; no messages are flushed any more).
  void DisconnectAll() { clients_.clear(); }
  /// No client has anything queued.
  bool AllSent() const;
  std::size_t size() const { return clients_.size(); }
  /// Messages dropped from full queues, by the clients connected now and departed.
  std::uint64_t messages_dropped() const;
  /// The stats reply's "per_client" array: client, queued, sent, dropped of each.
  void WritePerClient(JsonWriter& w) const;

 private:
  /// Sends `why` as a "refused" status (best effort) and closes `fd`.
  void Refuse(int fd, const std::string& why);
  void Admit(int fd);
  void ServeRequests(ClientConnection& client);
  void ServeBufferedRequests();
  void PauseAccepting(double now);
  void UpdateInterest(ClientConnection& client);
  void RemoveClient(std::uint64_t id, const std::string& why);
  void RemoveFailedClients();

  Poller& poller_;
  const DaemonConfig& config_;
  DaemonStats& stats_;
  const Logger& log_;
  HelloFn hello_;
  RequestFn on_request_;
  DepartureFn on_departure_;

  int listen_fd_ = -1;
  std::string socket_path_;
  bool socket_created_ = false;
  bool stopped_listening_ = false;
  bool accept_paused_ = false;
  double accept_resume_at_ = 0.0;  ///< [s] CLOCK_MONOTONIC

  std::map<std::uint64_t, std::unique_ptr<ClientConnection>> clients_;
  std::vector<std::uint64_t> failed_clients_;
  std::vector<std::uint64_t> buffered_clients_;  ///< requests read but not served yet
  std::uint64_t next_client_id_ = 1;
};

}  // namespace rackdet::daemon
