find_package(GTest REQUIRED)
include(GoogleTest)

# Real recordings live beside the checkout (../shared/data); tests that need
# them skip with a message naming the folder when it is absent. The GPU run
# points ARSIM_DATA_DIR at the copy it carries.
set(ARSIM_DATA_DIR "${PROJECT_SOURCE_DIR}/../shared/data" CACHE PATH "Folder with the shared RGB-D recordings")

add_library(arsim_test_main STATIC test_main.cpp test_util.cpp)
target_link_libraries(arsim_test_main PUBLIC GTest::gtest arsim_server_core)
target_compile_definitions(arsim_test_main PUBLIC
  ARSIM_DATA_DIR="${ARSIM_DATA_DIR}"
  ARSIM_CONFIG_DIR="${PROJECT_SOURCE_DIR}/deploy/configs"
  ARSIM_SERVER_BINARY="$<TARGET_FILE:arsim-server>")
target_include_directories(arsim_test_main PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})

# arsim_test(NAME LABEL sources...): one GoogleTest binary, its cases labelled.
function(arsim_test name label)
  add_executable(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE arsim_test_main)
  gtest_discover_tests(${name} PROPERTIES LABELS "${label}" DISCOVERY_TIMEOUT 60)
endfunction()

arsim_test(test_kernels unit
  unit/test_backend.cpp
  unit/test_preprocess.cpp
  unit/test_icp.cpp
  unit/test_volume.cpp
  unit/test_marching_cubes.cpp
  unit/test_synthetic.cpp)
arsim_test(test_solver_unit unit
  unit/test_pbd.cpp
  unit/test_solver.cpp
  unit/test_neighbours.cpp)
target_link_libraries(test_solver_unit PRIVATE arsim_solver)
arsim_test(test_host unit
  unit/test_io.cpp
  unit/test_ate.cpp
  unit/test_config.cpp
  unit/test_scene_file.cpp)
arsim_test(test_sources integration
  integration/test_sources.cpp
  integration/test_server_cli.cpp)
add_dependencies(test_sources arsim-server)
arsim_test(test_solver_validation validation
  validation/test_solver_validation.cpp)
target_link_libraries(test_solver_validation PRIVATE arsim_validate)
arsim_test(test_solver_stability stability
  validation/test_solver_stability.cpp)
target_link_libraries(test_solver_stability PRIVATE arsim_validate)
arsim_test(test_fusion_acceptance validation
  validation/test_fusion_acceptance.cpp)

if(ARSIM_BUILD_BENCHMARKS)
  find_package(benchmark REQUIRED)
  add_executable(bench_kernels bench/bench_kernels.cpp)
  target_link_libraries(bench_kernels PRIVATE arsim_fusion arsim_kernels benchmark::benchmark)
endif()

# MCAP writer and reader (proto/mcap): a standalone gtest binary, without arsim_test_main and the project it
# pulls in. Its cross-check against the official Python reader runs when deploy/setup-test-tools.sh has made
# .venv-test/ at the repository root, and is skipped (saying so) otherwise.
add_executable(test_mcap unit/test_mcap.cpp)
target_link_libraries(test_mcap PRIVATE arsim_mcap GTest::gtest_main)
target_compile_definitions(test_mcap PRIVATE ARSIM_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
gtest_discover_tests(test_mcap PROPERTIES LABELS unit DISCOVERY_TIMEOUT 60)

# The protocol library on its own (no solver, no fusion): its unit tests and
# the stream's sockets on loopback.
add_executable(test_wire unit/test_wire.cpp)
target_link_libraries(test_wire PRIVATE arsim_wire GTest::gtest_main)
gtest_discover_tests(test_wire PROPERTIES LABELS unit DISCOVERY_TIMEOUT 60)
add_executable(test_stream integration/test_stream.cpp)
target_link_libraries(test_stream PRIVATE arsim_wire GTest::gtest_main Threads::Threads)
gtest_discover_tests(test_stream PROPERTIES LABELS integration DISCOVERY_TIMEOUT 60)
arsim_test(test_stream_cli integration integration/test_stream_cli.cpp)
target_compile_definitions(test_stream_cli PRIVATE ARSIM_CLIENT_DIR="$<TARGET_FILE_DIR:arsim-spawn>")
add_dependencies(test_stream_cli arsim-server arsim-spawn arsim-play arsim-record arsim-relay)
if(TARGET arsim_view)
  add_executable(test_view unit/test_view.cpp)
  target_link_libraries(test_view PRIVATE arsim_view GTest::gtest_main)
  gtest_discover_tests(test_view PROPERTIES LABELS unit DISCOVERY_TIMEOUT 60)
  add_dependencies(test_stream_cli arsim-view)
  target_compile_definitions(test_stream_cli PRIVATE ARSIM_HAVE_VIEWER=1)
endif()

# The compositing renderer on Mesa (headless EGL) and the video's encoder and
# MP4 writer (libavcodec/libavformat), where the build has them.
if(TARGET arsim_scene_render)
  arsim_test(test_render unit unit/test_render.cpp)
  target_link_libraries(test_render PRIVATE arsim_scene_render)
endif()
if(TARGET arsim_video)
  add_executable(test_video unit/test_video.cpp)
  target_link_libraries(test_video PRIVATE arsim_video GTest::gtest_main)
  gtest_discover_tests(test_video PROPERTIES LABELS unit DISCOVERY_TIMEOUT 60)
endif()
if(TARGET arsim_video_output)
  arsim_test(test_video_cli integration integration/test_video_cli.cpp)
  target_link_libraries(test_video_cli PRIVATE arsim_video arsim_wire)
  add_dependencies(test_video_cli arsim-server)
  if(TARGET arsim-view)
    add_dependencies(test_video_cli arsim-view)
    target_compile_definitions(test_video_cli PRIVATE ARSIM_CLIENT_DIR="$<TARGET_FILE_DIR:arsim-view>")
  endif()
endif()
