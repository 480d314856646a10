# Host-side libraries: file formats, RGB-D sources, evaluation, configuration.
add_library(arsim_io STATIC io/image_io.cpp io/trajectory.cpp io/ply.cpp io/obj.cpp)
target_include_directories(arsim_io PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(arsim_io PUBLIC arsim_kernels Eigen3::Eigen PRIVATE PNG::PNG arsim_turbojpeg)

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

add_executable(arsim-server main.cpp)
target_link_libraries(arsim-server PRIVATE arsim_server_core CLI11::CLI11 spdlog::spdlog fmt::fmt Threads::Threads)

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
