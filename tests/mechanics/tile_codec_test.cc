#include "vtim/tile/tile_codec.h"

#include <gtest/gtest.h>

#include <vector>
#include <sys/resource.h>

#include <cstring>
#include <fstream>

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

SoilTile SampleSoilTile() {
  SoilTile t;
  t.key = TileKey{2, 5, -4};
  t.Resize(3, 2);  // 9 classes: 3 bytes of padding
  for (size_t i = 0; i < t.soil_class.size(); ++i) t.soil_class[i] = uint8_t(1 + i);
  for (size_t i = 0; i < t.nodes.size(); ++i) t.nodes[i].density = 1400.0f + float(i);
  return t;
}

// The block with its CRC made right again after a change (what a writer that
// computes the checksum of a wrong block leaves).
std::string Resealed(std::string block) {
  std::memset(block.data() + 12, 0, 4);
  const uint32_t crc = Crc32(block.data(), block.size());
  std::memcpy(block.data() + 12, &crc, 4);
  return block;
}

// A 32-byte block whose header claims `cells` and `halo_low` (the soil tile's layers)
// and a body of 4 bytes, with a right CRC.
std::string ClaimingHeader(uint32_t magic, uint16_t cells, uint8_t halo_low, uint8_t halo_high, TileKey key) {
  std::string b(kTileHeaderBytes + 4, '\0');
  const uint16_t format = 1, header_bytes = 32;
  const uint32_t body = 4;
  std::memcpy(b.data(), &magic, 4);
  std::memcpy(b.data() + 4, &format, 2);
  std::memcpy(b.data() + 6, &header_bytes, 2);
  std::memcpy(b.data() + 8, &body, 4);
  std::memcpy(b.data() + 16, &key.tx, 4);
  std::memcpy(b.data() + 20, &key.ty, 4);
  std::memcpy(b.data() + 24, &key.terrain, 4);
  std::memcpy(b.data() + 28, &cells, 2);
  b[30] = char(halo_low);
  b[31] = char(halo_high);
  return Resealed(b);
}

// Caps the address space for one test at what it uses now plus `extra` bytes, so that
// an allocation a decoder must not make throws std::bad_alloc instead of paging in
// gigabytes. Not for sanitizer builds (their shadow memory needs the address space).
class AddressSpaceCap {
 public:
  explicit AddressSpaceCap(size_t extra) {
    getrlimit(RLIMIT_AS, &saved_);
    size_t pages = 0;
    std::ifstream("/proc/self/statm") >> pages;
    rlimit r = saved_;
    r.rlim_cur = rlim_t(pages) * 4096 + extra;
    if (saved_.rlim_cur == RLIM_INFINITY || r.rlim_cur < saved_.rlim_cur) setrlimit(RLIMIT_AS, &r);
  }
  ~AddressSpaceCap() { setrlimit(RLIMIT_AS, &saved_); }

 private:
  rlimit saved_{};
};

constexpr size_t kOneGiB = size_t(1) << 30;

TEST(Crc32, MatchesTheStandardCheckValue) {
  // The CRC-32/IEEE check value of "123456789".
  EXPECT_EQ(Crc32("123456789", 9), 0xCBF43926u);
}

// Eight bytes at a time (the slices) gives the bit-at-a-time CRC for every length,
// alignment and starting value, and a CRC continued over a second part that of the whole.
TEST(Crc32, SlicedEqualsBitAtATimeAtEveryLengthAndAlignment) {
  std::vector<uint8_t> bytes(300);
  uint32_t seed = 12345;
  for (uint8_t& b : bytes) b = uint8_t((seed = seed * 1103515245u + 12345u) >> 16);
  auto bitwise = [](const uint8_t* p, size_t n, uint32_t crc) {
    crc = ~crc;
    for (size_t i = 0; i < n; ++i) {
      crc ^= p[i];
      for (int k = 0; k < 8; ++k) crc = (crc & 1u) ? 0xEDB88320u ^ (crc >> 1) : crc >> 1;
    }
    return ~crc;
  };
  for (size_t offset = 0; offset < 8; ++offset) {
    for (size_t n = 0; n + offset <= 200; ++n) {
      ASSERT_EQ(Crc32(bytes.data() + offset, n), bitwise(bytes.data() + offset, n, 0)) << offset << " " << n;
      ASSERT_EQ(Crc32(bytes.data() + offset, n, 0xdeadbeefu), bitwise(bytes.data() + offset, n, 0xdeadbeefu));
    }
  }
  EXPECT_EQ(Crc32(bytes.data() + 37, 263, Crc32(bytes.data(), 37)), Crc32(bytes.data(), 300));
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

// Found by surface_tile_fuzzer (tests/fuzz/regressions/surface_tile_fuzzer/
// uscs_padding_not_zero): the padding after the codes was not checked, so a block that
// the encoder never writes decoded, and did not encode back to itself.
TEST(SurfaceTileCodec, RefusesNonZeroPaddingAfterTheUscsCodes) {
  SurfaceTile t = SampleTile();
  t.Resize(5);  // 25 codes: 3 bytes of padding
  std::string bytes = EncodeSurfaceTile(t);
  bytes[bytes.size() - 2] = 1;
  SurfaceTile out;
  Status s = DecodeSurfaceTile(Resealed(bytes), t.key, &out);
  EXPECT_EQ(s.code(), Status::Code::kCorruption);
  EXPECT_NE(s.message().find("padding"), std::string::npos) << s.ToString();
}

// The soil tile's twin below was found by soil_tile_fuzzer; this one showed as a
// surface_tile_fuzzer run at 1.1 GB: the tile was sized from the header (here
// (65535 + 3)^2 heights, 17 GB) before the body size was checked against it.
TEST(SurfaceTileCodec, RefusesAHugeClaimedShapeWithoutAllocatingIt) {
  const TileKey key{1, 0, 0};
  const std::string blob = ClaimingHeader(kSurfaceTileMagic, 65535, kHaloLow, kHaloHigh, key);
  AddressSpaceCap cap(kOneGiB);
  SurfaceTile out;
  Status s = DecodeSurfaceTile(blob, key, &out);
  EXPECT_EQ(s.code(), Status::Code::kCorruption) << s.ToString();
}

// Found by soil_tile_fuzzer (regressions/soil_tile_fuzzer/huge_shape_small_body: a
// 476-byte blob claiming 33554^2 columns of 58 layers, 2 TB): out of memory.
TEST(SoilTileCodec, RefusesAHugeClaimedShapeWithoutAllocatingIt) {
  const TileKey key{1, 0, 0};
  const std::string blob = ClaimingHeader(kSoilTileMagic, 65535, 255, 0, key);
  AddressSpaceCap cap(kOneGiB);
  SoilTile out;
  Status s = DecodeSoilTile(blob, key, &out);
  EXPECT_EQ(s.code(), Status::Code::kCorruption) << s.ToString();
}

TEST(SoilTileCodec, RoundTripsEveryByte) {
  const SoilTile t = SampleSoilTile();
  const std::string bytes = EncodeSoilTile(t);
  SoilTile back;
  ASSERT_TRUE(DecodeSoilTile(bytes, t.key, &back).ok());
  EXPECT_EQ(EncodeSoilTile(back), bytes);
}

// Format 1 (before density_residual and bulldozed_mass): 16-byte columns and
// phase_time at node byte 16. It is read: the residual is 0, and the soil bulldozing
// moved is counted at the column's top-layer density.
TEST(SoilTileCodec, ReadsFormat1TilesWithTheirBulldozedSoilAsMass) {
  SoilTile t = SampleSoilTile();
  t.column[4].berm = 0.002f;
  t.column[5].removed = 0.001f;
  t.column[5].horizontal_energy = 3.0f;
  std::string v1 = EncodeSoilTile(t);  // format 2; rewritten as format 1 below
  const size_t columns = t.column.size(), at_columns = kTileHeaderBytes + 12;
  std::string cols;
  for (const SoilColumn& c : t.column) cols.append(reinterpret_cast<const char*>(&c), 16);
  std::string nodes = v1.substr(at_columns + columns * sizeof(SoilColumn));
  for (size_t i = 0; i < t.nodes.size(); ++i) {
    const float phase_time = 0.25f;
    std::memcpy(nodes.data() + i * sizeof(SoilNode) + 16, &phase_time, 4);
  }
  v1 = v1.substr(0, at_columns) + cols + nodes;
  const uint16_t format = 1;
  const uint32_t body = uint32_t(v1.size() - kTileHeaderBytes);
  std::memcpy(v1.data() + 4, &format, 2);
  std::memcpy(v1.data() + 8, &body, 4);
  SoilTile back;
  ASSERT_TRUE(DecodeSoilTile(Resealed(v1), t.key, &back).ok());
  for (size_t i = 0; i < t.nodes.size(); ++i) {
    EXPECT_EQ(back.nodes[i].density, t.nodes[i].density);
    EXPECT_EQ(back.nodes[i].density_residual, 0.0f);
  }
  EXPECT_FLOAT_EQ(back.column[4].bulldozed_mass, 0.002f * t.nodes[4 * 2].density);
  EXPECT_FLOAT_EQ(back.column[5].bulldozed_mass, -0.001f * t.nodes[5 * 2].density);
  EXPECT_EQ(back.column[5].horizontal_energy, 3.0f);
  EXPECT_EQ(back.column[0].bulldozed_mass, 0.0f);
  // Written again, it is format 2.
  const std::string v2 = EncodeSoilTile(back);
  uint16_t written = 0;
  std::memcpy(&written, v2.data() + 4, 2);
  EXPECT_EQ(written, kSoilTileFormat);
  std::memcpy(v1.data() + 4, &kSoilTileFormat, 2);
  EXPECT_EQ(DecodeSoilTile(Resealed(v1), t.key, &back).code(), Status::Code::kCorruption);  // sizes of format 1
}

// Found by soil_tile_fuzzer (regressions/soil_tile_fuzzer/class_padding_not_zero).
TEST(SoilTileCodec, RefusesNonZeroPaddingAfterTheClasses) {
  const SoilTile t = SampleSoilTile();
  std::string bytes = EncodeSoilTile(t);
  bytes[kTileHeaderBytes + 11] = 1;  // the last of the 3 padding bytes
  SoilTile out;
  Status s = DecodeSoilTile(Resealed(bytes), t.key, &out);
  EXPECT_EQ(s.code(), Status::Code::kCorruption);
  EXPECT_NE(s.message().find("padding"), std::string::npos) << s.ToString();
}

TEST(SoilTileCodec, RefusesANonZeroHaloHigh) {
  const SoilTile t = SampleSoilTile();
  std::string bytes = EncodeSoilTile(t);
  bytes[31] = 2;
  SoilTile out;
  EXPECT_EQ(DecodeSoilTile(Resealed(bytes), t.key, &out).code(), Status::Code::kCorruption);
}

// Found by nurbs_patch_fuzzer (regressions/nurbs_patch_fuzzer/header_terrain_not_zero):
// a patch block's header fields that the encoder writes as 0 were not checked.
TEST(NurbsPatchCodec, RefusesABlockHeaderWithATileKey) {
  NurbsPatch p;
  p.header = NurbsPatchHeader{1, 1, 2, 2, 0, 0, 1, 1};
  p.data = {0, 0, 1, 1, 0, 0, 1, 1, 0.1f, 1, 0.2f, 1, 0.3f, 1, 0.4f, 2};
  std::string bytes = EncodeNurbsPatch(p);
  bytes[24] = 32;  // terrain
  NurbsPatch out;
  EXPECT_EQ(DecodeNurbsPatch(Resealed(bytes), 1, &out).code(), Status::Code::kCorruption);
}

// Found by nurbs_patch_fuzzer (regressions/nurbs_patch_fuzzer/
// count_overflows_float_count): count_v = 2037937156 overflowed the int arithmetic of
// NurbsFloats (undefined behaviour) before any bound was checked.
TEST(NurbsPatchCodec, RefusesCountsBeyondTheBoundBeforeCountingFloats) {
  NurbsPatch p;
  p.header = NurbsPatchHeader{2, 2, 4, 3, 0, 0, 1, 1};
  p.data.assign(size_t(NurbsFloats(p.header)), 1.0f);
  std::string bytes = EncodeNurbsPatch(p);
  const int32_t count_v = 2037937156;
  std::memcpy(bytes.data() + kTileHeaderBytes + 12, &count_v, 4);
  NurbsPatch out;
  Status s = DecodeNurbsPatch(Resealed(bytes), 1, &out);
  EXPECT_EQ(s.code(), Status::Code::kCorruption);
  EXPECT_NE(s.message().find("count_v = 2037937156"), std::string::npos) << s.ToString();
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
