#include "vtim/tile/tile_codec.h"

#include <gtest/gtest.h>

#include <cstring>

namespace vtim {
namespace {

SurfaceTile SampleTile() {
  SurfaceTile t;
  t.key = TileKey{7, 3, -2};
  t.Resize(8);
  for (size_t i = 0; i < t.height.size(); ++i) t.height[i] = 0.25f * float(i);
  for (size_t i = 0; i < t.rci.size(); ++i) {
    t.rci[i] = 30.0f + float(i);
    t.uscs[i] = uint8_t(i % 16);
  }
  return t;
}

TEST(Crc32, MatchesTheStandardCheckValue) {
  // The CRC-32/IEEE check value of "123456789".
  EXPECT_EQ(Crc32("123456789", 9), 0xCBF43926u);
}

TEST(SurfaceTileCodec, RoundTripsEveryValue) {
  const SurfaceTile t = SampleTile();
  const std::string bytes = EncodeSurfaceTile(t);
  EXPECT_EQ(bytes.size() % 4, 0u);
  SurfaceTile back;
  ASSERT_TRUE(DecodeSurfaceTile(bytes, t.key, &back).ok());
  EXPECT_EQ(back.cells, t.cells);
  EXPECT_EQ(back.height, t.height);
  EXPECT_EQ(back.rci, t.rci);
  EXPECT_EQ(back.uscs, t.uscs);
}

TEST(SurfaceTileCodec, AnyFlippedByteIsReportedAsCorruption) {
  const SurfaceTile t = SampleTile();
  const std::string good = EncodeSurfaceTile(t);
  for (size_t pos : {size_t(0), size_t(5), size_t(13), size_t(20), size_t(40), good.size() / 2, good.size() - 1}) {
    std::string bad = good;
    bad[pos] = char(bad[pos] ^ 0x10);
    SurfaceTile out;
    Status s = DecodeSurfaceTile(bad, t.key, &out);
    EXPECT_EQ(s.code(), Status::Code::kCorruption) << "byte " << pos;
  }
}

TEST(SurfaceTileCodec, RefusesATileStoredUnderAnotherKey) {
  const SurfaceTile t = SampleTile();
  SurfaceTile out;
  Status s = DecodeSurfaceTile(EncodeSurfaceTile(t), TileKey{7, 3, -1}, &out);
  EXPECT_EQ(s.code(), Status::Code::kCorruption);
  EXPECT_NE(s.message().find("belongs to"), std::string::npos);
}

TEST(SurfaceTileCodec, RefusesTruncatedBlocks) {
  const std::string good = EncodeSurfaceTile(SampleTile());
  SurfaceTile out;
  EXPECT_EQ(DecodeSurfaceTile(good.substr(0, 10), TileKey{7, 3, -2}, &out).code(), Status::Code::kCorruption);
  EXPECT_EQ(DecodeSurfaceTile(good.substr(0, good.size() - 4), TileKey{7, 3, -2}, &out).code(),
            Status::Code::kCorruption);
}

TEST(NurbsPatchCodec, RoundTripsAndDetectsCorruption) {
  NurbsPatch p;
  p.header = NurbsPatchHeader{1, 1, 2, 2, 0, 0, 1, 1};
  p.data = {0, 0, 1, 1, 0, 0, 1, 1, 0.1f, 1, 0.2f, 1, 0.3f, 1, 0.4f, 2};
  const std::string bytes = EncodeNurbsPatch(p);
  NurbsPatch back;
  ASSERT_TRUE(DecodeNurbsPatch(bytes, 12, &back).ok());
  EXPECT_EQ(back.id, 12);
  EXPECT_EQ(back.data, p.data);
  std::string bad = bytes;
  bad[bad.size() - 2] ^= 1;
  EXPECT_EQ(DecodeNurbsPatch(bad, 12, &back).code(), Status::Code::kCorruption);
}

}  // namespace
}  // namespace vtim
