#pragma once
// FFmpeg's error codes as the words FFmpeg gives them.
extern "C" {
#include <libavutil/error.h>
}

#include <string>

namespace arsim::video {

inline std::string av_error(int code) {
  char buf[AV_ERROR_MAX_STRING_SIZE] = {0};
  av_strerror(code, buf, sizeof buf);
  return buf;
}

}  // namespace arsim::video
