# Every shader of this folder compiled into the programs that draw with them,
# as string constants in arsim_shaders.h: shaders/fluid_depth.frag becomes
# arsim::shaders::kFluidDepthFrag. Reconfigures when a shader changes.
file(GLOB _shader_files RELATIVE ${CMAKE_CURRENT_SOURCE_DIR} CONFIGURE_DEPENDS
  ${CMAKE_CURRENT_SOURCE_DIR}/*.vert ${CMAKE_CURRENT_SOURCE_DIR}/*.frag)
list(SORT _shader_files)
set(_header ${CMAKE_CURRENT_BINARY_DIR}/arsim_shaders.h)
set(_text "// Generated from shaders/ by shaders/CMakeLists.txt.\n#pragma once\nnamespace arsim::shaders {\n")
foreach(_s IN LISTS _shader_files)
  file(READ ${CMAKE_CURRENT_SOURCE_DIR}/${_s} _src)
  string(REGEX REPLACE "[._]([a-z0-9])" ";\\1" _parts "${_s}")
  set(_name "k")
  foreach(_p IN LISTS _parts)
    string(SUBSTRING "${_p}" 0 1 _first)
    string(TOUPPER "${_first}" _first)
    string(SUBSTRING "${_p}" 1 -1 _rest)
    string(APPEND _name "${_first}${_rest}")
  endforeach()
  string(APPEND _text "constexpr const char* ${_name} = R\"glsl(${_src})glsl\";\n")
  set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${_s})
endforeach()
string(APPEND _text "}  // namespace arsim::shaders\n")
file(WRITE ${_header}.tmp "${_text}")
file(COPY_FILE ${_header}.tmp ${_header} ONLY_IF_DIFFERENT)

add_library(arsim_shaders INTERFACE)
target_include_directories(arsim_shaders INTERFACE ${CMAKE_CURRENT_BINARY_DIR})
