#pragma once
// What the DEM run (run/run.cpp) and the kinematic model
// (models/kinematic.cpp) share beyond the Recorder (recorder.hpp): the mixing
// reference both measure M against and checkpoint, the mixing.csv header,
// and the checks a checkpoint must pass before either resumes from it.

#include <fmt/format.h>
#include <fmt/ranges.h>

#include <algorithm>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "jamix/dem/checkpoint.hpp"
#include "jamix/dem/errors.hpp"
#include "jamix/dem/vec3.hpp"
#include "jamix/study/analysis/mixing.hpp"
#include "jamix/study/analysis/mixing_curve.hpp"
#include "jamix/study/run/scene.hpp"

namespace jamix::study {

/// The grains (or points) as the discharge began: M compares the boxes
/// with these counts.
struct MixingReference {
  std::vector<Vec3> position;
  std::vector<int> color;
  std::vector<std::uint8_t> mobile;  ///< empty: every one counts

  std::unique_ptr<MixingMeter> meter(const Scene& scene) const {
    return std::make_unique<MixingMeter>(
        MixingMeterDef{scene.mixing.heights, scene.mixing.box_height, scene.mixing.box_width}, scene.silo.geometry,
        position, color, mobile);
  }
  std::vector<std::uint8_t> save() const {
    dem::ByteWriter w;
    w.put_vector(position);
    w.put_vector(std::vector<std::int32_t>(color.begin(), color.end()));
    w.put_vector(mobile);
    return w.bytes();
  }
  /// Checks what the checksum cannot: one colour (-1 for none, or a band
  /// 0 .. orifices - 1) and mobile flag per grain, finite positions.
  static MixingReference restore(const std::vector<std::uint8_t>& bytes, int orifices) {
    dem::ByteReader r(bytes, "mixing_initial");
    MixingReference m;
    m.position = r.get_vector<Vec3>();
    const auto colors = r.get_vector<std::int32_t>();
    m.color.assign(colors.begin(), colors.end());
    m.mobile = r.get_vector<std::uint8_t>();
    auto damaged = [](const std::string& what) {
      return InputError("checkpoint damaged: section 'mixing_initial': " + what + "; it cannot be resumed");
    };
    if (m.color.size() != m.position.size() || (!m.mobile.empty() && m.mobile.size() != m.position.size()))
      throw damaged(fmt::format("{} positions, {} colours and {} mobile flags", m.position.size(), m.color.size(),
                                m.mobile.size()));
    for (std::size_t i = 0; i < m.position.size(); ++i) {
      if (!m.position[i].allFinite()) throw damaged(fmt::format("grain {}'s position is not finite", i));
      if (m.color[i] < -1 || m.color[i] >= orifices)
        throw damaged(fmt::format("grain {} has colour {}, not -1 (none) or a band 0 to {}", i, m.color[i],
                                  orifices - 1));
    }
    return m;
  }
};

/// A fresh run (neither resume nor overwrite) refuses a folder that already
/// holds one: days of results are never overwritten without a word.
inline void refuse_to_overwrite(const std::string& out, bool resume, bool overwrite) {
  if (resume || overwrite) return;
  for (const char* f : {"summary.json", "checkpoint.jck", "efflux.csv"})
    if (std::filesystem::exists(std::filesystem::path(out) / f))
      throw InputError(fmt::format("--out {} already holds a run ({} is there): continue it with --resume, replace it "
                                   "with --overwrite, or choose another folder",
                                   out, f));
}

/// --overwrite, once the new run has passed every check: the old run's files
/// (those run.hpp lists, the summary first) are removed, so the folder never
/// holds one run's summary or snapshots beside another run's efflux.csv and
/// checkpoint. Files a run does not write (notes, jamstats reports) stay.
inline void clear_old_run(const std::string& out) {
  namespace fs = std::filesystem;
  for (const char* f : {"summary.json", "checkpoint.jck", "checkpoint.jck.tmp", "efflux.csv", "events.jsonl",
                        "mixing.csv", "passes.csv", "surface.csv", "snapshots", "pictures"}) {
    std::error_code ec;
    fs::remove_all(fs::path(out) / f, ec);
    if (ec)
      throw InputError(fmt::format("--overwrite: cannot remove the old run's {}/{}: {}", out, f, ec.message()));
  }
}

/// mixing.csv's header for the scene's mixing heights (analysis/mixing_curve.hpp).
inline std::string mixing_csv_header(const Scene& scene) { return mixing_csv_header(scene.mixing.heights); }

/// mixing_boxes.csv: the rows of mixing.csv, box by box. phi_z<h>_o<k> is the
/// paper's phi_i = N_i(t) / N_i(0) of the box over orifice k at height h, so
/// M_z<h> = (1 - mean over k of phi_z<h>_o<k>) / (1 - 1/n_o) row by row.
inline std::string mixing_boxes_csv_header(const Scene& scene) {
  std::string header = "t,drop";
  for (double h : scene.mixing.heights)
    for (int k = 1; k <= scene.silo.geometry.orifices; ++k) header += fmt::format(",phi_z{:g}_o{}", h, k);
  return header + "\n";
}

/// One row of mixing_boxes.csv from a measurement (MixingMeasurement::phi, per height then orifice).
inline std::string mixing_boxes_csv_row(double t, double drop, const std::vector<std::vector<double>>& phi) {
  std::string row = fmt::format("{:.8g},{:.8g}", t, drop);
  for (const auto& at_height : phi)
    for (double p : at_height) row += fmt::format(",{:.8g}", p);
  return row + "\n";
}

/// The scene as a checkpoint records it: all of it but [output] (which a
/// resumed run may change) and where it was read from.
inline nlohmann::json checkpoint_scene_key(const Scene& scene) {
  nlohmann::json j = scene.to_json();
  j.erase("output");
  j.erase("source");
  return j;
}

/// Stores `meta` as the checkpoint's meta section (JSON text), which read_checkpoint_meta reads back.
inline void set_checkpoint_meta(dem::Checkpoint& c, const nlohmann::json& meta) {
  const std::string m = meta.dump();
  c.sections["meta"] = std::vector<std::uint8_t>(m.begin(), m.end());
}

/// A scene key without its planned end (integration.drop and .duration): what
/// must match for a resume that may extend the run (PlannedEnd::may_change).
inline nlohmann::json without_planned_end(nlohmann::json key) {
  if (auto it = key.find("integration"); it != key.end() && it->is_object()) {
    it->erase("drop");
    it->erase("duration");
  }
  return key;
}

/// Whether a resume may give another planned end than the checkpoint's scene
/// (the DEM run checks the new end against where the run stands; a model that
/// cannot extend a run keeps the end fixed).
enum class PlannedEnd { fixed, may_change };

/// `meta` once it is one `model`'s ("dem" when the meta names none) of
/// format `version`, made for this scene; else CheckpointIncompatible saying which.
inline nlohmann::json check_checkpoint_meta(const nlohmann::json& meta, const std::string& model, int version,
                                            const Scene& scene, const std::string& dir,
                                            PlannedEnd end = PlannedEnd::fixed) {
  const std::string found = meta.value("model", "dem");
  if (found != model)
    throw CheckpointIncompatible(fmt::format("--resume: the checkpoint in {} is the {} model's, not the {} model's",
                                             dir, found, model));
  if (meta.at("version") != version)
    throw CheckpointIncompatible(fmt::format("{}/checkpoint.jck: {} checkpoint version {} is not supported (expected {})",
                                             dir, model, meta.at("version").dump(), version));
  const bool same = end == PlannedEnd::fixed
                        ? meta.at("scene") == checkpoint_scene_key(scene)
                        : without_planned_end(meta.at("scene")) == without_planned_end(checkpoint_scene_key(scene));
  if (!same)
    throw CheckpointIncompatible(fmt::format("cannot resume: the scene differs from the one the checkpoint in {} was "
                                             "made with (only [output]{} may change); checkpoint scene: {}",
                                             dir, end == PlannedEnd::fixed ? "" : " and a longer integration.drop or duration",
                                             meta.at("scene").dump()));
  return meta;
}

/// The checkpoint's meta section as JSON; InputError "checkpoint damaged"
/// naming `file` when it is not JSON (a raw parse message was exit 5).
inline nlohmann::json parse_checkpoint_meta(const dem::Checkpoint& c, const std::string& file) {
  const auto& bytes = c.at("meta");
  nlohmann::json meta = nlohmann::json::parse(bytes.begin(), bytes.end(), nullptr, false);
  if (meta.is_discarded() || !meta.is_object())
    throw InputError(fmt::format("checkpoint '{}' damaged: section 'meta' is not valid JSON; it cannot be resumed",
                                 file));
  return meta;
}

/// Runs `read`, which takes values out of a checkpoint's meta section: a key
/// missing or of the wrong type becomes "checkpoint damaged: section 'meta'"
/// naming `file` and what is wrong (exit 2), not a raw JSON message (exit 5).
template <class Read>
auto reading_checkpoint_meta(const std::string& file, Read&& read) {
  try {
    return read();
  } catch (const nlohmann::json::exception& e) {
    throw InputError(fmt::format("checkpoint '{}' damaged: section 'meta' is not what jamix writes ({}); it cannot "
                                 "be resumed",
                                 file, e.what()));
  }
}

/// meta["phase"], once it is one of `phases`: a misspelt phase used to be
/// resumed as a finished run.
inline std::string checkpoint_phase(const nlohmann::json& meta, const std::vector<std::string>& phases,
                                    const std::string& file) {
  const std::string phase = meta.at("phase").get<std::string>();
  if (std::find(phases.begin(), phases.end(), phase) == phases.end())
    throw InputError(fmt::format("checkpoint '{}' damaged: section 'meta': phase \"{}\" is not one of \"{}\"; it "
                                 "cannot be resumed",
                                 file, phase, fmt::join(phases, "\", \"")));
  return phase;
}

/// The checkpoint's meta section, once it is known to be one `model`
/// ("dem" when the meta names none) of format `version` made for this
/// scene; else CheckpointIncompatible saying which, or InputError when the
/// section is damaged. `dir` is the run folder.
inline nlohmann::json read_checkpoint_meta(const dem::Checkpoint& c, const std::string& model, int version,
                                           const Scene& scene, const std::string& dir,
                                           PlannedEnd end = PlannedEnd::fixed) {
  const std::string file = (std::filesystem::path(dir) / "checkpoint.jck").string();
  const auto meta = parse_checkpoint_meta(c, file);
  return reading_checkpoint_meta(file, [&] { return check_checkpoint_meta(meta, model, version, scene, dir, end); });
}

}  // namespace jamix::study
