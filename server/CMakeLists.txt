# Host-side libraries: file formats, RGB-D sources, evaluation, configuration.
# Image files alone, without the kernels, so that the viewer can save frames.
add_library(arsim_image STATIC io/image_io.cpp)
target_include_directories(arsim_image PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(arsim_image PRIVATE PNG::PNG arsim_turbojpeg)

add_library(arsim_io STATIC io/trajectory.cpp io/ply.cpp io/obj.cpp)
target_include_directories(arsim_io PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(arsim_io PUBLIC arsim_image arsim_kernels Eigen3::Eigen)

add_library(arsim_sources STATIC
  source/source.cpp
  source/file_source_util.cpp
  source/tum_source.cpp
  source/seven_scenes_source.cpp
  source/synthetic_source.cpp
  source/kinect_depth_model.cpp
  source/freenect_source.cpp
)
target_include_directories(arsim_sources PUBLIC ${CMAKE_CURRENT_SOURCE_DIR} PRIVATE ${FREENECT_INCLUDE_DIR})
target_link_libraries(arsim_sources PUBLIC arsim_io arsim_kernels PRIVATE nlohmann_json::nlohmann_json Threads::Threads ${CMAKE_DL_LIBS})

add_library(arsim_eval STATIC eval/ate.cpp eval/depth_agreement.cpp eval/surface_error.cpp)
target_include_directories(arsim_eval PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(arsim_eval PUBLIC arsim_io arsim_kernels Eigen3::Eigen OpenMP::OpenMP_CXX)

add_library(arsim_server_core STATIC fusion_runner.cpp config.cpp report.cpp scene_file.cpp sim_runner.cpp
  commands.cpp stream_session.cpp)
target_include_directories(arsim_server_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(arsim_server_core PUBLIC arsim_fusion arsim_solver arsim_sources arsim_eval arsim_wire nlohmann_json::nlohmann_json spdlog::spdlog fmt::fmt)

# The compositing renderer (OpenGL 3.3 core through libepoxy, headless by
# EGL) and the H.264 video (FFmpeg's libavcodec/libavformat), found without
# pkg-config so that a bare GPU machine with .deb files in a prefix builds
# too. Where either is missing the server is built without video.
find_path(EPOXY_INCLUDE_DIR epoxy/gl.h)
find_library(EPOXY_LIBRARY NAMES epoxy libepoxy.so.0)
option(ARSIM_VIDEO "Build the H.264 video where FFmpeg's libraries are found" ON)
if(ARSIM_VIDEO)
  find_path(AVCODEC_INCLUDE_DIR libavcodec/avcodec.h PATH_SUFFIXES ffmpeg)
  foreach(_av avcodec avformat avutil swscale)
    string(TOUPPER ${_av} _AV)
    find_library(${_AV}_LIBRARY NAMES ${_av})
  endforeach()
endif()
if(EPOXY_INCLUDE_DIR AND EPOXY_LIBRARY)
  add_library(arsim_render STATIC render/gl_math.cpp render/gl_context.cpp render/compositor.cpp render/shape_mesh.cpp)
  target_include_directories(arsim_render PUBLIC ${CMAKE_CURRENT_SOURCE_DIR} ${EPOXY_INCLUDE_DIR})
  target_link_libraries(arsim_render PUBLIC ${EPOXY_LIBRARY} PRIVATE arsim_shaders)
  # EGL only: no X11 headers needed (a GPU machine has none).
  target_compile_definitions(arsim_render PRIVATE EGL_NO_X11 MESA_EGL_NO_X11_HEADERS)
  set(ARSIM_HAVE_RENDER ON PARENT_SCOPE)
  set(ARSIM_HAVE_RENDER ON)
else()
  message(STATUS "arsim: no renderer (needs libepoxy-dev and EGL)")
endif()
if(ARSIM_HAVE_RENDER)
  add_library(arsim_scene_render STATIC render/scene_renderer.cpp)
  target_link_libraries(arsim_scene_render PUBLIC arsim_render arsim_server_core)
endif()
if(ARSIM_VIDEO AND AVCODEC_INCLUDE_DIR AND AVCODEC_LIBRARY AND AVFORMAT_LIBRARY AND AVUTIL_LIBRARY AND SWSCALE_LIBRARY)
  add_library(arsim_video STATIC video/h264_encoder.cpp video/h264_decoder.cpp video/mp4_writer.cpp)
  target_include_directories(arsim_video PUBLIC ${CMAKE_CURRENT_SOURCE_DIR} ${AVCODEC_INCLUDE_DIR})
  target_link_libraries(arsim_video PUBLIC ${AVFORMAT_LIBRARY} ${AVCODEC_LIBRARY} ${SWSCALE_LIBRARY} ${AVUTIL_LIBRARY})
endif()
if(TARGET arsim_scene_render AND TARGET arsim_video)
  add_library(arsim_video_output STATIC video_output.cpp)
  target_link_libraries(arsim_video_output PUBLIC arsim_scene_render arsim_video)
  target_compile_definitions(arsim_video_output PUBLIC ARSIM_HAVE_VIDEO=1)
else()
  message(STATUS "arsim: the server is built without video (needs the renderer and libavcodec-dev, libavformat-dev, libswscale-dev)")
endif()

add_executable(arsim-server main.cpp)
target_link_libraries(arsim-server PRIVATE arsim_server_core CLI11::CLI11 spdlog::spdlog fmt::fmt Threads::Threads)
if(TARGET arsim_video_output)
  target_link_libraries(arsim-server PRIVATE arsim_video_output)
endif()

add_executable(arsim-bench-fusion bench_fusion.cpp)
target_link_libraries(arsim-bench-fusion PRIVATE arsim_server_core CLI11::CLI11)

# The solver's validation and stability cases, shared by arsim-validate and the tests.
add_library(arsim_validate STATIC validate/solver_cases.cpp)
target_include_directories(arsim_validate PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(arsim_validate PUBLIC arsim_solver)

add_executable(arsim-validate validate/validate_main.cpp)
target_link_libraries(arsim-validate PRIVATE arsim_validate CLI11::CLI11 nlohmann_json::nlohmann_json)

add_executable(arsim-bench-solver bench_solver.cpp)
target_link_libraries(arsim-bench-solver PRIVATE arsim_solver CLI11::CLI11 nlohmann_json::nlohmann_json)

# libFuzzer target for the command decoder (ARSIM_FUZZ with clang; see the file's comment).
if(ARSIM_FUZZ)
  add_executable(fuzz_commands fuzz_commands.cpp)
  target_compile_options(fuzz_commands PRIVATE -g -fsanitize=fuzzer,address,undefined)
  target_link_options(fuzz_commands PRIVATE -fsanitize=fuzzer,address,undefined)
  target_link_libraries(fuzz_commands PRIVATE arsim_server_core)
endif()

add_executable(arsim-bench-stream bench_stream.cpp)
target_link_libraries(arsim-bench-stream PRIVATE arsim_wire CLI11::CLI11 nlohmann_json::nlohmann_json Threads::Threads)

# The renderer's and the encoder's cost per frame (the encoder where FFmpeg is found).
if(TARGET arsim_scene_render)
  add_executable(arsim-bench-render bench_render.cpp)
  target_link_libraries(arsim-bench-render PRIVATE arsim_scene_render CLI11::CLI11 nlohmann_json::nlohmann_json)
  if(TARGET arsim_video)
    target_link_libraries(arsim-bench-render PRIVATE arsim_video)
    target_compile_definitions(arsim-bench-render PRIVATE ARSIM_HAVE_VIDEO=1)
  endif()
endif()
