// rackdet: the command-line tool. Only wires subcommands together.
#include <cstring>
#include <iostream>
#include <map>
#include <string>
#include <vector>

#include "cli/args.h"
#include "cli/commands.h"
#include "rackdet/version.h"
#include "tools/git_revision.h"

namespace {

using Command = int (*)(const rackdet::cli::Args&, std::ostream&, std::ostream&);

struct Entry {
  Command run;
  const char* summary;
};

const std::map<std::string, Entry>& Commands() {
  static const std::map<std::string, Entry> commands = {
      {"simulate", {rackdet::cli::RunSimulate, "simulate LiDAR scans of a scenario into a scan log"}},
      {"info", {rackdet::cli::RunInfo, "sensor, scan count and racks of a scan log"}},
      {"render", {rackdet::cli::RunRender, "draw one scan (points, truth, detections) as SVG"}},
      {"train", {rackdet::cli::RunTrain, "train a rack type's Haar cascade on simulated scans"}},
      {"reference", {rackdet::cli::RunReference, "build a rack's multi-view ICP references"}},
      {"replay", {rackdet::cli::RunReplay, "run the detector over scan logs, JSON Lines out"}},
      {"eval", {rackdet::cli::RunEval, "compare detections with the logs' truth"}},
      {"emulate", {rackdet::cli::RunEmulate, "serve a scan log as a live SCIP 2.0 or CoLa-A sensor on loopback"}},
      {"bench", {rackdet::cli::RunBench, "the paper's Table I on our data: four methods, one run"}},
      {"convert", {rackdet::cli::RunConvert, "a ROS bag, CARMEN or scan log to the native scan log"}},
      {"listen", {rackdet::cli::RunListen, "connect to rackdetd and print rack poses as they arrive"}},
  };
  return commands;
}

void PrintUsage(std::ostream& os) {
  os << "usage: rackdet <command> [args...]\n\ncommands:\n";
  for (const auto& [name, entry] : Commands()) {
    os << "  " << name << std::string(12 - name.size(), ' ') << entry.summary << "\n";
  }
  os << "\nrackdet <command> --help shows a command's options.\n";
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2 || !std::strcmp(argv[1], "--help") || !std::strcmp(argv[1], "-h")) {
    PrintUsage(argc < 2 ? std::cerr : std::cout);
    return argc < 2 ? 2 : 0;
  }
  if (!std::strcmp(argv[1], "--version")) {
    std::cout << "rackdet " << RACKDET_VERSION_STRING << " (git " << rackdet::GitRevision() << ")\n";
    return 0;
  }
  const auto it = Commands().find(argv[1]);
  if (it == Commands().end()) {
    std::cerr << "rackdet: unknown command '" << argv[1] << "'\n";
    PrintUsage(std::cerr);
    return 2;
  }
  const rackdet::cli::Args args(argv + 2, argv + argc);
  try {
    return it->second.run(args, std::cout, std::cerr);
  } catch (const rackdet::cli::UsageError& e) {
    std::cerr << "rackdet " << argv[1] << ": " << e.what() << "\n";
    return 2;
  } catch (const std::exception& e) {
    std::cerr << "rackdet " << argv[1] << ": " << e.what() << "\n";
    return 1;
  }
}
