#include "rpc/echo.h"

#include "absl/strings/str_cat.h"

namespace e2eaff::rpc {

std::string EchoForError(std::string_view s, size_t max) {
  if (s.size() <= max) return std::string(s);
  size_t n = max;
  // Do not end in the middle of a multi-byte UTF-8 character (10xxxxxx
  // continuation bytes): a torn character makes the message invalid UTF-8.
  while (n > 0 && (static_cast<unsigned char>(s[n]) & 0xC0) == 0x80) --n;
  return absl::StrCat(absl::string_view(s.data(), n), "... (", s.size(), " bytes)");
}

}  // namespace e2eaff::rpc
