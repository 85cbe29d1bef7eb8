// rackdet reference --rack R.rack --out R.refs: the multi-reference ICP's reference views of a
// rack type, ray cast from its model (reference_views.h), plus the full-outline reference.
#include <cstdio>
#include <ostream>
#include <sstream>
#include <string>

#include "cli/args.h"
#include "cli/commands.h"
#include "rackdet/formats/model_io.h"
#include "rackdet/formats/reference_io.h"
#include "rackdet/train/reference_views.h"

namespace rackdet::cli {
namespace {

constexpr const char* kUsage =
    "usage: rackdet reference --rack R.rack --out R.refs [--views a,b,...] [--spacing M]\n"
    "                         [--distance M] [--occlusion] [--no-outline] [--text]\n"
    "\n"
    "Ray casts a rack model into the reference views of the multi-reference ICP (paper Fig. 4)\n"
    "and writes them as a rackdet-refs file: one view per region around the rack (front,\n"
    "front-left, front-right, left, right, under, back, back-left, back-right), each the leg\n"
    "faces visible from its viewpoint sampled every --spacing metres with their normals, then\n"
    "the full outline (every face), the single reference of the F-Haar + single ICP baseline.\n"
    "\n"
    "  --rack R.rack    the rack model (required)\n"
    "  --out R.refs     the file to write (required)\n"
    "  --views LIST     comma-separated subset of the views, in that order (default: all nine)\n"
    "  --spacing M      sample spacing along the surfaces [m] (default 0.001)\n"
    "  --distance M     how far outside the legs the viewpoints stand [m] (default 1.5)\n"
    "  --occlusion      let legs hide each other (default: each leg is cast alone)\n"
    "  --no-outline     leave out the full-outline reference\n"
    "  --text           write the text form, not the binary one (same values, slower to load)\n";

std::vector<std::string> SplitCommas(const std::string& text) {
  std::vector<std::string> out;
  std::stringstream ss(text);
  std::string item;
  while (std::getline(ss, item, ',')) {
    if (!item.empty()) out.push_back(item);
  }
  return out;
}

}  // namespace

int RunReference(const Args& args, std::ostream& out, std::ostream& err) {
  ArgParser parser({"rack", "out", "views", "spacing", "distance"},
                   {"occlusion", "no-outline", "text", "help"});
  ReferenceViewConfig config;
  std::string rack_path, out_path;
  std::vector<std::string> wanted;
  try {
    parser.Parse(args);
    if (parser.Has("help")) {
      out << kUsage;
      return 0;
    }
    if (!parser.positional().empty()) throw UsageError("unexpected '" + parser.positional()[0] + "'");
    rack_path = parser.Get("rack", "");
    out_path = parser.Get("out", "");
    if (rack_path.empty()) throw UsageError("--rack is required");
    if (out_path.empty()) throw UsageError("--out is required");
    config.point_spacing = parser.GetDouble("spacing", config.point_spacing);
    config.view_distance = parser.GetDouble("distance", config.view_distance);
    if (!(config.point_spacing > 0.0) || config.point_spacing > 0.05) {
      throw UsageError("--spacing must be in (0, 0.05] m");
    }
    if (!(config.view_distance > 0.0)) throw UsageError("--distance must be > 0");
    config.inter_leg_occlusion = parser.Has("occlusion");
    wanted = SplitCommas(parser.Get("views", ""));
  } catch (const UsageError& e) {
    err << "rackdet reference: " << e.what() << "\n\n" << kUsage;
    return 2;
  }

  try {
    const RackModel rack = LoadRackModel(rack_path);
    const std::vector<NamedViewpoint> all = DefaultViewpoints(rack, config.view_distance);
    if (wanted.empty()) {
      config.viewpoints = all;
    } else {
      for (const std::string& name : wanted) {
        bool found = false;
        for (const NamedViewpoint& vp : all) {
          if (vp.name == name) config.viewpoints.push_back(vp), found = true;
        }
        if (!found) {
          std::string names;
          for (const NamedViewpoint& vp : all) names += (names.empty() ? "" : ", ") + vp.name;
          err << "rackdet reference: unknown view '" << name << "' (known: " << names << ")\n";
          return 2;
        }
      }
    }
    ReferenceSet set;
    set.rack = rack.name;
    set.views = BuildReferenceViews(rack, config);
    if (!parser.Has("no-outline")) set.views.push_back(BuildOutlineReference(rack, config.point_spacing));

    char spacing[32];
    std::snprintf(spacing, sizeof spacing, "%g", config.point_spacing);
    std::ostringstream comment;
    comment << "ICP reference views of " << rack.name << ", made by `rackdet reference` from "
            << rack_path << "\n"
            << "spacing " << spacing << " m, viewpoints " << config.view_distance
            << " m outside the legs, inter-leg occlusion " << (config.inter_leg_occlusion ? "on" : "off")
            << "; points in the rack frame, x y nx ny (unit outward normal)";
    SaveReferences(out_path, set, comment.str(),
                   parser.Has("text") ? ReferenceEncoding::kText : ReferenceEncoding::kBinary);
    for (const ReferenceView& v : set.views) {
      out << v.name << ": " << v.points_rack.size() << " points\n";
      if (v.points_rack.empty()) err << "rackdet reference: warning: view '" << v.name << "' sees nothing\n";
    }
    out << "wrote " << set.views.size() << " references to " << out_path << "\n";
  } catch (const std::exception& e) {
    err << "rackdet reference: " << e.what() << "\n";
    return 1;
  }
  return 0;
}

}  // namespace rackdet::cli
