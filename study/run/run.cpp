#include "jamix/study/run/run.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <numeric>
#include <nlohmann/json.hpp>
#include <ostream>
#include <random>
#include <sstream>

#include "jamix/arches/arch_detection.hpp"
#include "jamix/arches/events.hpp"
#include "jamix/arches/jam_monitor.hpp"
#include "jamix/dem/checkpoint.hpp"
#include "jamix/dem/engine_build.hpp"
#include "jamix/dem/errors.hpp"
#include "jamix/dem/silo.hpp"
#include "jamix/study/analysis/flow.hpp"
#include "jamix/study/analysis/mixing.hpp"
#include "jamix/study/plot/plot.hpp"
#include "jamix/study/run/folders.hpp"
#include "jamix/study/run/progress.hpp"
#include "jamix/study/run/protocol.hpp"
#include "jamix/study/run/record_file.hpp"
#include "jamix/study/run/recorder.hpp"
#include "jamix/study/run/run_state.hpp"
#include "jamix/study/run/size_estimate.hpp"
#include "jamix/study/run/stop_request.hpp"

namespace jamix::study {

namespace {

// The index k of the first k x every after t: the next snapshot or picture. Counting on from t,
// not by one, so that an [output] interval changed on --resume starts from where the run stands
// (counting by one wrote one file per sample until the count caught up with t).
long next_multiple(double t, double every) { return static_cast<long>(std::floor((t + 1e-9) / every)) + 1; }

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;
constexpr int kCheckpointVersion = 2;  // 2: the recorder saves itself (Recorder::save)

double seconds_since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

class Runner {
 public:
  Runner(const Scene& scene, const RunConfig& config, std::ostream& log)
      : scene_(scene), config_(config), log_(log), out_(config.out) {}

  int run();
  /// Fill only (or load the cached fill); returns the silo, plugs in.
  dem::Silo fill();
  /// The silo as built, before its fill settles it (built_silo).
  dem::Silo built();

 private:
  dem::WorldDef world_def() const;
  void build_fresh();
  std::string fill_cache_file() const;
  void check_fill_cache() const;
  void check_size() const;
  bool load_fill_from_cache();
  void fill_phase();
  void begin_discharge();
  bool discharge_phase();  // false: stopped early (RunConfig::stop_after_samples, or a stop request)
  int stopped(const char* phase);  // the exit status of a run stopped on request (4), said in the log
  struct StoppedOnRequest {};      // thrown out of the fill after its checkpoint
  void finish();
  void sample();
  bool done() const;
  double mean_down_velocity() const;
  void write_mixing_row();
  void write_snapshot(const std::string& tag);
  void write_picture(const std::string& path);
  void checkpoint();
  void resume();
  void restore_from(const dem::Checkpoint& c, const nlohmann::json& meta, const std::string& file);
  void take_planned_end(const nlohmann::json& checkpoint_scene);
  std::string path(const std::string& name) const { return (fs::path(out_) / name).string(); }
  arches::JamDetectorDef jam_def() const {
    return {scene_.jamming.jam_time, scene_.jamming.settled_kinetic_energy};
  }
  void check_jams();
  bool records_passes() const { return scene_.run.feed == dem::FeedMode::Multipass && scene_.observe.passes; }

  const Scene& scene_;
  RunConfig config_;
  std::ostream& log_;
  std::string out_;

  std::unique_ptr<dem::Silo> silo_;
  dem::SiloLayout layout_;
  std::unique_ptr<Recorder> recorder_;
  std::unique_ptr<Controller> controller_;
  std::unique_ptr<MixingMeter> mixer_;
  RecordFile mixing_file_;
  RecordFile mixing_boxes_file_;  // not reopened when resuming a checkpoint from before it existed
  MixingReference mixing_initial_;

  std::string phase_ = "fill";
  FillResult fill_result_;
  double fill_wall_s_ = 0.0;
  double drop_ = 0.0;
  double vz_integral_ = 0.0;  // integral of <-v_z> dt
  double last_sample_t_ = 0.0;
  long samples_ = 0;
  double last_mixing_row_t_ = -1.0;  // [tau] of the last row written: the end writes one only if the time differs
  long next_mixing_k_ = 0, next_snapshot_k_ = 1, next_picture_k_ = 1, next_jam_check_k_ = 1, next_surface_k_ = 1;
  // [tau] Between looks at the free surface (surface.csv, the burial of re-inserted grains in passes.csv):
  // a grain sinks through the 3 d surface layer in tens of tau at the paper's flow rates.
  static constexpr double kSurfaceEvery = 0.5;
  std::string ended_because_;  // set when the run ends before its planned end (all orifices jammed)
  // Each resume that moved the planned end further ({"at_time", "at_drop", "key", "from", "to"}), in summary.json.
  nlohmann::json extensions_ = nlohmann::json::array();
  // The scene key checkpoints carry when a resume gave a longer end that did not apply (null: this scene's).
  nlohmann::json checkpoint_scene_;
  long jam_checks_ = 0, arch_detections_ = 0;
  double jam_check_s_ = 0.0;  // [s] wall time spent in check_jams: the detection's overhead
  double discharge_wall_s_ = 0.0;
  double discharge_grain_steps_ = 0.0;
  // [s] Where the discharge's wall time went (summary.json's "discharge_time"): the bare stepping (World::run, what
  // bench_silo times), the silo's exit stage, sample() (outputs, mixing, jam checks, pictures), checkpoints. Counted
  // from the discharge wall time time_split_from_s_ on (nonzero when resumed from a checkpoint that did not count them).
  double stepping_s_ = 0.0, exit_stage_s_ = 0.0, sampling_s_ = 0.0, checkpoint_s_ = 0.0, time_split_from_s_ = 0.0;
  nlohmann::json discharge_time() const;
  Clock::time_point segment_start_ = Clock::now(), last_checkpoint_ = Clock::now();
  std::unique_ptr<Progress> progress_;
};

dem::WorldDef Runner::world_def() const {
  dem::WorldDef w = dem::silo_world_def(scene_.silo, scene_.run);
  w.contact = scene_.contact;
  w.dt = scene_.time_step();
  w.skin = scene_.skin;
  return w;
}

void Runner::build_fresh() {
  dem::World world(world_def());
  std::mt19937_64 rng(scene_.seed);
  layout_ = dem::build_silo(world, scene_.silo, rng);
  silo_ = std::make_unique<dem::Silo>(std::move(world), scene_.silo, scene_.run, layout_, scene_.seed + 1);
  silo_->mutable_world().set_threads(config_.threads);
  log_ << fmt::format("jamix: {}: {} orifices (D = {} d, w = {} d), L = {} d, thickness {} d; {} grains, {} wall "
                      "grains; k_n = {}, dt = {:.3g} tau\n",
                      scene_.name, scene_.silo.geometry.orifices, scene_.silo.geometry.orifice_width,
                      scene_.silo.geometry.spacing, scene_.silo.geometry.width(), scene_.silo.geometry.thickness,
                      layout_.mobile_grains, layout_.wall_grains, scene_.contact.kn, scene_.time_step());
  if (scene_.silo.floor == dem::FloorKind::Lattice) {
    std::string gaps;
    for (int k = 1; k <= scene_.silo.geometry.orifices; ++k)
      gaps += fmt::format(" {}: {:.3f}", k, scene_.silo.orifice_gap(k).clear_width());
    log_ << fmt::format("jamix: lattice floor (spacing {} d, span D = {} d): clear gaps [d]{}\n",
                        scene_.silo.lattice_spacing(), scene_.silo.geometry.orifice_width, gaps);
  }
}

std::string Runner::fill_cache_file() const {
  // Keyed by the scene's fill and by the engine build: another build may
  // settle another packing (another realization), so it never reuses this one.
  return (fs::path(config_.fill_cache) / fmt::format("fill-{}-{}.jck", scene_.fill_hash(), dem::engine_build()))
      .string();
}

// Before anything is built: how large the run is, and whether this machine
// can hold it (a silo too large for it used to allocate until bad_alloc).
void Runner::check_size() const {
  const SizeEstimate size = estimate_size(scene_);
  const MachineMemory memory = machine_memory();
  log_ << fmt::format("jamix: {}: {}\n", scene_.name, describe_size(size, memory));
  require_fits_in_memory(size, memory, scene_);
}

// Checked before the fill, not when the fill is saved (hours later): a cache
// that holds this scene's fill is only read (it may be read-only); any other
// must be a folder that takes the new fill.
void Runner::check_fill_cache() const {
  if (config_.fill_cache.empty()) return;
  std::error_code ec;
  if (fs::is_regular_file(fill_cache_file(), ec)) return;
  require_writable_folder(config_.fill_cache, "--fill-cache");
}

bool Runner::load_fill_from_cache() {
  if (config_.fill_cache.empty()) return false;
  const std::string file = fill_cache_file();
  if (!fs::exists(file)) return false;
  // A damaged entry is named and never trusted: the silo is filled anew. It is
  // restored into a World of its own, so a half-restored one is never used.
  try {
    const dem::Checkpoint c = dem::Checkpoint::read(file);
    const auto meta = parse_checkpoint_meta(c, file);
    if (meta.value("hash", "") != scene_.fill_hash() || meta.value("engine_build", "") != dem::engine_build()) {
      log_ << fmt::format("jamix: ignoring the saved fill {}: made by another scene or engine build\n", file);
      return false;
    }
    dem::World world(world_def());
    dem::restore_world(world, c.at("world"));
    dem::ByteReader layout(c.at("layout"), "layout");
    FillResult result;
    reading_checkpoint_meta(file, [&] {
      result.settled = meta.at("settled");
      result.time = meta.at("time");
      result.steps = meta.at("steps");
      result.ke_per_grain = meta.at("ke_per_grain");
      result.surface_height = meta.at("surface_height");
    });
    layout_.plug_ids = layout.get_vector<std::int64_t>();
    silo_ = std::make_unique<dem::Silo>(std::move(world), scene_.silo, scene_.run, layout_, scene_.seed + 1);
    silo_->mutable_world().set_threads(config_.threads);
    fill_result_ = result;
  } catch (const InputError& e) {
    // A damaged checkpoint's message ends in "it cannot be resumed", said of a run folder; a saved fill is
    // not resumed but made again, and the new one replaces it.
    std::string why = e.what();
    if (const auto at = why.rfind("; it cannot be resumed"); at != std::string::npos) why.erase(at);
    log_ << fmt::format("jamix: ignoring the saved fill {}: {}; filling anew (the new fill replaces it)\n", file, why);
    return false;
  }
  log_ << fmt::format("jamix: reusing the saved fill {}\n", file);
  return true;
}

void Runner::fill_phase() {
  Progress progress("fill", 1.0, "");
  const auto t0 = Clock::now();
  dem::World& world = silo_->mutable_world();
  auto after_check = [&](const FillResult&) {
    const bool stop = stop_requested() != 0;
    if (stop || seconds_since(last_checkpoint_) >= scene_.output.checkpoint_every) {
      fill_wall_s_ += seconds_since(t0);
      checkpoint();
      fill_wall_s_ -= seconds_since(t0);
    }
    if (stop) throw StoppedOnRequest{};
  };
  fill_result_ = settle(world, scene_.fill, config_.quiet ? nullptr : &progress, after_check, 0.0);
  fill_result_.steps = world.step_count();
  fill_wall_s_ += seconds_since(t0);
  fill_result_.wall_s = fill_wall_s_;
  fill_result_.surface_height = free_surface_height(world, scene_.silo.geometry.width());
  if (!fill_result_.settled)
    log_ << fmt::format("jamix: warning: the fill did not settle within fill.max_time = {} tau (KE per grain {:.2e} > "
                        "{:.1e}); continuing\n",
                        scene_.fill.max_time, fill_result_.ke_per_grain, scene_.fill.ke_threshold);
  log_ << fmt::format("jamix: filled in {:.1f} tau ({} steps, {:.1f} s); free surface at {:.2f} d (target {} d)\n",
                      fill_result_.time, fill_result_.steps, fill_result_.wall_s, fill_result_.surface_height,
                      scene_.silo.fill_height);
  // Save the fill for reuse (sweeps), keyed by what determines it.
  dem::Checkpoint c;
  c.sections["world"] = dem::save_world(world);
  dem::ByteWriter layout;
  layout.put_vector(silo_->plug_ids());
  c.sections["layout"] = layout.bytes();
  const nlohmann::json meta = {{"settled", fill_result_.settled}, {"time", fill_result_.time},
                               {"steps", fill_result_.steps}, {"ke_per_grain", fill_result_.ke_per_grain},
                               {"surface_height", fill_result_.surface_height}, {"hash", scene_.fill_hash()},
                               {"engine_build", dem::engine_build()}};
  set_checkpoint_meta(c, meta);
  if (!config_.fill_cache.empty()) {
    fs::create_directories(config_.fill_cache);
    c.write_atomic(fill_cache_file());
  }
}

void Runner::begin_discharge() {
  silo_->remove_plugs();
  dem::World& world = silo_->mutable_world();
  world.restore_clock(0, 0.0);  // times from here on are since the start of the discharge
  world.set_needs_setup(true);
  phase_ = "discharge";

  const int n = scene_.silo.geometry.orifices;
  recorder_ = std::make_unique<Recorder>(n, records_passes(), jam_def());
  recorder_->efflux.create(path("efflux.csv"), "t,id,orifice,color,x_exit\n");
  recorder_->events.create(path("events.jsonl"), "");
  if (records_passes()) {
    recorder_->passes.create(path("passes.csv"), Recorder::kPassesHeader);
    recorder_->surface.create(path("surface.csv"), "t,height_mean,height_min,height_max,slope_rms\n");
    const auto& s = world.state();
    for (std::size_t i = 0; i < s.size(); ++i)
      if (!world.info().wall[i]) recorder_->entries[world.info().id[i]] = {s.position[i][0], 0.0, true};
  }
  silo_->subscribe(recorder_.get());

  if (scene_.observe.mixing) {
    const auto& s = world.state();
    mixing_initial_.position = s.position;
    mixing_initial_.color.assign(world.info().color.begin(), world.info().color.end());
    mixing_initial_.mobile.resize(s.size());
    for (std::size_t i = 0; i < s.size(); ++i) mixing_initial_.mobile[i] = world.info().wall[i] ? 0 : 1;
    mixer_ = mixing_initial_.meter(scene_);
    mixing_file_.create(path("mixing.csv"), mixing_csv_header(scene_));
    mixing_boxes_file_.create(path("mixing_boxes.csv"), mixing_boxes_csv_header(scene_));
  }
  controller_ = std::make_unique<Controller>(scene_.protocol);
  {
    SiloValves valves(*silo_);
    controller_->start(valves);
  }
  write_snapshot("initial");
  write_picture(path("pictures/silo_initial.png"));
  if (mixer_) {
    write_mixing_row();
    next_mixing_k_ = next_multiple(silo_->world().time(), scene_.mixing.every);
  }
}

double Runner::mean_down_velocity() const {
  const auto& w = silo_->world();
  const auto& s = w.state();
  double sum = 0.0;
  std::size_t n = 0;
  for (std::size_t i = 0; i < s.size(); ++i) {
    if (w.info().wall[i] || s.position[i][2] <= 0.0) continue;
    sum -= s.velocity[i][2];
    ++n;
  }
  return n ? sum / static_cast<double>(n) : 0.0;
}

void Runner::write_mixing_row() {
  const auto& w = silo_->world();
  std::vector<std::uint8_t> mobile(w.size());
  for (std::size_t i = 0; i < w.size(); ++i) mobile[i] = w.info().wall[i] ? 0 : 1;
  const MixingMeasurement m = mixer_->measure_detail(w.state().position, w.info().color, mobile);
  mixing_file_.write(mixing_csv_row(w.time(), drop_, m.M));
  last_mixing_row_t_ = w.time();
  if (mixing_boxes_file_.is_open()) mixing_boxes_file_.write(mixing_boxes_csv_row(w.time(), drop_, m.phi));
}

void Runner::write_snapshot(const std::string& tag) {
  if (!scene_.observe.snapshots) return;
  fs::create_directories(path("snapshots"));
  std::ofstream f(path("snapshots/silo_" + tag + ".dump"));
  dem::write_lammps_dump(f, silo_->world().snapshot());
}

void Runner::write_picture(const std::string& file) {
  if (!scene_.observe.snapshots) return;
  fs::create_directories(fs::path(file).parent_path());
  SiloRenderDef def;
  def.width_px = scene_.output.picture_width;
  const auto& g = scene_.silo.geometry;
  const double top = std::max(scene_.silo.fill_height, fill_result_.surface_height) + 6.0;
  def.view = std::array<double, 4>{-1.5, g.width() + 1.5, -scene_.run.exit_depth - 1.0, top};
  if (mixer_) def.overlays = overlays_for(mixer_->boxes());
  render_silo_png(file, silo_->world().snapshot(), def);
}

void Runner::sample() {
  dem::World& world = silo_->mutable_world();
  const double t = world.time();
  const double vz = mean_down_velocity();
  drop_ += vz * (t - last_sample_t_);
  vz_integral_ += vz * (t - last_sample_t_);
  last_sample_t_ = t;
  ++samples_;
  {
    SiloValves valves(*silo_);
    controller_->update(valves, t, drop_);
  }
  if (scene_.observe.events && t + 1e-9 >= next_jam_check_k_ * scene_.jamming.check_every) {
    check_jams();
    ++next_jam_check_k_;
  }
  if (mixer_ && t + 1e-9 >= next_mixing_k_ * scene_.mixing.every) {
    write_mixing_row();
    next_mixing_k_ = next_multiple(t, scene_.mixing.every);
  }
  if (records_passes() && t + 1e-9 >= next_surface_k_ * kSurfaceEvery) {
    recorder_->observe_surface(world, t, scene_.silo.geometry.width());
    ++next_surface_k_;
  }
  if (scene_.output.snapshot_every > 0.0 && t + 1e-9 >= next_snapshot_k_ * scene_.output.snapshot_every) {
    write_snapshot(fmt::format("t{:08.2f}", t));
    next_snapshot_k_ = next_multiple(t, scene_.output.snapshot_every);
  }
  if (scene_.output.picture_every > 0.0 && t + 1e-9 >= next_picture_k_ * scene_.output.picture_every) {
    write_picture(path(fmt::format("pictures/silo_t{:08.2f}.png", t)));
    next_picture_k_ = next_multiple(t, scene_.output.picture_every);
  }
  const long health_every = std::max<long>(1, std::lround(1000.0 * world.dt() / scene_.output.sample_every));
  if (samples_ % health_every == 0) silo_->check_health();
}

// Event-driven: an arch graph is built only for orifices that have been quiet
// for jam_time (JamMonitor::jam_candidates), never while they discharge.
void Runner::check_jams() {
  const auto start = std::chrono::steady_clock::now();
  struct Clock {  // adds the time spent here to jam_check_s_ on every way out
    std::chrono::steady_clock::time_point start;
    double& total;
    ~Clock() { total += std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count(); }
  } clock{start, jam_check_s_};
  const double t = silo_->world().time();
  ++jam_checks_;
  if (recorder_->monitor.jam_candidates(t).empty()) return;
  const dem::Snapshot snap = silo_->world().snapshot();
  const arches::ArchDetectionDef arch_def;
  recorder_->monitor.advance(t, [&](int k) {
    ++arch_detections_;
    return arches::BlockCheck{arches::detect_arch(snap, scene_.silo.geometry, arch_def, k),
                              arches::window_kinetic_energy(snap, scene_.silo.geometry, arch_def, k)};
  });
  recorder_->write_events();
  if (scene_.jamming.stop_when_all_jammed)
    if (std::string why = nothing_can_flow(recorder_->monitor, scene_.silo.geometry.orifices, *controller_, t, drop_);
        !why.empty())
      ended_because_ = why;
}

bool Runner::done() const {
  if (!ended_because_.empty()) return true;
  const double t = silo_->world().time();
  if (scene_.duration) return t + 1e-9 >= *scene_.duration;
  if (scene_.drop) return drop_ >= *scene_.drop;
  return controller_->finished(drop_);
}

bool Runner::discharge_phase() {
  dem::World& world = silo_->mutable_world();
  const auto sample_steps = static_cast<std::uint64_t>(std::max(1.0, std::round(scene_.output.sample_every / world.dt())));
  const bool by_drop = !scene_.duration && (scene_.drop || scene_.protocol.kind == ProtocolKind::Controlled);
  const double total = scene_.duration ? *scene_.duration
                       : scene_.drop   ? *scene_.drop
                                       : scene_.protocol.switches * scene_.protocol.T;
  Progress progress("discharge", total, by_drop ? "d of drop" : "tau");
  segment_start_ = Clock::now();
  const std::uint64_t steps_at_start = world.step_count();
  std::uint64_t last_steps = steps_at_start;
  while (!done()) {
    const double stepped_before = silo_->stepping_seconds();
    const auto run_start = Clock::now();
    silo_->run(sample_steps);
    const double stepped = silo_->stepping_seconds() - stepped_before;
    stepping_s_ += stepped;
    exit_stage_s_ += seconds_since(run_start) - stepped;
    const auto sample_start = Clock::now();
    sample();
    sampling_s_ += seconds_since(sample_start);
    if (!config_.quiet) {
      const auto& ex = silo_->exits();
      std::string flows;
      for (auto e : ex) flows += fmt::format("{} ", e);
      progress.update(by_drop ? drop_ : world.time(),
                      fmt::format("t {:.1f} tau, drop {:.2f} d, exits {}", world.time(), drop_, flows));
    }
    if (seconds_since(last_checkpoint_) >= scene_.output.checkpoint_every) {
      discharge_grain_steps_ += static_cast<double>(world.step_count() - last_steps) * world.mobile_count();
      discharge_wall_s_ += seconds_since(segment_start_);
      segment_start_ = Clock::now();
      last_steps = world.step_count();
      checkpoint();
      checkpoint_s_ += seconds_since(segment_start_);
    }
    if ((config_.stop_after_samples >= 0 && samples_ >= config_.stop_after_samples) || stop_requested()) {
      discharge_grain_steps_ += static_cast<double>(world.step_count() - last_steps) * world.mobile_count();
      discharge_wall_s_ += seconds_since(segment_start_);
      checkpoint();
      return false;
    }
  }
  discharge_grain_steps_ += static_cast<double>(world.step_count() - last_steps) * world.mobile_count();
  discharge_wall_s_ += seconds_since(segment_start_);
  if (!config_.quiet) progress.finish(fmt::format("t {:.1f} tau, drop {:.2f} d", world.time(), drop_));
  return true;
}

// What each orifice is as built, so a reader never has to guess what D meant:
// the floor's construction, the clear gap between the flanking grains'
// surfaces (at their centre height) and the valve region's width.
nlohmann::json orifices_as_built(const Scene& scene) {
  nlohmann::json built = nlohmann::json::array();
  for (int k = 1; k <= scene.silo.geometry.orifices; ++k) {
    const dem::OrificeGap gap = scene.silo.orifice_gap(k);
    built.push_back({{"orifice", k},
                     {"floor", dem::floor_kind_name(scene.silo.floor)},
                     {"span", scene.silo.geometry.orifice_width},
                     {"center", scene.silo.geometry.orifice_center(k)},
                     {"gap_lo", gap.lo},
                     {"gap_hi", gap.hi},
                     {"clear_gap", gap.clear_width()},
                     {"valve_width", dem::valve_width(scene.silo, scene.run, k)}});
  }
  return built;
}

nlohmann::json Runner::discharge_time() const {
  const double wall = discharge_wall_s_ - time_split_from_s_;
  if (!(wall > 0.0))  // a finished run from before the split, resumed: nothing was timed
    return {{"note", "not measured: the discharge ran before jamix split its wall time (an older checkpoint)"}};
  const double rest = wall - stepping_s_ - exit_stage_s_ - sampling_s_ - checkpoint_s_;  // progress lines, the loop
  return {{"wall_s", wall},
          {"stepping_s", stepping_s_},
          {"exit_stage_s", exit_stage_s_},
          {"sampling_s", sampling_s_},
          {"checkpoint_s", checkpoint_s_},
          {"rest_s", rest},
          {"overhead", 1.0 - stepping_s_ / wall},
          {"note", "wall_s of the discharge counted here (from_wall_s on, for a run resumed from an older checkpoint); "
                   "stepping_s is World::run, the bare stepping bench_silo times; overhead = 1 - stepping_s / wall_s"}};
}

void Runner::finish() {
  // A resumed finished run (phase "done") has written its last row, snapshot
  // and picture already: only the summary is rewritten, so a resume changes
  // no output file but the summary's wall-clock fields.
  const bool already_finished = phase_ == "done";
  phase_ = "done";
  const dem::World& world = silo_->world();
  if (!already_finished) {
    // The end's own row, unless the last sample wrote one at this time (comparing with the row's nominal time,
    // k x every, repeated the last row whenever the run ended on a sample).
    if (mixer_ && std::fabs(world.time() - last_mixing_row_t_) > 1e-9) write_mixing_row();
    write_snapshot("final");
    write_picture(path("pictures/silo_final.png"));
  }
  silo_->check_health();

  const double t_end = world.time();
  const nlohmann::json flow = flow_summary(recorder_->exit_times, t_end);
  nlohmann::json summary = {
      {"jamix_version", "0.1.0"},
      {"engine_build", dem::engine_build()},
      {"scene", scene_.to_json()},
      {"grains", world.mobile_count()},
      {"wall_grains", world.size() - world.mobile_count()},
      {"steps", world.step_count()},
      {"dt", world.dt()},
      {"time", t_end},
      {"drop", drop_},
      {"mean_vz", t_end > 0 ? vz_integral_ / t_end : 0.0},
      {"wall_s", discharge_wall_s_},
      {"grain_steps_per_s", discharge_wall_s_ > 0 ? discharge_grain_steps_ / discharge_wall_s_ : 0.0},
      {"threads", config_.threads},
      {"periods", scene_.protocol.kind == ProtocolKind::Controlled ? controller_->period() + 1 : 0},
      {"jams", recorder_->jams},
      {"jam_checks", jam_checks_},
      {"arch_detections", arch_detections_},
      {"jam_check_s", jam_check_s_},
      {"discharge_time", discharge_time()},
      {"ended_because", ended_because_.empty() ? "planned end" : ended_because_},
      {"extensions", extensions_},
      {"t_start", 0.0},
      {"t_end", t_end},
      {"orifices", scene_.silo.geometry.orifices},
      {"fill",
       {{"settled", fill_result_.settled}, {"time", fill_result_.time}, {"steps", fill_result_.steps},
        {"ke_per_grain", fill_result_.ke_per_grain}, {"surface_height", fill_result_.surface_height},
        {"wall_s", fill_result_.wall_s}}},
      {"notes",
       {{"mean_vz", "time average of <-v_z> over non-wall grains with z > 0, sampled every output.sample_every"},
        {"flow_rate", "grains per tau per orifice over flow_window (first 10 % left out); error from 10 block means"}}},
  };
  summary.update(flow);
  summary["orifices_as_built"] = orifices_as_built(scene_);
  recorder_->efflux.flush();
  recorder_->events.flush();
  if (recorder_->passes.is_open()) recorder_->passes.flush();
  if (mixing_file_.is_open()) mixing_file_.flush();
  if (mixing_boxes_file_.is_open()) mixing_boxes_file_.flush();
  std::ofstream(path("summary.json")) << summary.dump(2) << "\n";
  checkpoint();  // phase "done": a --resume of a finished run only rewrites the summary
  log_ << fmt::format("jamix: discharged {:.1f} tau, mean drop {:.1f} d, {} grains left; {:.3g} grain-steps/s\n",
                      t_end, drop_, std::accumulate(silo_->exits().begin(), silo_->exits().end(), std::uint64_t{0}),
                      summary["grain_steps_per_s"].get<double>());
  std::string flows;
  for (std::size_t k = 0; k < flow["flow_rate"].size(); ++k)
    flows += fmt::format(" {}: {:.3f} +- {:.3f}", k + 1, flow["flow_rate"][k].get<double>(),
                         flow["flow_rate_err"][k].get<double>());
  log_ << "jamix: flow rate per orifice [grains/tau]" << flows << "\n";
  if (!ended_because_.empty()) log_ << "jamix: the run ended early: " << ended_because_ << "\n";
  if (recorder_->jams > 0) log_ << fmt::format("jamix: {} jams (events.jsonl; statistics: jamix jamstats {})\n", recorder_->jams, out_);
  log_ << fmt::format("jamix: wrote {}/summary.json, efflux.csv, events.jsonl{}{}{}\n", out_,
                      mixer_ ? (mixing_boxes_file_.is_open() ? ", mixing.csv, mixing_boxes.csv" : ", mixing.csv") : "",
                      recorder_->passes.is_open() ? ", passes.csv" : "",
                      scene_.observe.snapshots ? ", snapshots/, pictures/" : "");
}

void Runner::checkpoint() {
  dem::Checkpoint c;
  c.sections["world"] = dem::save_world(silo_->world());
  c.sections["silo"] = dem::save_silo_state(silo_->save_state());
  dem::ByteWriter layout;
  layout.put_vector(silo_->plug_ids());
  c.sections["layout"] = layout.bytes();
  nlohmann::json meta = {{"version", kCheckpointVersion},
                         {"phase", phase_},
                         {"scene", checkpoint_scene_.is_null() ? checkpoint_scene_key(scene_) : checkpoint_scene_},
                         {"fill",
                          {{"settled", fill_result_.settled}, {"time", fill_result_.time},
                           {"steps", fill_result_.steps}, {"ke_per_grain", fill_result_.ke_per_grain},
                           {"surface_height", fill_result_.surface_height}, {"wall_s", fill_wall_s_}}}};
  if (phase_ != "fill") {
    c.sections["mixing_initial"] = mixing_initial_.save();
    meta["runner"] = {{"drop", drop_},
                      {"vz_integral", vz_integral_},
                      {"last_sample_t", last_sample_t_},
                      {"samples", samples_},
                      {"next_mixing_k", next_mixing_k_},  // derived from last_sample_t on restore; kept for older binaries
                      {"last_mixing_row_t", last_mixing_row_t_},
                      {"next_snapshot_k", next_snapshot_k_},
                      {"next_picture_k", next_picture_k_},
                      {"next_jam_check_k", next_jam_check_k_},
                      {"next_surface_k", next_surface_k_},
                      {"jam_checks", jam_checks_},
                      {"arch_detections", arch_detections_},
                      {"jam_check_s", jam_check_s_},
                      {"ended_because", ended_because_},
                      {"extensions", extensions_},
                      {"wall_s", discharge_wall_s_},
                      {"grain_steps", discharge_grain_steps_},
                      {"time_split",
                       {{"from_wall_s", time_split_from_s_},
                        {"stepping_s", stepping_s_},
                        {"exit_stage_s", exit_stage_s_},
                        {"sampling_s", sampling_s_},
                        {"checkpoint_s", checkpoint_s_}}},
                      {"controller", controller_->save()},
                      {"recorder", recorder_->save()},
                      {"mixing_file", mixing_file_.is_open() ? mixing_file_.flush() : 0}};
    // Only when written: a run resumed from a checkpoint from before the file goes on without it.
    if (mixing_boxes_file_.is_open()) meta["runner"]["mixing_boxes_file"] = mixing_boxes_file_.flush();
  }
  set_checkpoint_meta(c, meta);
  c.write_atomic(path("checkpoint.jck"));
  last_checkpoint_ = Clock::now();
}

void Runner::resume() {
  const std::string file = path("checkpoint.jck");
  const dem::Checkpoint c = dem::Checkpoint::read(file);
  const auto meta = read_checkpoint_meta(c, "dem", kCheckpointVersion, scene_, out_, PlannedEnd::may_change);
  reading_checkpoint_meta(file, [&] { restore_from(c, meta, file); });
}

void Runner::restore_from(const dem::Checkpoint& c, const nlohmann::json& meta, const std::string& file) {
  const std::string phase = checkpoint_phase(meta, {"fill", "filled", "discharge", "done"}, file);
  dem::World world(world_def());
  dem::restore_world(world, c.at("world"));
  dem::ByteReader layout(c.at("layout"), "layout");
  layout_.plug_ids = layout.get_vector<std::int64_t>();
  silo_ = std::make_unique<dem::Silo>(std::move(world), scene_.silo, scene_.run, layout_, scene_.seed + 1);
  silo_->restore_state(dem::restore_silo_state(c.at("silo")));
  silo_->mutable_world().set_threads(config_.threads);
  phase_ = phase;
  const auto& f = meta.at("fill");
  fill_result_.settled = f.at("settled");
  fill_result_.time = f.at("time");
  fill_result_.steps = f.at("steps");
  fill_result_.ke_per_grain = f.at("ke_per_grain");
  fill_result_.surface_height = f.at("surface_height");
  fill_wall_s_ = f.at("wall_s");
  fill_result_.wall_s = fill_wall_s_;
  log_ << fmt::format("jamix: resuming {} from its checkpoint at t = {:.2f} tau ({} phase)\n", out_,
                      silo_->world().time(), phase_);
  if (phase_ == "fill") return;

  const auto& r = meta.at("runner");
  drop_ = r.at("drop");
  vz_integral_ = r.at("vz_integral");
  last_sample_t_ = r.at("last_sample_t");
  samples_ = r.at("samples");
  last_mixing_row_t_ = r.value("last_mixing_row_t", -1.0);  // older checkpoints: the end writes its row
  next_snapshot_k_ = r.at("next_snapshot_k");
  next_picture_k_ = r.at("next_picture_k");
  // The next mixing row, snapshot and picture are counted from where the run stands: for an unchanged
  // interval that is the count the checkpoint holds; [output] may change on --resume; and a finished run's
  // end row, which older binaries counted as a nominal one, does not make an extension skip the next.
  next_mixing_k_ = next_multiple(last_sample_t_, scene_.mixing.every);
  if (scene_.output.snapshot_every > 0.0) next_snapshot_k_ = next_multiple(last_sample_t_, scene_.output.snapshot_every);
  if (scene_.output.picture_every > 0.0) next_picture_k_ = next_multiple(last_sample_t_, scene_.output.picture_every);
  next_jam_check_k_ = r.at("next_jam_check_k");
  // Checkpoints from before the surface record: it starts at the next multiple.
  next_surface_k_ = r.value("next_surface_k", static_cast<long>(std::floor(last_sample_t_ / kSurfaceEvery)) + 1);
  jam_checks_ = r.at("jam_checks");
  arch_detections_ = r.at("arch_detections");
  jam_check_s_ = r.value("jam_check_s", 0.0);
  ended_because_ = r.at("ended_because");
  extensions_ = r.value("extensions", nlohmann::json::array());
  discharge_wall_s_ = r.at("wall_s");
  discharge_grain_steps_ = r.at("grain_steps");
  if (r.contains("time_split")) {
    const auto& ts = r.at("time_split");
    time_split_from_s_ = ts.at("from_wall_s");
    stepping_s_ = ts.at("stepping_s"), exit_stage_s_ = ts.at("exit_stage_s");
    sampling_s_ = ts.at("sampling_s"), checkpoint_s_ = ts.at("checkpoint_s");
  } else {
    time_split_from_s_ = discharge_wall_s_;  // a checkpoint from before the split: count from here on
  }

  take_planned_end(meta.at("scene"));  // before any output file is touched: it may refuse

  const int n = scene_.silo.geometry.orifices;
  controller_ = std::make_unique<Controller>(scene_.protocol);
  controller_->restore(r.at("controller"));
  if (scene_.observe.mixing) {
    mixing_initial_ = MixingReference::restore(c.at("mixing_initial"), n);
    mixer_ = mixing_initial_.meter(scene_);
  }
  // The output files last: they are cut back to the checkpoint only once every section has been read back.
  recorder_ = std::make_unique<Recorder>(n, records_passes(), jam_def());
  recorder_->restore(r.at("recorder"), out_);
  silo_->subscribe(recorder_.get());
  if (mixer_) mixing_file_.reopen(path("mixing.csv"), r.at("mixing_file"));
  // A checkpoint from before mixing_boxes.csv: the resumed run goes on without it.
  if (mixer_ && r.contains("mixing_boxes_file"))
    mixing_boxes_file_.reopen(path("mixing_boxes.csv"), r.at("mixing_boxes_file"));
}

// A resume may move the planned end further (a longer integration.drop or
// duration than the checkpoint's scene): the discharge goes on from where it
// stands, a finished one too, as if it had been planned that long. The
// trajectory is the longer run's; a finished run's outputs keep what its end
// wrote (the mixing row at that end, when it fell between rows). Shortening
// the end, or changing which key gives it, is refused: the run may be past it.
void Runner::take_planned_end(const nlohmann::json& checkpoint_scene) {
  struct End {
    std::string key;  // "drop", "duration", or "" (the protocol's own end)
    double value = 0.0;
  };
  const auto end_of = [](const nlohmann::json& scene) {
    const auto& i = scene.at("integration");
    if (i.contains("duration")) return End{"duration", i.at("duration").get<double>()};
    if (i.contains("drop")) return End{"drop", i.at("drop").get<double>()};
    return End{};
  };
  if (phase_ == "filled") return;  // nothing discharged yet: any end is a plan
  const End was = end_of(checkpoint_scene), now = end_of(checkpoint_scene_key(scene_));
  if (was.key == now.key && was.value == now.value) return;
  const auto name = [](const End& e) {
    return e.key.empty() ? std::string("the protocol's own end (no integration.drop or duration)")
                         : fmt::format("integration.{} = {:g} {}", e.key, e.value, e.key == "drop" ? "d" : "tau");
  };
  if (was.key != now.key)
    throw InputError(fmt::format("--resume: the run in {} was planned with {}; it cannot be resumed with {} (give "
                                 "the same key, longer, to extend it)",
                                 out_, name(was), name(now)));
  if (now.value < was.value)
    throw InputError(fmt::format("--resume: {} is shorter than the run's planned end in {}, {}: a resume may keep or "
                                 "extend the planned end, not shorten it",
                                 name(now), out_, name(was)));
  // A resume that does not extend keeps the checkpoint's planned end, so that the run can still be resumed
  // with the scene it was made with.
  if (!ended_because_.empty()) {
    log_ << fmt::format("jamix: the run in {} ended early ({}): {} does not extend it\n", out_, ended_because_,
                        name(now));
    checkpoint_scene_ = checkpoint_scene;
    return;
  }
  const double t = silo_->world().time();
  if (phase_ == "done" && (now.key == "drop" ? drop_ >= now.value : t + 1e-9 >= now.value)) {  // it ran past
    checkpoint_scene_ = checkpoint_scene;
    return;
  }
  log_ << fmt::format("jamix: extending the run in {} from {} to {} (at t = {:.2f} tau, mean drop {:.2f} d)\n", out_,
                      name(was), name(now), t, drop_);
  extensions_.push_back({{"at_time", t}, {"at_drop", drop_}, {"key", now.key}, {"from", was.value}, {"to", now.value}});
  if (phase_ == "done") phase_ = "discharge";
}

dem::Silo Runner::fill() {
  check_size();
  check_fill_cache();
  build_fresh();
  if (!load_fill_from_cache()) {
    try {
      fill_phase();
    } catch (const StoppedOnRequest&) {  // a fill for a study has no run folder to resume in
      throw SimulationError(fmt::format("stopped by signal {} during the fill", stop_requested()));
    }
  }
  return std::move(*silo_);
}

dem::Silo Runner::built() {
  check_size();
  build_fresh();
  return std::move(*silo_);
}

int Runner::run() {
  if (out_.empty()) throw InputError("--out DIR is required");
  check_size();
  // How long the run is planned to be, before hours of fill: a drop of 1e12 d used to run until killed, unannounced.
  log_ << fmt::format("jamix: {}: {}\n", scene_.name, describe_planned_discharge(scene_));
  require_writable_folder(out_, "--out");
  refuse_to_overwrite(out_, config_.resume, config_.overwrite);
  check_fill_cache();
  // Every check has passed: from here on the folder is the new run's.
  if (config_.overwrite && !config_.resume) clear_old_run(out_);
  if (config_.resume) {
    if (!fs::exists(path("checkpoint.jck")))
      throw InputError(fmt::format("--resume: no checkpoint in {} (start without --resume)", out_));
    resume();
  } else {
    build_fresh();
    if (load_fill_from_cache()) phase_ = "filled";
  }
  if (phase_ == "fill") {
    try {
      fill_phase();
    } catch (const StoppedOnRequest&) {
      return stopped("fill");
    }
    phase_ = "filled";
  }
  if (phase_ == "filled") {
    begin_discharge();
    checkpoint();
  }
  if (phase_ == "discharge" && !discharge_phase()) return stopped("discharge");
  finish();
  return 0;
}

int Runner::stopped(const char* phase) {
  if (const int signal = stop_requested())
    log_ << fmt::format("jamix: stopped by signal {} in the {} at t = {:.2f} tau; checkpointed in {}: continue with "
                        "the same command and --resume\n",
                        signal, phase, silo_->world().time(), out_);
  return 4;
}

}  // namespace

int run_scene(const Scene& scene, const RunConfig& config, std::ostream& log) {
  Runner runner(scene, config, log);
  return runner.run();
}

dem::Silo filled_silo(const Scene& scene, const RunConfig& config, std::ostream& log) {
  RunConfig c = config;
  if (c.out.empty()) c.out = ".";
  Runner runner(scene, c, log);
  return runner.fill();
}

dem::Silo built_silo(const Scene& scene, const RunConfig& config, std::ostream& log) {
  RunConfig c = config;
  if (c.out.empty()) c.out = ".";
  Runner runner(scene, c, log);
  return runner.built();
}

}  // namespace jamix::study
