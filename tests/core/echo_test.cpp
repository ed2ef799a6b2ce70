#include "core/echo.h"

#include <gtest/gtest.h>

#include <string>

namespace mfdc {
namespace {

TEST(Echo, EscapesNonPrintableBytesAndCuts) {
  // Well-formed UTF-8 stays (column names may be Greek); control bytes, C1 controls and bytes of
  // no character are escaped.
  EXPECT_EQ(Echo(std::string("a\0b\n\x1b[1m\xce\xb8\xff\xc3(\xc2\x85", 15)), "a\\x00b\\x0a\\x1b[1m\xce\xb8\\xff\\xc3(\\xc2\\x85");
  EXPECT_EQ(Echo(std::string(100, 'y'), 10), "yyyyyyyyyy... (100 bytes)");
  EXPECT_EQ(Echo("\xce\xb8\xce\xb8\xce\xb8", 5), "\xce\xb8\xce\xb8... (6 bytes)");  // cut between characters
  const std::string once = Echo("tab\there");
  EXPECT_EQ(Echo(once), once);  // idempotent: safe to apply where a message leaves the program
}
TEST(Echo, EscapesEveryByteOfAnIllFormedCharacter) {
  // Overlong forms (a '/' in two bytes), UTF-16 surrogates and code points above U+10FFFF are no
  // UTF-8 characters: each byte is escaped, so the echo can neither hide a '/' nor make a
  // terminal misread it.
  EXPECT_EQ(Echo("\xc0\xaf"), "\\xc0\\xaf");
  EXPECT_EQ(Echo("\xed\xa0\x80"), "\\xed\\xa0\\x80");
  EXPECT_EQ(Echo("\xf4\x90\x80\x80"), "\\xf4\\x90\\x80\\x80");
  // A truncated character at the end of the text.
  EXPECT_EQ(Echo("ab\xe2\x82"), "ab\\xe2\\x82");
  // The largest character and a three-byte one stay as written.
  EXPECT_EQ(Echo("\xf4\x8f\xbf\xbf \xe2\x82\xac"), "\xf4\x8f\xbf\xbf \xe2\x82\xac");
  EXPECT_EQ(Echo(""), "");
}

TEST(Echo, TheCutCountsBytesOfTheTextAndNeverSplitsAnEscape) {
  // 60 bytes by default; an escaped byte counts once in the text (four in the echo).
  EXPECT_EQ(Echo(std::string(61, 'a')), std::string(60, 'a') + "... (61 bytes)");
  EXPECT_EQ(Echo(std::string(60, 'a')), std::string(60, 'a'));
  EXPECT_EQ(Echo(std::string(3, '\x01'), 2), "\\x01\\x01... (3 bytes)");
}

}  // namespace
}  // namespace mfdc
