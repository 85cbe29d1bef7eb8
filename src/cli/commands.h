// The subcommands of the `rackdet` tool. Each file declares its command's options in one
// place (a struct of options with their defaults, and the function that adds them to the
// subcommand's CLI::App) and returns how to run the command once they are parsed.
#pragma once

#include <functional>
#include <iosfwd>
#include <string>
#include <vector>

namespace CLI {
class App;
}

namespace rackdet::cli {

using Args = std::vector<std::string>;

/// Runs a parsed subcommand: `args` are the words after its name as given (simulate and
/// train record them in the files they write). Prints to the streams and returns the exit
/// code: 0 ok, 1 failure; a UsageError it throws means 2.
using Run = std::function<int(const Args& args, std::ostream& out, std::ostream& err)>;

/// Each adds its options to `app` (the subcommand, named and described by the caller), which
/// must outlive the returned Run; the parsed values live in the Run.
Run AddSimulate(CLI::App& app);
Run AddInfo(CLI::App& app);
Run AddRender(CLI::App& app);
Run AddTrain(CLI::App& app);
Run AddReference(CLI::App& app);
Run AddReplay(CLI::App& app);
/// `rackdet regress`: a replay compared with a golden replay (src/cli/regress_command.cc).
Run AddRegress(CLI::App& app);
Run AddEval(CLI::App& app);
Run AddBench(CLI::App& app);
Run AddEmulate(CLI::App& app);
Run AddConvert(CLI::App& app);
/// `rackdet listen`: prints rackdetd's poses as they arrive (src/cli/listen_command.cc).
Run AddListen(CLI::App& app);

}  // namespace rackdet::cli
