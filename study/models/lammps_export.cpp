#include "jamix/study/models/lammps_export.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <sstream>
#include <unordered_map>
#include <unordered_set>

#include "jamix/dem/errors.hpp"
#include "jamix/study/analysis/flow.hpp"

namespace jamix::study {

namespace fs = std::filesystem;

void export_lammps(const Scene& scene, dem::Silo silo, const std::string& dir, const LammpsExportDef& def) {
  if (scene.silo.geometry.is_2d())
    throw InputError("export-lammps: 2D disk scenes (silo.thickness = 0) are not exported yet; use a quasi-3D scene");
  if (scene.protocol.kind == ProtocolKind::Controlled || scene.protocol.kind == ProtocolKind::Schedule)
    throw InputError(fmt::format("export-lammps: protocol \"{}\" acts on the mean drop or a schedule, which this "
                                 "export does not translate yet; use kind = \"open\" or \"random\"",
                                 protocol_name(scene.protocol.kind)));
  if (!scene.duration)
    throw InputError("export-lammps: give integration.duration (tau): LAMMPS runs a fixed number of steps");
  fs::create_directories(dir);
  if (def.open_orifices) silo.remove_plugs();
  const dem::World& w = silo.world();
  const auto& s = w.state();
  const auto& g = scene.silo.geometry;
  const bool periodic_z = scene.run.feed != dem::FeedMode::None;

  double top = 0.0;
  for (std::size_t i = 0; i < s.size(); ++i) top = std::max(top, s.position[i][2] + s.radius[i]);
  const double zlo = -(scene.run.exit_depth + scene.run.fall_zone);
  // Periodic z: the same period as jamix's reinsert = "fall", so the two feeds are the same.
  const double zhi = periodic_z ? zlo + dem::recirculation_period(scene.silo, scene.run) : top + 5.0;
  const double xlo = -3.0, xhi = g.width() + 3.0;

  {
    std::ofstream f(fs::path(dir) / "silo.data");
    f << fmt::format("LAMMPS data file written by jamix export-lammps from scene '{}' (seed {})\n\n", scene.name,
                     scene.seed);
    f << fmt::format("{} atoms\n2 atom types\n\n", s.size());
    f << fmt::format("{:.17g} {:.17g} xlo xhi\n0 {:.17g} ylo yhi\n{:.17g} {:.17g} zlo zhi\n\n", xlo, xhi, g.thickness,
                     zlo, zhi);
    f << "Atoms # sphere\n\n";
    // Density such that LAMMPS's 4/3 pi r^3 rho reproduces jamix's mass exactly
    // up to rounding: rho = m / (pi/6 d^3).
    for (std::size_t i = 0; i < s.size(); ++i) {
      const double d = 2.0 * s.radius[i];
      const double rho = s.mass[i] / (std::numbers::pi / 6.0 * d * d * d);
      const auto& x = s.position[i];
      f << fmt::format("{} {} {:.17g} {:.17g} {:.17g} {:.17g} {:.17g}\n", w.info().id[i], w.info().wall[i] ? 2 : 1, d,
                       rho, x[0], x[1], x[2]);
    }
    f << "\nVelocities\n\n";
    for (std::size_t i = 0; i < s.size(); ++i) {
      const auto& v = s.velocity[i];
      const auto& o = s.angular_velocity[i];
      f << fmt::format("{} {:.17g} {:.17g} {:.17g} {:.17g} {:.17g} {:.17g}\n", w.info().id[i], v[0], v[1], v[2], o[0],
                       o[1], o[2]);
    }
  }
  {
    std::ofstream f(fs::path(dir) / "colors.csv");
    f << "id,color\n";
    for (std::size_t i = 0; i < s.size(); ++i)
      if (!w.info().wall[i]) f << w.info().id[i] << "," << w.info().color[i] << "\n";
  }
  const auto& c = scene.contact;
  const double dt = scene.time_step();
  const auto steps = static_cast<long long>(std::llround(*scene.duration / dt));
  const auto dump_steps = std::max<long long>(1, std::llround(def.dump_every / dt));
  {
    std::ofstream f(fs::path(dir) / "in.silo");
    f << fmt::format("# LAMMPS deck written by jamix export-lammps: scene '{}'\n", scene.name);
    f << fmt::format("# {} orifices, D = {} d, w = {} d, L = {} d, thickness {} d; feed {} ({})\n", g.orifices,
                     g.orifice_width, g.spacing, g.width(), g.thickness, dem::feed_mode_name(scene.run.feed),
                     periodic_z ? "leavers fall back in from the top: z is periodic" : "leavers are lost");
    f << "units           lj\natom_style      sphere\ndimension       3\n";
    f << fmt::format("boundary        f p {}\n", periodic_z ? "p" : "f");
    f << "variable        newton index on\nnewton          ${newton}\ncomm_modify     vel yes\nread_data       silo.data\n";
    f << fmt::format("pair_style      gran/hooke/history {:.17g} {:.17g} {:.17g} {:.17g} {:.17g} {}\n", c.kn, c.kt(),
                     c.gamma_n, c.effective_gamma_t(), c.mu, c.dampflag ? 1 : 0);
    f << "pair_coeff      * *\n";
    f << fmt::format("variable        skin index {:.17g}\n", scene.skin);
    f << "neighbor        ${skin} bin\n";
    f << "neigh_modify    delay 0 every 1 check yes exclude type 2 2\n";
    f << fmt::format("timestep        {:.17g}\n", dt);
    f << "group           mobile type 1\ngroup           wall type 2\n";
    f << "fix             integrate mobile nve/sphere\nfix             hold wall freeze\n";
    f << "fix             fall mobile gravity 1.0 vector 0 0 -1\n";
    if (def.dump_every > 0.0) {
      f << fmt::format("dump            efflux mobile custom {} efflux.dump id x y z\n", dump_steps);
      f << fmt::format("dump_modify     efflux thresh z < {:.17g}\n", -scene.run.exit_depth);
    }
    if (!periodic_z) f << "thermo_modify   lost ignore\n";
    f << "thermo          10000\n";
    f << fmt::format("variable        steps index {}\n", steps);
    f << "run             ${steps}\n";
  }
  {
    std::ofstream f(fs::path(dir) / "README.txt");
    f << "LAMMPS version of scene '" << scene.name << "' (jamix export-lammps).\n"
      << "Run:     lmp -in in.silo            (MPI: mpirun -np 2 lmp -in in.silo)\n"
      << "Options: -var skin 0.2  -var steps 10000  -var newton off\n"
      << "Back:    jamix lammps-efflux efflux.dump --scene SCENE.toml --colors colors.csv --out DIR\n";
  }
}

void import_lammps_efflux(const Scene& scene, const std::string& dump_path, const std::string& colors_csv,
                          const std::string& out_dir, std::ostream& log) {
  std::unordered_map<long long, int> color;
  if (!colors_csv.empty()) {
    std::ifstream in(colors_csv);
    if (!in) throw InputError(fmt::format("cannot open '{}'", colors_csv));
    std::string line;
    std::getline(in, line);
    long long id;
    int c;
    while (std::getline(in, line))
      if (std::sscanf(line.c_str(), "%lld,%d", &id, &c) == 2) color[id] = c;
  }
  std::ifstream in(dump_path);
  if (!in) throw InputError(fmt::format("cannot open LAMMPS efflux dump '{}'", dump_path));
  const double dt = scene.time_step();
  const auto& g = scene.silo.geometry;
  fs::create_directories(out_dir);
  std::ofstream efflux(fs::path(out_dir) / "efflux.csv");
  efflux << "t,id,orifice,color,x_exit\n";
  std::vector<std::vector<double>> exit_times(g.orifices);
  std::unordered_set<long long> previous, current;
  std::string line;
  long long step = 0;
  double t_end = 0.0;
  long frames = 0;
  while (std::getline(in, line)) {
    if (line.rfind("ITEM: TIMESTEP", 0) == 0) {
      std::getline(in, line);
      step = std::stoll(line);
    } else if (line.rfind("ITEM: NUMBER OF ATOMS", 0) == 0) {
      std::getline(in, line);
      const long n = std::stol(line);
      for (int b = 0; b < 4; ++b) std::getline(in, line);  // BOX BOUNDS and its 3 lines
      std::getline(in, line);                              // ITEM: ATOMS id x y z
      if (line.rfind("ITEM: ATOMS id x y z", 0) != 0)
        throw InputError(fmt::format("{}: expected 'ITEM: ATOMS id x y z', found '{}'", dump_path, line));
      current.clear();
      const double t = step * dt;
      t_end = t;
      for (long r = 0; r < n; ++r) {
        std::getline(in, line);
        long long id;
        double x, y, z;
        if (std::sscanf(line.c_str(), "%lld %lf %lf %lf", &id, &x, &y, &z) != 4)
          throw InputError(fmt::format("{}: bad atom row '{}'", dump_path, line));
        current.insert(id);
        if (frames > 0 && !previous.count(id)) {
          const int k = std::clamp(static_cast<int>(std::lround((x - g.edge) / g.spacing)) + 1, 1, g.orifices);
          const auto it = color.find(id);
          efflux << fmt::format("{:.10g},{},{},{},{:.10g}\n", t, id, k, it == color.end() ? -1 : it->second, x);
          exit_times[k - 1].push_back(t);
        }
      }
      std::swap(previous, current);
      ++frames;
    }
  }
  if (frames < 2) throw InputError(fmt::format("{}: fewer than two frames: nothing to measure", dump_path));
  nlohmann::json summary = flow_summary(exit_times, t_end);
  summary["source"] = "lammps";
  summary["dump"] = dump_path;
  summary["time"] = t_end;
  summary["frames"] = frames;
  std::ofstream(fs::path(out_dir) / "summary.json") << summary.dump(2) << "\n";
  log << fmt::format("jamix: {} frames up to t = {:.1f} tau; wrote {}/efflux.csv and summary.json\n", frames, t_end,
                     out_dir);
}

}  // namespace jamix::study
