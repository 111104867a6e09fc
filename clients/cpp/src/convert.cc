#include "convert.h"

namespace vtim::client {
namespace {

template <typename T, typename R>
void Assign(const R& repeated, std::vector<T>* out) {
  out->assign(repeated.begin(), repeated.end());
}

}  // namespace

TerrainInfo FromProto(const v1::TerrainInfo& p) {
  TerrainInfo t;
  t.name = p.name();
  t.crs = p.crs();
  t.description = p.description();
  t.extent = {p.extent().min_x(), p.extent().min_y(), p.extent().max_x(), p.extent().max_y()};
  t.base_spacing = p.base_spacing();
  t.nodes_x = p.nodes_x();
  t.nodes_y = p.nodes_y();
  t.min_height = p.min_height();
  t.max_height = p.max_height();
  t.soil_grid_spacing = p.soil_grid_spacing();
  Assign(p.layer_thickness(), &t.layer_thickness);
  return t;
}

RegionTile FromProto(const v1::RegionTile& p) {
  RegionTile t;
  t.tx = p.tx();
  t.ty = p.ty();
  t.x0 = p.x0();
  t.y0 = p.y0();
  t.spacing = p.spacing();
  t.columns_x = p.columns_x();
  t.columns_y = p.columns_y();
  t.layers = p.layers();
  Assign(p.height_change(), &t.height_change);
  Assign(p.berm(), &t.berm);
  Assign(p.energy(), &t.energy);
  Assign(p.density(), &t.density);
  return t;
}

void FromProto(const v1::QueryResponse& p, QueryResult* out) {
  Assign(p.height(), &out->height);
  Assign(p.undisturbed_height(), &out->undisturbed_height);
  Assign(p.height_change(), &out->height_change);
  Assign(p.normal_x(), &out->normal_x);
  Assign(p.normal_y(), &out->normal_y);
  Assign(p.normal_z(), &out->normal_z);
  Assign(p.rci(), &out->rci);
  out->uscs.resize(size_t(p.uscs_size()));
  for (int i = 0; i < p.uscs_size(); ++i) {
    const v1::UscsClass c = v1::UscsClass(p.uscs(i));
    out->uscs[size_t(i)] = c == v1::USCS_UNSPECIFIED ? std::string() : v1::UscsClass_Name(c).substr(5);  // "USCS_"
  }
}

void FromProto(const v1::StepWheelsResponse& p, StepResult* out) {
  out->step = p.step();
  out->sequence = p.sequence();
  out->energy = p.energy();
  out->power = p.power();
  out->wheels.resize(size_t(p.wheels_size()));
  for (int i = 0; i < p.wheels_size(); ++i) {
    const v1::WheelOutput& w = p.wheels(i);
    WheelOutput& o = out->wheels[size_t(i)];
    o.fx = w.fx();
    o.fy = w.fy();
    o.fz = w.fz();
    o.mx = w.mx();
    o.my = w.my();
    o.mz = w.mz();
    o.sinkage = w.sinkage();
    o.contact_area = w.contact_area();
    o.slip_velocity = w.slip_velocity();
    o.energy = w.energy();
    o.power = w.power();
    o.contacts = w.contacts();
  }
}

void FromProto(const v1::ApplyLoadsResponse& p, LoadsResult* out) {
  out->step = p.step();
  out->sequence = p.sequence();
  out->vertical_energy = p.vertical_energy();
  out->horizontal_energy = p.horizontal_energy();
  out->power = p.power();
  out->compacted_volume = p.compacted_volume();
  out->bulldozed_volume = p.bulldozed_volume();
  out->max_sinkage = p.max_sinkage();
  out->max_stress = p.max_stress();
  out->loads.resize(size_t(p.loads_size()));
  for (int i = 0; i < p.loads_size(); ++i) {
    const v1::LoadOutput& l = p.loads(i);
    out->loads[size_t(i)] = {l.sinkage(), l.vertical_energy(), l.horizontal_energy(),
                             l.power(),   l.shear_force(),     l.bulldozing_force()};
  }
}

v1::OpenSessionRequest ToProto(const SessionOptions& o) {
  v1::OpenSessionRequest r;
  r.set_name(o.name);
  r.set_terrain(o.terrain);
  r.set_idle_timeout_s(o.idle_timeout_s);
  for (const WheelSpec& w : o.wheels) {
    v1::WheelSpec* ws = r.add_wheels();
    ws->set_name(w.name);
    v1::TireSpec* t = ws->mutable_tire();
    t->set_preset(w.tire.preset);
    t->set_radius(w.tire.radius);
    t->set_width(w.tire.width);
    t->set_rings(w.tire.rings);
    t->set_elements(w.tire.elements);
    t->set_radial_stiffness(w.tire.radial_stiffness);
    t->set_interradial_stiffness(w.tire.interradial_stiffness);
    t->set_radial_damping(w.tire.radial_damping);
    t->set_tread_tangential_stiffness(w.tire.tread_tangential_stiffness);
    t->set_tread_lateral_stiffness(w.tire.tread_lateral_stiffness);
  }
  return r;
}

void ToProto(const WheelState& w, v1::WheelState* out) {
  out->set_x(w.x);
  out->set_y(w.y);
  out->set_z(w.z);
  out->set_qw(w.qw);
  out->set_qx(w.qx);
  out->set_qy(w.qy);
  out->set_qz(w.qz);
  out->set_vx(w.vx);
  out->set_vy(w.vy);
  out->set_vz(w.vz);
  out->set_wx(w.wx);
  out->set_wy(w.wy);
  out->set_wz(w.wz);
}

void ToProto(const SurfaceLoad& l, v1::SurfaceLoad* out) {
  out->set_x(l.x);
  out->set_y(l.y);
  out->set_fz(l.fz);
  out->set_fx(l.fx);
  out->set_fy(l.fy);
  out->set_area(l.area);
  out->set_shear_x(l.shear_x);
  out->set_shear_y(l.shear_y);
  out->set_slip_x(l.slip_x);
  out->set_slip_y(l.slip_y);
  out->set_bulldoze_x(l.bulldoze_x);
  out->set_bulldoze_y(l.bulldoze_y);
}

}  // namespace vtim::client
