# libFuzzer targets (configure with clang and -DARSIM_FUZZ=ON; each file's
# header says how to seed and run it). ARSIM_FUZZ instruments the whole
# project with the fuzzer's coverage and the sanitizers (top CMakeLists.txt).
function(arsim_fuzz_target name)
  add_executable(${name} ${ARGN})
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_compile_options(${name} PRIVATE -g -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=undefined)
  target_link_options(${name} PRIVATE -fsanitize=fuzzer,address,undefined)
endfunction()

# The command path: any bytes a client may send, carried out on a small simulation.
arsim_fuzz_target(fuzz_commands fuzz_commands.cpp)
target_link_libraries(fuzz_commands PRIVATE arsim_server_core)

# The MCAP reader.
arsim_fuzz_target(fuzz_mcap_reader fuzz_mcap_reader.cpp)
target_link_libraries(fuzz_mcap_reader PRIVATE arsim_mcap)
