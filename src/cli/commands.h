// The subcommands of the `rackdet` tool. Each takes its arguments after the subcommand
// name, prints to the given streams and returns the process exit code (0 ok, 1 failure,
// 2 usage error).
#pragma once

#include <iosfwd>
#include <string>
#include <vector>

namespace rackdet::cli {

using Args = std::vector<std::string>;

int RunSimulate(const Args& args, std::ostream& out, std::ostream& err);
int RunInfo(const Args& args, std::ostream& out, std::ostream& err);
int RunRender(const Args& args, std::ostream& out, std::ostream& err);
int RunTrain(const Args& args, std::ostream& out, std::ostream& err);
int RunReference(const Args& args, std::ostream& out, std::ostream& err);
int RunReplay(const Args& args, std::ostream& out, std::ostream& err);
int RunEval(const Args& args, std::ostream& out, std::ostream& err);
int RunBench(const Args& args, std::ostream& out, std::ostream& err);
int RunEmulate(const Args& args, std::ostream& out, std::ostream& err);
int RunConvert(const Args& args, std::ostream& out, std::ostream& err);
/// `rackdet listen`: prints rackdetd's poses as they arrive (src/cli/listen_command.cc).
int RunListen(const Args& args, std::ostream& out, std::ostream& err);

}  // namespace rackdet::cli
