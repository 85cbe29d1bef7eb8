// rackdet: the command-line tool. Only wires subcommands together.
#include <iostream>
#include <map>
#include <memory>
#include <string>

#include <CLI/CLI.hpp>

#include "cli/commands.h"
#include "cli/options.h"
#include "rackdet/version.h"
#include "tools/git_revision.h"

namespace {

struct Entry {
  const char* name;
  const char* summary;
  rackdet::cli::Run (*add)(CLI::App&);
};

// In the order --help lists them.
constexpr Entry kCommands[] = {
    {"bench", "the paper's Table I on our data: four methods, one run", rackdet::cli::AddBench},
    {"convert", "a ROS bag, CARMEN or scan log to the native scan log", rackdet::cli::AddConvert},
    {"emulate", "serve a scan log as a live SCIP 2.0 or CoLa-A sensor on loopback",
     rackdet::cli::AddEmulate},
    {"eval", "compare detections with the logs' truth", rackdet::cli::AddEval},
    {"info", "sensor, scan count and racks of a scan log", rackdet::cli::AddInfo},
    {"listen", "connect to rackdetd and print rack poses as they arrive", rackdet::cli::AddListen},
    {"reference", "build a rack's multi-view ICP references", rackdet::cli::AddReference},
    {"render", "draw one scan (points, truth, detections) as SVG", rackdet::cli::AddRender},
    {"regress", "replay scan logs and compare with a golden replay", rackdet::cli::AddRegress},
    {"replay", "run the detector over scan logs, JSON Lines out", rackdet::cli::AddReplay},
    {"simulate", "simulate LiDAR scans of a scenario into a scan log", rackdet::cli::AddSimulate},
    {"train", "train a rack type's Haar cascade on simulated scans", rackdet::cli::AddTrain},
};

}  // namespace

int main(int argc, char** argv) {
  CLI::App app("rackdet: rack detection for 2-D LiDAR, offline tools (the daemon is rackdetd).",
               "rackdet");
  app.set_version_flag("--version", std::string("rackdet ") + RACKDET_VERSION_STRING + " (git " +
                                        rackdet::GitRevision() + ")");
  // The last of a repeated option wins; the subcommands inherit this and the formatter.
  app.option_defaults()->multi_option_policy(CLI::MultiOptionPolicy::TakeLast);
  // One subcommand: a word after its name is then never taken for another subcommand.
  app.require_subcommand(1);
  auto formatter = std::make_shared<rackdet::cli::HelpFormatter>();
  formatter->column_width(34);
  app.formatter(formatter);
  std::map<std::string, rackdet::cli::Run> runs;
  for (const Entry& c : kCommands) runs[c.name] = c.add(*app.add_subcommand(c.name, c.summary));
  app.footer("rackdet <command> --help shows a command's options.");  // after: not inherited

  const std::string command = argc > 1 ? argv[1] : "";
  if (argc < 2) {
    std::cerr << app.help();
    return 2;
  }
  if (!runs.count(command) && command != "--help" && command != "-h" && command != "--version") {
    std::cerr << "rackdet: unknown command '" << command << "'\n" << app.help();
    return 2;
  }
  const std::string who = runs.count(command) ? "rackdet " + command : "rackdet";
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp&) {
    std::cout << app.help();
    return 0;
  } catch (const CLI::CallForVersion& e) {
    std::cout << e.what() << "\n";
    return 0;
  } catch (const CLI::ParseError& e) {
    std::cerr << who << ": " << e.what() << "\n" << who << " --help lists the options.\n";
    return 2;
  }
  const rackdet::cli::Args args(argv + 2, argv + argc);
  try {
    return runs.at(command)(args, std::cout, std::cerr);
  } catch (const rackdet::cli::UsageError& e) {
    std::cerr << who << ": " << e.what() << "\n";
    return 2;
  } catch (const std::exception& e) {
    std::cerr << who << ": " << e.what() << "\n";
    return 1;
  }
}
