// LoadVehicle: a preset by name, or a vehicle file in JSON (docs/TOOLS.md, "Vehicle
// files"). A file may start from a preset ("base") and set any field; unknown keys
// are refused so that a misspelt field is not silently ignored.
#include <fstream>
#include <set>
#include <sstream>

#include <nlohmann/json.hpp>

#include "vtim/cli/input_file.h"

#include "vehicle.h"

namespace vtim::drive {
namespace {

using nlohmann::json;

// Reads the fields of one JSON object, naming each failure by its path.
class Fields {
 public:
  Fields(const json& object, std::string path) : object_(object), path_(std::move(path)) {}

  Status Check(std::initializer_list<const char*> allowed) const {
    if (!object_.is_object()) return Status::InvalidArgument(Where("") + "expected an object");
    std::set<std::string> names(allowed.begin(), allowed.end());
    for (auto it = object_.begin(); it != object_.end(); ++it) {
      if (!names.count(it.key())) return Status::InvalidArgument(Where(it.key()) + "unknown field");
    }
    return Status::Ok();
  }
  Status Number(const char* key, double* out) const {
    if (!object_.contains(key)) return Status::Ok();
    const json& v = object_.at(key);
    if (!v.is_number()) return Status::InvalidArgument(Where(key) + "expected a number");
    *out = v.get<double>();
    return Status::Ok();
  }
  Status Integer(const char* key, int* out) const {
    if (!object_.contains(key)) return Status::Ok();
    const json& v = object_.at(key);
    if (!v.is_number_integer() || v.get<int64_t>() < 0 || v.get<int64_t>() > 1000000) {
      return Status::InvalidArgument(Where(key) + "expected an integer in [0, 1000000]");
    }
    *out = v.get<int>();
    return Status::Ok();
  }
  Status Bool(const char* key, bool* out) const {
    if (!object_.contains(key)) return Status::Ok();
    const json& v = object_.at(key);
    if (!v.is_boolean()) return Status::InvalidArgument(Where(key) + "expected true or false");
    *out = v.get<bool>();
    return Status::Ok();
  }
  Status String(const char* key, std::string* out) const {
    if (!object_.contains(key)) return Status::Ok();
    const json& v = object_.at(key);
    if (!v.is_string()) return Status::InvalidArgument(Where(key) + "expected a string");
    *out = v.get<std::string>();
    return Status::Ok();
  }
  Status Triple(const char* key, Vec3* out) const {
    if (!object_.contains(key)) return Status::Ok();
    const json& v = object_.at(key);
    if (!v.is_array() || v.size() != 3 || !v[0].is_number() || !v[1].is_number() || !v[2].is_number()) {
      return Status::InvalidArgument(Where(key) + "expected an array of 3 numbers");
    }
    *out = {v[0].get<double>(), v[1].get<double>(), v[2].get<double>()};
    return Status::Ok();
  }
  bool Has(const char* key) const { return object_.contains(key); }
  const json& At(const char* key) const { return object_.at(key); }
  std::string Where(const std::string& key) const {
    return (path_.empty() ? key : key.empty() ? path_ : path_ + "." + key) + ": ";
  }

 private:
  const json& object_;
  std::string path_;
};

Status ReadTire(const json& j, TireChoice* t) {
  Fields f(j, "tire");
  VTIM_RETURN_IF_ERROR(f.Check({"preset", "radius", "width", "rings", "elements", "radial_stiffness",
                                "interradial_stiffness", "radial_damping", "tread_tangential_stiffness",
                                "tread_lateral_stiffness"}));
  if (f.Has("preset")) {
    // A new preset starts from that preset's values, not the base vehicle's overrides.
    std::string preset;
    VTIM_RETURN_IF_ERROR(f.String("preset", &preset));
    *t = TireChoice();
    t->preset = preset;
  }
  VTIM_RETURN_IF_ERROR(f.Number("radius", &t->radius));
  VTIM_RETURN_IF_ERROR(f.Number("width", &t->width));
  VTIM_RETURN_IF_ERROR(f.Integer("rings", &t->rings));
  VTIM_RETURN_IF_ERROR(f.Integer("elements", &t->elements));
  VTIM_RETURN_IF_ERROR(f.Number("radial_stiffness", &t->radial_stiffness));
  VTIM_RETURN_IF_ERROR(f.Number("interradial_stiffness", &t->interradial_stiffness));
  VTIM_RETURN_IF_ERROR(f.Number("radial_damping", &t->radial_damping));
  VTIM_RETURN_IF_ERROR(f.Number("tread_tangential_stiffness", &t->tread_tangential_stiffness));
  VTIM_RETURN_IF_ERROR(f.Number("tread_lateral_stiffness", &t->tread_lateral_stiffness));
  return Status::Ok();
}

Status ReadVehicle(const json& j, VehicleSpec* v) {
  Fields f(j, "");
  VTIM_RETURN_IF_ERROR(f.Check({"base", "name", "mass", "inertia", "wheels", "tire", "wheel_mass", "wheel_inertia",
                                "suspension", "torque_limit", "steering", "max_acceleration"}));
  std::string base;
  VTIM_RETURN_IF_ERROR(f.String("base", &base));
  if (!base.empty()) {
    if (base == "car") *v = CarPreset();
    else if (base == "truck") *v = TruckPreset();
    else if (base == "8x8") *v = EightByEightPreset();
    else return Status::InvalidArgument("base: '" + base + "' is not car, truck or 8x8");
  } else if (!f.Has("wheels")) {
    return Status::InvalidArgument("wheels: required unless the file names a \"base\" preset");
  }
  VTIM_RETURN_IF_ERROR(f.String("name", &v->name));
  VTIM_RETURN_IF_ERROR(f.Number("mass", &v->mass));
  VTIM_RETURN_IF_ERROR(f.Triple("inertia", &v->inertia));
  VTIM_RETURN_IF_ERROR(f.Number("wheel_mass", &v->wheel_mass));
  VTIM_RETURN_IF_ERROR(f.Number("wheel_inertia", &v->wheel_inertia));
  VTIM_RETURN_IF_ERROR(f.Number("torque_limit", &v->torque_limit));
  VTIM_RETURN_IF_ERROR(f.Number("max_acceleration", &v->max_acceleration));
  if (f.Has("tire")) VTIM_RETURN_IF_ERROR(ReadTire(f.At("tire"), &v->tire));
  if (f.Has("suspension")) {
    Fields s(f.At("suspension"), "suspension");
    VTIM_RETURN_IF_ERROR(s.Check({"stiffness", "damping", "travel", "bump_stiffness"}));
    VTIM_RETURN_IF_ERROR(s.Number("stiffness", &v->suspension_stiffness));
    VTIM_RETURN_IF_ERROR(s.Number("damping", &v->suspension_damping));
    VTIM_RETURN_IF_ERROR(s.Number("travel", &v->suspension_travel));
    VTIM_RETURN_IF_ERROR(s.Number("bump_stiffness", &v->bump_stiffness));
  }
  if (f.Has("steering")) {
    Fields s(f.At("steering"), "steering");
    VTIM_RETURN_IF_ERROR(s.Check({"max_angle_deg", "rate_deg_s"}));
    VTIM_RETURN_IF_ERROR(s.Number("max_angle_deg", &v->max_steer_deg));
    VTIM_RETURN_IF_ERROR(s.Number("rate_deg_s", &v->steer_rate_deg_s));
  }
  if (f.Has("wheels")) {
    const json& list = f.At("wheels");
    if (!list.is_array()) return Status::InvalidArgument("wheels: expected an array of wheels");
    v->wheels.clear();
    for (size_t i = 0; i < list.size(); ++i) {
      Fields w(list[i], "wheels[" + std::to_string(i) + "]");
      VTIM_RETURN_IF_ERROR(w.Check({"name", "position", "steered", "driven"}));
      if (!w.Has("position")) return Status::InvalidArgument(w.Where("position") + "required");
      WheelSpec spec;
      spec.name = "wheel " + std::to_string(i + 1);
      VTIM_RETURN_IF_ERROR(w.String("name", &spec.name));
      VTIM_RETURN_IF_ERROR(w.Triple("position", &spec.position));
      VTIM_RETURN_IF_ERROR(w.Bool("steered", &spec.steered));
      VTIM_RETURN_IF_ERROR(w.Bool("driven", &spec.driven));
      v->wheels.push_back(spec);
    }
  }
  return Status::Ok();
}

}  // namespace

StatusOr<VehicleSpec> LoadVehicle(const std::string& name_or_file) {
  VehicleSpec v;
  if (name_or_file == "car") {
    v = CarPreset();
  } else if (name_or_file == "truck") {
    v = TruckPreset();
  } else if (name_or_file == "8x8") {
    v = EightByEightPreset();
  } else {
    std::ifstream in(name_or_file);
    if (!in) {
      const std::string why = cli::WhyCannotRead(name_or_file);
      return Status::NotFound((why.empty() ? name_or_file + ": cannot be opened" : why) +
                              " (nor is it car, truck or 8x8)");
    }
    json j;
    try {
      j = json::parse(in);
    } catch (const json::parse_error& e) {
      return Status::InvalidArgument(name_or_file + ": not JSON: " + e.what());
    }
    v.name = name_or_file;
    Status s = ReadVehicle(j, &v);
    if (!s.ok()) return s.WithContext(name_or_file);
  }
  Status s = v.Validate();
  if (!s.ok()) return s.WithContext(name_or_file);
  return v;
}

}  // namespace vtim::drive
