// The soil_class table's columns of SoilParameters, one row per field, in the table's
// order: the one list the SQLite store, the PostgreSQL store and vtim-import copy
// read and write a soil class by, so that a field cannot reach one of them and not
// the others. A field added to SoilParameters without a row here fails to compile
// (the static_assert below counts the struct's fields); a row without its column in
// a store's migrations fails the stores' tests (StoreTest.SoilClassColumnsAreTheList).
//
// A row's value travels as a double: every field is a double or a small enum, and an
// enum's values are exact in a double. `integer` rows are INTEGER columns.
//
// Thread safety: constant data.
#pragma once

#include <cstddef>
#include <cstdint>
#include <iterator>
#include <string>
#include <utility>

#include "vtim/mechanics/soil_parameters.h"

namespace vtim {

struct SoilClassColumn {
  const char* name;    // the soil_class column, named as the SoilParameters field
  int schema_version;  // the store schema version that added the column
  bool integer;        // INTEGER (an enum's value) rather than REAL
  double (*get)(const SoilParameters& p);
  void (*set)(SoilParameters* p, double v);
};

#define VTIM_SOIL_REAL(field, since)                                                                   \
  SoilClassColumn {                                                                                         \
    #field, since, false, [](const SoilParameters& p) { return p.field; },                             \
        [](SoilParameters* p, double v) { p->field = v; }                                              \
  }
#define VTIM_SOIL_ENUM(field, type, since)                                                             \
  SoilClassColumn {                                                                                         \
    #field, since, true, [](const SoilParameters& p) { return double(int64_t(p.field)); },             \
        [](SoilParameters* p, double v) { p->field = type(int32_t(v)); }                               \
  }

inline constexpr SoilClassColumn kSoilClassColumns[] = {
    VTIM_SOIL_REAL(min_dry_density, 2),
    VTIM_SOIL_REAL(max_dry_density, 2),
    VTIM_SOIL_REAL(vcc_density, 2),
    VTIM_SOIL_REAL(vcc_stress, 2),
    VTIM_SOIL_REAL(compression_index, 2),
    VTIM_SOIL_REAL(saturation_slope, 2),
    VTIM_SOIL_REAL(reference_saturation, 2),
    VTIM_SOIL_REAL(saturation, 2),
    VTIM_SOIL_REAL(recompression_index, 2),
    VTIM_SOIL_REAL(rebound_constant, 2),
    VTIM_SOIL_REAL(compression_time, 2),
    VTIM_SOIL_REAL(rebound_time, 2),
    VTIM_SOIL_ENUM(concentration_mode, ConcentrationMode, 2),
    VTIM_SOIL_REAL(concentration_factor, 2),
    VTIM_SOIL_REAL(cohesion, 2),
    VTIM_SOIL_REAL(friction_angle, 2),
    VTIM_SOIL_REAL(shear_modulus, 2),
    VTIM_SOIL_REAL(bulldozing_modulus, 2),
    VTIM_SOIL_REAL(unit_weight, 2),
    VTIM_SOIL_ENUM(cerruti_form, CerrutiForm, 6),
};

#undef VTIM_SOIL_REAL
#undef VTIM_SOIL_ENUM

namespace soil_columns_detail {
// Converts to any field type: T{Any{}, ...} compiles for as many Anys as T has fields.
struct Any {
  template <typename U>
  constexpr operator U() const;  // declared only: used in unevaluated requires
};
template <typename T, size_t... I>
constexpr bool Takes(std::index_sequence<I...>) {
  return requires { T{(void(I), Any{})...}; };
}
// The number of fields of the aggregate T (at most 64).
template <typename T, size_t N = 0>
constexpr size_t FieldCount() {
  if constexpr (N < 64 && Takes<T>(std::make_index_sequence<N + 1>{})) {
    return FieldCount<T, N + 1>();
  } else {
    return N;
  }
}
}  // namespace soil_columns_detail

static_assert(soil_columns_detail::FieldCount<SoilParameters>() == std::size(kSoilClassColumns),
              "a field of SoilParameters has no row in kSoilClassColumns (db/include/vtim/db/soil_columns.h): add it, "
              "with a store migration adding its soil_class column");

// The columns a database at `schema_version` has, comma-separated in the list's order.
inline std::string SoilClassColumnNames(int schema_version) {
  std::string names;
  for (const SoilClassColumn& c : kSoilClassColumns) {
    if (c.schema_version > schema_version) continue;
    if (!names.empty()) names += ", ";
    names += c.name;
  }
  return names;
}

// How many columns a database at `schema_version` has.
inline int SoilClassColumnCount(int schema_version) {
  int n = 0;
  for (const SoilClassColumn& c : kSoilClassColumns) n += c.schema_version <= schema_version;
  return n;
}

// The first field of `p` that a database at `schema_version` cannot keep (it differs
// from the default and its column is newer), or nullptr.
inline const SoilClassColumn* UnstorableSoilField(const SoilParameters& p, int schema_version) {
  const SoilParameters defaults;
  for (const SoilClassColumn& c : kSoilClassColumns) {
    if (c.schema_version > schema_version && c.get(p) != c.get(defaults)) return &c;
  }
  return nullptr;
}

}  // namespace vtim
