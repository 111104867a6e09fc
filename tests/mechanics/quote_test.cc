// QuoteUserText: short, printable quotes of what a user sent.
#include <gtest/gtest.h>

#include "vtim/base/quote.h"

namespace vtim {
namespace {

TEST(QuoteUserText, AShortStringIsQuotedWhole) { EXPECT_EQ(QuoteUserText("mars"), "'mars'"); }

TEST(QuoteUserText, ALongStringIsCutAndItsLengthSaid) {
  EXPECT_EQ(QuoteUserText(std::string(4000, 'z')), "'" + std::string(64, 'z') + "...' (4000 bytes)");
}

TEST(QuoteUserText, ControlCharactersAreEscaped) { EXPECT_EQ(QuoteUserText("a\nb\x7f"), "'a\\x0ab\\x7f'"); }

TEST(QuoteUserText, ACutNeverSplitsAUtf8Character) {
  std::string s = "x";  // then 2-byte characters: byte 64 is the first half of one
  for (int i = 0; i < 100; ++i) s += "\xc3\xa9";  // e acute
  const std::string q = QuoteUserText(s);
  const std::string kept = q.substr(1, q.find("...") - 1);
  EXPECT_EQ(kept.size(), 63u) << q;
  EXPECT_EQ(kept, s.substr(0, kept.size()));
  EXPECT_NE(q.find("(201 bytes)"), std::string::npos) << q;
}

}  // namespace
}  // namespace vtim
