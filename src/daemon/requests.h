// Answers the clients' requests (docs/protocol.md, "Requests"): subscribe, set_target,
// enable, disable, stats and odometry. Every request line gets exactly one reply, after whatever it
// caused was broadcast; a line that is not a valid request gets an error reply and changes
// nothing. Blank lines are ignored.
//
// Contract: owned by the event loop and called on its thread only, by the client hub, one
// line at a time in the order received. It borrows the loop's configuration, counters,
// client hub and scan pipeline, which all outlive it; `live` gives the loop's state for
// the stats reply.
#pragma once

#include <functional>
#include <string>

#include "daemon/client.h"
#include "daemon/client_hub.h"
#include "daemon/scan_pipeline.h"
#include "daemon/stats.h"
#include "rackdet/config/config.h"
#include "rackdet/protocol/protocol.h"

namespace rackdet::daemon {

class RequestHandler {
 public:
  RequestHandler(const DaemonConfig& config, DaemonStats& stats, ClientHub& hub,
                 ScanPipeline& pipeline, std::function<LiveState()> live)
      : config_(config), stats_(stats), hub_(hub), pipeline_(pipeline), live_(std::move(live)) {}

  void Handle(ClientConnection& client, const ClientConnection::Line& line);

 private:
  /// The reply to a valid request, after acting on it.
  std::string Answer(ClientConnection& client, const Request& r);
  std::string SetTarget(const ClientConnection& client, const Request& r);
  std::string Stats(const ClientConnection& client, const Request& r) const;
  std::string Odometry(const Request& r);

  const DaemonConfig& config_;
  DaemonStats& stats_;
  ClientHub& hub_;
  ScanPipeline& pipeline_;
  std::function<LiveState()> live_;
};

}  // namespace rackdet::daemon
