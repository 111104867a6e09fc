#include "nurbs_json.h"

#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "input_file.h"

namespace vtim::tools {
namespace {

using nlohmann::json;

int LineOf(const std::string& text, size_t byte) {
  int line = 1;
  for (size_t i = 0; i < byte && i < text.size(); ++i) line += text[i] == '\n';
  return line;
}

Status Field(const std::string& where, const std::string& m) { return Status::InvalidArgument(where + ": " + m); }

Status Number(const json& p, const char* key, const std::string& where, double* out) {
  if (!p.contains(key) || !p[key].is_number()) return Field(where, std::string(key) + " must be a number");
  *out = p[key].get<double>();
  return Status::Ok();
}

// An integer in [lo, hi]; a JSON integer beyond int is refused, not truncated.
Status Integer(const json& p, const char* key, const std::string& where, int lo, int hi, int* out) {
  if (!p.contains(key) || !p[key].is_number_integer()) return Field(where, std::string(key) + " must be an integer");
  const json& v = p[key];
  const bool in_range = v.is_number_unsigned() ? v.get<uint64_t>() <= uint64_t(hi)
                                               : v.get<int64_t>() >= lo && v.get<int64_t>() <= hi;
  if (!in_range) {
    return Field(where, std::string(key) + " = " + v.dump() + " is outside [" + std::to_string(lo) + ", " +
                            std::to_string(hi) + "]");
  }
  *out = v.get<int>();
  return Status::Ok();
}

Status NumberArray(const json& p, const char* key, const std::string& where, std::vector<float>* out) {
  if (!p.contains(key) || !p[key].is_array()) return Field(where, std::string(key) + " must be an array of numbers");
  out->clear();
  for (size_t i = 0; i < p[key].size(); ++i) {
    if (!p[key][i].is_number()) return Field(where, std::string(key) + "[" + std::to_string(i) + "] is not a number");
    out->push_back(p[key][i].get<float>());
  }
  return Status::Ok();
}

// A count_v x count_u array of numbers (rows south to north).
Status Matrix(const json& p, const char* key, const std::string& where, int rows, int cols, std::vector<float>* out) {
  if (!p[key].is_array() || int(p[key].size()) != rows) {
    return Field(where, std::string(key) + " must have count_v = " + std::to_string(rows) + " rows");
  }
  out->clear();
  for (int j = 0; j < rows; ++j) {
    const json& row = p[key][j];
    if (!row.is_array() || int(row.size()) != cols) {
      return Field(where, std::string(key) + "[" + std::to_string(j) + "] must have count_u = " +
                              std::to_string(cols) + " values");
    }
    for (int i = 0; i < cols; ++i) {
      if (!row[i].is_number()) {
        return Field(where, std::string(key) + "[" + std::to_string(j) + "][" + std::to_string(i) + "] is not a number");
      }
      out->push_back(row[i].get<float>());
    }
  }
  return Status::Ok();
}

}  // namespace

StatusOr<std::vector<NurbsPatch>> ReadNurbsFile(const std::string& path, const TerrainGrid& grid) {
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    VTIM_RETURN_IF_ERROR(WhyCannotRead(path));
    return Status::IOError(path + ": cannot be opened");
  }
  std::stringstream buffer;
  buffer << in.rdbuf();
  return ParseNurbsJson(path, buffer.str(), grid);
}

StatusOr<std::vector<NurbsPatch>> ParseNurbsJson(const std::string& path, const std::string& text,
                                                 const TerrainGrid& grid) {
  json doc;
  try {
    doc = json::parse(text);
  } catch (const json::parse_error& e) {
    return Status::InvalidArgument(path + ":" + std::to_string(LineOf(text, e.byte)) + ": not valid JSON (" +
                                   e.what() + ")");
  } catch (const json::exception& e) {  // out_of_range: a number beyond a double ("1e400")
    return Status::InvalidArgument(path + ": not valid JSON (" + e.what() + ")");
  }
  if (!doc.is_object() || !doc.contains("patches") || !doc["patches"].is_array()) {
    return Status::InvalidArgument(path + ": expected an object with an array \"patches\"");
  }
  bool local = false;
  if (doc.contains("frame")) {
    if (doc["frame"] == "local") local = true;
    else if (doc["frame"] != "world") return Status::InvalidArgument(path + ": frame must be \"world\" or \"local\"");
  }
  const double ox = local ? 0 : grid.origin_x, oy = local ? 0 : grid.origin_y;
  std::vector<NurbsPatch> patches;
  for (size_t n = 0; n < doc["patches"].size(); ++n) {
    const json& p = doc["patches"][n];
    const std::string where = path + ": patches[" + std::to_string(n) + "]";
    if (!p.is_object()) return Field(where, "must be an object");
    NurbsPatch patch;
    NurbsPatchHeader& h = patch.header;
    double x0, x1, y0, y1;
    // Degrees bounded here: the knot counts below add them to the counts.
    VTIM_RETURN_IF_ERROR(Integer(p, "degree_u", where, 1, kMaxNurbsDegree, &h.degree_u));
    VTIM_RETURN_IF_ERROR(Integer(p, "degree_v", where, 1, kMaxNurbsDegree, &h.degree_v));
    VTIM_RETURN_IF_ERROR(Number(p, "x_min", where, &x0));
    VTIM_RETURN_IF_ERROR(Number(p, "x_max", where, &x1));
    VTIM_RETURN_IF_ERROR(Number(p, "y_min", where, &y0));
    VTIM_RETURN_IF_ERROR(Number(p, "y_max", where, &y1));
    std::vector<float> ku, kv, z, w;
    VTIM_RETURN_IF_ERROR(NumberArray(p, "knots_u", where, &ku));
    VTIM_RETURN_IF_ERROR(NumberArray(p, "knots_v", where, &kv));
    if (!p.contains("heights") || !p["heights"].is_array() || p["heights"].empty() || !p["heights"][0].is_array()) {
      return Field(where, "heights must be an array of rows of numbers");
    }
    h.count_v = int(p["heights"].size());
    h.count_u = int(p["heights"][0].size());
    if (int(ku.size()) != h.count_u + h.degree_u + 1) {
      return Field(where, "knots_u has " + std::to_string(ku.size()) + " values, expected count_u + degree_u + 1 = " +
                              std::to_string(h.count_u + h.degree_u + 1));
    }
    if (int(kv.size()) != h.count_v + h.degree_v + 1) {
      return Field(where, "knots_v has " + std::to_string(kv.size()) + " values, expected count_v + degree_v + 1 = " +
                              std::to_string(h.count_v + h.degree_v + 1));
    }
    VTIM_RETURN_IF_ERROR(Matrix(p, "heights", where, h.count_v, h.count_u, &z));
    if (p.contains("weights")) {
      VTIM_RETURN_IF_ERROR(Matrix(p, "weights", where, h.count_v, h.count_u, &w));
    } else {
      w.assign(z.size(), 1.0f);
    }
    h.x_min = float(x0 - ox);
    h.x_max = float(x1 - ox);
    h.y_min = float(y0 - oy);
    h.y_max = float(y1 - oy);
    patch.data = ku;
    patch.data.insert(patch.data.end(), kv.begin(), kv.end());
    for (size_t k = 0; k < z.size(); ++k) {
      patch.data.push_back(z[k]);
      patch.data.push_back(w[k]);
    }
    Status valid = ValidateNurbsPatch(patch);
    if (!valid.ok()) return Field(where, valid.message());
    if (h.x_max < 0 || h.y_max < 0 || h.x_min > grid.width() || h.y_min > grid.height()) {
      return Field(where, "the rectangle does not overlap the terrain");
    }
    patches.push_back(std::move(patch));
  }
  return patches;
}

}  // namespace vtim::tools
