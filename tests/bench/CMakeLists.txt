# The benchmark programs: what accuracy costs in time, per subsystem
# (docs/performance.md quotes them with their commands).
add_executable(arsim-bench-fusion bench_fusion.cpp)
target_link_libraries(arsim-bench-fusion PRIVATE arsim_server_core CLI11::CLI11)

add_executable(arsim-bench-solver bench_solver.cpp)
target_link_libraries(arsim-bench-solver PRIVATE arsim_solver CLI11::CLI11 nlohmann_json::nlohmann_json)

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

# The fusion kernels one at a time (Google Benchmark).
find_package(benchmark REQUIRED)
add_executable(arsim-bench-kernels bench_kernels.cpp)
target_link_libraries(arsim-bench-kernels PRIVATE arsim_fusion arsim_kernels benchmark::benchmark)
