#include "rackdet/detect/detector_config.h"

namespace rackdet {

const char* MethodName(DetectionMethod m) {
  switch (m) {
    case DetectionMethod::kTraditionalHaar: return "haar";
    case DetectionMethod::kFHaar: return "f-haar";
    case DetectionMethod::kFHaarSingleIcp: return "f-haar-icp";
    case DetectionMethod::kProposed: return "proposed";
  }
  return "?";
}

bool ParseMethod(const std::string& name, DetectionMethod* m) {
  for (DetectionMethod c : {DetectionMethod::kTraditionalHaar, DetectionMethod::kFHaar,
                            DetectionMethod::kFHaarSingleIcp, DetectionMethod::kProposed}) {
    if (name == MethodName(c)) {
      *m = c;
      return true;
    }
  }
  return false;
}

}  // namespace rackdet
