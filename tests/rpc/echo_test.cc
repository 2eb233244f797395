// rpc::EchoForError (rpc/echo.h): short strings unchanged, long ones cut to
// a bounded prefix that names the full size, never inside a UTF-8 character.
#include <string>

#include <gtest/gtest.h>

#include "rpc/echo.h"

namespace e2eaff::rpc {
namespace {

TEST(EchoForError, ShortStringsAreUnchanged) {
  EXPECT_EQ(EchoForError(""), "");
  EXPECT_EQ(EchoForError("w3"), "w3");
  EXPECT_EQ(EchoForError(std::string(64, 'a')), std::string(64, 'a'));
}

TEST(EchoForError, LongStringsAreCutAndTheirSizeNamed) {
  const std::string id(100 * 1024, 'x');
  const std::string e = EchoForError(id);
  EXPECT_EQ(e, std::string(64, 'x') + "... (102400 bytes)");
  EXPECT_EQ(EchoForError(std::string(10, 'y'), 4), "yyyy... (10 bytes)");
}

TEST(EchoForError, NeverEndsInsideAUtf8Character) {
  // 63 ASCII bytes, then "é" (2 bytes) straddling the 64-byte cut.
  const std::string s = std::string(63, 'a') + "\xc3\xa9" + std::string(10, 'b');
  EXPECT_EQ(EchoForError(s), std::string(63, 'a') + "... (75 bytes)");
}

}  // namespace
}  // namespace e2eaff::rpc
