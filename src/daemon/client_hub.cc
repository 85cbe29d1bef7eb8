#include "daemon/client_hub.h"

#include <algorithm>
#include <cerrno>
#include <sys/socket.h>
#include <unistd.h>

#include "daemon/listen_socket.h"
#include "daemon/worker.h"
#include "rackdet/protocol/protocol.h"

namespace rackdet::daemon {

namespace {

// Requests taken from one client per turn of the loop: a client pipelining thousands of
// requests is served in slices, between the other clients and the sensor.
constexpr std::size_t kRequestsPerTurn = 32;
constexpr double kAcceptPauseS = 0.2;  // accept() out of descriptors: retry after this

}  // namespace

ClientHub::ClientHub(Poller& poller, const DaemonConfig& config, DaemonStats& stats,
                     const Logger& log, HelloFn hello, RequestFn on_request)
    : poller_(poller),
      config_(config),
      stats_(stats),
      log_(log),
      hello_(std::move(hello)),
      on_request_(std::move(on_request)) {}

ClientHub::~ClientHub() {
  clients_.clear();
  if (listen_fd_ >= 0) ::close(listen_fd_);
  if (socket_created_) ::unlink(socket_path_.c_str());
}

std::string ClientHub::Listen(const OutputConfig& out) {
  std::string error;
  socket_path_ = out.socket;
  listen_fd_ = OpenListenSocket(out, log_, &error);
  if (listen_fd_ < 0) return error;
  socket_created_ = true;
  if (std::string why = ApplySocketPermissions(out, log_); !why.empty()) return why;
  poller_.Watch(listen_fd_, kTagListen, EPOLLIN);
  return "";
}

void ClientHub::StopListening() {
  poller_.Remove(listen_fd_);
  ::close(listen_fd_);
  listen_fd_ = -1;
  ::unlink(socket_path_.c_str());
  socket_created_ = false;
  stopped_listening_ = true;
}

void ClientHub::OnAccept() {
  for (;;) {
    const int fd = ::accept4(listen_fd_, nullptr, nullptr, SOCK_NONBLOCK | SOCK_CLOEXEC);
    if (fd < 0) {
      if (errno == EINTR) continue;
      if (errno == EMFILE || errno == ENFILE || errno == ENOBUFS || errno == ENOMEM) {
        // The connection waits in the backlog; the listening socket stays readable, so it is
        // left alone for a moment instead of spinning on it.
        log_.Log(LogKind::kClientError, LogLevel::kWarning,
                 Errno("accept") + "; pausing new connections", MonotonicNow());
        PauseAccepting(MonotonicNow());
      } else if (errno != EAGAIN && errno != EWOULDBLOCK) {
        log_.Log(LogKind::kClientError, LogLevel::kWarning, Errno("accept"), MonotonicNow());
      }
      return;
    }
    if (stopped_listening_) {
      Refuse(fd, "shutting down");
    } else if (clients_.size() >= static_cast<std::size_t>(config_.output.max_clients)) {
      Refuse(fd, "too many clients");
    } else {
      Admit(fd);
    }
  }
}

void ClientHub::Refuse(int fd, const std::string& why) {
  ++stats_.clients_refused;
  const std::string m =
      EncodeStatus("refused", [&](JsonWriter& w) { w.Key("reason").String(why); });
  (void)::send(fd, m.data(), m.size(), MSG_NOSIGNAL | MSG_DONTWAIT);
  ::close(fd);
  log_.Log(LogKind::kClientRefused, LogLevel::kWarning, "refused a client: " + why, MonotonicNow());
}

void ClientHub::Admit(int fd) {
  const std::uint64_t id = next_client_id_++;
  ++stats_.connections;
  auto client = std::make_unique<ClientConnection>(
      fd, id, static_cast<std::size_t>(config_.output.client_queue),
      static_cast<std::size_t>(config_.output.max_request_bytes));
  const std::uint32_t events = EPOLLIN | EPOLLRDHUP;
  if (!poller_.Add(fd, kTagClientBase + id, events)) {
    log_.Log(LogKind::kClientError, LogLevel::kWarning, Errno("cannot watch a new client"),
             MonotonicNow());
    return;  // the client's destructor closes it
  }
  client->epoll_events = events;
  ClientConnection& c = *client;
  clients_.emplace(id, std::move(client));
  log_.Log(
      LogKind::kClientConnection, LogLevel::kDebug,
      "client " + std::to_string(id) + " connected (" + std::to_string(clients_.size()) + " now)",
      MonotonicNow());
  Send(c, std::make_shared<const std::string>(hello_(id)));
}

void ClientHub::OnClient(std::uint64_t id, std::uint32_t events) {
  const auto it = clients_.find(id);
  if (it == clients_.end()) return;
  ClientConnection& c = *it->second;
  if (events & EPOLLOUT) {
    if (!c.Flush()) {
      failed_clients_.push_back(id);
      return;
    }
  }
  if ((events & (EPOLLHUP | EPOLLERR)) && c.queue_room() == 0) {
    // Gone (or broken) while its reading was paused: nobody is left to read the replies.
    failed_clients_.push_back(id);
    return;
  }
  if (events & (EPOLLIN | EPOLLRDHUP | EPOLLHUP | EPOLLERR)) ServeRequests(c);
  UpdateInterest(c);
}

void ClientHub::OnTick(double now) {
  if (accept_paused_ && now >= accept_resume_at_ && listen_fd_ >= 0) {
    accept_paused_ = false;
    poller_.Watch(listen_fd_, kTagListen, EPOLLIN);
  }
}

void ClientHub::AfterEvents() {
  ServeBufferedRequests();
  RemoveFailedClients();
}

void ClientHub::ServeRequests(ClientConnection& c) {
  // Never more requests than the queue has room for replies: a client that does not read
  // its replies is not read either (its own sends block), and loses none of them.
  const std::size_t budget = std::min(kRequestsPerTurn, c.queue_room());
  if (budget == 0) return;
  std::vector<ClientConnection::Line> lines;
  const bool open = c.ReadLines(&lines, budget);
  for (const auto& line : lines) on_request_(c, line);
  if (!open) {
    (void)c.Flush();  // what it can still take, e.g. after shutdown(SHUT_WR)
    failed_clients_.push_back(c.id());
  } else if (c.has_buffered_input()) {
    buffered_clients_.push_back(c.id());
  }
}

void ClientHub::ServeBufferedRequests() {
  std::vector<std::uint64_t> ids;
  ids.swap(buffered_clients_);
  std::sort(ids.begin(), ids.end());
  ids.erase(std::unique(ids.begin(), ids.end()), ids.end());
  for (const std::uint64_t id : ids) {
    const auto it = clients_.find(id);
    if (it == clients_.end()) continue;
    ClientConnection& c = *it->second;
    if (c.queue_room() == 0) continue;  // resumed from OnClient once its queue drains
    ServeRequests(c);
    UpdateInterest(c);
  }
}

void ClientHub::PauseAccepting(double now) {
  if (accept_paused_ || listen_fd_ < 0) return;
  poller_.Remove(listen_fd_);
  accept_paused_ = true;
  accept_resume_at_ = now + kAcceptPauseS;
}

void ClientHub::Send(ClientConnection& client, SharedMessage message, bool droppable) {
  client.Enqueue(std::move(message), droppable);
  if (!client.Flush()) {
    failed_clients_.push_back(client.id());
    return;
  }
  UpdateInterest(client);
}

void ClientHub::UpdateInterest(ClientConnection& c) {
  // Reading pauses while the queue is full (see ServeRequests); requests already buffered
  // are served from buffered_clients_ once it drains.
  const bool reading = c.queue_room() > 0;
  const std::uint32_t events =
      (reading ? static_cast<std::uint32_t>(EPOLLIN | EPOLLRDHUP) : 0u) |
      (c.want_write() ? static_cast<std::uint32_t>(EPOLLOUT) : 0u);
  if (reading && c.has_buffered_input() && !(c.epoll_events & EPOLLIN)) {
    buffered_clients_.push_back(c.id());
  }
  if (events == c.epoll_events) return;
  if (poller_.Modify(c.fd(), kTagClientBase + c.id(), events)) c.epoll_events = events;
}

void ClientHub::Broadcast(std::string message, unsigned type) {
  SharedMessage shared;
  for (auto& [id, c] : clients_) {
    if (!(c->subscription & type)) continue;
    if (!shared) shared = std::make_shared<const std::string>(std::move(message));
    Send(*c, shared, /*droppable=*/true);
  }
}

void ClientHub::RemoveClient(std::uint64_t id, const std::string& why) {
  const auto it = clients_.find(id);
  if (it == clients_.end()) return;
  stats_.departed_client_drops += it->second->dropped();
  poller_.Remove(it->second->fd());
  clients_.erase(it);
  log_.Log(LogKind::kClientConnection, LogLevel::kDebug,
           "client " + std::to_string(id) + " " + why + " (" + std::to_string(clients_.size()) +
               " left)",
           MonotonicNow());
  if (on_departure_) on_departure_(id);
}

void ClientHub::RemoveFailedClients() {
  // A departure may broadcast (its target ends), which may fail more clients.
  while (!failed_clients_.empty()) {
    std::vector<std::uint64_t> ids;
    ids.swap(failed_clients_);
    for (const std::uint64_t id : ids) RemoveClient(id, "disconnected");
  }
}

void ClientHub::SetClientLimits(std::size_t queue_limit, std::size_t max_line_bytes) {
  for (auto& [id, c] : clients_) {
    c->set_queue_limit(queue_limit);
    c->set_max_line_bytes(max_line_bytes);
  }
}

bool ClientHub::AllSent() const {
  return std::all_of(clients_.begin(), clients_.end(),
                     [](const auto& c) { return !c.second->want_write(); });
}

std::uint64_t ClientHub::messages_dropped() const {
  std::uint64_t dropped = stats_.departed_client_drops;
  for (const auto& [id, c] : clients_) dropped += c->dropped();
  return dropped;
}

void ClientHub::WritePerClient(JsonWriter& w) const {
  w.BeginArray();
  for (const auto& [id, c] : clients_) {
    w.BeginObject()
        .Key("client").Uint(id)
        .Key("queued").Uint(c->queued())
        .Key("sent").Uint(c->sent())
        .Key("dropped").Uint(c->dropped())
        .EndObject();
  }
  w.EndArray();
}

}  // namespace rackdet::daemon
