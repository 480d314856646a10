# arsim_kernel_library(NAME SOURCES...): a library of kernel translation units
# (.cu) built for the configured backend. Under ARSIM_CUDA they go to nvcc;
# otherwise the host compiler compiles the very same files as C++ with Thrust's
# OpenMP device system.
function(arsim_kernel_library name)
  add_library(${name} STATIC ${ARGN})
  target_include_directories(${name} PUBLIC ${PROJECT_SOURCE_DIR}/cuda)
  target_link_libraries(${name} PUBLIC OpenMP::OpenMP_CXX)
  set_target_properties(${name} PROPERTIES POSITION_INDEPENDENT_CODE ON)
  if(ARSIM_CUDA)
    target_compile_options(${name} PRIVATE
      $<$<COMPILE_LANGUAGE:CUDA>:--extended-lambda --expt-relaxed-constexpr -Xcompiler=-fopenmp>)
    # ${CMAKE_DL_LIBS}: NVTX 3 (core/parallel.h) finds a profiler through dlopen.
    target_link_libraries(${name} PUBLIC CUDA::cudart ${CMAKE_DL_LIBS})
    set_target_properties(${name} PROPERTIES CUDA_SEPARABLE_COMPILATION OFF)
  else()
    foreach(src IN LISTS ARGN)
      if(src MATCHES "\\.cu$")
        set_source_files_properties(${src} PROPERTIES LANGUAGE CXX COMPILE_OPTIONS "-xc++")
      endif()
    endforeach()
    target_compile_definitions(${name} PUBLIC
      THRUST_DEVICE_SYSTEM=THRUST_DEVICE_SYSTEM_OMP ARSIM_BACKEND_CPU=1)
    target_include_directories(${name} SYSTEM PUBLIC ${ARSIM_THRUST_INCLUDE})
  endif()
endfunction()
