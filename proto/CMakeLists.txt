# macmappo::proto — the generated wire-format classes (never committed).
find_package(Protobuf REQUIRED)
add_library(macmappo_proto macmappo.proto tensorboard.proto)
add_library(macmappo::proto ALIAS macmappo_proto)
protobuf_generate(TARGET macmappo_proto LANGUAGE cpp)
target_include_directories(macmappo_proto PUBLIC ${CMAKE_CURRENT_BINARY_DIR}/..)
target_link_libraries(macmappo_proto PUBLIC protobuf::libprotobuf)
