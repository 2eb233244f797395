# gRPC plumbing shared by the server, the workers and the CLI.
e2eaff_library(e2eaff_rpc
  SOURCES credentials.cc echo.cc stop_signals.cc
  DEPS e2eaff_proto gRPC::grpc++ absl::status absl::statusor absl::strings)
