# The lightweight programs of a second machine: the protocol library (proto/)
# and, for arsim-view, what common/ shares with the server; nothing of server/.
add_library(arsim_client_common INTERFACE)
target_include_directories(arsim_client_common INTERFACE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(arsim_client_common INTERFACE arsim_wire CLI11::CLI11)

add_executable(arsim-spawn arsim_spawn.cpp)
target_link_libraries(arsim-spawn PRIVATE arsim_client_common)

add_executable(arsim-keys arsim_keys.cpp)
target_link_libraries(arsim-keys PRIVATE arsim_client_common)

add_executable(arsim-relay arsim_relay.cpp)
target_link_libraries(arsim-relay PRIVATE arsim_client_common spdlog::spdlog fmt::fmt Threads::Threads)

add_executable(arsim-record arsim_record.cpp)
target_link_libraries(arsim-record PRIVATE arsim_client_common spdlog::spdlog fmt::fmt)

add_executable(arsim-play arsim_play.cpp)
target_link_libraries(arsim-play PRIVATE arsim_client_common spdlog::spdlog fmt::fmt)

# arsim-view: the compositing renderer (common/render, OpenGL 3.3 core
# through libepoxy) in a GLFW window, or headless through EGL. Built where
# those are found.
find_package(glfw3 3.3 CONFIG QUIET)
if(TARGET arsim_render AND glfw3_FOUND)
  add_library(arsim_view STATIC view/scene_state.cpp view/renderer.cpp)
  target_include_directories(arsim_view PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
  target_link_libraries(arsim_view PUBLIC arsim_wire arsim_render arsim_image)
  add_executable(arsim-view arsim_view.cpp)
  target_link_libraries(arsim-view PRIVATE arsim_view arsim_client_common glfw spdlog::spdlog fmt::fmt)
  if(TARGET arsim_video)
    target_link_libraries(arsim-view PRIVATE arsim_video)
    target_compile_definitions(arsim-view PRIVATE ARSIM_VIEW_VIDEO=1)
  endif()
else()
  message(STATUS "arsim: arsim-view not built (needs libepoxy-dev and libglfw3-dev)")
endif()
