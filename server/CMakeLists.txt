# The server: file formats, RGB-D sources, evaluation, configuration, the
# scene and its commands, the stream session, and what it renders and encodes.
add_library(arsim_io STATIC io/trajectory.cpp io/ply.cpp io/obj.cpp)
target_include_directories(arsim_io PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(arsim_io PUBLIC arsim_image arsim_kernels arsim_solver Eigen3::Eigen)

add_library(arsim_sources STATIC
  source/source.cpp
  source/file_source_util.cpp
  source/tum_source.cpp
  source/seven_scenes_source.cpp
  source/synthetic_source.cpp
  source/kinect_depth_model.cpp
  source/freenect_source.cpp
  source/capture.cpp
)
target_include_directories(arsim_sources PUBLIC ${CMAKE_CURRENT_SOURCE_DIR} PRIVATE ${FREENECT_INCLUDE_DIR})
target_link_libraries(arsim_sources PUBLIC arsim_io arsim_kernels PRIVATE nlohmann_json::nlohmann_json Threads::Threads ${CMAKE_DL_LIBS})

add_library(arsim_eval STATIC eval/ate.cpp eval/depth_agreement.cpp eval/surface_error.cpp)
target_include_directories(arsim_eval PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(arsim_eval PUBLIC arsim_io arsim_kernels Eigen3::Eigen OpenMP::OpenMP_CXX)

add_library(arsim_server_core STATIC fusion_runner.cpp config.cpp report.cpp fields.cpp scene_file.cpp sim_runner.cpp
  commands.cpp mesh_updates.cpp stream_session.cpp process.cpp)
target_include_directories(arsim_server_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(arsim_server_core PUBLIC arsim_fusion arsim_solver arsim_sources arsim_eval arsim_wire
  arsim_version nlohmann_json::nlohmann_json spdlog::spdlog fmt::fmt)

# The fused room and the simulated objects drawn over the camera's picture
# (common/render), and that picture encoded as H.264 (common/media).
if(TARGET arsim_render)
  add_library(arsim_scene_render STATIC scene_renderer.cpp)
  target_link_libraries(arsim_scene_render PUBLIC arsim_render arsim_server_core)
endif()
if(TARGET arsim_scene_render AND TARGET arsim_video)
  add_library(arsim_video_output STATIC video_output.cpp)
  target_link_libraries(arsim_video_output PUBLIC arsim_scene_render arsim_video)
  target_compile_definitions(arsim_video_output PUBLIC ARSIM_HAVE_VIDEO=1)
else()
  message(STATUS "arsim: the server is built without video (needs the renderer and FFmpeg's libraries)")
endif()

# The frame loop over all of the above, and the command line that configures it.
add_library(arsim_pipeline STATIC pipeline.cpp command_line.cpp)
target_link_libraries(arsim_pipeline PUBLIC arsim_server_core PRIVATE CLI11::CLI11 Threads::Threads)
if(TARGET arsim_video_output)
  target_link_libraries(arsim_pipeline PRIVATE arsim_video_output)
endif()

add_executable(arsim-server main.cpp)
target_link_libraries(arsim-server PRIVATE arsim_pipeline)
