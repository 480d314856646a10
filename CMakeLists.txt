cmake_minimum_required(VERSION 3.24)
project(arsim VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
# Every program in one place: build/bin/arsim-server, build/bin/arsim-view, ...
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

# The CUDA backend is on when nvcc is found; the CPU backend compiles the same
# cuda/ sources with the host compiler and Thrust's OpenMP backend.
include(CheckLanguage)
check_language(CUDA)
if(CMAKE_CUDA_COMPILER)
  set(_arsim_cuda_default ON)
else()
  set(_arsim_cuda_default OFF)
endif()
option(ARSIM_CUDA "Build the CUDA backend (otherwise the CPU/OpenMP backend)" ${_arsim_cuda_default})
option(ARSIM_BUILD_TESTS "Build the tests" ON)
option(ARSIM_BUILD_BENCHMARKS "Build the benchmarks" ON)
option(ARSIM_FUZZ "Build the libFuzzer targets (configure with clang)" OFF)

# Where the recorded RGB-D datasets (TUM, 7-Scenes, fakenect) are: the tests
# and benchmarks read them from here. The environment's ARSIM_DATA_DIR, when
# set at configure time, is the default; else the folder beside the checkout.
if(DEFINED ENV{ARSIM_DATA_DIR} AND NOT "$ENV{ARSIM_DATA_DIR}" STREQUAL "")
  set(_arsim_data_default "$ENV{ARSIM_DATA_DIR}")
else()
  get_filename_component(_arsim_data_default "${PROJECT_SOURCE_DIR}/../shared/data" ABSOLUTE)
endif()
set(ARSIM_DATA_DIR "${_arsim_data_default}" CACHE PATH "Folder with the recorded RGB-D datasets")
# On (CI sets it): a recording the tests need and do not find is a failure, not a skip.
if(DEFINED ENV{ARSIM_REQUIRE_DATA} AND "$ENV{ARSIM_REQUIRE_DATA}")
  set(_arsim_require_default ON)
else()
  set(_arsim_require_default OFF)
endif()
option(ARSIM_REQUIRE_DATA "Fail, rather than skip, where a recorded dataset is missing" ${_arsim_require_default})

find_package(OpenMP REQUIRED)
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(CLI11 CONFIG REQUIRED)
find_package(spdlog REQUIRED)
find_package(fmt REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(PNG REQUIRED)
find_package(Threads REQUIRED)
# libturbojpeg and libfreenect's headers, found without pkg-config so that a
# GPU host with the Debian packages unpacked into a prefix (deploy/offline) builds too.
find_path(TURBOJPEG_INCLUDE_DIR turbojpeg.h REQUIRED)
find_library(TURBOJPEG_LIBRARY NAMES turbojpeg libturbojpeg.so.0 REQUIRED)
add_library(arsim_turbojpeg INTERFACE)
target_include_directories(arsim_turbojpeg INTERFACE ${TURBOJPEG_INCLUDE_DIR})
target_link_libraries(arsim_turbojpeg INTERFACE ${TURBOJPEG_LIBRARY})
# libfreenect is loaded at run time (the real library or its fakenect replay
# library, chosen by the source URI), so only its headers are needed here.
find_path(FREENECT_INCLUDE_DIR libfreenect.h PATH_SUFFIXES libfreenect REQUIRED)

if(ARSIM_CUDA)
  # sm_90 machine code for the H100/H200 plus PTX that newer and other GPUs JIT.
  if(NOT DEFINED CMAKE_CUDA_ARCHITECTURES)
    set(CMAKE_CUDA_ARCHITECTURES "90-real;80-virtual")
  endif()
  enable_language(CUDA)
  set(CMAKE_CUDA_STANDARD 17)
  set(CMAKE_CUDA_STANDARD_REQUIRED ON)
  find_package(CUDAToolkit REQUIRED)
else()
  # Thrust from the CUDA toolkit's CCCL if present, else Debian's libthrust-dev.
  find_path(ARSIM_THRUST_INCLUDE thrust/version.h
    HINTS /usr/local/cuda/include/cccl /usr/local/cuda/include ${CUDAToolkit_ROOT}/include/cccl
    PATHS /usr/include)
  if(NOT ARSIM_THRUST_INCLUDE)
    message(FATAL_ERROR "Thrust not found: install the CUDA toolkit or Debian's libthrust-dev")
  endif()
  message(STATUS "arsim: CPU backend, Thrust from ${ARSIM_THRUST_INCLUDE}")
endif()

if(ARSIM_FUZZ)
  # Coverage and sanitizers in every library the fuzz targets reach.
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined)
  add_link_options(-fsanitize=address,undefined)
endif()

include(cmake/ArsimKernels.cmake)

# The version every program and the stream's header report.
configure_file(cmake/arsim_version.h.in ${PROJECT_BINARY_DIR}/generated/arsim_version.h @ONLY)
add_library(arsim_version INTERFACE)
target_include_directories(arsim_version INTERFACE ${PROJECT_BINARY_DIR}/generated)

add_subdirectory(cuda)
add_subdirectory(proto)
add_subdirectory(shaders)
add_subdirectory(common)
add_subdirectory(server)
add_subdirectory(client)

if(ARSIM_BUILD_BENCHMARKS)
  add_subdirectory(tests/bench)
endif()
if(ARSIM_FUZZ)
  add_subdirectory(tests/fuzz)
endif()
if(ARSIM_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
