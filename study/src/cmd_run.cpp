#include <fmt/format.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <ostream>
#include <random>

#include "jamix/dem/errors.hpp"
#include "jamix/dem/silo_builder.hpp"
#include "jamix/dem/time_step.hpp"
#include "jamix/study/commands.hpp"
#include "jamix/study/fill.hpp"

namespace jamix::study {

namespace {

// The built-in default scene until scene files arrive: a small five-orifice
// silo filled by sedimentation (orifices plugged), left to settle.
dem::SiloBuildDef default_silo() {
  dem::SiloBuildDef s;
  s.geometry.orifices = 5;
  s.geometry.orifice_width = 3.0;
  s.geometry.spacing = 8.0;
  s.geometry.edge = 6.0;
  s.geometry.thickness = 3.0;
  s.fill_height = 15.0;
  return s;
}

}  // namespace

int run_command(const RunOptions& options, std::ostream& log) {
  if (!options.scene.empty())
    throw InputError(fmt::format("scene files are not supported yet ('{}'); run without a scene for the built-in one",
                                 options.scene));
  if (options.out.empty()) throw InputError("--out DIR is required");
  std::filesystem::create_directories(options.out);

  const dem::SiloBuildDef silo = default_silo();
  silo.validate();
  dem::ContactParams contact;  // k_n = 2e5 (Rycroft et al. 2009), gamma_n = 50, mu = 0.5
  const std::uint64_t seed = 1;
  std::mt19937_64 rng(seed);

  dem::WorldDef wdef = dem::silo_world_def(silo, dem::initial_column_height(silo));
  wdef.contact = contact;
  const double m_light = dem::grain_mass(silo.smallest_diameter(), wdef.dimension);
  wdef.dt = dem::auto_time_step(contact, m_light);
  dem::World world(wdef);
  const dem::SiloLayout layout = dem::build_silo(world, silo, rng);
  log << fmt::format("jamix: silo of {} orifices, L = {} d, thickness {} d: {} mobile grains, {} wall grains, dt = {:.3g} tau\n",
                     silo.geometry.orifices, silo.geometry.width(), silo.geometry.thickness, layout.mobile_grains,
                     layout.wall_grains, wdef.dt);

  FillDef fill;
  Progress progress("fill", 1.0, "");  // fraction of the log-KE drop to the threshold
  const FillResult r = settle(world, fill, &progress);
  const double height = free_surface_height(world, 0.0, silo.geometry.width());
  const double grain_steps = static_cast<double>(r.steps) * static_cast<double>(world.size());

  {
    std::ofstream dump(options.out + "/fill.dump");
    dem::write_lammps_dump(dump, world.snapshot());
  }
  nlohmann::json summary = {
      {"grains", layout.mobile_grains},
      {"wall_grains", layout.wall_grains},
      {"steps", r.steps},
      {"dt", wdef.dt},
      {"fill_time", r.time},
      {"settled", r.settled},
      {"ke_per_grain", r.ke_per_grain},
      {"fill_height", height},
      {"wall_s", r.wall_s},
      {"grain_steps_per_s", r.wall_s > 0 ? grain_steps / r.wall_s : 0.0},
      {"seed", seed},
  };
  std::ofstream(options.out + "/summary.json") << summary.dump(2) << "\n";
  log << fmt::format("jamix: {} after {:.1f} tau ({} steps, {:.1f} s, {:.3g} grain-steps/s); free surface at {:.1f} d\n",
                     r.settled ? "settled" : "NOT settled (fill.max_time reached)", r.time, r.steps, r.wall_s,
                     grain_steps / std::max(r.wall_s, 1e-9), height);
  log << fmt::format("jamix: wrote {0}/fill.dump (LAMMPS text dump: OVITO, ParaView) and {0}/summary.json\n", options.out);
  return r.settled ? 0 : 1;
}

}  // namespace jamix::study
