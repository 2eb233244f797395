# The wire contract, package e2eaff.v1. Generated code goes to the build tree
# under e2eaff/v1/*.pb.{h,cc} and *.grpc.pb.{h,cc}.
file(GLOB E2EAFF_PROTOS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/e2eaff/v1/*.proto)
add_library(e2eaff_proto STATIC ${E2EAFF_PROTOS})
target_link_libraries(e2eaff_proto PUBLIC protobuf::libprotobuf gRPC::grpc++)
target_include_directories(e2eaff_proto PUBLIC ${CMAKE_CURRENT_BINARY_DIR})
protobuf_generate(TARGET e2eaff_proto LANGUAGE cpp
  IMPORT_DIRS ${CMAKE_CURRENT_SOURCE_DIR}
  PROTOC_OUT_DIR ${CMAKE_CURRENT_BINARY_DIR})
protobuf_generate(TARGET e2eaff_proto LANGUAGE grpc
  GENERATE_EXTENSIONS .grpc.pb.h .grpc.pb.cc
  PLUGIN "protoc-gen-grpc=$<TARGET_FILE:gRPC::grpc_cpp_plugin>"
  IMPORT_DIRS ${CMAKE_CURRENT_SOURCE_DIR}
  PROTOC_OUT_DIR ${CMAKE_CURRENT_BINARY_DIR})
