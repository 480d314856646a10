#include "source/source.h"

#include <algorithm>
#include <cstdio>

#include "source/freenect_source.h"
#include "source/seven_scenes_source.h"
#include "source/synthetic_source.h"
#include "source/tum_source.h"

namespace arsim::source {

std::unique_ptr<RgbdSource> open_source(const std::string& uri, const SourceOptions& options) {
  const auto colon = uri.find(':');
  const std::string scheme = uri.substr(0, colon);
  const std::string arg = colon == std::string::npos ? "" : uri.substr(colon + 1);
  if (scheme == "kinect") {
    int index = 0;
    if (!arg.empty()) {
      char* end = nullptr;
      const long v = std::strtol(arg.c_str(), &end, 10);
      if (*end || v < 0) throw SourceError("source '" + uri + "': kinect index must be a non-negative integer");
      index = int(v);
    }
    return open_kinect(index, options);
  }
  if (arg.empty() && scheme != "synthetic")
    throw SourceError("source '" + uri + "': expected SCHEME:ARGUMENT, e.g. tum:DIR");
  if (scheme == "fakenect") return open_fakenect(arg, options);
  if (scheme == "tum") return std::make_unique<TumSource>(arg, options);
  if (scheme == "7scenes") return std::make_unique<SevenScenesSource>(arg, options);
  if (scheme == "synthetic") return open_synthetic(arg.empty() ? "room" : arg, options);
  throw SourceError("source '" + uri + "': unknown scheme '" + scheme +
                    "' (expected kinect, fakenect, tum, 7scenes or synthetic)");
}

std::string check_depth(const std::vector<float>& depth, const std::string& what, double units_per_metre) {
  std::vector<float> valid;
  valid.reserve(depth.size());
  for (float d : depth)
    if (d > 0.0f) valid.push_back(d);
  if (valid.empty()) return what + ": no valid depth pixels";
  const auto mid = valid.begin() + valid.size() / 2;
  std::nth_element(valid.begin(), mid, valid.end());
  const float median = *mid;
  // A Kinect sees 0.4-8 m; a median far outside means the units are wrong.
  if (median < 0.2f || median > 15.0f) {
    char buf[256];
    std::snprintf(buf, sizeof buf,
                  ": depth scale looks wrong: median depth %.3g m at %.6g units per metre (expected 0.2-15 m)",
                  double(median), units_per_metre);
    return what + buf;
  }
  return {};
}

}  // namespace arsim::source
