// Encoding and decoding of stored tile payloads: one flat block per tile with a magic
// number, a format version, the tile's own key and a CRC-32 over the whole block.
// docs/STORE.md gives the layout byte by byte. Stateless functions; thread-safe.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>

#include "vtim/base/status.h"
#include "vtim/tile/nurbs_patch.h"
#include "vtim/tile/road_block.h"
#include "vtim/tile/soil_tile.h"
#include "vtim/tile/surface_tile.h"

namespace vtim {

constexpr uint32_t kSurfaceTileMagic = 0x46535456u;  // "VTSF" in file byte order
constexpr uint32_t kNurbsPatchMagic = 0x424e5456u;   // "VTNB"
constexpr uint32_t kSoilTileMagic = 0x53535456u;     // "VTSS"
constexpr uint32_t kRoadBlockMagic = 0x42525456u;    // "VTRB"
// Soil tiles: format 2 holds SoilNode::density_residual at node offset 16; format 1 had
// phase_time there (never read by the physics), which decodes as a residual of 0.
constexpr uint16_t kSoilTileFormat = 2;
constexpr uint16_t kSoilTileOldestFormat = 1;
// Format 1's SoilColumn had no bulldozed_mass (16 bytes); it decodes as the height
// bulldozing moved times the column's top-layer density.
constexpr size_t kSoilColumnBytesFormat1 = 16;
constexpr uint16_t kSurfaceTileFormat = 1;
constexpr uint16_t kNurbsPatchFormat = 1;
constexpr uint16_t kRoadBlockFormat = 1;
constexpr size_t kTileHeaderBytes = 32;

// CRC-32 (IEEE 802.3, reflected, polynomial 0xEDB88320), as zlib's crc32().
uint32_t Crc32(const void* data, size_t size, uint32_t crc = 0);

std::string EncodeSurfaceTile(const SurfaceTile& tile);
// Checks magic, version, sizes, checksum and that the block's key is `expected`.
// On failure returns Corruption with what failed (the caller names terrain and tile).
Status DecodeSurfaceTile(std::string_view bytes, const TileKey& expected, SurfaceTile* out);

// Soil tiles: header (cells = columns per side, halo_low = layers), then the class
// bytes (padded to 4), the 16-byte columns and the 32-byte nodes.
std::string EncodeSoilTile(const SoilTile& tile);
Status DecodeSoilTile(std::string_view bytes, const TileKey& expected, SoilTile* out);

std::string EncodeNurbsPatch(const NurbsPatch& patch);
Status DecodeNurbsPatch(std::string_view bytes, int64_t id, NurbsPatch* out);

// A tile's road block (road_block.h): the header with the tile's key (cells and halos
// 0), then the block's words. Decoding checks it with ValidateRoadBlock.
std::string EncodeRoadBlock(const TileKey& key, const std::vector<float>& block);
Status DecodeRoadBlock(std::string_view bytes, const TileKey& expected, std::vector<float>* out);

}  // namespace vtim
