# The protocol library clients and server share: the wire schema, the particle
# codec, the ZeroMQ endpoints and the MCAP recording format.
find_package(Protobuf REQUIRED)
find_path(ZMQ_INCLUDE_DIR zmq.h REQUIRED)
find_path(CPPZMQ_INCLUDE_DIR zmq.hpp REQUIRED)
find_library(ZMQ_LIBRARY NAMES zmq libzmq.so.5 REQUIRED)
find_path(LZ4_INCLUDE_DIR lz4frame.h REQUIRED)
find_library(LZ4_LIBRARY NAMES lz4 liblz4.so.1 REQUIRED)
find_path(ZSTD_INCLUDE_DIR zstd.h REQUIRED)
find_library(ZSTD_LIBRARY NAMES zstd libzstd.so.1 REQUIRED)

# MCAP (mcap.dev) writer and reader, written from the specification.
add_library(arsim_mcap STATIC mcap/mcap.cpp mcap/crc32.cpp)
target_include_directories(arsim_mcap PUBLIC ${CMAKE_CURRENT_SOURCE_DIR} PRIVATE ${LZ4_INCLUDE_DIR} ${ZSTD_INCLUDE_DIR})
target_link_libraries(arsim_mcap PRIVATE ${LZ4_LIBRARY} ${ZSTD_LIBRARY})

# The schema and the endpoints both ends use.
protobuf_generate_cpp(ARSIM_PROTO_SRCS ARSIM_PROTO_HDRS arsim.proto)
add_library(arsim_wire STATIC
  ${ARSIM_PROTO_SRCS}
  wire/protocol.cpp
  wire/particle_codec.cpp
  wire/curve.cpp
  wire/stream_server.cpp
  wire/stream_client.cpp
  wire/recording.cpp)
# core/fixed16.h: the quantisation both the codec and the solver's device readout use.
target_include_directories(arsim_wire PRIVATE ${PROJECT_SOURCE_DIR}/cuda)
target_include_directories(arsim_wire PUBLIC ${CMAKE_CURRENT_SOURCE_DIR} ${CMAKE_CURRENT_BINARY_DIR}
  ${ZMQ_INCLUDE_DIR} ${CPPZMQ_INCLUDE_DIR} ${Protobuf_INCLUDE_DIRS} ${ZSTD_INCLUDE_DIR})
target_link_libraries(arsim_wire PUBLIC ${Protobuf_LIBRARIES} ${ZMQ_LIBRARY} arsim_mcap PRIVATE spdlog::spdlog fmt::fmt Threads::Threads ${ZSTD_LIBRARY})
