#pragma once
// What the DEM run (run.cpp) and the kinematic model (kinematic.cpp) share
// beyond the Recorder (recorder.hpp): the mixing reference both measure M
// against and checkpoint, the mixing.csv header, and the checks a
// checkpoint must pass before either resumes from it. Private to study/src.

#include <fmt/format.h>

#include <cstdint>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "jamix/dem/checkpoint.hpp"
#include "jamix/dem/errors.hpp"
#include "jamix/dem/vec3.hpp"
#include "jamix/study/mixing.hpp"
#include "jamix/study/scene.hpp"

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
  static MixingReference restore(const std::vector<std::uint8_t>& bytes) {
    dem::ByteReader r(bytes, "mixing_initial");
    MixingReference m;
    m.position = r.get_vector<Vec3>();
    const auto colors = r.get_vector<std::int32_t>();
    m.color.assign(colors.begin(), colors.end());
    m.mobile = r.get_vector<std::uint8_t>();
    return m;
  }
};

/// "t,drop,M,M_z<h>..." for the scene's mixing heights.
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

inline std::string mixing_csv_header(const Scene& scene) {
  std::string header = "t,drop,M";
  for (double h : scene.mixing.heights) header += fmt::format(",M_z{:g}", h);
  return header + "\n";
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

/// The checkpoint's meta section, once it is known to be one `model`
/// ("dem" when the meta names none) of format `version` made for this
/// scene; else CheckpointIncompatible saying which. `dir` is the run folder.
inline nlohmann::json read_checkpoint_meta(const dem::Checkpoint& c, const std::string& model, int version,
                                           const Scene& scene, const std::string& dir) {
  const auto meta = nlohmann::json::parse(std::string(c.at("meta").begin(), c.at("meta").end()));
  const std::string found = meta.value("model", "dem");
  if (found != model)
    throw CheckpointIncompatible(fmt::format("--resume: the checkpoint in {} is the {} model's, not the {} model's",
                                             dir, found, model));
  if (meta.at("version") != version)
    throw CheckpointIncompatible(fmt::format("{}/checkpoint.jck: {} checkpoint version {} is not supported (expected {})",
                                             dir, model, meta.at("version").dump(), version));
  if (meta.at("scene") != checkpoint_scene_key(scene))
    throw CheckpointIncompatible(fmt::format("cannot resume: the scene differs from the one the checkpoint in {} was "
                                             "made with (only [output] may change); checkpoint scene: {}",
                                             dir, meta.at("scene").dump()));
  return meta;
}

}  // namespace jamix::study
