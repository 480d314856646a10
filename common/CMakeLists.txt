# What the server and the clients both use: image files, the compositing
# renderer and the H.264 video. Nothing here depends on server/ or client/.
# Libraries are found without pkg-config, so that a GPU host with the Debian
# packages unpacked into a prefix (deploy/offline) builds too.

# Image files (PNG, JPEG).
add_library(arsim_image STATIC media/image_io.cpp)
target_include_directories(arsim_image PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(arsim_image PRIVATE PNG::PNG arsim_turbojpeg)

# The compositing renderer: OpenGL 3.3 core through libepoxy, headless by EGL.
# Where libepoxy is missing, nothing that draws is built.
find_path(EPOXY_INCLUDE_DIR epoxy/gl.h)
find_library(EPOXY_LIBRARY NAMES epoxy libepoxy.so.0)
if(EPOXY_INCLUDE_DIR AND EPOXY_LIBRARY)
  add_library(arsim_render STATIC render/gl_math.cpp render/gl_context.cpp render/compositor.cpp render/shape_mesh.cpp)
  target_include_directories(arsim_render PUBLIC ${CMAKE_CURRENT_SOURCE_DIR} ${EPOXY_INCLUDE_DIR})
  target_link_libraries(arsim_render PUBLIC ${EPOXY_LIBRARY} PRIVATE arsim_shaders)
  # EGL only: no X11 headers needed (a headless GPU host has none).
  target_compile_definitions(arsim_render PRIVATE EGL_NO_X11 MESA_EGL_NO_X11_HEADERS)
else()
  message(STATUS "arsim: no renderer (needs libepoxy-dev and EGL)")
endif()

# H.264 encoding and decoding and the MP4 writer (FFmpeg's libavcodec,
# libavformat, libswscale). Where they are missing, nothing has video.
option(ARSIM_VIDEO "Build the H.264 video where FFmpeg's libraries are found" ON)
if(ARSIM_VIDEO)
  find_path(AVCODEC_INCLUDE_DIR libavcodec/avcodec.h PATH_SUFFIXES ffmpeg)
  foreach(_av avcodec avformat avutil swscale)
    string(TOUPPER ${_av} _AV)
    find_library(${_AV}_LIBRARY NAMES ${_av})
  endforeach()
  if(AVCODEC_INCLUDE_DIR AND AVCODEC_LIBRARY AND AVFORMAT_LIBRARY AND AVUTIL_LIBRARY AND SWSCALE_LIBRARY)
    add_library(arsim_video STATIC media/h264_encoder.cpp media/h264_decoder.cpp media/mp4_writer.cpp)
    target_include_directories(arsim_video PUBLIC ${CMAKE_CURRENT_SOURCE_DIR} ${AVCODEC_INCLUDE_DIR})
    target_link_libraries(arsim_video PUBLIC ${AVFORMAT_LIBRARY} ${AVCODEC_LIBRARY} ${SWSCALE_LIBRARY} ${AVUTIL_LIBRARY})
  else()
    message(STATUS "arsim: no video (needs libavcodec-dev, libavformat-dev, libswscale-dev)")
  endif()
endif()
