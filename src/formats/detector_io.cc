#include "rackdet/formats/detector_io.h"

#include <algorithm>
#include <filesystem>
#include <stdexcept>

#include "rackdet/formats/cascade_io.h"
#include "rackdet/formats/model_io.h"
#include "rackdet/formats/reference_io.h"

namespace rackdet {

namespace fs = std::filesystem;

RackPipeline LoadRackPipeline(const std::string& models_dir, const std::string& rack) {
  const fs::path dir(models_dir);
  RackPipeline p;
  p.model = LoadRackModel((dir / (rack + ".rack")).string());
  const std::string cascade_path = (dir / (rack + ".cascade")).string();
  p.cascade = LoadHaarCascade(cascade_path);
  const std::string refs_path = (dir / (rack + ".refs")).string();
  ReferenceSet refs = LoadReferences(refs_path);
  if (p.model.name != rack) {
    throw std::runtime_error((dir / (rack + ".rack")).string() + ": names rack '" + p.model.name +
                             "', expected '" + rack + "'");
  }
  if (!p.cascade.rack().empty() && p.cascade.rack() != rack) {
    throw std::runtime_error(cascade_path + ": is a cascade for rack '" + p.cascade.rack() +
                             "', expected '" + rack + "'");
  }
  if (refs.rack != rack) {
    throw std::runtime_error(refs_path + ": holds references of rack '" + refs.rack + "', expected '" +
                             rack + "'");
  }
  p.references = std::move(refs.views);
  return p;
}

std::vector<std::string> AvailableRacks(const std::string& models_dir) {
  std::vector<std::string> racks;
  std::error_code ec;
  for (const auto& entry : fs::directory_iterator(models_dir, ec)) {
    if (entry.path().extension() != ".rack") continue;
    const std::string name = entry.path().stem().string();
    const fs::path dir(models_dir);
    if (fs::exists(dir / (name + ".cascade")) && fs::exists(dir / (name + ".refs"))) racks.push_back(name);
  }
  if (ec) throw std::runtime_error(models_dir + ": cannot list the models directory: " + ec.message());
  std::sort(racks.begin(), racks.end());
  return racks;
}

std::unique_ptr<Detector> LoadDetector(const std::string& models_dir, const std::vector<std::string>& racks,
                                       const DetectorConfig& config) {
  std::vector<std::string> names = racks.empty() ? AvailableRacks(models_dir) : racks;
  if (names.empty()) {
    throw std::runtime_error(models_dir + ": no rack type with a .rack, a .cascade and a .refs file");
  }
  std::vector<RackPipeline> pipelines;
  for (const std::string& name : names) pipelines.push_back(LoadRackPipeline(models_dir, name));
  return std::make_unique<Detector>(std::move(pipelines), config);
}

}  // namespace rackdet
