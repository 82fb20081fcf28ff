#include "jamix/dem/silo.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <sstream>
#include <unordered_map>
#include <unordered_set>

#include "jamix/dem/errors.hpp"

namespace jamix::dem {

const char* feed_color_name(FeedColor f) {
  switch (f) {
    case FeedColor::Leaver: return "leaver";
    case FeedColor::Orifice: return "orifice";
    case FeedColor::Lowest: return "lowest";
  }
  return "?";
}

const char* feed_mode_name(FeedMode f) {
  switch (f) {
    case FeedMode::SinglePass: return "single-pass";
    case FeedMode::Multipass: return "multipass";
    case FeedMode::None: return "none";
  }
  return "?";
}

double recirculation_period(const SiloBuildDef& build, const SiloRunDef& run) {
  const double top = wall_top(build) + 0.5 * build.largest_diameter() + 3.0;
  return top + run.exit_depth + run.fall_zone;
}

WorldDef silo_world_def(const SiloBuildDef& build, const SiloRunDef& run) {
  WorldDef w = silo_world_def(build, initial_column_height(build));
  if (run.feed == FeedMode::Multipass && run.reinsert == Reinsert::Fall) {
    w.domain_lo[2] = -(run.exit_depth + run.fall_zone);
    w.period_z = recirculation_period(build, run);
    w.domain_hi[2] = w.domain_lo[2] + w.period_z;
  }
  return w;
}

void SiloRunDef::validate() const {
  if (!(valve.width >= 0.0))
    throw InputError(fmt::format("valve.width = {} d: must be >= 0 (0 means the orifice width)", valve.width));
  if (!(valve.height > 0.0))
    throw InputError(fmt::format("valve.height = {} d: must be positive (the paper freezes 5 d)", valve.height));
  if (!(fall_zone > 0.0)) throw InputError(fmt::format("fall zone = {} d: must be positive", fall_zone));
  if (!(settle_search >= 0.0 && settle_search <= 5.0))
    throw InputError(fmt::format("settle_search = {} d: must lie in [0, 5] (0: insert exactly at the exit x)", settle_search));
  if (!(exit_depth >= 1.0))
    throw InputError(fmt::format("exit depth = {} d: must be >= 1 d so a grain has cleared the floor", exit_depth));
  if (!(max_overlap > 0.0 && max_overlap < 1.0))
    throw InputError(fmt::format("max_overlap = {}: must lie in (0, 1)", max_overlap));
  if (exit_check_every < 1) throw InputError(fmt::format("exit_check_every = {}: must be >= 1", exit_check_every));
}

Silo::Silo(World world, const SiloBuildDef& build, const SiloRunDef& run, SiloLayout layout, std::uint64_t seed)
    : world_(std::move(world)), build_(build), run_(run), layout_(std::move(layout)), rng_(seed) {
  build_.validate();
  run_.validate();
  const int n = build_.geometry.orifices;
  closed_.assign(n, 0);
  valve_grains_.assign(n, {});
  exits_.assign(n, 0);
}

int Silo::orifice_at(double x) const {
  const SiloGeometry& g = build_.geometry;
  const double k = std::round((x - g.edge) / g.spacing) + 1.0;
  return static_cast<int>(std::clamp(k, 1.0, static_cast<double>(g.orifices)));
}

void Silo::remove_plugs() {
  if (layout_.plug_ids.empty()) return;
  // Slots may have been reordered since the build: find the plugs by id.
  std::unordered_map<std::int64_t, std::uint32_t> slot;
  for (std::uint32_t i = 0; i < world_.size(); ++i) slot[world_.info().id[i]] = i;
  std::vector<std::uint32_t> plugs;
  for (std::int64_t id : layout_.plug_ids)
    if (auto it = slot.find(id); it != slot.end()) plugs.push_back(it->second);
  world_.remove_grains(plugs);
  layout_.plug_ids.clear();
}

void Silo::step() {
  world_.step();
  if (world_.step_count() % static_cast<std::uint64_t>(run_.exit_check_every) == 0) stage_exits();
}

// The same as `steps` calls of step(), in World::run pieces that end at the
// exit checks (World::run fuses each step's drift into the step before).
void Silo::run(std::uint64_t steps) {
  const auto every = static_cast<std::uint64_t>(run_.exit_check_every);
  while (steps > 0) {
    const std::uint64_t piece = std::min(steps, every - world_.step_count() % every);
    const auto start = std::chrono::steady_clock::now();  // two clock reads per exit check: ~50 ns in ~1 ms of steps
    world_.run(piece);
    stepping_s_ += std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    steps -= piece;
    if (world_.step_count() % every == 0) stage_exits();
  }
}

void Silo::stage_exits() {
  if (run_.feed == FeedMode::Multipass && run_.reinsert == Reinsert::Fall) return stage_exits_periodic();
  const ParticleState& s = world_.state();
  const double z_exit = -run_.exit_depth;
  std::vector<std::uint32_t> leavers;
  for (std::uint32_t i = 0; i < s.size(); ++i)
    if (s.position[i][2] < z_exit && !world_.info().wall[i]) leavers.push_back(i);
  if (leavers.empty()) return;

  const double t = world_.time();
  std::vector<std::uint32_t> removed;
  for (std::uint32_t i : leavers) {
    const Vec3 x = s.position[i];
    const EffluxEvent e{t, world_.info().id[i], orifice_at(x[0]), world_.info().color[i], x[0]};
    ++exits_[e.orifice - 1];
    for (SiloObserver* o : observers_) o->on_efflux(e);
    switch (run_.feed) {
      case FeedMode::None:
        removed.push_back(i);
        break;
      case FeedMode::Multipass:
        // The same grain, back at the free surface at the x where it left
        // (reinsert = fall is stage_exits_periodic).
        insert_at_surface(i, x[0], x[1], 0.0, build_.geometry.width());
        break;
      case FeedMode::SinglePass: {
        // A new grain (of the leaver's size, keeping the size distribution)
        // at the free surface of a band, in that band's colour: the leaver's
        // colour's band (an uncoloured leaver's: the uncoloured strip on its
        // side), the band above the orifice it left by, or the lowest column.
        const SiloGeometry& g = build_.geometry;
        const FeedColumn column = run_.feed_color == FeedColor::Lowest    ? lowest_column(i)
                                  : run_.feed_color == FeedColor::Orifice ? FeedColumn{e.orifice - 1, {}}
                                                                          : FeedColumn{e.color, {}};
        const int c = column.color;
        const auto [lo, hi] = run_.feed_color == FeedColor::Lowest ? column.span : feed_span(g, c, e.x_exit);
        const double r = s.radius[i];
        std::uniform_real_distribution<double> ux(lo + r, hi - r), uy(0.0, g.is_2d() ? 0.0 : g.thickness);
        const double nx = ux(rng_), ny = uy(rng_);
        world_.renew(i, world_.take_next_id(), c);
        insert_at_surface(i, nx, ny, lo, hi);  // settles within its band
        break;
      }
    }
  }
  if (!removed.empty()) world_.remove_grains(removed);
}

// With a periodic z the leaver is never moved: it falls on through the bottom
// of the box and wraps to the top at the next list rebuild. It is counted the
// first time its centre is found below the exit depth, and not again until it
// has wrapped (its z is then above the floor).
void Silo::stage_exits_periodic() {
  const ParticleState& s = world_.state();
  const double z_exit = -run_.exit_depth, t = world_.time();
  const double period = world_.def().period_z;
  std::vector<std::int64_t> below;
  for (std::uint32_t i = 0; i < s.size(); ++i) {
    const Vec3& x = s.position[i];
    if (x[2] >= z_exit || world_.info().wall[i]) continue;
    const std::int64_t id = world_.info().id[i];
    below.push_back(id);
    if (std::binary_search(below_.begin(), below_.end(), id)) continue;
    const EffluxEvent e{t, id, orifice_at(x[0]), world_.info().color[i], x[0]};
    ++exits_[e.orifice - 1];
    for (SiloObserver* o : observers_) o->on_efflux(e);
    // Its next pass starts where it will reappear: same x and y, one period up.
    const InsertEvent ins{t, id, e.color, Vec3(x[0], x[1], x[2] + period), true};
    for (SiloObserver* o : observers_) o->on_insert(ins);
  }
  std::sort(below.begin(), below.end());
  below_.swap(below);
}

// The pile is the grains that touch something: a grain whose force is its
// weight alone is in flight (or was just inserted above the clearance).
// Resting on the highest grain of any kind ran away in multipass runs: at
// ~10 insertions per tau over an orifice's strip a grain was often put on
// one still falling, the next on that one, and a column of airborne grains
// grew by metres (tests/dem/test_silo.cpp, ReinsertionRestsOnThePile).
// Grains in flight are still never overlapped: the grain is lifted clear of
// any that occupies the spot on the pile.
double resting_height(const World& world, const SiloRunDef& run, double x, double y, double r,
                      std::int64_t skip_slot, bool* supported, bool count_flying) {
  const ParticleState& s = world.state();
  const Vec3 g = world.def().gravity;
  const double py = world.def().period_y;
  auto horizontal_sq = [&](std::size_t j) {
    const double dx = x - s.position[j][0];
    double dy = y - s.position[j][1];
    if (py > 0.0) dy -= py * std::round(dy / py);
    return dx * dx + dy * dy;
  };
  auto in_flight = [&](std::size_t j) {
    if (s.inv_mass[j] == 0.0) return false;  // walls, frozen grains
    return (s.force[j] - s.mass[j] * g).norm() <= 1e-9 * s.mass[j];
  };
  // Below the floor top a mobile grain is on its way out, not part of the pile.
  auto leaving = [&](std::size_t j) { return s.inv_mass[j] != 0.0 && s.position[j][2] < 0.0; };
  double z = r;  // at least on the floor
  bool on_something = false;
  std::vector<std::size_t> flying;
  for (std::size_t j = 0; j < s.size(); ++j) {
    if (static_cast<std::int64_t>(j) == skip_slot) continue;
    const double reach = r + s.radius[j];
    if (std::fabs(x - s.position[j][0]) >= reach) continue;
    const double h2 = horizontal_sq(j);
    if (h2 >= reach * reach) continue;
    if (leaving(j) || (!count_flying && in_flight(j))) {
      flying.push_back(j);
      continue;
    }
    // Resting on j: centre distance exactly r + r_j.
    z = std::max(z, s.position[j][2] + std::sqrt(reach * reach - h2));
    on_something = true;
  }
  if (supported) *supported = on_something;
  z += run.insert_clearance;
  // Lift clear of grains in flight that overlap the spot (each lift can
  // only meet another grain above, so at most flying.size() rounds).
  for (std::size_t round = 0; round <= flying.size(); ++round) {
    bool lifted = false;
    for (std::size_t j : flying) {
      const double reach = r + s.radius[j] + run.insert_clearance;
      const double dz = z - s.position[j][2];
      const double h2 = horizontal_sq(j);
      if (dz * dz + h2 < reach * reach) {
        z = s.position[j][2] + std::sqrt(reach * reach - h2);
        lifted = true;
      }
    }
    if (!lifted) break;
  }
  return z;
}

Vec3 surface_spot(const World& world, const SiloRunDef& run, std::uint32_t slot, double x, double y, double lo,
                  double hi) {
  const double r = world.state().radius[slot];
  x = std::clamp(x, lo + r, hi - r);  // keep clear of the walls (and inside the band)
  // The lowest of 9 spots within settle_search of x (x itself first, so a
  // flat surface keeps the grain at x): a peak sheds the grain to a hollow.
  // Only spots resting on something count: over an orifice's crater every
  // grain within reach may be in free fall, and a spot with nothing under it
  // would drop the grain straight out.
  bool supported = false;
  double z = resting_height(world, run, x, y, r, slot, &supported);
  if (run.settle_search > 0.0) {
    const double x0 = x;
    for (int k : {-1, 1, -2, 2, -3, 3, -4, 4}) {
      const double xc = std::clamp(x0 + 0.25 * k * run.settle_search, lo + r, hi - r);
      bool on_something = false;
      const double zc = resting_height(world, run, xc, y, r, slot, &on_something);
      if (on_something && (!supported || zc < z - 1e-9)) z = zc, x = xc, supported = true;
    }
  }
  // Nothing but grains in flight under any spot: rest on the highest of them
  // (a rare, momentary state; never drop a grain through an empty column).
  if (!supported) z = resting_height(world, run, x, y, r, slot, nullptr, /*count_flying=*/true);
  return Vec3(x, y, z);
}

Silo::FeedColumn Silo::lowest_column(std::uint32_t slot) const {
  // The columns: every band, and the uncoloured strips of a centred layout.
  const SiloGeometry& g = build_.geometry;
  const double r = world_.state().radius[slot], y = g.is_2d() ? 0.0 : 0.5 * g.thickness;
  std::vector<FeedColumn> columns;
  for (int b = 0; b < g.orifices; ++b) columns.push_back({b, color_band_span(g, b)});
  if (g.uncolored_strip() > 0.0)
    for (bool right : {false, true}) columns.push_back({-1, uncolored_strip_span(g, right)});
  double lowest = std::numeric_limits<double>::infinity();
  std::size_t best = 0;
  for (std::size_t k = 0; k < columns.size(); ++k) {
    const auto [lo, hi] = columns[k].span;
    double h = 0.0;
    for (int q = 0; q < 4; ++q)
      h += resting_height(world_, run_, std::clamp(lo + (q + 0.5) * (hi - lo) / 4.0, lo + r, hi - r), y, r, slot);
    if (h < lowest - 1e-9) lowest = h, best = k;
  }
  return columns[best];
}

void Silo::insert_at_surface(std::uint32_t slot, double x, double y, double lo, double hi) {
  world_.place(slot, surface_spot(world_, run_, slot, x, y, lo, hi), Vec3::Zero());
  const InsertEvent e{world_.time(), world_.info().id[slot], world_.info().color[slot], world_.state().position[slot],
                      run_.feed == FeedMode::Multipass};
  for (SiloObserver* o : observers_) o->on_insert(e);
}

double valve_width(const SiloBuildDef& build, const SiloRunDef& run, int k) {
  // By default the region spans the clear gap plus one largest grain: a grain
  // centred up to a largest radius beyond the gap's edge overhangs the throat,
  // and left unfrozen it slides in beside the frozen block (with the region
  // only as wide as the gap, one did, 2.9 tau after closing: tests/study/
  // test_extremes.cpp). The paper: a 3 d region over its 3 d orifice.
  return run.valve.width > 0.0 ? run.valve.width : build.orifice_gap(k).clear_width() + build.largest_diameter();
}

void Silo::close_orifice(int k) {
  if (k < 1 || k > build_.geometry.orifices)
    throw InputError(fmt::format("valve: orifice {} does not exist (the silo has {})", k, build_.geometry.orifices));
  if (closed_[k - 1]) return;
  const double xc = build_.orifice_gap(k).center(), half = 0.5 * valve_width(build_, run_, k);
  const ParticleState& s = world_.state();
  std::vector<std::int64_t>& ids = valve_grains_[k - 1];
  ids.clear();
  for (std::uint32_t i = 0; i < s.size(); ++i) {
    if (world_.info().wall[i] || s.is_frozen(i)) continue;
    const Vec3& x = s.position[i];
    if (std::fabs(x[0] - xc) < half && x[2] > 0.0 && x[2] < run_.valve.height) {
      world_.freeze(i);
      ids.push_back(world_.info().id[i]);
    }
  }
  std::vector<std::int64_t> below;
  for (std::uint32_t i = 0; i < s.size(); ++i)
    if (!world_.info().wall[i] && !s.is_frozen(i) && s.position[i][2] <= 0.0 && orifice_at(s.position[i][0]) == k)
      below.push_back(world_.info().id[i]);
  closed_[k - 1] = 1;
  const ValveEvent e{world_.time(), k, false, static_cast<int>(ids.size()), std::move(below)};
  for (SiloObserver* o : observers_) o->on_valve(e);
}

void Silo::open_orifice(int k) {
  if (k < 1 || k > build_.geometry.orifices)
    throw InputError(fmt::format("valve: orifice {} does not exist (the silo has {})", k, build_.geometry.orifices));
  if (!closed_[k - 1]) return;
  std::unordered_map<std::int64_t, std::uint32_t> slot;
  for (std::uint32_t i = 0; i < world_.size(); ++i) slot[world_.info().id[i]] = i;
  int released = 0;
  for (std::int64_t id : valve_grains_[k - 1])
    if (auto it = slot.find(id); it != slot.end()) {
      world_.release(it->second);
      ++released;
    }
  valve_grains_[k - 1].clear();
  closed_[k - 1] = 0;
  const ValveEvent e{world_.time(), k, true, released, {}};
  for (SiloObserver* o : observers_) o->on_valve(e);
}

void Silo::check_health() const {
  const ParticleState& s = world_.state();
  const auto& info = world_.info();
  for (std::size_t i = 0; i < s.size(); ++i) {
    if (!s.position[i].allFinite() || !s.velocity[i].allFinite() || !s.angular_velocity[i].allFinite())
      throw SimulationError(fmt::format(
          "step {} (t = {:.6g} tau): grain {} has a non-finite state (position {:.4g} {:.4g} {:.4g}); likely cause: "
          "the time step is too large for the contact stiffness (k_n = {}, dt = {})",
          world_.step_count(), world_.time(), info.id[i], s.position[i][0], s.position[i][1], s.position[i][2],
          world_.def().contact.kn, world_.dt()));
  }
  // Largest overlap among the listed pairs.
  const NeighborList& nl = world_.neighbors();
  double worst = 0.0;
  std::size_t wi = 0, wj = 0;
  for (std::size_t i = 0; i + 1 < nl.offsets().size() && i < s.size(); ++i)
    for (auto k = nl.offsets()[i]; k < nl.offsets()[i + 1]; ++k) {
      const auto j = NeighborList::index_of(nl.partners()[k]);
      if (j >= s.size()) continue;
      Vec3 d = s.position[i] - s.position[j];
      d += nl.image_offset(nl.partners()[k]);
      const double radsum = s.radius[i] + s.radius[j];
      const double overlap = (radsum - d.norm()) / radsum;
      if (overlap > worst) worst = overlap, wi = i, wj = j;
    }
  if (worst > run_.max_overlap)
    throw SimulationError(fmt::format(
        "step {} (t = {:.6g} tau): grains {} and {} overlap by {:.1f} % of their radii sum (guard: {:.0f} %) at "
        "({:.3f}, {:.3f}, {:.3f}); likely cause: the time step is too large for k_n = {} (dt = {}), or the "
        "grains are too soft for the load (raise contact.kn)",
        world_.step_count(), world_.time(), info.id[wi], info.id[wj], 100.0 * worst, 100.0 * run_.max_overlap,
        s.position[wi][0], s.position[wi][1], s.position[wi][2], world_.def().contact.kn, world_.dt()));
}

Silo::State Silo::save_state() const {
  State st;
  st.closed = closed_;
  st.valve_grains = valve_grains_;
  st.exits = exits_;
  std::ostringstream rng;
  rng << rng_;
  st.rng = rng.str();
  st.next_id = world_.next_id();
  st.plugs = layout_.plug_ids.size();
  st.below = below_;
  return st;
}

void Silo::restore_state(const State& st) {
  if (st.closed.size() != closed_.size() || st.exits.size() != exits_.size())
    throw InputError("checkpoint does not match the scene: a different number of orifices");
  // What the checksum cannot catch (a format 1 file, a writer's bug): states the silo never writes.
  auto damaged = [](const std::string& what) {
    return InputError("checkpoint damaged: section 'silo': " + what + "; it cannot be resumed");
  };
  if (st.valve_grains.size() != closed_.size())
    throw damaged(fmt::format("{} valve lists for {} orifices", st.valve_grains.size(), closed_.size()));
  std::unordered_set<std::int64_t> ids(world_.info().id.begin(), world_.info().id.end());
  const std::int64_t last_id = world_.info().id.empty()
                                   ? -1
                                   : *std::max_element(world_.info().id.begin(), world_.info().id.end());
  for (std::size_t k = 0; k < closed_.size(); ++k) {
    if (st.closed[k] > 1) throw damaged(fmt::format("orifice {} has valve state {}, not open (0) or closed (1)", k + 1, st.closed[k]));
    if (!st.closed[k] && !st.valve_grains[k].empty())
      throw damaged(fmt::format("open orifice {} holds {} frozen valve grains", k + 1, st.valve_grains[k].size()));
    for (std::int64_t id : st.valve_grains[k])
      if (!ids.count(id)) throw damaged(fmt::format("orifice {}'s valve holds grain id {}, which is no grain", k + 1, id));
  }
  for (std::int64_t id : st.below)
    if (!ids.count(id)) throw damaged(fmt::format("grain id {} below the floor is no grain", id));
  if (!std::is_sorted(st.below.begin(), st.below.end())) throw damaged("the grains below the floor are not in order");
  if (st.next_id <= last_id) throw damaged(fmt::format("next grain id {} is not past the last one, {}", st.next_id, last_id));
  if (st.plugs > layout_.plug_ids.size())
    throw damaged(fmt::format("{} plug grains in place, of {}", st.plugs, layout_.plug_ids.size()));
  std::mt19937_64 restored_rng;
  std::istringstream rng(st.rng);
  if (!(rng >> restored_rng)) throw damaged("the random generator's state does not read back");
  closed_ = st.closed;
  valve_grains_ = st.valve_grains;
  exits_ = st.exits;
  rng_ = restored_rng;
  world_.set_next_id(st.next_id);
  if (st.plugs == 0) layout_.plug_ids.clear();
  below_ = st.below;
}

}  // namespace jamix::dem
