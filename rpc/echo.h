// Bounded echo of request strings in error messages.
//
// Contract: EchoForError(s, max) returns s unchanged when it has at most
// `max` bytes; otherwise its first bytes (at most `max`, cut back to a UTF-8
// character boundary) followed by "... (N bytes)", N being s.size(). Every
// status message that quotes a client-supplied string (ids, names, tokens)
// goes through it: gRPC sends the message as the grpc-message trailer, and a
// trailer above the client's metadata limit (8 KiB by default) makes the
// client drop the real status and report "received initial metadata size
// exceeds limit" instead. Thread-safe (pure function).
#pragma once

#include <cstddef>
#include <string>
#include <string_view>

namespace e2eaff::rpc {

std::string EchoForError(std::string_view s, size_t max = 64);

}  // namespace e2eaff::rpc
