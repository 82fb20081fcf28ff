#include "jamix/study/run/scene.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <set>
#include <sstream>
#include <toml++/toml.h>

#include "jamix/dem/errors.hpp"
#include "jamix/dem/neighbor_list.hpp"
#include "jamix/dem/particles.hpp"
#include "jamix/dem/time_step.hpp"
#include "jamix/study/analysis/mixing.hpp"
#include "jamix/study/run/fidelity_levels.hpp"
#include "jamix/study/run/size_estimate.hpp"

namespace jamix::study {

namespace {

constexpr int kMaxInt = std::numeric_limits<int>::max();

#include "quickstart_scene.inc"  // kQuickstartToml: scenes/quickstart.toml, embedded by CMake

// What may appear where: the single list the parser, the suggestions and the
// docs (docs/scenes.md) follow.
const std::vector<std::pair<std::string, std::vector<std::string>>>& schema() {
  static const std::vector<std::pair<std::string, std::vector<std::string>>> s = {
      {"", {"seed", "name", "fidelity", "fidelity_table"}},
      {"silo", {"orifices", "orifice_width", "spacing", "edge", "thickness", "band_layout", "fill_height", "feed", "feed_color", "exit_depth",
                "reinsert", "settle_search", "floor", "floor_spacing"}},
      {"particles", {"polydispersity"}},
      {"contact", {"kn", "gamma_n", "gamma_t", "mu", "kt_over_kn", "dampflag"}},
      {"integration", {"dt", "steps_per_collision", "duration", "drop", "skin"}},
      {"protocol", {"kind", "T", "switch_orifices", "switches", "schedule"}},
      {"fill", {"ke_threshold", "max_time"}},
      {"valve", {"width", "height"}},
      {"output", {"snapshot_every", "picture_every", "checkpoint_every", "sample_every", "picture_width"}},
      {"mixing", {"heights", "box_height", "box_width", "every"}},
      {"jamming", {"jam_time", "settled_kinetic_energy", "check_every", "stop_when_all_jammed", "warmup"}},
      {"observe", {"flow", "events", "mixing", "passes", "snapshots", "tolerance"}},
      {"kinematic", {"diffusion_length", "grain_diffusion", "flow_rate", "grains_per_area", "markov_rates", "dt", "cell"}},
  };
  return s;
}

std::string suggestion(const std::string& word, const std::vector<std::string>& candidates) {
  std::string best;
  int best_d = 1 << 30;
  for (const auto& c : candidates) {
    const int d = edit_distance(word, c);
    if (d < best_d) best_d = d, best = c;
  }
  if (best.empty() || best_d > std::max<int>(2, static_cast<int>(word.size()) / 3)) return "";
  return best;
}

std::string where(const std::string& source, const toml::node& n) {
  const auto& src = n.source();
  return src.begin.line ? fmt::format("{}:{}: ", source, src.begin.line) : fmt::format("{}: ", source);
}

std::string show(const toml::node& n) {
  if (n.is_string()) return '"' + n.as_string()->get() + '"';
  if (n.is_table()) return "a table";
  if (const toml::array* a = n.as_array()) {  // short arrays as written, so the message shows the value
    if (a->size() > 8) return fmt::format("an array of {} values", a->size());
    std::string out;
    for (const toml::node& e : *a) out += (out.empty() ? "" : ", ") + show(e);
    return "[" + out + "]";
  }
  if (n.is_boolean()) return n.as_boolean()->get() ? "true" : "false";
  if (n.is_integer()) return std::to_string(n.as_integer()->get());
  if (n.is_floating_point()) return fmt::format("{}", n.as_floating_point()->get());
  return "a date/time";
}

/// Reads the keys of one section, remembering which were used so the rest
/// can be reported as unknown.
class Section {
 public:
  Section(const toml::table* t, std::string name, const std::string& source)
      : table_(t), name_(std::move(name)), source_(source) {}

  std::string key_name(const std::string& key) const { return name_.empty() ? key : name_ + "." + key; }

  const toml::node* find(const std::string& key) {
    used_.insert(key);
    return table_ ? table_->get(key) : nullptr;
  }

  [[noreturn]] void fail(const toml::node& n, const std::string& key, const std::string& allowed) const {
    throw InputError(fmt::format("{}{} = {}: {}", where(source_, n), key_name(key), show(n), allowed));
  }

  double number(const std::string& key, double def, const std::string& allowed) {
    const toml::node* n = find(key);
    if (!n) return def;
    if (auto v = n->value<double>(); v && (n->is_floating_point() || n->is_integer()) && std::isfinite(*v)) return *v;
    fail(*n, key, "must be a number; " + allowed);
  }
  std::optional<double> optional_number(const std::string& key, const std::string& allowed) {
    const toml::node* n = find(key);
    if (!n) return std::nullopt;
    used_.erase(key);
    return number(key, 0.0, allowed);
  }
  std::int64_t integer(const std::string& key, std::int64_t def, const std::string& allowed) {
    const toml::node* n = find(key);
    if (!n) return def;
    if (n->is_integer()) return n->as_integer()->get();
    fail(*n, key, "must be a whole number; " + allowed);
  }
  /// A whole number in [lo, hi], checked before it is narrowed to int (a
  /// TOML integer is 64 bits: 4294967298 orifices used to wrap to 2).
  int whole_number(const std::string& key, int def, int lo, int hi, const std::string& allowed) {
    const toml::node* n = find(key);
    if (!n) return def;
    if (n->is_integer())
      if (const std::int64_t v = n->as_integer()->get(); v >= lo && v <= hi) return static_cast<int>(v);
    fail(*n, key, fmt::format("must be a whole number in [{}, {}]; {}", lo, hi, allowed));
  }
  /// An array of whole numbers, each in [lo, hi] (a fraction is an error, never truncated).
  std::vector<int> whole_numbers(const std::string& key, std::vector<int> def, int lo, int hi,
                                 const std::string& allowed) {
    const toml::node* n = find(key);
    if (!n) return def;
    const std::string what = fmt::format("must be an array of whole numbers in [{}, {}]; {}", lo, hi, allowed);
    const toml::array* a = n->as_array();
    if (!a) fail(*n, key, what);
    std::vector<int> out;
    for (const toml::node& e : *a) {
      if (!e.is_integer() || e.as_integer()->get() < lo || e.as_integer()->get() > hi) fail(*n, key, what);
      out.push_back(static_cast<int>(e.as_integer()->get()));
    }
    return out;
  }
  /// Fails on `key` as the file gives it unless `ok` (a value read with the
  /// other getters that is of the right type but means nothing).
  void require(const std::string& key, bool ok, const std::string& allowed) const {
    if (ok || !table_) return;
    if (const toml::node* n = table_->get(key)) fail(*n, key, allowed);
  }
  bool boolean(const std::string& key, bool def) {
    const toml::node* n = find(key);
    if (!n) return def;
    if (n->is_boolean()) return n->as_boolean()->get();
    fail(*n, key, "must be true or false");
  }
  std::string choice(const std::string& key, const std::string& def, const std::vector<std::string>& allowed) {
    const toml::node* n = find(key);
    if (!n) return def;
    std::string list;
    for (const auto& a : allowed) list += (list.empty() ? "\"" : ", \"") + a + "\"";
    if (!n->is_string()) fail(*n, key, "must be one of " + list);
    const std::string v = n->as_string()->get();
    if (std::find(allowed.begin(), allowed.end(), v) != allowed.end()) return v;
    const std::string near = suggestion(v, allowed);
    fail(*n, key, "must be one of " + list + (near.empty() ? "" : fmt::format(" (did you mean \"{}\"?)", near)));
  }
  std::vector<double> numbers(const std::string& key, std::vector<double> def, const std::string& allowed) {
    const toml::node* n = find(key);
    if (!n) return def;
    const toml::array* a = n->as_array();
    if (!a) fail(*n, key, "must be an array of numbers, e.g. [4, 6, 8]");
    std::vector<double> out;
    for (const toml::node& e : *a) {
      auto v = e.value<double>();
      if (!v || !(e.is_floating_point() || e.is_integer()) || !std::isfinite(*v))
        fail(*n, key, "must be an array of numbers; " + allowed);
      out.push_back(*v);
    }
    return out;
  }
  /// A file named by the scene, relative to the scene file's folder; "" when absent.
  std::string path(const std::string& key, const std::string& allowed) {
    const toml::node* n = find(key);
    if (!n) return "";
    if (!n->is_string()) fail(*n, key, allowed);
    std::filesystem::path p(n->as_string()->get());
    if (p.is_relative() && source_.rfind("built-in:", 0) != 0) p = std::filesystem::path(source_).parent_path() / p;
    return p.lexically_normal().string();
  }
  const toml::array* array(const std::string& key) {
    const toml::node* n = find(key);
    if (!n) return nullptr;
    if (!n->is_array()) fail(*n, key, "must be an array");
    return n->as_array();
  }

  /// Unknown keys: an error naming the key and the nearest valid one.
  void finish(const std::vector<std::string>& known) const {
    if (!table_) return;
    for (const auto& [k, node] : *table_) {
      const std::string key(k.str());
      if (used_.count(key)) continue;
      if (name_.empty() && node.is_table()) continue;  // sections are checked by the caller
      const std::string near = suggestion(key, known);
      throw InputError(fmt::format("{}unknown key '{}'{}; allowed in {}: {}", where(source_, node), key_name(key),
                                   near.empty() ? "" : fmt::format(" (did you mean '{}'?)", key_name(near)),
                                   name_.empty() ? "the top level" : "[" + name_ + "]", fmt::join(known, ", ")));
    }
  }

 private:
  const toml::table* table_;
  std::string name_;
  const std::string& source_;
  std::set<std::string> used_;
};

/// A switch that moved to [observe]: one concept, one name.
void moved_switch(Section& t, const std::string& key, const std::string& now) {
  if (const toml::node* n = t.find(key))
    throw InputError(fmt::format("{}{} = {}: this switch is now {} (a scene says in [observe] what it observes)",
                                 "", t.key_name(key), show(*n), now));
}

const std::vector<std::string>& keys_of(const std::string& section) {
  for (const auto& [name, keys] : schema())
    if (name == section) return keys;
  static const std::vector<std::string> none;
  return none;
}

std::uint64_t fnv1a(const std::string& s) {
  std::uint64_t h = 1469598103934665603ull;
  for (unsigned char c : s) h = (h ^ c) * 1099511628211ull;
  return h;
}

}  // namespace

int edit_distance(const std::string& a, const std::string& b) {
  std::vector<int> prev(b.size() + 1), cur(b.size() + 1);
  for (std::size_t j = 0; j <= b.size(); ++j) prev[j] = static_cast<int>(j);
  for (std::size_t i = 1; i <= a.size(); ++i) {
    cur[0] = static_cast<int>(i);
    for (std::size_t j = 1; j <= b.size(); ++j)
      cur[j] = std::min({prev[j] + 1, cur[j - 1] + 1, prev[j - 1] + (a[i - 1] == b[j - 1] ? 0 : 1)});
    std::swap(prev, cur);
  }
  return prev[b.size()];
}

const char* protocol_name(ProtocolKind k) {
  switch (k) {
    case ProtocolKind::Open: return "open";
    case ProtocolKind::Controlled: return "controlled";
    case ProtocolKind::Random: return "random";
    case ProtocolKind::Schedule: return "schedule";
  }
  return "?";
}

Scene parse_scene(const std::string& text, const std::string& source, const std::vector<std::string>& overrides,
                  SceneUse use) {
  toml::table root;
  try {
    root = toml::parse(text, source);
  } catch (const toml::parse_error& e) {
    throw InputError(fmt::format("{}:{}:{}: not valid TOML: {}", source, e.source().begin.line,
                                 e.source().begin.column, e.description()));
  }
  std::vector<std::string> set_paths;  // the keys --set has given so far
  for (const std::string& o : overrides) {
    const auto eq = o.find('=');
    if (eq == std::string::npos || eq == 0)
      throw InputError(fmt::format("--set {}: expected section.key=value, e.g. --set silo.orifice_width=4", o));
    const std::string path = o.substr(0, eq);
    toml::table value;
    try {
      value = toml::parse("v = " + o.substr(eq + 1));
    } catch (const toml::parse_error& e) {
      throw InputError(fmt::format("--set {}: the value is not valid TOML ({}); strings need quotes, e.g. "
                                   "silo.feed='\"none\"'",
                                   o, e.description()));
    }
    const auto dot = path.find('.');
    toml::table* target = &root;
    std::string key = path;
    if (dot != std::string::npos) {
      const std::string section = path.substr(0, dot);
      key = path.substr(dot + 1);
      if (!root.contains(section)) root.insert(section, toml::table{});
      target = root[section].as_table();
      if (!target) throw InputError(fmt::format("--set {}: '{}' is not a section", o, section));
    }
    target->insert_or_assign(key, *value["v"].node());
    set_paths.push_back(path);
    // integration.duration and integration.drop are alternatives: --set of
    // one replaces the other as the file gives it (both from --set stays an error).
    for (const auto& [given, other] : {std::pair{"integration.duration", "integration.drop"},
                                       std::pair{"integration.drop", "integration.duration"}})
      if (path == given && std::find(set_paths.begin(), set_paths.end(), other) == set_paths.end())
        target->erase(std::string(other).substr(std::string("integration.").size()));
  }
  Scene s;
  s.source = source;
  s.name = std::filesystem::path(source).stem().string();

  // Unknown sections first, with a suggestion.
  std::vector<std::string> sections;
  for (const auto& [name, keys] : schema())
    if (!name.empty()) sections.push_back(name);
  for (const auto& [k, node] : root) {
    if (!node.is_table()) continue;
    const std::string name(k.str());
    if (std::find(sections.begin(), sections.end(), name) == sections.end()) {
      const std::string near = suggestion(name, sections);
      throw InputError(fmt::format("{}unknown section [{}]{}; sections: {}", where(source, node), name,
                                   near.empty() ? "" : fmt::format(" (did you mean [{}]?)", near),
                                   fmt::join(sections, ", ")));
    }
  }

  Section top(&root, "", source);
  const std::int64_t seed = top.integer("seed", 1, "the random seed (>= 0)");
  if (seed < 0) throw InputError(fmt::format("{}: seed = {}: must be >= 0", source, seed));
  s.seed = static_cast<std::uint64_t>(seed);
  if (const toml::node* n = top.find("name")) {
    if (!n->is_string()) top.fail(*n, "name", "must be a string");
    s.name = n->as_string()->get();
  }
  {
    std::vector<std::string> allowed{"scene", "auto"};
    for (const FidelityLevel& l : fidelity_levels()) allowed.push_back(l.name);
    s.fidelity = top.choice("fidelity", s.fidelity, allowed);
  }
  s.fidelity_table = top.path("fidelity_table", "must be a path to a fidelity.json written by jamix fidelity");
  top.finish(keys_of(""));

  auto section = [&](const char* name) { return Section(root[name].as_table(), name, source); };

  {
    Section t = section("silo");
    auto& g = s.silo.geometry;
    g.orifices = t.whole_number("orifices", g.orifices, 1, kMaxInt, "number of exit orifices (paper: 5)");
    g.orifice_width = t.number("orifice_width", g.orifice_width, "orifice width D in d (paper: 3 or 2)");
    g.spacing = t.number("spacing", g.spacing, "centre-to-centre orifice spacing w in d (paper: 15)");
    g.edge = t.number("edge", g.edge, "wall to nearest orifice centre in d (paper: 22.5 or 7.5)");
    g.thickness = t.number("thickness", g.thickness, "periodic depth in d, 0 for 2D disks (paper: 3)");
    g.band_layout = *dem::band_layout_from_name(  // choice() admits only the names
        t.choice("band_layout", dem::band_layout_name(g.band_layout),
                 {dem::band_layout_name(dem::BandLayout::Contiguous), dem::band_layout_name(dem::BandLayout::Centered)}));
    s.silo.fill_height = t.number("fill_height", s.silo.fill_height, "settled fill height H in d (paper: 160)");
    const std::string floor = t.choice("floor", "clear-gap", {"clear-gap", "lattice"});
    s.silo.floor = floor == "lattice" ? dem::FloorKind::Lattice : dem::FloorKind::ClearGap;
    s.silo.floor_spacing = t.number("floor_spacing", s.silo.floor_spacing,
                                    "lattice floor: centre spacing of its grains in d, 0 = the largest diameter");
    const std::string feed = t.choice("feed", "single-pass", {"single-pass", "multipass", "none"});
    s.run.feed = feed == "multipass" ? dem::FeedMode::Multipass
                 : feed == "none"    ? dem::FeedMode::None
                                     : dem::FeedMode::SinglePass;
    if (const toml::node* n = t.find("feed_color")) {
      if (s.run.feed != dem::FeedMode::SinglePass)
        t.fail(*n, "feed_color", "is a rule of the single-pass feed (silo.feed = \"single-pass\")");
      const std::string rule = t.choice("feed_color", "leaver", {"leaver", "orifice", "lowest"});
      s.run.feed_color = rule == "orifice" ? dem::FeedColor::Orifice
                         : rule == "lowest" ? dem::FeedColor::Lowest
                                            : dem::FeedColor::Leaver;
    }
    s.run.exit_depth = t.number("exit_depth", s.run.exit_depth, "depth below the floor top at which a grain has left");
    s.run.settle_search = t.number("settle_search", s.run.settle_search,
                                   "distance [d] within which a (re)inserted grain settles into the lowest spot");
    s.run.reinsert = t.choice("reinsert", "surface", {"surface", "fall"}) == "fall" ? dem::Reinsert::Fall
                                                                                   : dem::Reinsert::Surface;
    t.finish(keys_of("silo"));
  }
  {
    Section t = section("particles");
    s.silo.polydispersity = t.number("polydispersity", s.silo.polydispersity, "diameters uniform in [1-p, 1+p] d");
    t.finish(keys_of("particles"));
  }
  {
    Section t = section("contact");
    auto& c = s.contact;
    c.kn = t.number("kn", c.kn, "normal stiffness in m g / d (paper: 2e6)");
    c.gamma_n = t.number("gamma_n", c.gamma_n, "normal damping in 1/tau (paper: 50)");
    c.gamma_t = t.number("gamma_t", c.gamma_t, "tangential damping in 1/tau (paper: 0)");
    c.mu = t.number("mu", c.mu, "friction coefficient (paper: 0.5)");
    c.kt_over_kn = t.number("kt_over_kn", c.kt_over_kn, "tangential over normal stiffness (usual: 2/7)");
    c.dampflag = t.boolean("dampflag", c.dampflag);
    t.finish(keys_of("contact"));
  }
  {
    Section t = section("integration");
    if (const toml::node* n = t.find("dt")) {
      if (n->is_string()) {
        if (n->as_string()->get() != "auto") t.fail(*n, "dt", "must be \"auto\" or a positive number in tau");
      } else if (auto v = n->value<double>(); v && (n->is_floating_point() || n->is_integer())) {
        if (!(*v > 0.0) || !std::isfinite(*v)) t.fail(*n, "dt", "must be \"auto\" or a positive number in tau");
        s.dt = *v;
      } else {
        t.fail(*n, "dt", "must be \"auto\" or a positive number in tau");
      }
    }
    if (const toml::node* n = t.find("steps_per_collision")) {
      if (s.dt)
        t.fail(*n, "steps_per_collision",
               "sets the \"auto\" step (t_c / steps_per_collision); it cannot be given with a numeric dt");
      s.steps_per_collision = t.number("steps_per_collision", s.steps_per_collision,
                                       "steps per collision time of the lightest pair, for dt = \"auto\"");
    }
    s.duration = t.optional_number("duration", "tau of discharge after the fill");
    s.drop = t.optional_number("drop", "mean drop <v_z> t / d after the fill");
    s.skin = t.number("skin", s.skin, "Verlet skin in d");
    if (s.duration && s.drop)
      throw InputError(fmt::format("{}: integration.duration and integration.drop are both set: give one of them",
                                   source));
    if (s.duration && !(*s.duration >= 0.0))
      throw InputError(fmt::format("{}: integration.duration = {}: must be >= 0 tau", source, *s.duration));
    if (s.drop && !(*s.drop >= 0.0))
      throw InputError(fmt::format("{}: integration.drop = {}: must be >= 0 d", source, *s.drop));
    t.finish(keys_of("integration"));
  }
  {
    Section t = section("protocol");
    const std::string kind = t.choice("kind", "open", {"open", "controlled", "random", "schedule"});
    s.protocol.kind = kind == "controlled" ? ProtocolKind::Controlled
                      : kind == "random"   ? ProtocolKind::Random
                      : kind == "schedule" ? ProtocolKind::Schedule
                                           : ProtocolKind::Open;
    s.protocol.T = t.number("T", s.protocol.T, "mean drop between switches in d (paper: 0 to 38.4)");
    s.protocol.switch_orifices =
        t.whole_numbers("switch_orifices", s.protocol.switch_orifices, 1, kMaxInt, "orifice numbers counted from 1");
    t.require("switch_orifices",
              s.protocol.switch_orifices.size() != 2 || s.protocol.switch_orifices[0] != s.protocol.switch_orifices[1],
              "must name two different orifices, closed in turn (paper: [2, 4])");
    s.protocol.switches = t.whole_number("switches", s.protocol.switches, 1, kMaxInt, "switchings (paper: 14)");
    if (const toml::array* a = t.array("schedule")) {
      for (const toml::node& e : *a) {
        const toml::table* row = e.as_table();
        if (!row) t.fail(e, "schedule", "each entry must be a table like {time = 10, orifice = 2, action = \"close\"}");
        Section r(row, "protocol.schedule", source);
        ScheduleEntry entry;
        entry.time = r.optional_number("time", "tau after the start of the discharge");
        entry.drop = r.optional_number("drop", "mean drop in d");
        r.require("time", !entry.time || *entry.time >= 0.0, "must be >= 0 (tau after the start of the discharge)");
        r.require("drop", !entry.drop || *entry.drop >= 0.0, "must be >= 0 (d of mean drop since the start of the discharge)");
        entry.orifice = r.whole_number("orifice", 0, 1, kMaxInt, "orifice counted from 1");
        entry.open = r.choice("action", "close", {"open", "close"}) == "open";
        if (!entry.time == !entry.drop)
          throw InputError(fmt::format("{}protocol.schedule entry needs exactly one of 'time' or 'drop'", where(source, e)));
        r.finish({"time", "drop", "orifice", "action"});
        s.protocol.schedule.push_back(entry);
      }
    }
    t.finish(keys_of("protocol"));
  }
  {
    Section t = section("fill");
    s.fill.ke_threshold = t.number("ke_threshold", s.fill.ke_threshold, "kinetic energy per grain in m g d (paper: 1e-8)");
    s.fill.max_time = t.number("max_time", s.fill.max_time, "longest settling time in tau");
    t.finish(keys_of("fill"));
  }
  {
    Section t = section("valve");
    s.run.valve.width = t.number("width", s.run.valve.width, "frozen region width in d (0 = orifice width)");
    s.run.valve.height = t.number("height", s.run.valve.height, "frozen region height in d (paper: 5)");
    t.finish(keys_of("valve"));
  }
  {
    Section t = section("output");
    auto& o = s.output;
    o.snapshot_every = t.number("snapshot_every", o.snapshot_every, "tau between dumps (0 = first and last)");
    o.picture_every = t.number("picture_every", o.picture_every, "tau between PNG pictures (0 = first and last)");
    o.checkpoint_every = t.number("checkpoint_every", o.checkpoint_every, "wall-clock seconds between checkpoints");
    t.require("snapshot_every", o.snapshot_every >= 0.0, "must be >= 0 tau between dumps (0 = first and last only)");
    t.require("picture_every", o.picture_every >= 0.0, "must be >= 0 tau between pictures (0 = first and last only)");
    // 0 would write (and fsync) a checkpoint at every sample, a negative value means nothing.
    t.require("checkpoint_every", o.checkpoint_every > 0.0, "must be > 0 wall-clock seconds between checkpoints");
    o.sample_every = t.number("sample_every", o.sample_every, "tau between samples of the mean drop");
    o.picture_width = t.whole_number("picture_width", o.picture_width, 100, 8000, "pixels");
    t.finish(keys_of("output"));
  }
  {
    Section t = section("mixing");
    auto& m = s.mixing;
    moved_switch(t, "enabled", "observe.mixing");
    m.heights = t.numbers("heights", m.heights, "box centre heights in d (paper: 4, 6, 8, 30, 110)");
    m.box_height = t.number("box_height", m.box_height, "box height h in d (paper: 4)");
    m.box_width = t.number("box_width", m.box_width, "box width l in d (paper: 18)");
    m.every = t.number("every", m.every, "tau between rows of mixing.csv");
    t.finish(keys_of("mixing"));
  }
  {
    Section t = section("jamming");
    auto& j = s.jamming;
    moved_switch(t, "enabled", "observe.events");
    j.jam_time = t.number("jam_time", j.jam_time, "quiet time in tau before a blocked orifice counts as jammed");
    j.settled_kinetic_energy =
        t.number("settled_kinetic_energy", j.settled_kinetic_energy, "mean kinetic energy per grain in m g d");
    j.check_every = t.number("check_every", j.check_every, "tau between arch checks of quiet orifices");
    j.stop_when_all_jammed = t.boolean("stop_when_all_jammed", j.stop_when_all_jammed);
    j.warmup = t.number("warmup", j.warmup, "tau after the discharge starts before jam statistics begin");
    t.finish(keys_of("jamming"));
  }
  {
    Section t = section("observe");
    auto& o = s.observe;
    o.flow = t.boolean("flow", o.flow);
    o.events = t.boolean("events", o.events);
    o.mixing = t.boolean("mixing", o.mixing);
    o.passes = t.boolean("passes", o.passes);
    o.snapshots = t.boolean("snapshots", o.snapshots);
    if (const toml::node* n = t.find("tolerance")) {
      const toml::table* tol = n->as_table();
      if (!tol) t.fail(*n, "tolerance", "must be a table, e.g. [observe.tolerance] flow_rate = 0.05");
      Section r(tol, "observe.tolerance", source);
      for (const std::string& name : fidelity_observables())
        if (auto v = r.optional_number(name, "the largest error tolerated (>= 0), in the observable's unit")) {
          if (!(*v >= 0.0))
            throw InputError(fmt::format("{}: observe.tolerance.{} = {}: must be >= 0", source, name, *v));
          o.tolerance.emplace_back(name, *v);
        }
      r.finish(fidelity_observables());
    }
    t.finish(keys_of("observe"));
  }
  {
    Section t = section("kinematic");
    auto& k = s.kinematic;
    k.diffusion_length = t.number("diffusion_length", k.diffusion_length, "B in d (Nedderman & Tuzun: 2 to 3 d)");
    k.grain_diffusion = t.number("grain_diffusion", k.grain_diffusion, "b_p in d, <dx^2> = 2 b_p |dz|");
    k.flow_rate = t.numbers("flow_rate", k.flow_rate, "grains per tau per orifice while flowing");
    k.grains_per_area = t.number("grains_per_area", k.grains_per_area, "grains per d^2 of the x-z plane (0 = estimate)");
    k.markov_rates = t.path("markov_rates", "must be a path to a markov_rates.json written by jamix jamstats");
    k.dt = t.number("dt", k.dt, "time step in tau");
    k.cell = t.number("cell", k.cell, "velocity grid spacing in d");
    t.finish(keys_of("kinematic"));
  }
  if (use == SceneUse::Run)
    s.validate();
  else
    s.validate_silo();
  return s;
}

void Scene::validate_silo() const {
  // The grain count first: every later check (mixing boxes per orifice, a
  // lattice floor's grains) costs in proportion to the silo's size.
  silo.geometry.validate(silo.largest_diameter());
  if (const SizeEstimate size = estimate_size(*this); size.grains() > static_cast<double>(dem::NeighborList::kMaxGrains))
    throw InputError(fmt::format(
        "the silo ({} orifices, L = {} d, thickness {} d, fill_height {} d) would hold about {:.3g} grains; the engine "
        "holds at most {} (its neighbour list indexes grains in 28 bits): make it smaller (silo.fill_height, "
        "silo.orifices, silo.spacing, silo.thickness)",
        silo.geometry.orifices, silo.geometry.width(), silo.geometry.thickness, silo.fill_height, size.grains(),
        dem::NeighborList::kMaxGrains));
  silo.validate();
}

void Scene::validate() const {
  validate_silo();
  run.validate();
  contact.validate();
  fill.validate();
  if (!(skin > 0.0)) throw InputError(fmt::format("integration.skin = {} d: must be positive", skin));
  const int n = silo.geometry.orifices;
  auto check_orifice = [&](int k, const char* key) {
    if (k < 1 || k > n)
      throw InputError(fmt::format("{} names orifice {}: the silo has orifices 1 to {}", key, k, n));
  };
  if (protocol.kind == ProtocolKind::Controlled) {
    if (!(protocol.T >= 0.0)) throw InputError(fmt::format("protocol.T = {}: must be >= 0 d", protocol.T));
    if (protocol.switch_orifices.size() != 2)
      throw InputError(fmt::format("protocol.switch_orifices has {} entries: the controlled mechanism alternates "
                                   "exactly two orifices (paper: [2, 4])",
                                   protocol.switch_orifices.size()));
    for (int k : protocol.switch_orifices) check_orifice(k, "protocol.switch_orifices");
    if (protocol.switches < 1) throw InputError(fmt::format("protocol.switches = {}: must be >= 1", protocol.switches));
    if (protocol.T == 0.0 && !duration && !drop)
      throw InputError("protocol.T = 0 never switches: give integration.duration or integration.drop");
  }
  if (protocol.kind == ProtocolKind::Schedule) {
    if (protocol.schedule.empty()) throw InputError("protocol.kind = \"schedule\" needs protocol.schedule entries");
    for (const auto& e : protocol.schedule) check_orifice(e.orifice, "protocol.schedule");
  }
  if (protocol.kind != ProtocolKind::Controlled && !duration && !drop)
    throw InputError(fmt::format("integration: give duration (tau) or drop (d) for how long to discharge; protocol "
                                 "\"{}\" has no natural end",
                                 protocol_name(protocol.kind)));
  if (observe.mixing) {
    if (mixing.heights.empty())
      throw InputError("mixing.heights is empty: give at least one height or observe.mixing = false");
    // The mixing meter's own checks (box sizes, at least 2 orifices), run here: before the fill, not hours after it.
    mixing_boxes(MixingMeterDef{mixing.heights, mixing.box_height, mixing.box_width}, silo.geometry);
    for (double h : mixing.heights)
      if (!(h > 0.5 * mixing.box_height) || h + 0.5 * mixing.box_height > silo.fill_height)
        throw InputError(fmt::format("mixing.heights contains {} d: a box of height {} d must lie between the floor "
                                     "and the fill height {} d",
                                     h, mixing.box_height, silo.fill_height));
    if (!(mixing.every > 0.0)) throw InputError(fmt::format("mixing.every = {}: must be positive", mixing.every));
  }
  if (!(jamming.jam_time > 0.0))
    throw InputError(fmt::format("jamming.jam_time = {}: must be positive (tau)", jamming.jam_time));
  if (!(jamming.settled_kinetic_energy >= 0.0))
    throw InputError(fmt::format("jamming.settled_kinetic_energy = {}: must be >= 0", jamming.settled_kinetic_energy));
  if (!(jamming.check_every > 0.0))
    throw InputError(fmt::format("jamming.check_every = {}: must be positive (tau)", jamming.check_every));
  if (!(jamming.warmup >= 0.0))
    throw InputError(fmt::format("jamming.warmup = {}: must be >= 0 (tau)", jamming.warmup));
  if (!(output.sample_every > 0.0))
    throw InputError(fmt::format("output.sample_every = {}: must be positive", output.sample_every));
  if (output.picture_width < 100 || output.picture_width > 8000)
    throw InputError(fmt::format("output.picture_width = {}: must lie in [100, 8000] px", output.picture_width));
  // Below 5 steps per collision the two-body errors pass 2 % (docs/performance.md, "The time step").
  if (!(steps_per_collision >= 5.0 && steps_per_collision <= 10000.0))
    throw InputError(fmt::format("integration.steps_per_collision = {}: must lie in [5, 10000] (default {})",
                                 steps_per_collision, dem::kDefaultStepsPerCollision));
  if (dt) {
    const double m = dem::grain_mass(silo.smallest_diameter(), silo.geometry.is_2d() ? dem::Dimension::Two : dem::Dimension::Three);
    const double bound = dem::stability_bound(contact, m, dem::inertia_factor(silo.geometry.is_2d() ? dem::Dimension::Two : dem::Dimension::Three));
    if (*dt > bound)
      throw InputError(fmt::format(
          "integration.dt = {} tau exceeds the stability bound {:.4g} tau for k_n = {} and the lightest grain "
          "(diameter {} d, mass {:.4g} m); use a smaller dt or \"auto\" ({:.4g} tau)",
          *dt, bound, contact.kn, silo.smallest_diameter(), m, dem::auto_time_step(contact, m)));
  }
}

double Scene::time_step() const {
  if (dt) return *dt;
  const auto dim = silo.geometry.is_2d() ? dem::Dimension::Two : dem::Dimension::Three;
  return dem::auto_time_step(contact, dem::grain_mass(silo.smallest_diameter(), dim), steps_per_collision);
}

nlohmann::json Scene::to_json() const {
  const auto& g = silo.geometry;
  nlohmann::json schedule = nlohmann::json::array();
  for (const auto& e : protocol.schedule) {
    nlohmann::json j = {{"orifice", e.orifice}, {"action", e.open ? "open" : "close"}};
    if (e.time) j["time"] = *e.time;
    if (e.drop) j["drop"] = *e.drop;
    schedule.push_back(j);
  }
  nlohmann::json j = {
      {"source", source},
      {"name", name},
      {"seed", seed},
      {"silo",
       {{"orifices", g.orifices}, {"orifice_width", g.orifice_width}, {"spacing", g.spacing}, {"edge", g.edge},
        {"thickness", g.thickness}, {"width", g.width()}, {"fill_height", silo.fill_height},
        {"floor", dem::floor_kind_name(silo.floor)}, {"floor_spacing", silo.floor_spacing},
        {"feed", dem::feed_mode_name(run.feed)}, {"exit_depth", run.exit_depth},
        {"reinsert", run.reinsert == dem::Reinsert::Fall ? "fall" : "surface"}, {"settle_search", run.settle_search}}},
      {"particles", {{"polydispersity", silo.polydispersity}}},
      {"contact",
       {{"kn", contact.kn}, {"gamma_n", contact.gamma_n}, {"gamma_t", contact.gamma_t}, {"mu", contact.mu},
        {"kt_over_kn", contact.kt_over_kn}, {"dampflag", contact.dampflag}}},
      {"integration", {{"dt", time_step()}, {"dt_auto", !dt.has_value()}, {"skin", skin}}},
      {"protocol",
       {{"kind", protocol_name(protocol.kind)}, {"T", protocol.T}, {"switch_orifices", protocol.switch_orifices},
        {"switches", protocol.switches}, {"schedule", schedule}}},
      {"fill", {{"ke_threshold", fill.ke_threshold}, {"max_time", fill.max_time}}},
      // width 0: each orifice's clear gap plus the largest grain (dem::valve_width; per orifice in summary.json)
      {"valve", {{"width", run.valve.width}, {"height", run.valve.height}}},
      {"output",
       {{"snapshot_every", output.snapshot_every}, {"picture_every", output.picture_every},
        {"checkpoint_every", output.checkpoint_every}, {"sample_every", output.sample_every},
        {"picture_width", output.picture_width}}},
      {"mixing",
       {{"heights", mixing.heights}, {"box_height", mixing.box_height},
        {"box_width", mixing.box_width}, {"every", mixing.every}}},
      {"jamming",
       {{"jam_time", jamming.jam_time},
        {"settled_kinetic_energy", jamming.settled_kinetic_energy}, {"check_every", jamming.check_every},
        {"stop_when_all_jammed", jamming.stop_when_all_jammed}, {"warmup", jamming.warmup}}},
  };
  {
    nlohmann::json tol = nlohmann::json::object();
    for (const auto& [name, v] : observe.tolerance) tol[name] = v;
    j["observe"] = {{"flow", observe.flow}, {"events", observe.events}, {"mixing", observe.mixing},
                    {"passes", observe.passes}, {"snapshots", observe.snapshots}, {"tolerance", tol}};
    j["fidelity"] = fidelity;
    if (!fidelity_table.empty()) j["fidelity_table"] = fidelity_table;
    if (fidelity == "kinematic")
      j["kinematic"] = {{"diffusion_length", kinematic.diffusion_length}, {"grain_diffusion", kinematic.grain_diffusion},
                        {"flow_rate", kinematic.flow_rate}, {"grains_per_area", kinematic.grains_per_area},
                        {"markov_rates", kinematic.markov_rates}, {"dt", kinematic.dt}, {"cell", kinematic.cell}};
  }
  if (duration) j["integration"]["duration"] = *duration;
  if (drop) j["integration"]["drop"] = *drop;
  // Written only when they are not the default, so that the scenes (and the
  // checkpoints and saved fills keyed by them) of runs made before the key
  // existed stay the same; the resolved step is "dt" either way.
  if (steps_per_collision != dem::kDefaultStepsPerCollision)
    j["integration"]["steps_per_collision"] = steps_per_collision;
  if (run.feed_color != dem::FeedColor::Leaver) j["silo"]["feed_color"] = dem::feed_color_name(run.feed_color);
  if (silo.geometry.band_layout != dem::BandLayout::Contiguous)
    j["silo"]["band_layout"] = dem::band_layout_name(silo.geometry.band_layout);
  return j;
}

std::string Scene::fill_hash() const {
  const nlohmann::json j = to_json();
  nlohmann::json key = {{"silo", j["silo"]}, {"particles", j["particles"]}, {"contact", j["contact"]},
                        {"dt", time_step()}, {"skin", skin}, {"fill", j["fill"]}, {"seed", seed}};
  key["silo"].erase("feed");  // the feed starts after the fill
  key["silo"].erase("feed_color");
  key["silo"].erase("exit_depth");
  key["silo"].erase("reinsert");
  key["silo"].erase("settle_search");
  return fmt::format("{:016x}", fnv1a(key.dump()));
}

Scene read_scene_file(const std::string& path, const std::vector<std::string>& overrides, SceneUse use) {
  // A folder opens as an empty file, whose first complaint would be a missing integration.duration.
  if (std::filesystem::is_directory(path))
    throw InputError(fmt::format("scene file '{}' is a folder: expected a scene file (TOML), e.g. one of its .toml "
                                 "files",
                                 path));
  std::ifstream in(path);
  if (!in) throw InputError(fmt::format("cannot open scene file '{}'", path));
  std::stringstream text;
  text << in.rdbuf();
  return parse_scene(text.str(), path, overrides, use);
}

const char* quickstart_toml() { return kQuickstartToml; }

Scene quickstart_scene() {
  Scene s = parse_scene(kQuickstartToml, "built-in:quickstart");
  s.name = "quickstart";
  return s;
}

}  // namespace jamix::study
