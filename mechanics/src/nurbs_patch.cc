#include <cmath>
#include <sstream>

#include "vtim/tile/nurbs_patch.h"

namespace vtim {
namespace {

Status CheckKnots(const float* knots, int count, int degree, const char* name) {
  const int n = count + degree + 1;
  for (int i = 0; i < n; ++i) {
    if (!std::isfinite(knots[i])) {
      std::ostringstream m;
      m << name << "[" << i << "] is not finite";
      return Status::InvalidArgument(m.str());
    }
    if (i > 0 && knots[i] < knots[i - 1]) {
      std::ostringstream m;
      m << name << "[" << i << "] = " << knots[i] << " is less than " << name << "[" << i - 1
        << "] = " << knots[i - 1] << " (knots must not decrease)";
      return Status::InvalidArgument(m.str());
    }
  }
  if (!(knots[count] > knots[degree])) {
    std::ostringstream m;
    m << name << ": the domain [" << name << "[" << degree << "], " << name << "[" << count
      << "]] is empty";
    return Status::InvalidArgument(m.str());
  }
  return Status::Ok();
}

}  // namespace

Status ValidateNurbsPatch(const NurbsPatch& p) {
  const NurbsPatchHeader& h = p.header;
  for (auto [deg, name] : {std::pair{h.degree_u, "degree_u"}, std::pair{h.degree_v, "degree_v"}}) {
    if (deg < 1 || deg > kMaxNurbsDegree) {
      return Status::InvalidArgument(std::string(name) + " = " + std::to_string(deg) + " is outside [1, " +
                                     std::to_string(kMaxNurbsDegree) + "]");
    }
  }
  if (h.count_u < h.degree_u + 1 || h.count_u > kMaxNurbsControlSide) {
    return Status::InvalidArgument("count_u = " + std::to_string(h.count_u) + " is outside [degree_u + 1 = " +
                                   std::to_string(h.degree_u + 1) + ", " + std::to_string(kMaxNurbsControlSide) + "]");
  }
  if (h.count_v < h.degree_v + 1 || h.count_v > kMaxNurbsControlSide) {
    return Status::InvalidArgument("count_v = " + std::to_string(h.count_v) + " is outside [degree_v + 1 = " +
                                   std::to_string(h.degree_v + 1) + ", " + std::to_string(kMaxNurbsControlSide) + "]");
  }
  if (!(std::isfinite(h.x_min) && std::isfinite(h.x_max) && h.x_max > h.x_min)) {
    return Status::InvalidArgument("x_min, x_max: the rectangle is empty or not finite");
  }
  if (!(std::isfinite(h.y_min) && std::isfinite(h.y_max) && h.y_max > h.y_min)) {
    return Status::InvalidArgument("y_min, y_max: the rectangle is empty or not finite");
  }
  if (p.data.size() != size_t(NurbsFloats(h))) {
    return Status::InvalidArgument("patch data has " + std::to_string(p.data.size()) + " floats, expected " +
                                   std::to_string(NurbsFloats(h)));
  }
  VTIM_RETURN_IF_ERROR(CheckKnots(p.knots_u(), h.count_u, h.degree_u, "knots_u"));
  VTIM_RETURN_IF_ERROR(CheckKnots(p.knots_v(), h.count_v, h.degree_v, "knots_v"));
  const float* cp = p.control();
  for (int j = 0; j < h.count_v; ++j) {
    for (int i = 0; i < h.count_u; ++i) {
      const float z = cp[2 * (j * h.count_u + i)], w = cp[2 * (j * h.count_u + i) + 1];
      if (!std::isfinite(z)) {
        return Status::InvalidArgument("heights[" + std::to_string(j) + "][" + std::to_string(i) + "] is not finite");
      }
      if (!(std::isfinite(w) && w > 0)) {
        return Status::InvalidArgument("weights[" + std::to_string(j) + "][" + std::to_string(i) +
                                       "] must be positive and finite");
      }
    }
  }
  return Status::Ok();
}

}  // namespace vtim
