#include "jamix/dem/world.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <numeric>

#include "jamix/dem/errors.hpp"
#include "this_thread.hpp"
#include "jamix/dem/time_step.hpp"

namespace jamix::dem {

void WorldDef::validate() const {
  contact.validate();
  if (!(dt > 0.0) || !std::isfinite(dt))
    throw InputError(fmt::format("integration.dt = {} tau: must be a positive number or \"auto\"", dt));
  if (!(max_diameter > 0.0))
    throw InputError(fmt::format("largest grain diameter = {} d: must be positive", max_diameter));
  if (dimension == Dimension::Two && period_y != 0.0)
    throw InputError(fmt::format("2D disks move in the x-z plane: period_y must be 0, not {}", period_y));
  if (!gravity.allFinite()) throw InputError("gravity must be a finite vector");
  NeighborListDef nd{skin, domain_lo, domain_hi, period_y, period_z, 0.5 * max_diameter};
  nd.validate();
}

World::World(const WorldDef& def) : def_(def) {
  def_.validate();
  law_ = HookeHistoryLaw::from(def_.contact);
  neighbors_ = NeighborList(NeighborListDef{def_.skin, def_.domain_lo, def_.domain_hi, def_.period_y,
                                            def_.period_z, 0.5 * def_.max_diameter});
}

std::uint32_t World::add_grain(const GrainDef& g) {
  if (state_.size() >= NeighborList::kMaxGrains)
    throw InputError(fmt::format("a world holds at most {} grains (the neighbour list indexes grains in 28 bits)",
                                 NeighborList::kMaxGrains));
  if (!(g.diameter > 0.0) || g.diameter > def_.max_diameter * (1.0 + 1e-12))
    throw InputError(fmt::format("grain diameter {} d: must be positive and at most the declared largest diameter {} d",
                                 g.diameter, def_.max_diameter));
  if (!g.position.allFinite() || !g.velocity.allFinite() || !g.angular_velocity.allFinite())
    throw InputError("grain position and velocities must be finite");
  const double radius = 0.5 * g.diameter;
  const double mass = g.mass > 0.0 ? g.mass : grain_mass(g.diameter, def_.dimension);
  Vec3 x = g.position, v = g.velocity, w = g.angular_velocity;
  if (def_.dimension == Dimension::Two) {  // disks: motion in x-z, rotation about y
    x[1] = 0.0;
    v[1] = 0.0;
    w[0] = w[2] = 0.0;
  }
  if (g.wall) v.setZero(), w.setZero();
  state_.position.push_back(x);
  state_.velocity.push_back(v);
  state_.angular_velocity.push_back(w);
  state_.force.push_back(g.wall ? Vec3::Zero() : Vec3(mass * def_.gravity));
  state_.torque.push_back(Vec3::Zero());
  state_.radius.push_back(radius);
  state_.mass.push_back(mass);
  state_.inv_mass.push_back(g.wall ? 0.0 : 1.0 / mass);
  state_.inv_inertia.push_back(g.wall ? 0.0 : 1.0 / (inertia_factor(def_.dimension) * mass * radius * radius));
  const std::int64_t id = g.id >= 0 ? g.id : next_id_;
  next_id_ = std::max(next_id_, id + 1);
  info_.id.push_back(id);
  info_.color.push_back(g.color);
  info_.wall.push_back(g.wall ? 1 : 0);
  neighbors_.invalidate();
  needs_setup_ = true;
  return static_cast<std::uint32_t>(state_.size() - 1);
}

void World::remove_grains(std::span<const std::uint32_t> slots) {
  if (slots.empty()) return;
  const std::size_t n = state_.size();
  std::vector<std::uint32_t> old_to_new(n, 0);
  for (std::uint32_t s : slots) {
    if (s >= n) throw InputError(fmt::format("remove_grains: slot {} out of range (size {})", s, n));
    old_to_new[s] = NeighborList::kRemoved;
  }
  std::uint32_t next = 0;
  for (std::size_t i = 0; i < n; ++i) {
    if (old_to_new[i] == NeighborList::kRemoved) continue;
    old_to_new[i] = next;
    auto move = [&](auto& vec) { vec[next] = vec[i]; };
    move(state_.position), move(state_.velocity), move(state_.angular_velocity), move(state_.force);
    move(state_.torque), move(state_.radius), move(state_.mass), move(state_.inv_mass), move(state_.inv_inertia);
    move(info_.id), move(info_.color), move(info_.wall);
    ++next;
  }
  auto shrink = [&](auto& vec) { vec.resize(next); };
  shrink(state_.position), shrink(state_.velocity), shrink(state_.angular_velocity), shrink(state_.force);
  shrink(state_.torque), shrink(state_.radius), shrink(state_.mass), shrink(state_.inv_mass);
  shrink(state_.inv_inertia), shrink(info_.id), shrink(info_.color), shrink(info_.wall);
  // Rebuild now, while the slot map is known, so the history follows the grains.
  neighbors_.rebuild(state_, old_to_new);
}

void World::place(std::uint32_t slot, const Vec3& position, const Vec3& velocity) {
  Vec3 x = position, v = velocity;
  if (def_.dimension == Dimension::Two) x[1] = v[1] = 0.0;
  state_.position[slot] = x;
  state_.velocity[slot] = v;
  state_.angular_velocity[slot].setZero();
  state_.torque[slot].setZero();
  state_.force[slot] = state_.is_frozen(slot) ? Vec3::Zero() : Vec3(state_.mass[slot] * def_.gravity);
  // The scan copy of the position needs no update here: every run begins with the drift, which rewrites it.
  if (patch_placements_ && !needs_setup_ && neighbors_.patch_placed(state_, slot)) return;
  neighbors_.invalidate();
}

void World::renew(std::uint32_t slot, std::int64_t new_id, std::int32_t color) {
  info_.id[slot] = new_id;
  info_.color[slot] = color;
  next_id_ = std::max(next_id_, new_id + 1);
}

void World::freeze(std::uint32_t slot) {
  state_.velocity[slot].setZero();
  state_.angular_velocity[slot].setZero();
  state_.inv_mass[slot] = 0.0;
  state_.inv_inertia[slot] = 0.0;
  neighbors_.invalidate();  // frozen-frozen pairs leave the list
}

void World::release(std::uint32_t slot) {
  if (info_.wall[slot]) throw InputError(fmt::format("grain {} is a wall grain and cannot be released", info_.id[slot]));
  const double m = state_.mass[slot], r = state_.radius[slot];
  state_.inv_mass[slot] = 1.0 / m;
  state_.inv_inertia[slot] = 1.0 / (inertia_factor(def_.dimension) * m * r * r);
  state_.force[slot] += m * def_.gravity;  // its force so far lacked gravity
  neighbors_.invalidate();                 // pairs with other frozen grains come back
}

void World::check_time_step() const {
  if (mobile_count() == 0) return;
  const double m = lightest_mobile_mass();
  const double bound = stability_bound(def_.contact, m, inertia_factor(def_.dimension));
  if (def_.dt > bound)
    throw InputError(fmt::format(
        "integration.dt = {} tau exceeds the stability bound {:.4g} tau for k_n = {} and the lightest grain "
        "(mass {:.4g} m); use dt below the bound, or \"auto\" (t_c/{} = {:.4g} tau)",
        def_.dt, bound, def_.contact.kn, m, kDefaultStepsPerCollision,
        collision_time(def_.contact, 0.5 * m) / kDefaultStepsPerCollision));
}

void World::setup() {
  check_time_step();
  if (neighbors_.needs_rebuild(state_.position)) neighbors_.rebuild(state_);
  refresh_scan_points();
  stage_forces_and_kick(/*update_history=*/false, StepEnd::ForcesOnly);
  needs_setup_ = false;
}

void World::step() { run(1); }

// Within a run the first half kick and drift of the next step ride along at
// the end of this step's force region (each thread on its own grains, whose
// forces are final there), so the n steps of a run make one pass over the
// grains each, not two. Between runs the state is the same as after n
// single steps, bit for bit: the last step ends with the kick only.
void World::run(std::uint64_t steps) {
  if (steps == 0) return;
  if (needs_setup_) setup();
  forces_cleared_ = false;  // only a step inside this run may leave them cleared
  stage_kick_drift();
  for (std::uint64_t s = 0; s < steps; ++s) {
    stage_neighbors();
    stage_forces_and_kick(/*update_history=*/true, s + 1 < steps ? StepEnd::KickAndDrift : StepEnd::Kick);
    ++step_;
    time_ += def_.dt;
  }
}

// The hot per-grain loops must not call out per grain (GCC left
// finish_kick_drift out of line, and the call cost the fused pass its gain).
#define JAMIX_INLINE [[gnu::always_inline]] inline

// The integrator's per-grain updates (fix nve/sphere), written once for the
// stand-alone first half step and for the one fused into the force region.
struct World::GrainUpdate {
  Vec3* x;
  Vec3* v;
  Vec3* w;
  Vec3* f;
  Vec3* t;
  const double* m;
  const double* im;
  const double* ii;
  const double* rad;
  ScanPoint* xr;
  const Vec3* x0;  // positions at the list build, for the rebuild test
  bool can_test;
  double limit_sq, dtf, dt;
  Vec3 g;

  explicit GrainUpdate(World& world) {
    ParticleState& s = world.state_;
    const std::size_t n = s.size();
    x = s.position.data(), v = s.velocity.data(), w = s.angular_velocity.data();
    f = s.force.data(), t = s.torque.data();
    m = s.mass.data(), im = s.inv_mass.data(), ii = s.inv_inertia.data(), rad = s.radius.data();
    xr = world.scan_points_.data();  // sized by the caller
    const auto at_build = world.neighbors_.position_at_build();
    can_test = at_build.size() == n && world.neighbors_.is_valid();
    x0 = at_build.data();
    limit_sq = world.neighbors_.rebuild_distance_sq();
    dtf = 0.5 * world.def_.dt, dt = world.def_.dt;
    g = world.def_.gravity;
  }
  // The per-grain updates work on local copies and store each array once:
  // through the arrays' pointers (which may alias, as far as the compiler
  // knows) every store would force the next use to load again.
  JAMIX_INLINE Vec3 with_gravity(std::size_t i) const {
    Vec3 fi = f[i];
    if (im[i] != 0.0) fi += m[i] * g;  // frozen grains carry no weight
    return fi;
  }
  JAMIX_INLINE void half_kick(std::size_t i, const Vec3& fi, const Vec3& ti, Vec3& vi, Vec3& wi) const {
    vi += (dtf * im[i]) * fi;
    wi += (dtf * ii[i]) * ti;
  }
  /// x += dt v, the packed copy for the scan, and whether the grain moved
  /// half the skin since the list build (the Verlet list's rebuild test
  /// rides along, saving a pass over the positions).
  JAMIX_INLINE int drift(std::size_t i, const Vec3& vi) const {
    const Vec3 xi = x[i] + dt * vi;
    x[i] = xi;
    xr[i] = {xi[0], xi[1], xi[2], rad[i]};
    return !can_test || (xi - x0[i]).squaredNorm() > limit_sq ? 1 : 0;
  }
  /// The first half of a step: half kick with the stored forces, drift.
  JAMIX_INLINE int kick_drift(std::size_t i) const {
    Vec3 vi = v[i], wi = w[i];
    half_kick(i, f[i], t[i], vi, wi);
    v[i] = vi, w[i] = wi;
    return drift(i, vi);
  }
  /// The end of a step: gravity, and with `kick` the second half kick.
  JAMIX_INLINE void finish(std::size_t i, bool kick) const {
    const Vec3 fi = with_gravity(i);
    f[i] = fi;
    if (!kick) return;
    Vec3 vi = v[i], wi = w[i];
    half_kick(i, fi, t[i], vi, wi);
    v[i] = vi, w[i] = wi;
  }
  /// The end of a step and the first half of the next: gravity, two half
  /// kicks, drift. F and T are left zero, ready for the next step's sums
  /// (which then need no pass of their own to clear them).
  JAMIX_INLINE int finish_kick_drift(std::size_t i) const {
    const Vec3 fi = with_gravity(i), ti = t[i];
    Vec3 vi = v[i], wi = w[i];
    half_kick(i, fi, ti, vi, wi);
    half_kick(i, fi, ti, vi, wi);
    v[i] = vi, w[i] = wi;
    f[i].setZero(), t[i].setZero();
    return drift(i, vi);
  }
};

void World::stage_kick_drift() {
  scan_points_.resize(state_.size());
  const GrainUpdate u(*this);
  const std::size_t n = state_.size();
  int moved = u.can_test ? 0 : 1;
#pragma omp parallel for schedule(static) num_threads(threads_) if (threads_ > 1) reduction(| : moved)
  for (std::size_t i = 0; i < n; ++i) moved |= u.kick_drift(i);
  list_stale_ = moved != 0;
}

// Gravity, then per `end`: nothing, the second half kick, or that and the
// next step's first half kick and drift, leaving the forces cleared for the
// next step's sums (forces_cleared_). One pass over the range's grains.
// Returns whether one of them moved half the skin (only with KickAndDrift).
template <class ForEachSlot>
int World::finish_grains(const GrainUpdate& update, StepEnd step_end, ForEachSlot&& for_each_slot) {
  const GrainUpdate u = update;  // a local copy: the stores through its pointers cannot alias it
  int moved = 0;
  switch (step_end) {
    case StepEnd::ForcesOnly:
      for_each_slot([&](std::size_t i) { u.finish(i, /*kick=*/false); });
      break;
    case StepEnd::Kick:
      for_each_slot([&](std::size_t i) { u.finish(i, /*kick=*/true); });
      break;
    case StepEnd::KickAndDrift:
      moved = u.can_test ? 0 : 1;
      for_each_slot([&](std::size_t i) { moved |= u.finish_kick_drift(i); });
      break;
  }
  return moved;
}

void World::set_threads(int threads) {
  if (threads < 1) throw InputError(fmt::format("threads = {}: must be at least 1", threads));
  threads_ = threads;
  neighbors_.set_threads(threads);
}

void World::set_skin(double skin) {
  WorldDef d = def_;
  d.skin = skin;
  d.validate();
  def_.skin = skin;
  neighbors_.set_skin(skin);  // the next rebuild carries the history over
}

void World::stage_neighbors() {
  if (!list_stale_) return;  // set by stage_kick_drift (the same test as NeighborList::needs_rebuild)
  if (def_.sort_every > 0 && neighbors_.builds() % static_cast<std::uint64_t>(def_.sort_every) == 0) reorder_by_cell();
  else neighbors_.rebuild(state_);
  refresh_scan_points();  // the rebuild wrapped positions into the periodic box (and may have reordered them)
}

void World::refresh_scan_points() {
  const std::size_t n = state_.size();
  scan_points_.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    const Vec3& x = state_.position[i];
    scan_points_[i] = {x[0], x[1], x[2], state_.radius[i]};
  }
}

void World::reorder_by_cell() {
  const std::vector<std::uint32_t> order = neighbors_.cell_order(state_);  // order[k] = old slot now at k
  const std::size_t n = order.size();
  std::vector<std::uint32_t> old_to_new(n);
  for (std::size_t k = 0; k < n; ++k) old_to_new[order[k]] = static_cast<std::uint32_t>(k);
  auto permute = [&](auto& v) {
    std::remove_reference_t<decltype(v)> out(n);
    for (std::size_t k = 0; k < n; ++k) out[k] = v[order[k]];
    v.swap(out);
  };
  permute(state_.position), permute(state_.velocity), permute(state_.angular_velocity), permute(state_.force);
  permute(state_.torque), permute(state_.radius), permute(state_.mass), permute(state_.inv_mass);
  permute(state_.inv_inertia), permute(info_.id), permute(info_.color), permute(info_.wall);
  neighbors_.rebuild(state_, old_to_new);
}

namespace {
constexpr double kGrainWork = 1.4;  // balance_rows' work units per grain (clearing and finishing it)
double seconds_now() { return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count(); }
}  // namespace

void World::stage_forces_and_kick(bool update_history, StepEnd step_end) {
  const std::size_t n = state_.size();
  Vec3* f = state_.force.data();
  Vec3* t = state_.torque.data();
  const bool cleared = forces_cleared_;
  forces_cleared_ = step_end == StepEnd::KickAndDrift;
  if (threads_ == 1 || n < 2) {
    if (!cleared) {
      std::fill(f, f + n, Vec3::Zero());
      std::fill(t, t + n, Vec3::Zero());
    }
    contact_rows(0, n, n, f, t, update_history, {});
    const int moved = finish_grains(GrainUpdate(*this), step_end, [n](auto&& visit) {
      for (std::size_t i = 0; i < n; ++i) visit(i);
    });
    if (step_end == StepEnd::KickAndDrift) list_stale_ = moved != 0;
    return;
  }
  // Threads take contiguous row ranges of about equal work and own the
  // forces of their range. Rows hold partners j > i, so a thread reaches
  // only its own grains and some of the next ranges'. The sums are added in
  // the one-thread order whatever the split: each grain's contributions in
  // list-entry order. A contribution to a later thread's grain goes to this
  // thread's spill list; one to a "shared" grain of its own (a partner in an
  // earlier thread's rows) is deferred. After a barrier each thread adds, to
  // its shared grains, the earlier threads' spills in thread order and then
  // its deferred ones: entry order again. No two threads write the same
  // memory, and the trajectory is bit for bit the same for any thread count
  // (tested). Once a range's forces are final the same thread goes on to
  // gravity, the kick and, inside a run, the next step's first half kick and
  // drift: one parallel region per step. Unshared grains are final before the
  // barrier and are finished there; only the shared ones wait.
  const int nt = threads_;
  if (row_bounds_.size() != static_cast<std::size_t>(nt + 1) || row_bounds_build_ != neighbors_.version() ||
      row_bounds_.back() != n)
    balance_rows();
  const std::vector<std::size_t>& bounds = row_bounds_;
  spills_.resize(nt);
  deferred_.resize(nt);
  moved_.assign(nt, 0);
  ++busy_steps_;
  const GrainUpdate update(*this);
#pragma omp parallel num_threads(nt)
  {
    const int id = this_thread();
    const std::size_t begin = bounds[id], end = bounds[id + 1];
    if (!cleared) {
      std::fill(f + begin, f + end, Vec3::Zero());
      std::fill(t + begin, t + end, Vec3::Zero());
    }
    spills_[id].clear();
    deferred_[id].clear();
    const double busy_from = seconds_now();
    contact_rows(begin, end, end, f, t, update_history, {shared_flag_.data(), &spills_[id], &deferred_[id]});
    // Grains that no earlier thread's rows reach have their final forces now,
    // and no other thread reads them this step: finish them before the
    // barrier, so the threads wait only for the few that an earlier one shares.
    const std::vector<std::uint32_t>& shared = shared_[id];
    // The grains in [lo, hi) that are not shared, in slot order.
    auto unshared = [&](std::size_t lo, std::size_t hi) {
      return [&shared, lo, hi](auto&& visit) {
        std::size_t i = lo;
        for (auto s = std::lower_bound(shared.begin(), shared.end(), lo); s != shared.end() && *s < hi; ++s) {
          for (; i < *s; ++i) visit(i);
          i = *s + 1;
        }
        for (; i < hi; ++i) visit(i);
      };
    };
    const std::size_t late = end - std::min(late_grains_[id], end - begin);
    int moved = finish_grains(update, step_end, unshared(begin, late));
    const double barrier_from = seconds_now();
    busy_seconds_[id] += barrier_from - busy_from;
#pragma omp barrier
    const double post_from = seconds_now();
    for (int from = 0; from < id; ++from)
      for (const Spill& s : spills_[from])
        if (s.slot >= begin && s.slot < end) {
          f[s.slot] -= s.force;
          t[s.slot] -= s.torque;
        }
    for (const Spill& s : deferred_[id]) {
      f[s.slot] -= s.force;
      t[s.slot] -= s.torque;
    }
    // The drift may move the shared grains now: every thread has passed the
    // barrier, so no one reads their positions or velocities for this step any more.
    moved |= finish_grains(update, step_end, [&](auto&& visit) {
      for (const std::uint32_t s : shared) visit(s);
    });
    // Then the late grains: unshared ones kept back so that every thread has
    // about as much to do after the barrier as the one with the most shared.
    moved |= finish_grains(update, step_end, unshared(late, end));
    post_seconds_[id] += seconds_now() - post_from;
    moved_[id] = moved;
  }
  if (step_end == StepEnd::KickAndDrift)
    list_stale_ = std::any_of(moved_.begin(), moved_.end(), [](int m) { return m != 0; });
}

// Work per entry: a scan for every entry, and about three times as much again
// for a touching one (gather, law, scatter); per grain about 1.4 entries' worth
// for clearing its forces and finish_grains (measured: 1 thread, 5000 steps of
// the bench scene). Touching is judged by the touch bytes the last force
// evaluation left, which the rebuild carries.
//
// The ranges get work in proportion to each thread's measured speed (work per
// busy second since the last balance, smoothed): the two vCPUs of a shared
// machine can differ by a third and change from minute to minute, and a
// split by work alone then leaves the fast thread waiting at the barrier.
// Timing may move the split because the split does not move the results
// (the sums are in entry order for any split).
void World::balance_rows() {
  const std::size_t n = state_.size();
  const auto offsets = neighbors_.offsets();
  const auto touch = neighbors_.touch();
  const auto partners = neighbors_.partners();
  const int nt = threads_;
  std::vector<double> work(n + 1, 0.0);
  for (std::size_t i = 0; i < n; ++i) {
    double w = kGrainWork;
    for (std::uint32_t k = offsets[i]; k < offsets[i + 1]; ++k) w += 1.0 + 3.0 * touch[k];
    work[i + 1] = work[i] + w;
  }
  if (thread_speed_.size() != static_cast<std::size_t>(nt)) thread_speed_.assign(nt, 0.0);
  if (busy_seconds_.size() == static_cast<std::size_t>(nt) && range_work_.size() == static_cast<std::size_t>(nt))
    for (int k = 0; k < nt; ++k) {
      if (busy_seconds_[k] <= 0.0 || range_work_[k] <= 0.0) continue;
      const double measured = range_work_[k] * static_cast<double>(busy_steps_) / busy_seconds_[k];
      thread_speed_[k] = thread_speed_[k] > 0.0 ? 0.5 * thread_speed_[k] + 0.5 * measured : measured;
    }
  // Late grains: each thread keeps back some of its own finishing until
  // after the barrier, so that all have about as much to do there as the one
  // with the most shared grains (which cannot do less). Each count moves half
  // way toward the mean time after the barrier, in grains at its speed.
  if (late_grains_.size() != static_cast<std::size_t>(nt)) late_grains_.assign(nt, 0);
  if (post_seconds_.size() == static_cast<std::size_t>(nt) && busy_steps_ > 0) {
    const double mean = std::accumulate(post_seconds_.begin(), post_seconds_.end(), 0.0) / nt;
    for (int k = 0; k < nt; ++k) {
      if (thread_speed_[k] <= 0.0) continue;
      const double grains_per_second = thread_speed_[k] / kGrainWork;
      const double more = 0.5 * (mean - post_seconds_[k]) / static_cast<double>(busy_steps_) * grains_per_second;
      late_grains_[k] = static_cast<std::size_t>(std::max(0.0, static_cast<double>(late_grains_[k]) + more));
    }
  }
  post_seconds_.assign(nt, 0.0);
  busy_seconds_.assign(nt, 0.0);
  busy_steps_ = 0;
  const bool known = std::all_of(thread_speed_.begin(), thread_speed_.end(), [](double v) { return v > 0.0; });
  if (known) {
    // A thread stalled once (the machine ran something else) must not be
    // starved of work for long: no speed below a quarter of the mean.
    const double floor = 0.25 * std::accumulate(thread_speed_.begin(), thread_speed_.end(), 0.0) / nt;
    for (double& v : thread_speed_) v = std::max(v, floor);
  }
  const double total_speed = known ? std::accumulate(thread_speed_.begin(), thread_speed_.end(), 0.0) : nt;
  row_bounds_.assign(nt + 1, n);
  row_bounds_[0] = 0;
  double share = 0.0;
  for (int k = 1; k < nt; ++k) {
    share += (known ? thread_speed_[k - 1] : 1.0) / total_speed;
    row_bounds_[k] =
        static_cast<std::size_t>(std::lower_bound(work.begin(), work.end(), work[n] * share) - work.begin());
  }
  for (int k = 1; k < nt; ++k) row_bounds_[k] = std::min(std::max(row_bounds_[k], row_bounds_[k - 1]), n);
  range_work_.assign(nt, 0.0);
  for (int k = 0; k < nt; ++k) range_work_[k] = work[row_bounds_[k + 1]] - work[row_bounds_[k]];
  // Shared grains: partners in the rows of an earlier thread (any partner
  // past a thread's range belongs to a later one), listed per thread in slot order.
  shared_flag_.assign(n, 0);
  for (int k = 0; k < nt; ++k)
    for (std::uint32_t e = offsets[row_bounds_[k]]; e < offsets[row_bounds_[k + 1]]; ++e) {
      const std::uint32_t j = NeighborList::index_of(partners[e]);
      if (j >= row_bounds_[k + 1]) shared_flag_[j] = 1;
    }
  shared_.assign(nt, {});
  for (int k = 1; k < nt; ++k)
    for (std::size_t j = row_bounds_[k]; j < row_bounds_[k + 1]; ++j)
      if (shared_flag_[j]) shared_[k].push_back(static_cast<std::uint32_t>(j));
  row_bounds_build_ = neighbors_.version();
}

void World::contact_rows(std::size_t row_begin, std::size_t row_end, std::size_t own_end, Vec3* f, Vec3* t,
                         bool update_history, RowSinks sinks) {
  const Vec3* v = state_.velocity.data();
  const Vec3* w = state_.angular_velocity.data();
  const double* im = state_.inv_mass.data();
  const std::uint32_t* offsets = neighbors_.offsets().data();
  const std::uint32_t* partners = neighbors_.partners().data();
  Vec3* shear = neighbors_.shear().data();
  std::uint8_t* touch = neighbors_.touch().data();
  const double* shift_y = neighbors_.shift_y();
  const double* shift_z = neighbors_.shift_z();
  const double dt = def_.dt;

  // Three phases per batch of touching pairs: the scan below finds them
  // (positions only: it runs for every entry, touching or not), `flush`
  // gathers the rest of their data into the structure-of-arrays batch, the
  // law runs over the batch in SIMD lanes (contact_law.hpp), and the results
  // are scattered back.
  const ScanPoint* xr = scan_points_.data();
  const std::uint32_t* rows = neighbors_.rows().data();
  ContactBatch batch;
  std::uint32_t lane_i[ContactBatch::kCapacity], lane_j[ContactBatch::kCapacity], lane_k[ContactBatch::kCapacity];
  int lanes = 0;
  auto flush = [&] {
    for (int b = 0; b < lanes; ++b) {
      const std::uint32_t i = lane_i[b], j = lane_j[b], k = lane_k[b];
      batch.ri[b] = xr[i].r, batch.rj[b] = xr[j].r;  // the scan just read these lines
      batch.vx[b] = v[i][0] - v[j][0], batch.vy[b] = v[i][1] - v[j][1], batch.vz[b] = v[i][2] - v[j][2];
      batch.wix[b] = w[i][0], batch.wiy[b] = w[i][1], batch.wiz[b] = w[i][2];
      batch.wjx[b] = w[j][0], batch.wjy[b] = w[j][1], batch.wjz[b] = w[j][2];
      batch.meff[b] = im[i] + im[j];  // inverted below, in SIMD lanes (a scalar division per pair was 10 % of this)
      batch.sx[b] = shear[k][0], batch.sy[b] = shear[k][1], batch.sz[b] = shear[k][2];
    }
#pragma omp simd
    for (int b = 0; b < lanes; ++b) batch.meff[b] = 1.0 / batch.meff[b];
    batch.size = lanes;
    hooke_history_batch(law_, batch, dt, update_history);
    // The torques R a as their own rounded products, in a loop apart from the
    // sums, so the compiler cannot fuse one into a multiply-add in one path
    // and not in another: a deferred or spilled term must round exactly as
    // a direct one.
    alignas(64) double tix[ContactBatch::kCapacity], tiy[ContactBatch::kCapacity], tiz[ContactBatch::kCapacity];
    alignas(64) double tjx[ContactBatch::kCapacity], tjy[ContactBatch::kCapacity], tjz[ContactBatch::kCapacity];
#pragma omp simd
    for (int b = 0; b < lanes; ++b) {
      tix[b] = batch.ri[b] * batch.ax[b], tiy[b] = batch.ri[b] * batch.ay[b], tiz[b] = batch.ri[b] * batch.az[b];
      tjx[b] = batch.rj[b] * batch.ax[b], tjy[b] = batch.rj[b] * batch.ay[b], tjz[b] = batch.rj[b] * batch.az[b];
    }
    for (int b = 0; b < lanes; ++b) {
      const std::uint32_t i = lane_i[b], j = lane_j[b];
      shear[lane_k[b]] = Vec3(batch.sx[b], batch.sy[b], batch.sz[b]);
      const Vec3 force(batch.fx[b], batch.fy[b], batch.fz[b]);
      const Vec3 torque_i(tix[b], tiy[b], tiz[b]), torque_j(tjx[b], tjy[b], tjz[b]);
      if (sinks.shared != nullptr && sinks.shared[i]) {
        sinks.deferred->push_back({i, -force, torque_i});  // f -= -F is f += F exactly
      } else {
        f[i] += force;
        t[i] -= torque_i;
      }
      if (j >= own_end) {
        sinks.spill->push_back({j, force, torque_j});  // another thread's grain
      } else if (sinks.shared != nullptr && sinks.shared[j]) {
        sinks.deferred->push_back({j, force, torque_j});
      } else {
        f[j] -= force;
        t[j] -= torque_j;
      }
    }
    lanes = 0;
  };

  // The scan, block by block of list entries. Phase A (SIMD lanes, gathers
  // of the packed positions) computes every entry's delta, distance and
  // whether it touches; phase B, scalar, keeps the touch bytes and lists the
  // touching entries; phase C copies only those into the batch. (One entry
  // at a time, the scan was 30 % of the step: it stored seven values for
  // every entry, touching or not.)
  const double period_y = shift_y[1], period_z = shift_z[1];
  constexpr int kBlock = 32;
  static_assert(ContactBatch::kCapacity >= kBlock);
  alignas(64) double bd0[kBlock], bd1[kBlock], bd2[kBlock], brsq[kBlock];
  alignas(64) std::int32_t bhit[kBlock];
  int picked[kBlock];
  const std::uint32_t k_begin = offsets[row_begin], k_end = offsets[row_end];
  for (std::uint32_t k0 = k_begin; k0 < k_end; k0 += kBlock) {
    const int nb = static_cast<int>(std::min<std::uint32_t>(kBlock, k_end - k0));
#pragma omp simd
    for (int e = 0; e < nb; ++e) {
      const std::uint32_t p = partners[k0 + e];
      const std::uint32_t i = rows[k0 + e];
      const std::uint32_t j = p & NeighborList::kIndexMask;
      const std::uint32_t cy = (p >> 28) & 3u, cz = p >> 30;
      // The image tables (0, +period, -period) as selections, so the lanes need no table gather.
      const double sy = cy == 1u ? period_y : (cy == 2u ? -period_y : 0.0);
      const double sz = cz == 1u ? period_z : (cz == 2u ? -period_z : 0.0);
      const double d0 = xr[i].x - xr[j].x;
      const double d1 = xr[i].y - xr[j].y + sy;
      const double d2 = xr[i].z - xr[j].z + sz;
      const double rsq = d0 * d0 + d1 * d1 + d2 * d2;
      const double radsum = xr[i].r + xr[j].r;
      bd0[e] = d0, bd1[e] = d1, bd2[e] = d2, brsq[e] = rsq;
      bhit[e] = rsq < radsum * radsum ? 1 : 0;
    }
    // Touching is unpredictable, so B does not branch on it: every entry is
    // written into the next place of `picked`, which advances only for a touching one.
    int np = 0;
    for (int e = 0; e < nb; ++e) {
      const std::uint32_t k = k0 + static_cast<std::uint32_t>(e);
      const std::uint8_t was = touch[k];
      touch[k] = static_cast<std::uint8_t>(bhit[e]);
      if (was > bhit[e]) shear[k].setZero();  // a contact ended: the tangential spring is released (rare)
      picked[np] = e;
      np += bhit[e];
    }
    if (lanes + np > ContactBatch::kCapacity) flush();
    for (int q = 0; q < np; ++q) {
      const int e = picked[q];
      const std::uint32_t k = k0 + static_cast<std::uint32_t>(e);
      batch.dx[lanes] = bd0[e], batch.dy[lanes] = bd1[e], batch.dz[lanes] = bd2[e], batch.rsq[lanes] = brsq[e];
      lane_i[lanes] = rows[k], lane_j[lanes] = NeighborList::index_of(partners[k]), lane_k[lanes] = k;
      ++lanes;
    }
  }
  flush();
}

std::int64_t World::slot_of(std::int64_t id) const {
  for (std::size_t i = 0; i < info_.size(); ++i)
    if (info_.id[i] == id) return static_cast<std::int64_t>(i);
  return -1;
}

double World::kinetic_energy() const {
  const double factor = inertia_factor(def_.dimension);
  double e = 0.0;
  for (std::size_t i = 0; i < state_.size(); ++i) {
    if (state_.is_frozen(i)) continue;
    const double m = state_.mass[i], r = state_.radius[i];
    e += 0.5 * m * state_.velocity[i].squaredNorm() +
         0.5 * factor * m * r * r * state_.angular_velocity[i].squaredNorm();
  }
  return e;
}

double World::translational_kinetic_energy() const {
  double e = 0.0;
  for (std::size_t i = 0; i < state_.size(); ++i)
    if (!state_.is_frozen(i)) e += 0.5 * state_.mass[i] * state_.velocity[i].squaredNorm();
  return e;
}

Vec3 World::momentum() const {
  Vec3 p = Vec3::Zero();
  for (std::size_t i = 0; i < state_.size(); ++i)
    if (!state_.is_frozen(i)) p += state_.mass[i] * state_.velocity[i];
  return p;
}

std::size_t World::mobile_count() const {
  std::size_t c = 0;
  for (std::size_t i = 0; i < state_.size(); ++i) c += state_.is_frozen(i) ? 0 : 1;
  return c;
}

double World::lightest_mobile_mass() const {
  double m = std::numeric_limits<double>::infinity();
  for (std::size_t i = 0; i < state_.size(); ++i)
    if (!state_.is_frozen(i)) m = std::min(m, state_.mass[i]);
  return m;
}

Snapshot World::snapshot() const {
  Snapshot s;
  s.timestep = static_cast<std::int64_t>(step_);
  s.time = time_;
  s.box_lo = def_.domain_lo;
  s.box_hi = def_.domain_hi;
  if (def_.period_y > 0.0) {
    s.box_lo[1] = 0.0;
    s.box_hi[1] = def_.period_y;
    s.periodic[1] = true;
  }
  if (def_.period_z > 0.0) {
    s.box_hi[2] = def_.domain_lo[2] + def_.period_z;
    s.periodic[2] = true;
  }
  const std::size_t n = state_.size();
  s.id = info_.id;
  s.type.resize(n);
  for (std::size_t i = 0; i < n; ++i)
    s.type[i] = static_cast<int>(info_.wall[i] ? DumpType::Frozen : DumpType::Mobile);
  s.position = state_.position;
  s.radius = state_.radius;
  s.velocity = state_.velocity;
  s.color.assign(info_.color.begin(), info_.color.end());
  s.has_velocity = true;
  s.has_color = true;
  return s;
}

std::size_t World::memory_bytes() const {
  auto bytes = [](const auto& v) { return v.capacity() * sizeof(typename std::decay_t<decltype(v)>::value_type); };
  std::size_t spill_bytes = bytes(shared_flag_);
  for (const auto& s : spills_) spill_bytes += bytes(s);
  for (const auto& s : deferred_) spill_bytes += bytes(s);
  for (const auto& s : shared_) spill_bytes += bytes(s);
  return bytes(state_.position) + bytes(state_.velocity) + bytes(state_.angular_velocity) + bytes(state_.force) +
         bytes(state_.torque) + bytes(state_.radius) + bytes(state_.mass) + bytes(state_.inv_mass) +
         bytes(state_.inv_inertia) + bytes(info_.id) + bytes(info_.color) + bytes(info_.wall) +
         bytes(scan_points_) + spill_bytes + neighbors_.memory_bytes();
}

}  // namespace jamix::dem
