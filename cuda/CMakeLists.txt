# Kernels: written once, compiled for the configured backend.
arsim_kernel_library(arsim_kernels
  core/backend.cu
  fusion/preprocess.cu
  fusion/icp.cu
  fusion/dense_volume.cu
  fusion/hashed_volume.cu
  fusion/marching_cubes_table.cpp
  synthetic/render.cu
  synthetic/room.cpp
)

# The KinectFusion pipeline: host orchestration of the kernels (Eigen solves the
# 6x6 ICP systems here, never in device code).
add_library(arsim_fusion STATIC fusion/kinfu.cpp)
target_link_libraries(arsim_fusion PUBLIC arsim_kernels Eigen3::Eigen)

# The unified particle solver and the scene view it collides with.
arsim_kernel_library(arsim_solver
  scene/sdf_grid.cu
  solver/solver.cu
  solver/objects.cu
  solver/stage_grid.cu
  solver/stage_integrate.cu
  solver/stage_contacts.cu
  solver/stage_fluid.cu
  solver/stage_cloth.cu
  solver/stage_rigid.cu
  solver/readout.cu
  solver/shapes.cpp
)
target_link_libraries(arsim_solver PUBLIC arsim_kernels)

# The solver's validation suite: cases with textbook answers and stability
# cases, each with its bound, run by arsim-validate and asserted by the tests.
add_library(arsim_validate STATIC solver/validate/solver_cases.cpp solver/validate/fused_scenes.cpp
  solver/validate/fused_cases.cpp)
target_link_libraries(arsim_validate PUBLIC arsim_solver arsim_fusion)

add_executable(arsim-validate solver/validate/validate_main.cpp)
target_link_libraries(arsim-validate PRIVATE arsim_validate CLI11::CLI11 nlohmann_json::nlohmann_json)
