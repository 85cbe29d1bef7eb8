// rackdet reference --rack R.rack --out R.refs: the multi-reference ICP's reference views of a
// rack type, ray cast from its model (reference_views.h), plus the full-outline reference.
#include <cstdio>
#include <memory>
#include <ostream>
#include <sstream>
#include <string>

#include "cli/commands.h"
#include "cli/options.h"
#include "rackdet/formats/model_io.h"
#include "rackdet/formats/reference_io.h"
#include "rackdet/train/reference_views.h"

namespace rackdet::cli {
namespace {

struct ReferenceOptions {
  std::string rack_path, out_path;
  std::string views;  ///< comma-separated; empty: all nine
  ReferenceViewConfig config;
  bool no_outline = false;
  bool text = false;  ///< write the text form instead of the binary one
};

void AddOptions(CLI::App& app, ReferenceOptions* o) {
  app.footer(
      "Ray casts a rack model into the reference views of the multi-reference ICP (paper Fig. 4)\n"
      "and writes them as a rackdet-refs file: one view per region around the rack (front,\n"
      "front-left, front-right, left, right, under, back, back-left, back-right), each the leg\n"
      "faces visible from its viewpoint sampled every --spacing metres with their normals, then\n"
      "the full outline (every face), the single reference of the F-Haar + single ICP baseline.");
  app.add_option("--rack", o->rack_path, "the rack model")->required()->type_name("R.rack");
  app.add_option("--out", o->out_path, "the file to write")->required()->type_name("R.refs");
  app.add_option("--views", o->views,
                 "comma-separated subset of the views, in that order (default: all nine)")
      ->type_name("LIST");
  AddNumber(app, "--spacing", &o->config.point_spacing, "sample spacing along the surfaces [m]")
      ->type_name("M")
      ->check(Between(0, 0.05, false, true));
  AddNumber(app, "--distance", &o->config.view_distance,
            "how far outside the legs the viewpoints stand [m]")
      ->type_name("M")
      ->check(Above(0));
  app.add_flag("--occlusion", o->config.inter_leg_occlusion,
               "let legs hide each other (default: each leg is cast alone)");
  app.add_flag("--no-outline", o->no_outline, "leave out the full-outline reference");
  app.add_flag("--text", o->text, "write the text form, not the binary one (same values, slower to load)");
}

std::vector<std::string> SplitCommas(const std::string& text) {
  std::vector<std::string> out;
  std::stringstream ss(text);
  std::string item;
  while (std::getline(ss, item, ',')) {
    if (!item.empty()) out.push_back(item);
  }
  return out;
}

int Reference(const ReferenceOptions& o, std::ostream& out, std::ostream& err) {
  ReferenceViewConfig config = o.config;
  const std::string& rack_path = o.rack_path;
  const std::string& out_path = o.out_path;
  const std::vector<std::string> wanted = SplitCommas(o.views);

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
    if (!o.no_outline) set.views.push_back(BuildOutlineReference(rack, config.point_spacing));

    char spacing[32];
    std::snprintf(spacing, sizeof spacing, "%g", config.point_spacing);
    std::ostringstream comment;
    comment << "ICP reference views of " << rack.name << ", made by `rackdet reference` from "
            << rack_path << "\n"
            << "spacing " << spacing << " m, viewpoints " << config.view_distance
            << " m outside the legs, inter-leg occlusion " << (config.inter_leg_occlusion ? "on" : "off")
            << "; points in the rack frame, x y nx ny (unit outward normal)";
    SaveReferences(out_path, set, comment.str(), o.text ? ReferenceEncoding::kText : ReferenceEncoding::kBinary);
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

}  // namespace

Run AddReference(CLI::App& app) {
  auto o = std::make_shared<ReferenceOptions>();
  AddOptions(app, o.get());
  return [o](const Args&, std::ostream& out, std::ostream& err) { return Reference(*o, out, err); };
}

}  // namespace rackdet::cli
