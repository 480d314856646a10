# The lightweight programs of a second machine; they need the protocol
# library (proto/) only.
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

# arsim-view: OpenGL 3.3 core through GLFW (a window) or EGL (headless), with
# libepoxy loading the functions. Built where those are found; the shaders of
# shaders/ are compiled in.
find_path(EPOXY_INCLUDE_DIR epoxy/gl.h)
find_library(EPOXY_LIBRARY NAMES epoxy libepoxy.so.0)
find_package(glfw3 3.3 CONFIG QUIET)
if(EPOXY_INCLUDE_DIR AND EPOXY_LIBRARY AND glfw3_FOUND)
  set(_shader_header ${CMAKE_CURRENT_BINARY_DIR}/view_shaders.h)
  set(_shader_text "// Generated from shaders/ by client/CMakeLists.txt.\n#pragma once\nnamespace arsim::view::shaders {\n")
  foreach(_s view_mesh.vert view_mesh.frag view_points.vert view_points.frag)
    file(READ ${PROJECT_SOURCE_DIR}/shaders/${_s} _src)
    string(REGEX REPLACE "[._]([a-z])" ";\\1" _parts "${_s}")
    set(_name "k")
    foreach(_p IN LISTS _parts)
      string(SUBSTRING "${_p}" 0 1 _first)
      string(TOUPPER "${_first}" _first)
      string(SUBSTRING "${_p}" 1 -1 _rest)
      string(APPEND _name "${_first}${_rest}")
    endforeach()
    string(APPEND _shader_text "constexpr const char* ${_name} = R\"glsl(${_src})glsl\";\n")
    set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/shaders/${_s})
  endforeach()
  string(APPEND _shader_text "}  // namespace arsim::view::shaders\n")
  file(WRITE ${_shader_header}.tmp "${_shader_text}")
  file(COPY_FILE ${_shader_header}.tmp ${_shader_header} ONLY_IF_DIFFERENT)

  add_library(arsim_view STATIC view/scene_state.cpp view/renderer.cpp view/headless_context.cpp)
  target_include_directories(arsim_view PUBLIC ${CMAKE_CURRENT_SOURCE_DIR} ${CMAKE_CURRENT_BINARY_DIR} ${EPOXY_INCLUDE_DIR})
  target_link_libraries(arsim_view PUBLIC arsim_wire ${EPOXY_LIBRARY} PNG::PNG)
  add_executable(arsim-view arsim_view.cpp)
  target_link_libraries(arsim-view PRIVATE arsim_view arsim_client_common glfw spdlog::spdlog fmt::fmt)
  set(ARSIM_HAVE_VIEWER ON PARENT_SCOPE)
else()
  message(STATUS "arsim: arsim-view not built (needs libepoxy-dev and libglfw3-dev)")
endif()
