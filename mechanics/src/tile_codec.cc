#include "vtim/tile/tile_codec.h"

#include <array>
#include <bit>
#include <cstring>
#include <string>
#include <utility>

namespace vtim {
namespace {

static_assert(std::endian::native == std::endian::little, "tile payloads are little-endian");

// The 32-byte header that starts every stored block (docs/STORE.md).
struct BlockHeader {
  uint32_t magic;         // 0
  uint16_t format;        // 4
  uint16_t header_bytes;  // 6: 32
  uint32_t body_bytes;    // 8
  uint32_t crc32;         // 12: over the whole block with this field zero
  int32_t tx;             // 16
  int32_t ty;             // 20
  uint32_t terrain;       // 24
  uint16_t cells;         // 28
  uint8_t halo_low;       // 30
  uint8_t halo_high;      // 31
};
static_assert(sizeof(BlockHeader) == kTileHeaderBytes, "block header is 32 bytes");

constexpr std::array<uint32_t, 256> MakeCrcTable() {
  std::array<uint32_t, 256> t{};
  for (uint32_t i = 0; i < 256; ++i) {
    uint32_t c = i;
    for (int k = 0; k < 8; ++k) c = (c & 1u) ? 0xEDB88320u ^ (c >> 1) : c >> 1;
    t[i] = c;
  }
  return t;
}
constexpr std::array<uint32_t, 256> kCrcTable = MakeCrcTable();

// Slicing by 8: table k gives the CRC of a byte followed by k zero bytes, so eight
// bytes are folded with eight lookups and no dependence between them (a soil tile's
// 200 KiB at a checkpoint took 1.9 % of the drive's server time a byte at a time).
constexpr std::array<std::array<uint32_t, 256>, 8> MakeCrcSlices() {
  std::array<std::array<uint32_t, 256>, 8> t{};
  t[0] = MakeCrcTable();
  for (size_t k = 1; k < 8; ++k) {
    for (uint32_t i = 0; i < 256; ++i) t[k][i] = t[0][t[k - 1][i] & 0xffu] ^ (t[k - 1][i] >> 8);
  }
  return t;
}
constexpr std::array<std::array<uint32_t, 256>, 8> kCrcSlices = MakeCrcSlices();

void Append(std::string* out, const void* p, size_t n) { out->append(static_cast<const char*>(p), n); }

void SealBlock(std::string* block) {
  uint32_t crc = Crc32(block->data(), block->size());
  std::memcpy(block->data() + offsetof(BlockHeader, crc32), &crc, 4);
}

// Checks magic, format (oldest_format..format), declared sizes and CRC; copies the header out.
Status OpenBlock(std::string_view bytes, uint32_t magic, uint16_t format, BlockHeader* h, uint16_t oldest_format = 0) {
  if (bytes.size() < sizeof(BlockHeader)) {
    return Status::Corruption("block of " + std::to_string(bytes.size()) + " bytes is shorter than its header");
  }
  std::memcpy(h, bytes.data(), sizeof(BlockHeader));
  if (h->magic != magic) return Status::Corruption("bad magic number");
  if (oldest_format == 0) oldest_format = format;
  if (h->format < oldest_format || h->format > format) {
    return Status::Corruption("format version " + std::to_string(h->format) + ", this build reads " +
                              (oldest_format == format ? "" : std::to_string(oldest_format) + " to ") +
                              std::to_string(format));
  }
  if (h->header_bytes != sizeof(BlockHeader) || size_t(h->header_bytes) + h->body_bytes != bytes.size()) {
    return Status::Corruption("block size " + std::to_string(bytes.size()) + " does not match its header");
  }
  std::string copy(bytes);
  std::memset(copy.data() + offsetof(BlockHeader, crc32), 0, 4);
  if (Crc32(copy.data(), copy.size()) != h->crc32) return Status::Corruption("checksum mismatch");
  return Status::Ok();
}

size_t Pad4(size_t n) { return (n + 3) & ~size_t(3); }

// The encoder writes zeros after the `used` bytes of a padded run of `padded` bytes;
// a block with anything else there is not one it wrote (and would not round-trip).
bool ZeroPadding(const char* p, size_t used, size_t padded) {
  for (size_t i = used; i < padded; ++i) {
    if (p[i] != 0) return false;
  }
  return true;
}

// A block must carry the key it is stored under.
Status CheckKey(const BlockHeader& h, const TileKey& expected, const char* what) {
  if (h.tx == expected.tx && h.ty == expected.ty && h.terrain == expected.terrain) return Status::Ok();
  return Status::Corruption(std::string(what) + " belongs to terrain " + std::to_string(h.terrain) + " tile (" +
                            std::to_string(h.tx) + ", " + std::to_string(h.ty) + ")");
}

}  // namespace

uint32_t Crc32(const void* data, size_t size, uint32_t crc) {
  const auto* p = static_cast<const uint8_t*>(data);
  crc = ~crc;
  size_t i = 0;
  for (; i + 8 <= size; i += 8) {
    uint32_t lo, hi;  // little-endian words (static_assert above)
    std::memcpy(&lo, p + i, 4);
    std::memcpy(&hi, p + i + 4, 4);
    lo ^= crc;
    crc = kCrcSlices[7][lo & 0xffu] ^ kCrcSlices[6][(lo >> 8) & 0xffu] ^ kCrcSlices[5][(lo >> 16) & 0xffu] ^
          kCrcSlices[4][lo >> 24] ^ kCrcSlices[3][hi & 0xffu] ^ kCrcSlices[2][(hi >> 8) & 0xffu] ^
          kCrcSlices[1][(hi >> 16) & 0xffu] ^ kCrcSlices[0][hi >> 24];
  }
  for (; i < size; ++i) crc = kCrcTable[(crc ^ p[i]) & 0xffu] ^ (crc >> 8);
  return ~crc;
}

std::string EncodeSurfaceTile(const SurfaceTile& tile) {
  const size_t n = size_t(tile.cells);
  const size_t body = (tile.height.size() + tile.rci.size()) * sizeof(float) + Pad4(tile.uscs.size());
  BlockHeader h{kSurfaceTileMagic, kSurfaceTileFormat, uint16_t(sizeof(BlockHeader)), uint32_t(body), 0,
                tile.key.tx, tile.key.ty, tile.key.terrain, uint16_t(n), uint8_t(kHaloLow), uint8_t(kHaloHigh)};
  std::string out;
  out.reserve(sizeof(h) + body);
  Append(&out, &h, sizeof(h));
  Append(&out, tile.height.data(), tile.height.size() * sizeof(float));
  Append(&out, tile.rci.data(), tile.rci.size() * sizeof(float));
  Append(&out, tile.uscs.data(), tile.uscs.size());
  out.resize(sizeof(h) + body, '\0');
  SealBlock(&out);
  return out;
}

Status DecodeSurfaceTile(std::string_view bytes, const TileKey& expected, SurfaceTile* out) {
  BlockHeader h;
  VTIM_RETURN_IF_ERROR(OpenBlock(bytes, kSurfaceTileMagic, kSurfaceTileFormat, &h));
  VTIM_RETURN_IF_ERROR(CheckKey(h, expected, "block"));
  if (h.halo_low != kHaloLow || h.halo_high != kHaloHigh || h.cells == 0) {
    return Status::Corruption("unexpected tile shape");
  }
  // The sizes from the header first: a block of a few bytes may claim 65535 cells.
  const size_t n = h.cells, stride = size_t(HeightStride(h.cells));
  const size_t hb = stride * stride * sizeof(float), rb = n * n * sizeof(float);
  if (h.body_bytes != hb + rb + Pad4(n * n)) return Status::Corruption("body size does not match cells");
  SurfaceTile t;
  t.key = expected;
  t.Resize(h.cells);
  const char* p = bytes.data() + sizeof(BlockHeader);
  if (!ZeroPadding(p + hb + rb, t.uscs.size(), Pad4(t.uscs.size()))) {
    return Status::Corruption("non-zero padding after the USCS codes");
  }
  std::memcpy(t.height.data(), p, hb);
  std::memcpy(t.rci.data(), p + hb, rb);
  std::memcpy(t.uscs.data(), p + hb + rb, t.uscs.size());
  *out = std::move(t);
  return Status::Ok();
}

std::string EncodeSoilTile(const SoilTile& tile) {
  const size_t classes = Pad4(tile.soil_class.size());
  const size_t body = classes + tile.column.size() * sizeof(SoilColumn) + tile.nodes.size() * sizeof(SoilNode);
  BlockHeader h{kSoilTileMagic, kSoilTileFormat, uint16_t(sizeof(BlockHeader)), uint32_t(body), 0, tile.key.tx,
                tile.key.ty, tile.key.terrain, uint16_t(tile.columns), uint8_t(tile.layers), 0};
  std::string out;
  out.reserve(sizeof(h) + body);
  Append(&out, &h, sizeof(h));
  Append(&out, tile.soil_class.data(), tile.soil_class.size());
  out.resize(sizeof(h) + classes, '\0');
  Append(&out, tile.column.data(), tile.column.size() * sizeof(SoilColumn));
  Append(&out, tile.nodes.data(), tile.nodes.size() * sizeof(SoilNode));
  SealBlock(&out);
  return out;
}

Status DecodeSoilTile(std::string_view bytes, const TileKey& expected, SoilTile* out) {
  BlockHeader h;
  VTIM_RETURN_IF_ERROR(OpenBlock(bytes, kSoilTileMagic, kSoilTileFormat, &h, kSoilTileOldestFormat));
  VTIM_RETURN_IF_ERROR(CheckKey(h, expected, "soil block"));
  if (h.cells == 0 || h.halo_low == 0 || h.halo_high != 0) return Status::Corruption("unexpected soil tile shape");
  // The sizes from the header first: a block of a few bytes may claim 65535^2 columns.
  const size_t columns = size_t(h.cells) * h.cells;
  // Format 1's columns were 16 bytes: bulldozed_mass came with format 2.
  const size_t column_bytes = h.format == 1 ? kSoilColumnBytesFormat1 : sizeof(SoilColumn);
  const size_t classes = Pad4(columns), cols = columns * column_bytes;
  if (h.body_bytes != classes + cols + columns * h.halo_low * sizeof(SoilNode)) {
    return Status::Corruption("soil body size does not match columns and layers");
  }
  SoilTile t;
  t.key = expected;
  t.Resize(h.cells, h.halo_low);
  const char* p = bytes.data() + sizeof(BlockHeader);
  if (!ZeroPadding(p, t.soil_class.size(), classes)) {
    return Status::Corruption("non-zero padding after the soil classes");
  }
  std::memcpy(t.soil_class.data(), p, t.soil_class.size());
  if (h.format == 1) {
    for (size_t c = 0; c < columns; ++c) std::memcpy(&t.column[c], p + classes + c * column_bytes, column_bytes);
  } else {
    std::memcpy(t.column.data(), p + classes, cols);
  }
  std::memcpy(t.nodes.data(), p + classes + cols, t.nodes.size() * sizeof(SoilNode));
  if (h.format == 1) {
    for (SoilNode& n : t.nodes) n.density_residual = 0;  // was phase_time
    // The soil format 1 moved, counted at its column's top-layer density.
    for (size_t c = 0; c < columns; ++c) {
      SoilColumn& col = t.column[c];
      col.bulldozed_mass = (col.berm - col.removed) * t.nodes[c * size_t(h.halo_low)].density;
    }
  }
  *out = std::move(t);
  return Status::Ok();
}

std::string EncodeNurbsPatch(const NurbsPatch& patch) {
  const size_t body = sizeof(NurbsPatchHeader) + patch.data.size() * sizeof(float);
  BlockHeader h{kNurbsPatchMagic, kNurbsPatchFormat, uint16_t(sizeof(BlockHeader)), uint32_t(body), 0, 0, 0, 0, 0, 0, 0};
  std::string out;
  out.reserve(sizeof(h) + body);
  Append(&out, &h, sizeof(h));
  Append(&out, &patch.header, sizeof(patch.header));
  Append(&out, patch.data.data(), patch.data.size() * sizeof(float));
  SealBlock(&out);
  return out;
}

Status DecodeNurbsPatch(std::string_view bytes, int64_t id, NurbsPatch* out) {
  BlockHeader h;
  VTIM_RETURN_IF_ERROR(OpenBlock(bytes, kNurbsPatchMagic, kNurbsPatchFormat, &h));
  if (h.tx != 0 || h.ty != 0 || h.terrain != 0 || h.cells != 0 || h.halo_low != 0 || h.halo_high != 0) {
    return Status::Corruption("patch block header: tx, ty, terrain, cells and halos must be 0");
  }
  if (h.body_bytes < sizeof(NurbsPatchHeader)) return Status::Corruption("patch body shorter than its header");
  NurbsPatch p;
  p.id = id;
  std::memcpy(&p.header, bytes.data() + sizeof(BlockHeader), sizeof(NurbsPatchHeader));
  const size_t floats = (h.body_bytes - sizeof(NurbsPatchHeader)) / sizeof(float);
  // Counts bounded before NurbsFloats, whose int arithmetic they could overflow.
  for (auto [count, name] : {std::pair{p.header.count_u, "count_u"}, std::pair{p.header.count_v, "count_v"}}) {
    if (count < 1 || count > kMaxNurbsControlSide) {
      return Status::Corruption(std::string("patch header: ") + name + " = " + std::to_string(count) +
                                " is outside [1, " + std::to_string(kMaxNurbsControlSide) + "]");
    }
  }
  if (p.header.degree_u < 1 || p.header.degree_v < 1 || p.header.degree_u > kMaxNurbsDegree ||
      p.header.degree_v > kMaxNurbsDegree || floats != size_t(NurbsFloats(p.header)) ||
      (h.body_bytes - sizeof(NurbsPatchHeader)) % sizeof(float) != 0) {
    return Status::Corruption("patch header does not match its data");
  }
  p.data.resize(floats);
  std::memcpy(p.data.data(), bytes.data() + sizeof(BlockHeader) + sizeof(NurbsPatchHeader), floats * sizeof(float));
  Status valid = ValidateNurbsPatch(p);
  if (!valid.ok()) return Status::Corruption(valid.message());
  *out = std::move(p);
  return Status::Ok();
}

std::string EncodeRoadBlock(const TileKey& key, const std::vector<float>& block) {
  const size_t body = block.size() * sizeof(float);
  BlockHeader h{kRoadBlockMagic, kRoadBlockFormat, uint16_t(sizeof(BlockHeader)), uint32_t(body), 0, key.tx, key.ty,
                key.terrain, 0, 0, 0};
  std::string out;
  out.reserve(sizeof(h) + body);
  Append(&out, &h, sizeof(h));
  Append(&out, block.data(), body);
  SealBlock(&out);
  return out;
}

Status DecodeRoadBlock(std::string_view bytes, const TileKey& expected, std::vector<float>* out) {
  BlockHeader h;
  VTIM_RETURN_IF_ERROR(OpenBlock(bytes, kRoadBlockMagic, kRoadBlockFormat, &h));
  VTIM_RETURN_IF_ERROR(CheckKey(h, expected, "road block"));
  if (h.cells != 0 || h.halo_low != 0 || h.halo_high != 0 || h.body_bytes % sizeof(float) != 0) {
    return Status::Corruption("road block header: cells and halos must be 0, the body whole words");
  }
  std::vector<float> block(h.body_bytes / sizeof(float));
  std::memcpy(block.data(), bytes.data() + sizeof(BlockHeader), h.body_bytes);
  if (block.empty()) return Status::Corruption("empty road block");
  VTIM_RETURN_IF_ERROR(ValidateRoadBlock(block));
  *out = std::move(block);
  return Status::Ok();
}

}  // namespace vtim
