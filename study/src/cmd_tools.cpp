// Small subcommands: export to and import from LAMMPS, flow comparison, arch
// detection on a dump.
#include <fmt/format.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <ostream>

#include "jamix/arches/arch_detection.hpp"
#include "jamix/dem/errors.hpp"
#include "jamix/study/commands.hpp"
#include "jamix/study/lammps_export.hpp"
#include "jamix/study/run.hpp"
#include "jamix/study/scene.hpp"

namespace jamix::study {

namespace {
Scene scene_or_default(const std::string& path) { return path.empty() ? quickstart_scene() : read_scene_file(path); }

nlohmann::json read_json(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw InputError(fmt::format("cannot open '{}'", path));
  try {
    return nlohmann::json::parse(in);
  } catch (const nlohmann::json::exception& e) {
    throw InputError(fmt::format("'{}' is not valid JSON: {}", path, e.what()));
  }
}
}  // namespace

int export_lammps_command(const std::string& scene_path, const std::string& dir, const std::string& fill_cache,
                          std::ostream& log) {
  const Scene scene = scene_or_default(scene_path);
  RunConfig config;
  config.out = dir;
  config.fill_cache = fill_cache;
  std::filesystem::create_directories(dir);
  export_lammps(scene, filled_silo(scene, config, log), dir);
  log << fmt::format("jamix: wrote {0}/silo.data, {0}/in.silo, {0}/colors.csv; run: cd {0} && lmp -in in.silo\n", dir);
  return 0;
}

int lammps_efflux_command(const std::string& dump, const std::string& scene_path, const std::string& colors,
                          const std::string& out, std::ostream& log) {
  import_lammps_efflux(scene_or_default(scene_path), dump, colors, out, log);
  return 0;
}

int compare_flow_command(const std::string& a, const std::string& b, double max_relative, std::ostream& out) {
  auto summary = [](const std::string& p) {
    return read_json(std::filesystem::is_directory(p) ? (std::filesystem::path(p) / "summary.json").string() : p);
  };
  const nlohmann::json A = summary(a), B = summary(b);
  const auto& ra = A.at("flow_rate");
  const auto& rb = B.at("flow_rate");
  if (ra.size() != rb.size())
    throw InputError(fmt::format("the runs have {} and {} orifices: nothing to compare", ra.size(), rb.size()));
  nlohmann::json rows = nlohmann::json::array();
  bool all_ok = true;
  auto compare = [&](double x, double ex, double y, double ey, nlohmann::json row) {
    const double diff = x - y, sigma = std::sqrt(ex * ex + ey * ey);
    const double rel = std::fabs(diff) / (0.5 * (x + y));
    const bool ok = std::fabs(diff) <= 2.0 * sigma && rel <= max_relative;
    row.update({{"a", x}, {"a_err", ex}, {"b", y}, {"b_err", ey}, {"difference", diff}, {"combined_err", sigma},
                {"sigmas", sigma > 0 ? std::fabs(diff) / sigma : INFINITY}, {"relative", rel}, {"agree", ok}});
    all_ok = all_ok && ok;
    return row;
  };
  for (std::size_t k = 0; k < ra.size(); ++k)
    rows.push_back(compare(ra[k], A.at("flow_rate_err")[k], rb[k], B.at("flow_rate_err")[k], {{"orifice", k + 1}}));
  nlohmann::json total = nullptr;
  if (A.contains("flow_rate_total_err") && B.contains("flow_rate_total_err")) {
    const bool keep = all_ok;
    total = compare(A.at("flow_rate_total"), A.at("flow_rate_total_err"), B.at("flow_rate_total"),
                    B.at("flow_rate_total_err"), {{"orifice", "all"}});
    all_ok = keep && total["agree"].get<bool>();
  }
  out << nlohmann::json{{"a", a}, {"b", b}, {"rule", fmt::format("|a - b| <= 2 combined standard errors and <= {:g} "
                                                                 "relative", max_relative)},
                        {"orifices", rows}, {"total", total}, {"agree", all_ok}}
             .dump(2)
      << "\n";
  return all_ok ? 0 : 1;
}

int arches_command(const std::string& dump, const std::string& scene_path, std::ostream& out) {
  const Scene scene = scene_or_default(scene_path);
  const dem::Snapshot snap = dem::read_lammps_dump_file(dump);
  out << arches::detect_arches_json(snap, scene.silo.geometry, arches::ArchDetectionDef{}).dump(2) << "\n";
  return 0;
}

}  // namespace jamix::study
