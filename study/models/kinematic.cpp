#include "jamix/study/models/kinematic.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <numbers>
#include <ostream>

#include "jamix/dem/checkpoint.hpp"
#include "jamix/dem/errors.hpp"
#include "jamix/dem/silo_builder.hpp"
#include "jamix/study/analysis/flow.hpp"
#include "jamix/study/analysis/mixing.hpp"
#include "jamix/study/run/folders.hpp"
#include "jamix/study/run/progress.hpp"
#include "jamix/study/run/protocol.hpp"
#include "jamix/study/run/recorder.hpp"
#include "jamix/study/run/run_state.hpp"
#include "jamix/study/run/size_estimate.hpp"
#include "jamix/study/run/stop_request.hpp"

namespace jamix::study {

namespace fs = std::filesystem;

// ---------------------------------------------------------------- the field

KinematicField::KinematicField(const dem::SiloGeometry& geometry, double height, double diffusion_length,
                               double cell)
    : g_(geometry), height_(height), B_(diffusion_length), cell_(cell) {
  geometry.validate();
  if (!(B_ > 0.0) || !std::isfinite(B_))
    throw InputError(fmt::format("kinematic.diffusion_length = {}: must be a positive length in d (2 to 3 d "
                                 "in Nedderman & Tuzun's hoppers)",
                                 B_));
  if (!(cell_ > 0.0) || cell_ > 2.0)
    throw InputError(fmt::format("kinematic.cell = {}: must lie in (0, 2] d", cell_));
  if (!(height_ > 0.0)) throw InputError(fmt::format("kinematic model: column height {} d must be positive", height_));
  z0_ = g_.orifice_width * g_.orifice_width / (24.0 * B_);
  // Images: enough periodic repeats of the mirrored pair that the widest
  // Gaussian (at the top of the column) is summed to 1e-12.
  const double sigma_top = std::sqrt(2.0 * B_ * (height_ + 1.0 + z0_));
  images_ = 1 + static_cast<int>(std::ceil(8.0 * sigma_top / (2.0 * g_.width())));
  nx_ = static_cast<int>(std::ceil(g_.width() / cell_)) + 1;
  nz_ = static_cast<int>(std::ceil((height_ + 1.0) / cell_)) + 1;
  const int n = g_.orifices;
  unit_u_.assign(n, std::vector<float>(static_cast<std::size_t>(nx_) * nz_));
  unit_v_ = unit_u_;
  for (int k = 0; k < n; ++k)
    for (int j = 0; j < nz_; ++j)
      for (int i = 0; i < nx_; ++i) {
        const auto [u, v] = unit_velocity(k, std::min(i * cell_, g_.width()), j * cell_);
        unit_u_[k][static_cast<std::size_t>(j) * nx_ + i] = static_cast<float>(u);
        unit_v_[k][static_cast<std::size_t>(j) * nx_ + i] = static_cast<float>(v);
      }
  set_fluxes(std::vector<double>(n, 0.0));
}

std::pair<double, double> KinematicField::unit_velocity(int k, double x, double z) const {
  const double L = g_.width(), xk = g_.orifice_center(k + 1);
  const double h = std::max(z, 0.0) + z0_;
  const double norm = 1.0 / std::sqrt(4.0 * std::numbers::pi * B_ * h);
  double u = 0.0, v = 0.0;
  for (int m = -images_; m <= images_; ++m)
    for (double source : {xk + 2.0 * m * L, -xk + 2.0 * m * L}) {
      const double s = x - source;
      const double G = norm * std::exp(-s * s / (4.0 * B_ * h));
      v += G;
      u -= s / (2.0 * h) * G;
    }
  return {u, v};
}

void KinematicField::set_fluxes(const std::vector<double>& q) {
  if (q.size() != static_cast<std::size_t>(g_.orifices))
    throw InputError(fmt::format("kinematic model: {} fluxes for {} orifices", q.size(), g_.orifices));
  if (q == q_ && !u_.empty()) return;
  q_ = q;
  u_.assign(unit_u_[0].size(), 0.0f);
  v_.assign(unit_v_[0].size(), 0.0f);
  for (std::size_t k = 0; k < q.size(); ++k) {
    if (q[k] == 0.0) continue;
    const float w = static_cast<float>(q[k]);
    for (std::size_t c = 0; c < u_.size(); ++c) u_[c] += w * unit_u_[k][c], v_[c] += w * unit_v_[k][c];
  }
}

std::pair<double, double> KinematicField::velocity(double x, double z) const {
  const double fx = std::clamp(x / cell_, 0.0, nx_ - 1.000001), fz = std::clamp(z / cell_, 0.0, nz_ - 1.000001);
  const int i = static_cast<int>(fx), j = static_cast<int>(fz);
  const double a = fx - i, b = fz - j;
  const std::size_t c = static_cast<std::size_t>(j) * nx_ + i;
  auto lerp = [&](const std::vector<float>& f) {
    return (1 - b) * ((1 - a) * f[c] + a * f[c + 1]) + b * ((1 - a) * f[c + nx_] + a * f[c + nx_ + 1]);
  };
  return {lerp(u_), lerp(v_)};
}

std::pair<double, double> KinematicField::velocity_exact(double x, double z) const {
  double u = 0.0, v = 0.0;
  for (int k = 0; k < g_.orifices; ++k) {
    if (q_[k] == 0.0) continue;
    const auto [uk, vk] = unit_velocity(k, x, z);
    u += q_[k] * uk, v += q_[k] * vk;
  }
  return {u, v};
}

// ------------------------------------------------------------ defaults

// ---------------------------------------------------------------- fitting B and b_p

namespace {

// The mean path from (x, z) down to z1 (midpoint steps of at most 0.05 d and
// 0.1 tau), drifting sideways at `drift` u as the model's points do on
// average (u (1 + b_p / B), the header): the time it takes and x on arrival;
// t_max caps the time.
std::pair<double, double> mean_path_to(const KinematicField& field, double L, double drift, double x, double z,
                                       double z1, double t_max) {
  double t = 0.0;
  while (z > z1 && t < t_max) {
    const auto [u, v] = field.velocity(x, z);
    const double h = std::min(0.1, 0.05 / std::max(std::hypot(drift * u, v), 1e-9));
    const double xm = std::clamp(x + 0.5 * h * drift * u, 0.0, L), zm = z - 0.5 * h * v;
    const auto [um, vm] = field.velocity(xm, std::max(zm, 0.0));
    const double xn = std::clamp(x + h * drift * um, 0.0, L), zn = z - h * vm;
    if (zn <= z1) {  // arrive within this step: interpolate
      const double f = (z - z1) / std::max(z - zn, 1e-12);
      return {t + f * h, x + f * (xn - x)};
    }
    x = xn, z = zn, t += h;
  }
  return {t, x};
}

struct PathMisfit {
  double rms_log_time = 0.0, sum_r2 = 0.0, sum_dz = 0.0;
};

PathMisfit path_misfit(const dem::SiloGeometry& g, double height, const std::vector<double>& q, double B, double b_p,
                       const std::vector<TransportSample>& samples) {
  KinematicField field(g, height, B, 0.25);
  field.set_fluxes(q);
  PathMisfit m;
  double sum = 0.0;
  for (const TransportSample& p : samples) {
    const auto [t, x] = mean_path_to(field, g.width(), 1.0 + b_p / B, p.x0, p.z0, p.z1, 10.0 * p.dt);
    const double l = std::log(std::max(t, 1e-3 * p.dt) / p.dt);
    sum += l * l;
    m.sum_r2 += (p.x1 - x) * (p.x1 - x);
    m.sum_dz += p.z0 - p.z1;
  }
  m.rms_log_time = std::sqrt(sum / static_cast<double>(samples.size()));
  return m;
}

}  // namespace

TransportFit fit_transport(const dem::SiloGeometry& geometry, double height, const std::vector<double>& q,
                           const std::vector<TransportSample>& all) {
  if (all.size() < 20)
    throw InputError(fmt::format("kinematic fit: {} grain moves; at least 20 are needed", all.size()));
  if (std::all_of(q.begin(), q.end(), [](double v) { return !(v > 0.0); }))
    throw InputError("kinematic fit: every orifice's flux is zero: no flow to fit");
  // At most 3000 samples, an even stride through them (deterministic).
  std::vector<TransportSample> samples;
  const std::size_t stride = (all.size() + 2999) / 3000;
  for (std::size_t k = 0; k < all.size(); k += stride) samples.push_back(all[k]);
  TransportFit fit;
  fit.samples = samples.size();
  // B and b_p together: the mean path's drift u (1 + b_p / B) needs b_p, and b_p the path. Start at
  // b_p = 0 and alternate (B by the scan, b_p from the scatter); three rounds settle both.
  double b_p = 0.0;
  for (int round = 0; round < 3; ++round) {
    // Scan B = 0.25 .. 16 d on a log grid (4 points per factor 2).
    fit.scan.clear();
    std::size_t best = 0;
    for (int k = 0; k <= 24; ++k) {
      const double B = 0.25 * std::exp2(k / 4.0);
      fit.scan.emplace_back(B, path_misfit(geometry, height, q, B, b_p, samples).rms_log_time);
      if (fit.scan.back().second < fit.scan[best].second) best = fit.scan.size() - 1;
    }
    double lnB = std::log(fit.scan[best].first);
    if (best > 0 && best + 1 < fit.scan.size()) {
      // Parabola through the best point and its neighbours, in ln B.
      const double h = std::log(2.0) / 4.0, a = fit.scan[best - 1].second, b = fit.scan[best].second,
                   c = fit.scan[best + 1].second;
      const double curv = a - 2.0 * b + c;
      if (curv > 0.0) lnB += 0.5 * h * (a - c) / curv;
    }
    fit.diffusion_length = std::exp(lnB);
    const PathMisfit at = path_misfit(geometry, height, q, fit.diffusion_length, b_p, samples);
    fit.rms_log_time = at.rms_log_time;
    b_p = at.sum_dz > 0.0 ? at.sum_r2 / (2.0 * at.sum_dz) : 0.0;
  }
  fit.grain_diffusion = b_p;
  const KinematicDef literature;
  fit.rms_log_time_at_default =
      path_misfit(geometry, height, q, literature.diffusion_length, literature.grain_diffusion, samples).rms_log_time;
  return fit;
}

// ------------------------------------------------------------ the run

namespace {

using Clock = std::chrono::steady_clock;

/// Pooled jam / unjam rates [1/tau] by the number of adjacent orifices flowing (0, 1, 2).
struct MarkovRates {
  double jam[3] = {0, 0, 0}, unjam[3] = {0, 0, 0};
  bool any = false;
};

MarkovRates read_markov(const std::string& file) {
  MarkovRates r;
  if (file.empty()) return r;
  std::ifstream in(file);
  if (!in) throw InputError(fmt::format("kinematic.markov_rates = \"{}\": cannot open it (write one with jamix jamstats)", file));
  nlohmann::json j;
  try {
    in >> j;
  } catch (const std::exception& e) {
    throw InputError(fmt::format("kinematic.markov_rates = \"{}\": not JSON ({})", file, e.what()));
  }
  if (j.value("model", "") != "jamix.markov_jamming" || !j.contains("pooled"))
    throw InputError(fmt::format("kinematic.markov_rates = \"{}\": not a markov_rates.json of jamix jamstats "
                                 "(needs \"model\": \"jamix.markov_jamming\" and \"pooled\")",
                                 file));
  // A condition never observed (rate null) takes the rate pooled over all conditions.
  for (const char* kind : {"jam", "unjam"}) {
    double events = 0, exposure = 0;
    for (const auto& row : j["pooled"][kind]) events += row.value("events", 0.0), exposure += row.value("exposure", 0.0);
    const double all = exposure > 0 ? events / exposure : 0.0;
    double* out = std::string(kind) == "jam" ? r.jam : r.unjam;
    for (int m = 0; m < 3; ++m) out[m] = all;
    for (const auto& row : j["pooled"][kind]) {
      const int m = row.value("neighbours_flowing", -1);
      if (m >= 0 && m < 3 && row.contains("rate") && row["rate"].is_number()) out[m] = row["rate"].get<double>();
    }
  }
  r.any = true;
  return r;
}

struct Point {
  double x, z;
  std::int64_t id;
  int color;
};

class KinematicRun final : public Valves {
 public:
  KinematicRun(const Scene& scene, const RunConfig& config, std::ostream& log)
      : scene_(scene), config_(config), log_(log), g_(scene.silo.geometry), rng_(scene.seed) {
    // Its top moves down as one plug, so there is no lowest column to refill.
    if (scene.run.feed == dem::FeedMode::SinglePass && scene.run.feed_color == dem::FeedColor::Lowest)
      throw InputError("kinematic model: silo.feed_color = \"lowest\" needs a free surface, which the kinematic model "
                       "(a flat top moving down as a plug) does not have; use \"leaver\" or \"orifice\"");
  }

  void close_orifice(int k) override { set_valve(k, false); }
  void open_orifice(int k) override { set_valve(k, true); }

  int run();

 private:
  std::string path(const std::string& name) const { return (fs::path(config_.out) / name).string(); }
  void set_valve(int k, bool open);
  void update_fluxes();
  void step(double dt);
  void markov_step(double dt);
  void write_mixing_row();
  void start_fresh();
  void checkpoint(const std::string& phase);
  std::string resume();  // the checkpoint's phase
  std::string restore_from(const dem::Checkpoint& c, const nlohmann::json& meta, const std::string& file);
  bool done() const;

  const Scene& scene_;
  RunConfig config_;
  std::ostream& log_;
  dem::SiloGeometry g_;
  std::mt19937_64 rng_;
  std::normal_distribution<double> normal_{0.0, 1.0};
  std::uniform_real_distribution<double> uniform_{0.0, 1.0};

  std::unique_ptr<KinematicField> field_;
  std::vector<Point> points_;
  std::vector<double> flow_rate_;       // [grains/tau] per orifice while flowing
  std::vector<bool> valve_open_, chain_flowing_;
  std::vector<double> jammed_since_;   // [tau] when each chain jammed (meaningless while it flows)
  MarkovRates markov_;
  double n_ = 0.0;                      // grains per d^2
  double height_ = 0.0;                 // [d] column top
  double t_ = 0.0, drop_ = 0.0, vz_integral_ = 0.0;
  std::int64_t next_id_ = 0;
  std::uint64_t steps_ = 0;
  std::unique_ptr<Recorder> recorder_;
  std::unique_ptr<MixingMeter> mixer_;
  RecordFile mixing_file_;
  RecordFile mixing_boxes_file_;  // not reopened when resuming a checkpoint from before it existed
  long next_mixing_k_ = 0;
  MixingReference mixing_initial_;
  std::unique_ptr<Controller> controller_;
  std::string ended_because_;
  long next_jam_check_k_ = 1;
  double point_steps_ = 0.0, wall_s_ = 0.0;  // over every segment of the run (resumed ones included)
  Clock::time_point last_checkpoint_ = Clock::now();
};

// A kinematic checkpoint: the points, the random streams, the chains and
// valves, the controller, the recorder and the mixing reference; the
// field, density and rates are rebuilt from the scene (the scene must be
// the same, [output] aside).
constexpr int kKinematicCheckpointVersion = 2;  // 2: the mixing reference as the DEM run saves it

void KinematicRun::set_valve(int k, bool open) {
  if (valve_open_[k - 1] == open) return;
  valve_open_[k - 1] = open;
  // A closed orifice has no jam: it reopens flowing, as jamstats counts a reopened orifice (valve_open starts
  // an avalanche), and a jam it had does not carry over the closure.
  if (!open) chain_flowing_[k - 1] = true;
  recorder_->on_valve({t_, k, open, 0, {}});
  update_fluxes();
}

void KinematicRun::update_fluxes() {
  std::vector<double> q(g_.orifices, 0.0);
  for (int k = 0; k < g_.orifices; ++k)
    if (valve_open_[k] && chain_flowing_[k]) q[k] = flow_rate_[k] / n_;
  field_->set_fluxes(q);
}

void KinematicRun::markov_step(double dt) {
  if (!markov_.any) return;
  const int n = g_.orifices;
  std::vector<bool> next = chain_flowing_;
  for (int k = 0; k < n; ++k) {
    if (!valve_open_[k]) continue;
    int m = 0;  // adjacent orifices open and flowing
    if (k > 0 && valve_open_[k - 1] && chain_flowing_[k - 1]) ++m;
    if (k + 1 < n && valve_open_[k + 1] && chain_flowing_[k + 1]) ++m;
    double rate = markov_.jam[m];
    if (!chain_flowing_[k]) {
      // A jam lasts the monitor's jam_time at least (header), then ends at the rate that keeps its mean 1 / r_u.
      const double tj = scene_.jamming.jam_time, ru = markov_.unjam[m];
      if (t_ - jammed_since_[k] + 1e-12 < tj) continue;
      rate = ru <= 0.0 ? 0.0 : ru * tj >= 1.0 ? 1e300 : ru / (1.0 - ru * tj);
    }
    if (rate > 0.0 && uniform_(rng_) < -std::expm1(-rate * dt)) {
      next[k] = !chain_flowing_[k];
      if (!next[k]) jammed_since_[k] = t_;
    }
  }
  if (next != chain_flowing_) {
    chain_flowing_ = next;
    update_fluxes();
  }
}

void KinematicRun::step(double dt) {
  const double L = g_.width(), half = 0.5 * g_.orifice_width;
  const double b_p = scene_.kinematic.grain_diffusion;
  // The walk's noise-induced drift (header): u picks up b_p dv/dx = (b_p / B) u.
  const double drift = 1.0 + b_p / scene_.kinematic.diffusion_length;
  double v_top_sum = 0.0;
  int v_top_n = 0;
  std::vector<std::size_t> left;
  std::vector<int> left_by;  // the orifice (0-based) each leaver left by
  for (std::size_t i = 0; i < points_.size(); ++i) {
    Point& p = points_[i];
    const auto [u, v] = field_->velocity(p.x, p.z);
    const double dz = std::max(v, 0.0) * dt;
    p.z -= dz;
    p.x += drift * u * dt + (b_p > 0.0 ? std::sqrt(2.0 * b_p * dz) * normal_(rng_) : 0.0);
    if (p.x < 0.0) p.x = -p.x;  // the walls are mirrors
    if (p.x > L) p.x = 2.0 * L - p.x;
    p.x = std::clamp(p.x, 0.0, L);
    if (p.z > height_ - 2.0) v_top_sum += v, ++v_top_n;
    if (p.z >= 0.0) continue;
    // Below the floor: out through the nearest flowing orifice within a grain of its edge.
    int best = -1;
    double best_s = 1e300;
    for (int k = 0; k < g_.orifices; ++k) {
      if (field_->fluxes()[k] == 0.0) continue;
      const double s = std::fabs(p.x - g_.orifice_center(k + 1));
      if (s < best_s) best_s = s, best = k;
    }
    if (best < 0 || best_s > half + 1.0) {
      p.z = 0.0;  // on the floor
      continue;
    }
    const double xc = g_.orifice_center(best + 1);
    p.x = std::clamp(p.x, xc - half, xc + half);
    recorder_->on_efflux({t_ + dt, p.id, best + 1, p.color, p.x});
    left.push_back(i);
    left_by.push_back(best);
  }
  // The feed: the top moves down as a plug; a new grain fills the strip it left.
  const double v_top = v_top_n ? v_top_sum / v_top_n : 0.0;
  for (std::size_t n = 0; n < left.size(); ++n) {
    Point& p = points_[left[n]];
    const double z = height_ - uniform_(rng_) * std::max(v_top * dt, 1e-6);
    if (scene_.run.feed == dem::FeedMode::Multipass) {
      p.x = std::clamp(p.x, 0.0, L), p.z = z;  // the same grain where it left
      recorder_->on_insert({t_ + dt, p.id, p.color, Vec3(p.x, 0.5 * g_.thickness, p.z), true});
    } else if (scene_.run.feed == dem::FeedMode::SinglePass) {
      // A new grain anywhere over a band, in its colour: the leaver's colour's
      // band, or the band above the orifice it left by (dem::FeedColor).
      const int c = scene_.run.feed_color == dem::FeedColor::Orifice ? left_by[n] : p.color;
      const auto [lo, hi] = dem::feed_span(g_, c, p.x);
      p = {lo + uniform_(rng_) * (hi - lo), z, next_id_++, c};
      recorder_->on_insert({t_ + dt, p.id, p.color, Vec3(p.x, 0.5 * g_.thickness, p.z), false});
    } else {
      p.id = -1;  // gone
    }
  }
  if (scene_.run.feed == dem::FeedMode::None)
    std::erase_if(points_, [](const Point& p) { return p.id < 0; });
  t_ += dt;
  ++steps_;
}

void KinematicRun::write_mixing_row() {
  std::vector<Vec3> pos(points_.size());
  std::vector<int> color(points_.size());
  for (std::size_t i = 0; i < points_.size(); ++i)
    pos[i] = Vec3(points_[i].x, 0.5 * g_.thickness, points_[i].z), color[i] = points_[i].color;
  const MixingMeasurement m = mixer_->measure_detail(pos, color);
  mixing_file_.write(mixing_csv_row(t_, drop_, m.M));
  if (mixing_boxes_file_.is_open()) mixing_boxes_file_.write(mixing_boxes_csv_row(t_, drop_, m.phi));
  ++next_mixing_k_;
}

bool KinematicRun::done() const {
  if (!ended_because_.empty()) return true;
  if (scene_.duration) return t_ + 1e-9 >= *scene_.duration;
  if (scene_.drop) return drop_ >= *scene_.drop;
  return controller_->finished(drop_);
}

void KinematicRun::start_fresh() {
  // Points on a jittered square lattice of the model's density, coloured by band.
  const double a = 1.0 / std::sqrt(n_);
  for (double z = 0.5 * a; z < height_; z += a)
    for (double x = 0.5 * a; x < g_.width(); x += a) {
      const double px = std::clamp(x + 0.3 * a * (uniform_(rng_) - 0.5), 0.0, g_.width());
      const double pz = std::clamp(z + 0.3 * a * (uniform_(rng_) - 0.5), 0.0, height_);
      points_.push_back({px, pz, next_id_, dem::color_band(g_, px)});
      ++next_id_;
    }
  log_ << fmt::format("jamix: {} points\n", points_.size());
  recorder_->efflux.create(path("efflux.csv"), "t,id,orifice,color,x_exit\n");
  recorder_->events.create(path("events.jsonl"), "");
  if (scene_.run.feed == dem::FeedMode::Multipass && scene_.observe.passes) {
    recorder_->passes.create(path("passes.csv"), Recorder::kPassesHeader);  // no surface: x_buried, t_buried NaN
    for (const Point& p : points_) recorder_->entries[p.id] = {p.x, 0.0, true};
  }
  valve_open_.assign(g_.orifices, true);
  chain_flowing_.assign(g_.orifices, true);
  jammed_since_.assign(g_.orifices, 0.0);
  update_fluxes();
  if (scene_.observe.mixing) {
    for (const Point& p : points_)
      mixing_initial_.position.emplace_back(p.x, 0.5 * g_.thickness, p.z), mixing_initial_.color.push_back(p.color);
    mixer_ = mixing_initial_.meter(scene_);
    mixing_file_.create(path("mixing.csv"), mixing_csv_header(scene_));
    mixing_boxes_file_.create(path("mixing_boxes.csv"), mixing_boxes_csv_header(scene_));
    write_mixing_row();
  }
  controller_->start(*this);
}

void KinematicRun::checkpoint(const std::string& phase) {
  dem::Checkpoint c;
  dem::ByteWriter pts;
  std::vector<double> x, z;
  std::vector<std::int64_t> id;
  std::vector<std::int32_t> color;
  for (const Point& p : points_) x.push_back(p.x), z.push_back(p.z), id.push_back(p.id), color.push_back(p.color);
  pts.put_vector(x), pts.put_vector(z), pts.put_vector(id), pts.put_vector(color);
  c.sections["points"] = pts.bytes();
  c.sections["mixing_initial"] = mixing_initial_.save();
  std::ostringstream streams;  // the engines and distributions print their whole state
  streams << rng_ << ' ' << normal_ << ' ' << uniform_;
  nlohmann::json meta = {
      {"version", kKinematicCheckpointVersion},
      {"model", "kinematic"},
      {"phase", phase},
      {"scene", checkpoint_scene_key(scene_)},
      {"random", streams.str()},
      {"t", t_},
      {"drop", drop_},
      {"vz_integral", vz_integral_},
      {"next_id", next_id_},
      {"steps", steps_},
      {"next_mixing_k", next_mixing_k_},
      {"next_jam_check_k", next_jam_check_k_},
      {"point_steps", point_steps_},
      {"wall_s", wall_s_},
      {"ended_because", ended_because_},
      {"valve_open", std::vector<int>(valve_open_.begin(), valve_open_.end())},
      {"chain_flowing", std::vector<int>(chain_flowing_.begin(), chain_flowing_.end())},
      {"jammed_since", jammed_since_},
      {"controller", controller_->save()},
      {"recorder", recorder_->save()},
      {"mixing_file", mixing_file_.is_open() ? mixing_file_.flush() : 0}};
  // Only when written: a run resumed from a checkpoint from before the file goes on without it.
  if (mixing_boxes_file_.is_open()) meta["mixing_boxes_file"] = mixing_boxes_file_.flush();
  set_checkpoint_meta(c, meta);
  c.write_atomic(path("checkpoint.jck"));
  last_checkpoint_ = Clock::now();
}

std::string KinematicRun::resume() {
  const std::string file = path("checkpoint.jck");
  const dem::Checkpoint c = dem::Checkpoint::read(file);
  const auto meta = read_checkpoint_meta(c, "kinematic", kKinematicCheckpointVersion, scene_, config_.out);
  return reading_checkpoint_meta(file, [&] { return restore_from(c, meta, file); });
}

std::string KinematicRun::restore_from(const dem::Checkpoint& c, const nlohmann::json& meta, const std::string& file) {
  const std::string phase = checkpoint_phase(meta, {"discharge", "done"}, file);
  if (phase == "done") return phase;
  dem::ByteReader pts(c.at("points"), "points");
  const auto x = pts.get_vector<double>(), z = pts.get_vector<double>();
  const auto id = pts.get_vector<std::int64_t>();
  const auto color = pts.get_vector<std::int32_t>();
  points_.clear();
  for (std::size_t i = 0; i < x.size(); ++i) points_.push_back({x[i], z[i], id[i], color[i]});
  std::istringstream streams(meta.at("random").get<std::string>());
  streams >> rng_ >> normal_ >> uniform_;
  t_ = meta.at("t");
  drop_ = meta.at("drop");
  vz_integral_ = meta.at("vz_integral");
  next_id_ = meta.at("next_id");
  steps_ = meta.at("steps");
  next_mixing_k_ = meta.at("next_mixing_k");
  next_jam_check_k_ = meta.at("next_jam_check_k");
  point_steps_ = meta.at("point_steps");
  wall_s_ = meta.at("wall_s");
  ended_because_ = meta.at("ended_because");
  const auto vo = meta.at("valve_open").get<std::vector<int>>(), cf = meta.at("chain_flowing").get<std::vector<int>>();
  valve_open_.assign(vo.begin(), vo.end());
  chain_flowing_.assign(cf.begin(), cf.end());
  jammed_since_ = meta.at("jammed_since").get<std::vector<double>>();
  update_fluxes();
  controller_->restore(meta.at("controller"));
  recorder_->restore(meta.at("recorder"), config_.out);
  if (scene_.observe.mixing) {
    mixing_initial_ = MixingReference::restore(c.at("mixing_initial"), scene_.silo.geometry.orifices);
    mixer_ = mixing_initial_.meter(scene_);
    mixing_file_.reopen(path("mixing.csv"), meta.at("mixing_file"));
    if (meta.contains("mixing_boxes_file"))
      mixing_boxes_file_.reopen(path("mixing_boxes.csv"), meta.at("mixing_boxes_file"));
  }
  log_ << fmt::format("jamix: resuming {} (kinematic model) from its checkpoint at t = {:.2f} tau\n", config_.out, t_);
  return phase;
}

int KinematicRun::run() {
  if (config_.out.empty()) throw InputError("--out DIR is required");
  require_writable_folder(config_.out, "--out");
  const KinematicDef& kd = scene_.kinematic;
  const int n_o = g_.orifices;
  if (!(kd.dt > 0.0) || kd.dt > 1.0) throw InputError(fmt::format("kinematic.dt = {}: must lie in (0, 1] tau", kd.dt));
  if (!(kd.grain_diffusion >= 0.0))
    throw InputError(fmt::format("kinematic.grain_diffusion = {}: must be >= 0 d", kd.grain_diffusion));
  if (!(kd.grains_per_area >= 0.0))
    throw InputError(fmt::format("kinematic.grains_per_area = {}: must be >= 0 (0 = estimate)", kd.grains_per_area));
  n_ = kd.grains_per_area > 0.0 ? kd.grains_per_area : default_grains_per_area(scene_);
  if (kd.flow_rate.empty()) {
    flow_rate_.assign(n_o, beverloo_area_flux(g_.orifice_width) * n_);
  } else {
    if (kd.flow_rate.size() != static_cast<std::size_t>(n_o))
      throw InputError(fmt::format("kinematic.flow_rate has {} values: give one per orifice ({})", kd.flow_rate.size(), n_o));
    for (double w : kd.flow_rate)
      if (!(w >= 0.0)) throw InputError(fmt::format("kinematic.flow_rate contains {}: must be >= 0 grains/tau", w));
    flow_rate_ = kd.flow_rate;
  }
  markov_ = read_markov(kd.markov_rates);
  height_ = scene_.silo.fill_height;
  field_ = std::make_unique<KinematicField>(g_, height_, kd.diffusion_length, kd.cell);

  log_ << fmt::format("jamix: {} (kinematic model): {} orifices (D = {} d, w = {} d), L = {} d, column {} d; "
                      "{:.3f} points per d^2; B = {} d, b_p = {} d; W = {} grains/tau; {}\n",
                      scene_.name, n_o, g_.orifice_width, g_.spacing, g_.width(), height_, n_, kd.diffusion_length,
                      kd.grain_diffusion, fmt::join(flow_rate_, ", "),
                      markov_.any ? "Markov jamming from " + kd.markov_rates : "no jamming");
  const bool passes = scene_.run.feed == dem::FeedMode::Multipass && scene_.observe.passes;
  recorder_ = std::make_unique<Recorder>(n_o, passes,
                                         arches::JamDetectorDef{scene_.jamming.jam_time, scene_.jamming.settled_kinetic_energy});
  controller_ = std::make_unique<Controller>(scene_.protocol);
  refuse_to_overwrite(config_.out, config_.resume, config_.overwrite);
  if (config_.resume) {
    if (!fs::exists(path("checkpoint.jck")))
      throw InputError(fmt::format("--resume: no checkpoint in {} (start without --resume)", config_.out));
    if (resume() == "done") {
      log_ << fmt::format("jamix: {} has finished already (its summary.json stands)\n", config_.out);
      return 0;
    }
  } else {
    if (config_.overwrite) clear_old_run(config_.out);  // every check has passed
    start_fresh();
    checkpoint("discharge");
  }

  const bool by_drop = !scene_.duration && (scene_.drop || scene_.protocol.kind == ProtocolKind::Controlled);
  const double total = scene_.duration ? *scene_.duration
                       : scene_.drop   ? *scene_.drop
                                       : scene_.protocol.switches * scene_.protocol.T;
  Progress progress("kinematic", total, by_drop ? "d of drop" : "tau");
  const double dt = kd.dt;
  const auto sample_steps = std::max<long>(1, std::lround(scene_.output.sample_every / dt));
  auto segment_start = Clock::now();
  long samples_this_segment = 0;
  while (!done()) {
    for (long s = 0; s < sample_steps; ++s) {
      markov_step(dt);
      point_steps_ += static_cast<double>(points_.size());
      step(dt);
    }
    // Mean drop: <v> over the points in the silo (the DEM's <-v_z> over grains with z > 0).
    double vsum = 0.0;
    for (const Point& p : points_) vsum += std::max(field_->velocity(p.x, p.z).second, 0.0);
    const double vz = points_.empty() ? 0.0 : vsum / static_cast<double>(points_.size());
    drop_ += vz * sample_steps * dt;
    vz_integral_ += vz * sample_steps * dt;
    controller_->update(*this, t_, drop_);
    if (scene_.observe.events && t_ + 1e-9 >= next_jam_check_k_ * scene_.jamming.check_every) {
      recorder_->monitor.advance(t_, [&](int k) {
        arches::BlockCheck c;
        c.arch.blocked = !chain_flowing_[k - 1];
        return c;
      });
      recorder_->write_events();
      ++next_jam_check_k_;
      // (A chain with a non-zero unjam rate when no neighbour flows can restart alone: then the run goes on.)
      if (scene_.jamming.stop_when_all_jammed && !(markov_.any && markov_.unjam[0] > 0.0))
        if (std::string why = nothing_can_flow(recorder_->monitor, n_o, *controller_, t_, drop_); !why.empty())
          ended_because_ = why;
    }
    if (mixer_ && t_ + 1e-9 >= next_mixing_k_ * scene_.mixing.every) write_mixing_row();
    if (!config_.quiet)
      progress.update(by_drop ? drop_ : t_, fmt::format("t {:.1f} tau, drop {:.2f} d", t_, drop_));
    if (points_.empty()) ended_because_ = "the silo is empty";
    ++samples_this_segment;
    const bool stop_now = (config_.stop_after_samples >= 0 && samples_this_segment >= config_.stop_after_samples) ||
                          stop_requested() != 0;  // SIGINT/SIGTERM (stop_request.hpp)
    if (stop_now || std::chrono::duration<double>(Clock::now() - last_checkpoint_).count() >=
                        scene_.output.checkpoint_every) {
      wall_s_ += std::chrono::duration<double>(Clock::now() - segment_start).count();
      segment_start = Clock::now();
      checkpoint("discharge");
      if (stop_now) {
        log_ << fmt::format("jamix: stopped{} at t = {:.2f} tau as asked; checkpointed: continue with the same "
                            "command and --resume\n",
                            stop_requested() ? fmt::format(" by signal {}", stop_requested()) : std::string(), t_);
        return 4;
      }
    }
  }
  wall_s_ += std::chrono::duration<double>(Clock::now() - segment_start).count();
  const std::string& ended_because = ended_because_;
  const double wall_s = wall_s_;
  if (!config_.quiet) progress.finish(fmt::format("t {:.1f} tau, drop {:.2f} d", t_, drop_));
  if (mixer_ && std::fabs(t_ - (next_mixing_k_ - 1) * scene_.mixing.every) > 1e-9) write_mixing_row();

  const nlohmann::json flow = flow_summary(recorder_->exit_times, t_);
  nlohmann::json summary = {
      {"jamix_version", "0.1.0"},
      {"model", "kinematic"},
      {"scene", scene_.to_json()},
      {"grains", points_.size()},
      {"wall_grains", 0},
      {"steps", steps_},
      {"dt", dt},
      {"time", t_},
      {"drop", drop_},
      {"mean_vz", t_ > 0 ? vz_integral_ / t_ : 0.0},
      {"wall_s", wall_s},
      {"grain_steps_per_s", wall_s > 0 ? point_steps_ / wall_s : 0.0},
      {"threads", 1},
      {"jams", recorder_->jams},
      {"ended_because", ended_because.empty() ? "planned end" : ended_because},
      {"t_start", 0.0},
      {"t_end", t_},
      {"orifices", n_o},
      {"kinematic",
       {{"diffusion_length", kd.diffusion_length}, {"grain_diffusion", kd.grain_diffusion},
        {"grains_per_area", n_}, {"flow_rate_model", flow_rate_}, {"markov_rates", kd.markov_rates},
        {"jam_rates", markov_.jam}, {"unjam_rates", markov_.unjam}, {"z0", field_->z0()}}},
  };
  summary.update(flow);
  recorder_->efflux.flush();
  recorder_->events.flush();
  if (recorder_->passes.is_open()) recorder_->passes.flush();
  if (mixing_file_.is_open()) mixing_file_.flush();
  if (mixing_boxes_file_.is_open()) mixing_boxes_file_.flush();
  std::ofstream(path("summary.json")) << summary.dump(2) << "\n";
  checkpoint("done");  // a --resume of a finished run leaves it as it is
  log_ << fmt::format("jamix: kinematic model: {:.1f} tau, mean drop {:.1f} d in {:.2f} s; flow rate per orifice "
                      "[grains/tau] {}\n",
                      t_, drop_, wall_s, flow["flow_rate"].dump());
  if (!ended_because.empty()) log_ << "jamix: the run ended early: " << ended_because << "\n";
  log_ << fmt::format("jamix: wrote {}/summary.json, efflux.csv, events.jsonl{}{}\n", config_.out,
                      mixer_ ? (mixing_boxes_file_.is_open() ? ", mixing.csv, mixing_boxes.csv" : ", mixing.csv") : "",
                      passes ? ", passes.csv" : "");
  return 0;
}

}  // namespace

int run_kinematic(const Scene& scene, const RunConfig& config, std::ostream& log) {
  KinematicRun run(scene, config, log);
  return run.run();
}

}  // namespace jamix::study
