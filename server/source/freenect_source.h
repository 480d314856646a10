#pragma once
// Kinect v1 through libfreenect, live or replayed: `kinect[:INDEX]` loads the
// real libfreenect, `fakenect:DIR` loads libfreenect's own fakenect replay
// library (which reads a fakenect-record dump) behind the same API, so both
// run the very same code below.
#include <memory>
#include <string>
#include <vector>

#include "source/source.h"

namespace arsim::source {

std::unique_ptr<RgbdSource> open_kinect(int index, const SourceOptions& options);
std::unique_ptr<RgbdSource> open_fakenect(const std::string& dir, const SourceOptions& options);

// Checks a fakenect-record dump before libfreenect replays it (fakenect exits
// the process on a missing file and reads past the end of a short one).
struct FakenectDumpCheck {
  std::vector<std::string> good_lines;  // INDEX.txt lines safe to replay, in order
  std::vector<std::string> problems;    // one message per dropped line, naming the file
  int depth_frames = 0, color_frames = 0;
};
FakenectDumpCheck check_fakenect_dump(const std::string& dir);

// Where libfreenect's fakenect library is looked for, in order.
std::vector<std::string> fakenect_library_candidates();

}  // namespace arsim::source
