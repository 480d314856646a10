find_package(GTest REQUIRED)
include(GoogleTest)

# Test binaries stay here (build/tests), beside their CTest files.
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})

# The recorded datasets the tests read (found in ARSIM_DATA_DIR, top
# CMakeLists.txt), each with the least it holds: files and MiB. Without them
# those tests skip, naming the folder; with ARSIM_REQUIRE_DATA (CI) a missing
# or short recording stops the configuration here, and a test that finds one
# missing at run time fails instead of skipping.
set(ARSIM_RECORDINGS
  "tum_fr2_desk_50:104:31"
  "7scenes_redkitchen_0000_0299:901:35"
  "fakenect_planes:662:54")
set(_missing "")
foreach(_rec IN LISTS ARSIM_RECORDINGS)
  string(REPLACE ":" ";" _rec "${_rec}")
  list(GET _rec 0 _name)
  list(GET _rec 1 _want_files)
  list(GET _rec 2 _want_mib)
  set(_dir "${ARSIM_DATA_DIR}/${_name}")
  if(NOT IS_DIRECTORY "${_dir}")
    list(APPEND _missing "${_name} (no folder ${_dir})")
    continue()
  endif()
  file(GLOB_RECURSE _files LIST_DIRECTORIES false "${_dir}/*")
  list(LENGTH _files _nfiles)
  set(_bytes 0)
  foreach(_f IN LISTS _files)
    file(SIZE "${_f}" _size)
    math(EXPR _bytes "${_bytes} + ${_size}")
  endforeach()
  math(EXPR _mib "${_bytes} / 1048576")
  if(_nfiles LESS _want_files OR _mib LESS _want_mib)
    list(APPEND _missing "${_name} (${_nfiles} files, ${_mib} MiB in ${_dir}, expected at least ${_want_files} files, ${_want_mib} MiB)")
  endif()
endforeach()
if(_missing)
  string(REPLACE ";" "\n  " _list "${_missing}")
  if(ARSIM_REQUIRE_DATA)
    message(FATAL_ERROR "arsim: ARSIM_REQUIRE_DATA is on and recordings are missing or incomplete:\n  ${_list}\n"
      "Set ARSIM_DATA_DIR (environment or -DARSIM_DATA_DIR=...) to the folder that holds them.")
  endif()
  message(STATUS "arsim: the tests that read these recordings will skip:\n  ${_list}")
else()
  message(STATUS "arsim: recordings found in ${ARSIM_DATA_DIR}")
endif()

add_library(arsim_test_main STATIC test_main.cpp test_util.cpp)
target_link_libraries(arsim_test_main PUBLIC GTest::gtest arsim_server_core)
target_compile_definitions(arsim_test_main PUBLIC
  ARSIM_DATA_DIR="${ARSIM_DATA_DIR}"
  ARSIM_REQUIRE_DATA_DEFAULT=$<BOOL:${ARSIM_REQUIRE_DATA}>
  ARSIM_CONFIG_DIR="${PROJECT_SOURCE_DIR}/deploy/configs"
  ARSIM_SERVER_BINARY="$<TARGET_FILE:arsim-server>")
target_include_directories(arsim_test_main PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})

# arsim_test(NAME LABEL sources...): one GoogleTest binary, its cases labelled.
function(arsim_test name label)
  add_executable(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE arsim_test_main)
  gtest_discover_tests(${name} PROPERTIES LABELS "${label}" DISCOVERY_TIMEOUT 60)
endfunction()

arsim_kernel_library(arsim_test_kernels unit/launch_graph_kernels.cu unit/scene_query_kernels.cu)
target_link_libraries(arsim_test_kernels PUBLIC arsim_kernels)
arsim_test(test_kernels unit
  unit/test_backend.cpp
  unit/test_preprocess.cpp
  unit/test_icp.cpp
  unit/test_volume.cpp
  unit/test_hashed_volume.cpp
  unit/test_marching_cubes.cpp
  unit/test_synthetic.cpp)
target_link_libraries(test_kernels PRIVATE arsim_test_kernels)
arsim_test(test_solver_unit unit
  unit/test_pbd.cpp
  unit/test_solver.cpp
  unit/test_neighbours.cpp
  unit/test_scene_sdf.cpp)
target_link_libraries(test_solver_unit PRIVATE arsim_solver)
arsim_test(test_host unit
  unit/test_io.cpp
  unit/test_ate.cpp
  unit/test_config.cpp
  unit/test_scene_file.cpp
  unit/test_commands.cpp
  unit/test_mesh_updates.cpp)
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
arsim_test(test_solver_fused validation
  validation/test_solver_fused.cpp)
target_link_libraries(test_solver_fused PRIVATE arsim_validate)
arsim_test(test_fusion_acceptance validation
  validation/test_fusion_acceptance.cpp)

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
# Minutes of spawns, removes and viewers against one server (ARSIM_SOAK_SECONDS).
arsim_test(test_soak integration integration/test_soak.cpp)
add_dependencies(test_soak arsim-server)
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
  # deploy/demo.sh on this build's programs: what the README's first command writes.
  arsim_test(test_demo integration integration/test_demo.cpp)
  target_link_libraries(test_demo PRIVATE arsim_wire)
  target_compile_definitions(test_demo PRIVATE ARSIM_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  add_dependencies(test_demo arsim-server arsim-play)
  arsim_test(test_video_cli integration integration/test_video_cli.cpp)
  target_link_libraries(test_video_cli PRIVATE arsim_video arsim_wire)
  add_dependencies(test_video_cli arsim-server)
  if(TARGET arsim-view)
    add_dependencies(test_video_cli arsim-view)
    target_compile_definitions(test_video_cli PRIVATE ARSIM_CLIENT_DIR="$<TARGET_FILE_DIR:arsim-view>")
  endif()
endif()
