#include "jamix/study/models/lammps_export.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <nlohmann/json.hpp>
#include <sstream>

#include "jamix/dem/errors.hpp"

namespace jamix::study {

namespace fs = std::filesystem;

void LammpsExportDef::validate() const {
  if (!(check_every >= 0.0))
    throw InputError(fmt::format("export-lammps --check-every = {}: must be >= 0 tau (0 = output.sample_every)",
                                 check_every));
  if (!(frame_every >= 0.0))
    throw InputError(fmt::format("export-lammps --frame-every = {}: must be >= 0 tau (0 = the scene's mixing.every or "
                                 "jamming.check_every)",
                                 frame_every));
  if (!(pour_height >= 1.0 && pour_height <= 10.0))
    throw InputError(fmt::format("export-lammps pour height = {} d: must lie in [1, 10] d (the slab a replacement "
                                 "is poured into; it falls at most that far)",
                                 pour_height));
}

LammpsDeckPlan lammps_deck_plan(const Scene& scene, const LammpsExportDef& def) {
  def.validate();
  // Pour cells exist per colour band only: an uncoloured leaver would be deleted and never replaced.
  const bool pours = !lammps_pour_cells(scene, def).empty();
  if (pours && scene.run.feed == dem::FeedMode::SinglePass && scene.run.feed_color == dem::FeedColor::Lowest)
    throw InputError("export-lammps --surface-reinsert pour: silo.feed_color = \"lowest\" cannot be poured (the "
                     "deck's pour cells take a band's leavers, not the lowest band's share); export with "
                     "--surface-reinsert rest (the default), or feed_color \"leaver\" or \"orifice\"");
  if (pours && scene.silo.geometry.uncolored_strip() > 0.0)
    throw InputError("export-lammps --surface-reinsert pour: silo.band_layout = \"centered\" leaves uncoloured strips "
                     "by the walls, and the deck's pour cells (one per colour band) would not replace their grains; "
                     "export with --surface-reinsert rest (the default), or the contiguous layout");
  LammpsDeckPlan plan;
  plan.dt = scene.time_step();
  const double check = def.check_every > 0.0 ? def.check_every : scene.output.sample_every;
  plan.check_steps = std::max<long long>(1, std::llround(check / plan.dt));
  // A grain found below the exit depth is deleted at the next check: it must
  // not fall out of the box (fall_zone below the exit depth) before then.
  const double check_t = plan.check_steps * plan.dt;
  if (check_t > 0.25)
    throw InputError(fmt::format("export-lammps: the check interval is {} tau: at most 0.25 tau (a leaver falls "
                                 "through silo.fall_zone = {} d below the exit depth between checks otherwise); "
                                 "lower --check-every or output.sample_every",
                                 check_t, scene.run.fall_zone));
  double frame = def.frame_every;
  if (frame <= 0.0) {
    frame = 0.5;
    if (scene.observe.mixing) frame = scene.mixing.every;
    if (scene.observe.events) frame = std::min(frame, scene.jamming.check_every);
  }
  plan.frame_checks = std::max<long long>(1, std::llround(frame / check_t));
  if (scene.run.feed == dem::FeedMode::Multipass && scene.run.reinsert == dem::Reinsert::Fall)
    plan.period_z = dem::recirculation_period(scene.silo, scene.run);
  return plan;
}

namespace {

// Numbers in the deck: enough digits to be exact, no exponent surprises.
std::string num(double v) { return fmt::format("{:.17g}", v); }

bool surface_multipass(const Scene& s) {
  return s.run.feed == dem::FeedMode::Multipass && s.run.reinsert == dem::Reinsert::Surface;
}

// reinsert.py: dem::Silo::insert_at_surface and resting_height in Python, run
// by the deck at each check on every MPI rank (each gathers all grains and
// computes the same placements; `set atom` then moves each leaver, or
// `create_atoms` makes its single-pass replacement). It reads what jamix
// reads: positions, radii, masses, colours, and the forces of the last step
// (a grain whose force is its weight alone is in flight; a frozen one, wall or
// closed valve, has none and always supports).
std::string lammps_reinsert_py(const Scene& scene, const std::string& exit_z) {
  const auto& run = scene.run;
  const auto& g = scene.silo.geometry;
  const double reach_max = scene.silo.largest_diameter() + run.insert_clearance;
  const bool single_pass = run.feed == dem::FeedMode::SinglePass;
  // The columns a single-pass replacement may go to (dem::Silo::lowest_column, dem::feed_span):
  // every colour band, then the uncoloured strips of a centred layout (left, right).
  std::string columns, centers;
  for (int b = 0; b < g.orifices; ++b) {
    const auto span = dem::color_band_span(g, b);
    columns += fmt::format("({}, {}, {}), ", b, num(span.lo), num(span.hi));
    centers += fmt::format("{}, ", num(g.orifice_center(b + 1)));
  }
  if (g.uncolored_strip() > 0.0)
    for (bool right : {false, true}) {
      const auto span = dem::uncolored_strip_span(g, right);
      columns += fmt::format("(-1, {}, {}), ", num(span.lo), num(span.hi));
    }
  const char* feed_color = run.feed_color == dem::FeedColor::Lowest    ? "lowest"
                           : run.feed_color == dem::FeedColor::Orifice ? "orifice"
                                                                       : "leaver";
  return fmt::format(R"PY(# Written by jamix export-lammps for scene '{0}': the surface feed of jamix
# (dem::Silo::stage_exits and insert_at_surface), which feed.in runs at each
# check for the leavers (centre below the exit depth), in id order:
# - multipass: the leaver itself goes back at rest on the pile at the lowest of
#   nine spots within settle_search of its exit x, with its own size;
# - single pass: a new grain of the leaver's size and mass, in the colour of its
#   column (feed_color: the leaver's band, the band over its orifice, or the
#   lowest column), at a uniform x in that column and y in the thickness, at
#   rest on the lowest of nine spots within settle_search inside the column;
#   feed.in then deletes the leavers. Each placed grain is seen by the next.
import math
import random

SINGLE_PASS = {7}
FEED_COLOR = "{8}"   # silo.feed_color (single pass)
WIDTH = {1}          # [d] inner width of the silo
PERIOD_Y = {2}       # [d] periodic thickness
EXIT_Z = {3}         # [d] a grain below this has left
SETTLE_SEARCH = {4}  # [d] silo.settle_search
CLEARANCE = {5}      # [d] silo.insert_clearance
GRAVITY = 1.0        # [g] along -z
BIN = {6}            # [d] x-bins at least the widest reach (two largest radii + the clearance)
COLUMNS = [{9}]  # (colour, x lo, x hi) [d]: the bands, then any uncoloured strips
ORIFICE_CENTERS = [{10}]  # [d] the nearest one is a leaver's orifice (dem::Silo::orifice_at)
RNG = random.Random({11})  # silo seed: the same draws on every rank


def reinsert(ptr):
    from lammps import lammps
    lmp = lammps(ptr=ptr)
    # gather_atoms_concat: the same order on every rank, no need for consecutive ids.
    ids = list(lmp.gather_atoms_concat("id", 0, 1))
    n = len(ids)
    kind = list(lmp.gather_atoms_concat("type", 0, 1))
    color = list(lmp.gather_atoms_concat("i_color", 0, 1)) if SINGLE_PASS else []
    xs = lmp.gather_atoms_concat("x", 1, 3)
    fs = list(lmp.gather_atoms_concat("f", 1, 3))
    rad = list(lmp.gather_atoms_concat("radius", 1, 1))
    mass = list(lmp.gather_atoms_concat("rmass", 1, 1))
    pos = [[xs[3 * i], xs[3 * i + 1], xs[3 * i + 2]] for i in range(n)]
    frozen = [fs[3 * i] == 0.0 and fs[3 * i + 1] == 0.0 and fs[3 * i + 2] == 0.0 for i in range(n)]

    def in_flight(j):
        if frozen[j]:
            return False
        dfz = fs[3 * j + 2] + mass[j] * GRAVITY
        return math.sqrt(fs[3 * j] ** 2 + fs[3 * j + 1] ** 2 + dfz ** 2) <= 1e-9 * mass[j]

    bins = {{}}
    for i in range(n):
        bins.setdefault(math.floor(pos[i][0] / BIN), []).append(i)

    def near(x):
        b = math.floor(x / BIN)
        for k in (b - 1, b, b + 1):
            for j in bins.get(k, ()):
                yield j

    def horizontal_sq(x, y, j):
        dx = x - pos[j][0]
        dy = y - pos[j][1]
        if PERIOD_Y > 0.0:
            dy -= PERIOD_Y * round(dy / PERIOD_Y)
        return dx * dx + dy * dy

    def resting_height(x, y, r, skip, count_flying):
        z, on_something, flying = r, False, []
        for j in near(x):
            if j == skip:
                continue
            reach = r + rad[j]
            if abs(x - pos[j][0]) >= reach:
                continue
            h2 = horizontal_sq(x, y, j)
            if h2 >= reach * reach:
                continue
            if (not frozen[j] and pos[j][2] < 0.0) or (not count_flying and in_flight(j)):
                flying.append(j)
                continue
            z = max(z, pos[j][2] + math.sqrt(reach * reach - h2))
            on_something = True
        z += CLEARANCE
        for _ in range(len(flying) + 1):
            lifted = False
            for j in flying:
                reach = r + rad[j] + CLEARANCE
                dz = z - pos[j][2]
                h2 = horizontal_sq(x, y, j)
                if dz * dz + h2 < reach * reach:
                    z = pos[j][2] + math.sqrt(reach * reach - h2)
                    lifted = True
            if not lifted:
                break
        return z, on_something

    def clamp(v, lo, hi):
        return min(max(v, lo), hi)

    def surface_spot(x, y, r, skip, lo, hi):
        # dem::surface_spot: x first, then eight spots within settle_search; only spots on something count.
        x = clamp(x, lo + r, hi - r)
        z, supported = resting_height(x, y, r, skip, False)
        if SETTLE_SEARCH > 0.0:
            x0 = x
            for k in (-1, 1, -2, 2, -3, 3, -4, 4):
                xc = clamp(x0 + 0.25 * k * SETTLE_SEARCH, lo + r, hi - r)
                zc, on_something = resting_height(xc, y, r, skip, False)
                if on_something and (not supported or zc < z - 1e-9):
                    z, x, supported = zc, xc, True
        if not supported:
            z = resting_height(x, y, r, skip, True)[0]
        return x, z

    def column_of(i):
        # dem::Silo::stage_exits, single pass: the column a leaver's replacement goes to.
        if FEED_COLOR == "lowest":
            # dem::Silo::lowest_column: the lowest mean resting height at four x across each column.
            best, lowest = 0, math.inf
            for k, (c, lo, hi) in enumerate(COLUMNS):
                h = 0.0
                for q in range(4):
                    xq = clamp(lo + (q + 0.5) * (hi - lo) / 4.0, lo + rad[i], hi - rad[i])
                    h += resting_height(xq, 0.5 * PERIOD_Y, rad[i], i, False)[0]
                if h < lowest - 1e-9:
                    best, lowest = k, h
            return COLUMNS[best]
        if FEED_COLOR == "orifice":
            c = min(range(len(ORIFICE_CENTERS)), key=lambda k: abs(pos[i][0] - ORIFICE_CENTERS[k]))
            return COLUMNS[c]
        c = color[i]
        if c < 0 and len(COLUMNS) > len(ORIFICE_CENTERS):  # dem::feed_span: the strip on its side
            return COLUMNS[len(ORIFICE_CENTERS) + (1 if pos[i][0] >= 0.5 * WIDTH else 0)]
        band = COLUMNS[clamp(c, 0, len(ORIFICE_CENTERS) - 1)]
        return (c, band[1], band[2])  # the leaver's colour, uncoloured too (jamix renews it with its own)

    leavers = sorted((i for i in range(n) if kind[i] != 2 and pos[i][2] < EXIT_Z), key=lambda i: ids[i])
    next_id = max(ids) + 1 if ids else 1
    for i in leavers:
        r = rad[i]
        bins[math.floor(pos[i][0] / BIN)].remove(i)
        if SINGLE_PASS:
            c, lo, hi = column_of(i)
            x = RNG.uniform(lo + r, hi - r)
            y = RNG.uniform(0.0, PERIOD_Y)
            x, z = surface_spot(x, y, r, i, lo, hi)
            # The replacement: a new atom (the next id, as create_atoms numbers it) at rest, with the
            # leaver's size and mass; the leaver stays below the exit depth until feed.in deletes it.
            lmp.command("create_atoms 1 single %.17g %.17g %.17g units box" % (x, y, z))
            lmp.command("set atom %d diameter %.17g mass %.17g i_color %d vx 0 vy 0 vz 0 omega 0 0 0"
                        % (next_id, 2.0 * r, mass[i], c))
            lmp.command("group fresh id %d" % next_id)
            lmp.command("group free id %d" % next_id)
            if c >= 0:
                lmp.command("group col_%d id %d" % (c, next_id))
            next_id += 1
            j = len(pos)
            pos.append([x, y, z])
            rad.append(r)
            mass.append(mass[i])
            frozen.append(False)
            fs.extend([0.0, 0.0, -mass[i] * GRAVITY])
            bins.setdefault(math.floor(x / BIN), []).append(j)
            pos[i] = [pos[i][0], pos[i][1], -math.inf]  # gone: nothing rests on it
            continue
        y = pos[i][1]
        x, z = surface_spot(pos[i][0], y, r, i, 0.0, WIDTH)
        # Placed at rest; its force is its weight until the next step, so later
        # leavers of this check see it in flight, as in jamix (World::place).
        pos[i] = [x, y, z]
        bins.setdefault(math.floor(x / BIN), []).append(i)
        fs[3 * i], fs[3 * i + 1], fs[3 * i + 2] = 0.0, 0.0, -mass[i] * GRAVITY
        lmp.command("set atom %d x %.17g y %.17g z %.17g vx 0 vy 0 vz 0 omega 0 0 0" % (ids[i], x, y, z))
)PY",
                     scene.name, num(g.width()), num(g.thickness), exit_z, num(run.settle_search),
                     num(run.insert_clearance), num(reach_max + 1e-6), single_pass ? "True" : "False", feed_color,
                     columns, centers, scene.seed);
}

}  // namespace

const char* surface_reinsert_name(LammpsSurfaceReinsert r) {
  return r == LammpsSurfaceReinsert::Pour ? "pour" : "rest";
}

bool lammps_reinserts_at_rest(const Scene& scene, const LammpsExportDef& def) {
  return (surface_multipass(scene) || scene.run.feed == dem::FeedMode::SinglePass) &&
         def.surface_reinsert == LammpsSurfaceReinsert::Rest;
}

std::vector<LammpsPourCell> lammps_pour_cells(const Scene& scene, const LammpsExportDef& def) {
  const int n = scene.silo.geometry.orifices;
  std::vector<LammpsPourCell> cells;
  if (scene.run.feed == dem::FeedMode::SinglePass && def.surface_reinsert == LammpsSurfaceReinsert::Pour)
    for (int b = 0; b < n; ++b) cells.push_back({fmt::format("pour_{}", b), b, 0, 3 + b, b});
  if (surface_multipass(scene) && def.surface_reinsert == LammpsSurfaceReinsert::Pour)
    for (int k = 1; k <= n; ++k)
      for (int b = 0; b < n; ++b)
        cells.push_back({fmt::format("pour_{}_{}", k, b), b, k, 3 + (k - 1) * n + b, k - 1});
  return cells;
}

int lammps_falling_type(const Scene& scene, const LammpsExportDef& def) {
  return 3 + static_cast<int>(std::max<std::size_t>(scene.silo.geometry.orifices, lammps_pour_cells(scene, def).size()));
}

std::vector<std::pair<std::string, std::string>> lammps_deck_files(const Scene& scene, const LammpsDeckPlan& plan,
                                                                   const LammpsExportDef& def) {
  const int falling_type = lammps_falling_type(scene, def);
  const bool at_rest = lammps_reinserts_at_rest(scene, def);
  const auto& g = scene.silo.geometry;
  const auto& run = scene.run;
  const auto& c = scene.contact;
  const int n = g.orifices;
  const bool periodic_z = plan.period_z > 0.0;
  const double dmax = scene.silo.largest_diameter(), dmin = scene.silo.smallest_diameter();
  const double rho = 6.0 / std::numbers::pi;  // mass d^3 (m of a d = 1 grain): rho pi/6 d^3
  // LAMMPS holds at most 32 groups (all included); the deck uses 12 of its own
  // plus one per colour and one per valve.
  if (12 + 2 * n > 32)
    throw InputError(fmt::format("export-lammps: silo.orifices = {}: the deck needs 12 + 2 x orifices LAMMPS groups "
                                 "and LAMMPS has 32; at most 10 orifices",
                                 n));
  std::vector<std::pair<std::string, std::string>> files;
  const double chunk_t = plan.check_steps * plan.dt;
  const std::string exit_z = num(-run.exit_depth);

  // Surface ranges: where the free surface is measured for each pour cell.
  // Single pass: each colour band; multipass: each orifice's throat widened by
  // 2 d on either side (the pile above where its leavers go back).
  std::vector<std::pair<double, double>> surface_range;
  if (run.feed == dem::FeedMode::SinglePass && !at_rest)
    for (int b = 0; b < n; ++b) {
      const auto span = dem::color_band_span(g, b);
      surface_range.push_back({span.lo, span.hi});
    }
  if (surface_multipass(scene) && !at_rest)
    for (int k = 1; k <= n; ++k) {
      const auto gap = scene.silo.orifice_gap(k);
      surface_range.push_back({std::max(0.0, gap.lo - 2.0), std::min(g.width(), gap.hi + 2.0)});
    }
  const double pour_lift = dmax + run.insert_clearance;  // a poured grain's centre clears any resting grain's top

  std::ostringstream in;
  in << fmt::format("# LAMMPS deck written by jamix export-lammps: scene '{}' (seed {})\n", scene.name, scene.seed);
  in << fmt::format("# {} orifices, D = {} d, w = {} d, L = {} d, thickness {} d; feed {}{}; protocol {}\n", n,
                    g.orifice_width, g.spacing, g.width(), g.thickness, dem::feed_mode_name(run.feed),
                    run.feed == dem::FeedMode::Multipass ? (periodic_z ? " (reinsert fall: z periodic)"
                                                                        : " (reinsert surface)")
                                                         : "",
                    protocol_name(scene.protocol.kind));
  in << "# README.txt says what each step does and what this deck cannot express.\n";
  in << "units           lj\natom_style      sphere\ndimension       3\n";
  in << fmt::format("boundary        f p {}\n", periodic_z ? "p" : "f");
  in << "variable        newton index on\nnewton          ${newton}\ncomm_modify     vel yes\n";
  in << "fix             color all property/atom i_color\n";
  in << "read_data       silo.data\n";
  in << fmt::format("pair_style      gran/hooke/history {} {} {} {} {} {}\n", num(c.kn), num(c.kt()), num(c.gamma_n),
                    num(c.effective_gamma_t()), num(c.mu), c.dampflag ? 1 : 0);
  in << "pair_coeff      * *\n";
  in << fmt::format("variable        skin index {}\n", num(scene.skin));
  in << "neighbor        ${skin} bin\n";
  in << "neigh_modify    delay 0 every 1 check yes exclude type 2 2\n";
  in << fmt::format("timestep        {}\n", num(plan.dt));
  in << fmt::format("variable        seed index {}\n", 1000 + scene.seed % 100000);
  in << fmt::format("variable        max_time index {}\n",
                    num(scene.duration ? *scene.duration : 1e6));
  in << "# Groups: wall (type 2), held (frozen: walls and closed valves), free (integrated);\n"
        "# col_c the grains of colour c; v_k the grains a closed valve k froze.\n";
  in << "group           wall type 2\ngroup           held type 2\ngroup           free subtract all held\n";
  for (const char* grp : {"pick", "leave", "cell", "fresh", "vpick", "ez", "lk", "wasbelow"})
    in << fmt::format("group           {} empty\n", grp);
  for (int k = 1; k <= n; ++k) in << fmt::format("group           v_{} empty\n", k);
  // The data file gives a grain of colour b type 3 + b: it becomes type 1 with i_color b here.
  in << "set             type 1 i_color -1\nset             group wall i_color -1\n";
  for (int b = 0; b < n; ++b)
    in << fmt::format("group           col_{0} type {1}\nset             group col_{0} i_color {0}\n"
                      "set             group col_{0} type 1\n",
                      b, 3 + b);
  if (at_rest)
    in << "# The surface feed puts grains at rest on the pile by jamix's rule (feed.in calls it).\n"
          "python          reinsert input 1 SELF format p file reinsert.py\n";
  in << "fix             integrate free nve/sphere\nfix             hold held freeze\n";
  in << "fix             fall free gravity 1.0 vector 0 0 -1\n";
  // Regions: each orifice's exit zone (the nearest orifice, as dem::Silo::orifice_at) and valve.
  for (int k = 1; k <= n; ++k) {
    const std::string lo = k == 1 ? "INF" : num(g.orifice_center(k) - 0.5 * g.spacing);
    const std::string hi = k == n ? "INF" : num(g.orifice_center(k) + 0.5 * g.spacing);
    in << fmt::format("region          exit_{} block {} {} INF INF INF INF units box\n", k, lo, hi);
    const double xc = scene.silo.orifice_gap(k).center(), half = 0.5 * dem::valve_width(scene.silo, run, k);
    in << fmt::format("region          valve_{} block {} {} INF INF 0 {} units box\n", k, num(xc - half),
                      num(xc + half), num(run.valve.height));
  }
  // The mean drop's velocity and the surface heights: computes invoked by
  // thermo on each chunk's last step, so they are current at the check.
  in << "compute         nc all contact/atom\n";
  // The mean drop as run.cpp's: <-v_z> over the grains above the floor, except that a
  // replacement falling from its pour slab (type `falling` until it first touches something)
  // is not in the mean, neither its speed nor its count: jamix puts it at rest on the pile at
  // once, where it moves with its neighbours. Its fall's speed would add 27 % to a small
  // single-pass run's drop; counted at zero speed it took 4.3 % off a three-orifice one's
  // (its ~40 grains in flight among ~1,200: docs/validation.md, section 4).
  in << "variable        mvz atom \"-vz*(z>0)*(type==1)\"\nvariable        above atom \"(z>0)*(type==1)\"\n";
  in << fmt::format("variable        landed atom \"(type=={})*(c_nc>0)\"\n", falling_type);
  in << "compute         red all reduce sum v_mvz v_above\n";
  in << "variable        vzmean equal c_red[1]/(c_red[2]+(c_red[2]==0))\n";
  std::string thermo = "step time atoms v_vzmean";
  if (!surface_range.empty()) {
    std::string list;
    for (std::size_t j = 0; j < surface_range.size(); ++j) {
      // The pile is the grains that touch something (jamix: grains in flight do not count).
      in << fmt::format("variable        s_{} atom \"z*(c_nc>0)*(type==1)*(z>0)*(x>={})*(x<{})\"\n", j,
                        num(surface_range[j].first), num(surface_range[j].second));
      list += fmt::format(" v_s_{}", j);
    }
    in << "compute         surf all reduce max" << list << "\n";
    thermo += " c_surf[*]";
  }
  in << fmt::format("variable        below atom \"(type!=2)*(z<{})\"\n", exit_z);
  in << "variable        under atom \"(type!=2)*(z<=0)\"\n";
  in << fmt::format("thermo_style    custom {}\nthermo          {}\nthermo_modify   lost {}\n", thermo,
                    plan.check_steps, def.steps_only ? "ignore" : "error");
  in << fmt::format("variable        chunk_t equal {}\nvariable        frame_checks equal {}\n", num(chunk_t),
                    plan.frame_checks);
  in << "variable        check equal 0\nvariable        drop equal 0\nvariable        period equal 0\n"
        "variable        stop equal 0\nvariable        pouring equal 0\n";
  for (int k = 1; k <= n; ++k) in << fmt::format("variable        closed_{} equal 0\n", k);
  for (std::size_t i = 0; i < scene.protocol.schedule.size(); ++i)
    in << fmt::format("variable        sdone_{} equal 0\n", i);
  // Pour cells (lammps_pour_cells): each its fix, region and atom type; req_ the grains its
  // pour asked for, owe_ those it could not place yet (asked for again at the next check).
  const auto cells = lammps_pour_cells(scene, def);
  std::string owed = "0";
  for (const auto& cell : cells) {
    in << fmt::format("variable        on_{0} equal 0\nvariable        req_{0} equal 0\n"
                      "variable        owe_{0} equal 0\n",
                      cell.name);
    if (cell.orifice > 0)
      in << fmt::format("variable        xlo_{0} equal 0\nvariable        xhi_{0} equal 0\n", cell.name);
    owed += fmt::format("+v_owe_{}", cell.name);
  }
  in << fmt::format("variable        owed equal {}\n", owed);
  if (def.steps_only) {
    // Timing only: the grains stepped, nothing looked at.
    in << fmt::format("variable        steps index {}\nrun             ${{steps}}\n",
                      scene.duration ? std::llround(*scene.duration / plan.dt) : plan.check_steps);
    files.push_back({"in.silo", in.str()});
    return files;
  }
  in << "shell           mkdir frames\n";
  in << "print           \"\" file exits.dump screen no\nprint           \"\" file inserts.dump screen no\n";
  in << "print           \"\" file valve_below.dump screen no\n";
  in << "print           \"step,orifice,action,grains\" file valves.csv screen no\n";
  in << "print           \"step,drop,grains,period,owed\" file protocol.csv screen no\n";
  in << "include         protocol_start.in\n";
  in << "print           \"$(step),${drop},$(count(all)-count(wall)),${period},$(v_owed)\" append protocol.csv screen no\n";
  in << "write_dump      all custom frames/silo.$(step).dump id type x y z radius vx vy vz i_color\n";
  in << fmt::format("# The run: chunks of {} steps ({} tau), each followed by check.in, until the scene's end.\n",
                    plan.check_steps, num(chunk_t));
  in << "label           loop\n";
  in << fmt::format("run             {} post no\n", plan.check_steps);
  in << "include         check.in\n";
  in << "if              \"${stop} == 1\" then \"jump SELF done\"\n";
  in << "jump            SELF loop\n";
  in << "label           done\n";
  in << "if              \"$(v_check%v_frame_checks) != 0\" then "
        "\"write_dump all custom frames/silo.$(step).dump id type x y z radius vx vy vz i_color\"\n";
  in << "print           \"jamix deck: done at step $(step), t = $(time) tau, mean drop ${drop} d\"\n";
  files.push_back({"in.silo", in.str()});

  // held.in: the frozen group is the walls and every closed valve's grains.
  {
    std::ostringstream f;
    f << "# The frozen group: walls and the grains of every closed valve; the rest is integrated.\n";
    f << "group           held clear\ngroup           held type 2\n";
    for (int k = 1; k <= n; ++k) f << fmt::format("group           held union held v_{}\n", k);
    f << "group           free clear\ngroup           free subtract all held\n";
    files.push_back({"held.in", f.str()});
  }
  // Valves, as dem::Silo::close_orifice / open_orifice: close freezes the free
  // grains in the region (at rest), open releases the ones it froze.
  for (int k = 1; k <= n; ++k) {
    std::ostringstream cl, op;
    cl << fmt::format("# Close orifice {}: freeze the free grains in valve_{} (jamix: Silo::close_orifice).\n", k, k);
    cl << fmt::format("if              \"${{closed_{}}} == 1\" then \"jump SELF end\"\n", k);
    cl << fmt::format("group           vpick clear\ngroup           vpick region valve_{}\n", k);
    cl << fmt::format("group           v_{0} clear\ngroup           v_{0} intersect vpick free\n", k);
    cl << fmt::format("velocity        v_{0} set 0 0 0 units box\nset             group v_{0} omega 0 0 0\n", k);
    cl << "include         held.in\n";
    cl << fmt::format("variable        closed_{} equal 1\n", k);
    cl << fmt::format("print           \"$(step),{0},close,$(count(v_{0}))\" append valves.csv screen no\n", k);
    // The free grains already below the floor in this orifice's throat: they may still leave
    // (dem::ValveEvent::below); one frame per close, in valves.csv's order.
    cl << fmt::format("group           ez clear\ngroup           ez region exit_{}\n", k);
    cl << "group           vpick clear\ngroup           vpick variable under\n";
    cl << "group           cell clear\ngroup           cell intersect vpick ez free\n";
    cl << "write_dump      cell custom valve_below.dump id type x y z radius i_color modify append yes\n";
    cl << "label           end\n";
    files.push_back({fmt::format("close_{}.in", k), cl.str()});
    op << fmt::format("# Open orifice {}: release the grains valve {} froze (jamix: Silo::open_orifice).\n", k, k);
    op << fmt::format("if              \"${{closed_{}}} == 0\" then \"jump SELF end\"\n", k);
    op << fmt::format("print           \"$(step),{0},open,$(count(v_{0}))\" append valves.csv screen no\n", k);
    op << fmt::format("group           v_{} clear\n", k);
    op << "include         held.in\n";
    op << fmt::format("variable        closed_{} equal 0\n", k);
    op << "label           end\n";
    files.push_back({fmt::format("open_{}.in", k), op.str()});
  }
  // The protocol, as study/run/protocol.cpp's Controller.
  const auto& p = scene.protocol;
  {
    std::ostringstream start, upd;
    start << "# The protocol at the start of the discharge (Controller::start).\n";
    upd << "# The protocol at each check (Controller::update).\n";
    if (p.kind == ProtocolKind::Controlled) {
      const int A = p.switch_orifices[0], B = p.switch_orifices[1];
      // Period 0: open the second, close the first (open first, so both are never closed).
      start << fmt::format("include         open_{}.in\ninclude         close_{}.in\n", B, A);
      if (p.T > 0.0) {
        upd << fmt::format("if              \"$(floor(v_drop/{})) > ${{period}} && $(v_period+1) < {}\" then "
                           "\"include switch.in\"\n",
                           num(p.T), p.switches);
        std::ostringstream sw;
        sw << "# One switch (at most one per check): even periods close the first switch orifice, odd ones the "
              "second.\n";
        sw << "variable        period equal $(v_period+1)\n";
        sw << fmt::format("if              \"$(v_period%2) == 0\" then \"include open_{0}.in\" \"include close_{1}.in\" "
                          "else \"include open_{1}.in\" \"include close_{0}.in\"\n",
                          B, A);
        files.push_back({"switch.in", sw.str()});
      }
    }
    if (p.kind == ProtocolKind::Schedule)
      for (std::size_t i = 0; i < p.schedule.size(); ++i) {
        const ScheduleEntry& e = p.schedule[i];
        const std::string due = e.time ? fmt::format("$(time) >= {}", num(*e.time - 1e-9))
                                       : fmt::format("${{drop}} >= {}", num(*e.drop));
        upd << fmt::format("if              \"${{sdone_{0}}} == 0 && {1}\" then \"variable sdone_{0} equal 1\" "
                           "\"include {2}_{3}.in\"\n",
                           i, due, e.open ? "open" : "close", e.orifice);
      }
    start << "include         protocol.in\n";
    files.push_back({"protocol_start.in", start.str()});
    files.push_back({"protocol.in", upd.str()});
  }
  // pour_end.in: the grains poured at the last check (type 3 + cell) get their colour; what a
  // pour could not place is owed.
  {
    std::ostringstream f;
    f << "# The grains poured at the last check: pours end, the grains get their colour (type -> 1, i_color),\n"
         "# and what a pour could not place is owed to its cell.\n";
    f << "group           fresh clear\n";
    for (const auto& cell : cells) {
      f << fmt::format("if              \"${{on_{0}}} == 1\" then \"unfix {0}\" \"region {0} delete\" "
                       "\"variable on_{0} equal 0\"\n",
                       cell.name);
      f << fmt::format("group           cell clear\ngroup           cell type {}\n", cell.type);
      f << fmt::format("variable        owe_{0} equal $(v_req_{0}-count(cell))\nvariable        req_{0} equal 0\n",
                       cell.name);
      f << fmt::format("if              \"$(count(cell)) > 0\" then \"set group cell i_color {0}\" "
                       "\"set group cell type {1}\" \"group col_{0} union col_{0} cell\" \"group fresh union fresh cell\"\n",
                       cell.color, falling_type);
    }
    f << "if              \"$(count(fresh)) > 0\" then "
         "\"write_dump fresh custom inserts.dump id type x y z radius i_color modify append yes\"\n";
    f << "variable        pouring equal 0\n";
    files.push_back({"pour_end.in", f.str()});
  }
  // A pour into a slab of the free surface: fix pour never overlaps a grain
  // there, and gives each grain the speed of a fall from the slab's top.
  // It asks for this check's leavers of the cell plus what the cell owes.
  auto pour = [&](const LammpsPourCell& cell, const std::string& x_lo, const std::string& x_hi, int seed_offset) {
    return fmt::format(
        "variable        req_{0} equal $(count(cell)+v_owe_{0})\n"
        "if              \"${{req_{0}}} > 0\" then \"region {0} block {1} {2} 0 {3} $(c_surf[{4}]+{5}) "
        "$(c_surf[{4}]+{6}) units box\" \"fix {0} free pour ${{req_{0}}} {7} $(v_seed+v_check*{8}+{9}) region {0} "
        "diam range {10} {11} dens {12} {12} vol 0.3 100\" \"variable on_{0} equal 1\" \"variable pouring equal 1\"\n",
        cell.name, x_lo, x_hi, num(g.thickness), cell.surface + 1, num(pour_lift), num(pour_lift + def.pour_height),
        cell.type, cells.size() + 1, seed_offset, num(dmin), num(dmax), num(rho));
  };
  {
    std::ostringstream f;
    f << "# The leavers of this check (exits.dump written), replaced as the feed says.\n";
    int j = 0;
    for (const auto& cell : cells) {
      if (cell.orifice == 0) {
        // Single pass: the cell is a band; its leavers are those of its colour (feed_color = "leaver")
        // or those that left by the orifice under it ("orifice").
        const auto span = dem::color_band_span(g, cell.color);
        if (run.feed_color == dem::FeedColor::Leaver) {
          f << fmt::format("group           cell clear\ngroup           cell intersect leave col_{}\n", cell.color);
        } else {
          f << fmt::format("group           ez clear\ngroup           ez region exit_{}\n", cell.color + 1);
          f << "group           cell clear\ngroup           cell intersect leave ez\n";
        }
        f << pour(cell, num(span.lo + 0.5 * dmax), num(span.hi - 0.5 * dmax), j);
      } else {
        // Multipass: the leavers of one orifice and colour, poured back within settle_search of
        // the x-range they left from (kept from the last leavers while only owed grains remain).
        const double a = std::max(run.settle_search, 0.5 * dmax), lo = 0.5 * dmax, hi = g.width() - 0.5 * dmax;
        if (cell.color == 0) {
          f << fmt::format("group           ez clear\ngroup           ez region exit_{}\n", cell.orifice);
          f << "group           lk clear\ngroup           lk intersect leave ez\n";
        }
        f << fmt::format("group           cell clear\ngroup           cell intersect lk col_{}\n", cell.color);
        // [min x - a, max x + a] inside the walls (LAMMPS formulas have no min or max of two values).
        const std::string xl = fmt::format(
            "$((bound(cell,xmin)-{0}>{1})*(bound(cell,xmin)-{0})+(bound(cell,xmin)-{0}<={1})*{1})", num(a), num(lo));
        const std::string xh = fmt::format(
            "$((bound(cell,xmax)+{0}<{1})*(bound(cell,xmax)+{0})+(bound(cell,xmax)+{0}>={1})*{1})", num(a), num(hi));
        f << fmt::format("if              \"$(count(cell)) > 0\" then \"variable xlo_{0} equal {1}\" "
                         "\"variable xhi_{0} equal {2}\"\n",
                         cell.name, xl, xh);
        f << pour(cell, fmt::format("${{xlo_{}}}", cell.name), fmt::format("${{xhi_{}}}", cell.name), j);
      }
      ++j;
    }
    if (at_rest && run.feed == dem::FeedMode::SinglePass) {
      // A new grain at rest on the pile for each leaver (reinsert.py puts them in `fresh`), then
      // the leavers go. compress no: LAMMPS would renumber every atom otherwise.
      f << "group           fresh clear\n";
      f << "python          reinsert invoke\n";
      f << "write_dump      fresh custom inserts.dump id type x y z radius i_color modify append yes\n";
      f << "delete_atoms    group leave compress no\n";
      f << "group           fresh clear\n";
    } else if (at_rest) {
      // The leavers themselves, moved onto the pile (reinsert.py), written where they now lie.
      f << "python          reinsert invoke\n";
      f << "write_dump      leave custom inserts.dump id type x y z radius i_color modify append yes\n";
      f << "group           leave clear\n";
    } else if (!periodic_z) {
      // compress no: LAMMPS would renumber every atom otherwise, and ids are the grains' identity.
      f << "delete_atoms    group leave compress no\n";
    }
    files.push_back({"feed.in", f.str()});
    if (at_rest) files.push_back({"reinsert.py", lammps_reinsert_py(scene, exit_z)});
  }
  // check.in: what run.cpp's sample() and dem::Silo::stage_exits do, once per chunk.
  {
    std::ostringstream f;
    f << "# After each chunk, in jamix's order: poured grains coloured, mean drop, protocol, exits, feed, records.\n";
    f << "variable        check equal $(v_check+1)\n";
    f << "if              \"${pouring} == 1\" then \"include pour_end.in\"\n";
    f << "variable        drop equal $(v_drop+v_vzmean*v_chunk_t)\n";
    // A replacement that has landed (touches something) is an ordinary grain from now on.
    if (!cells.empty())
      f << "group           cell clear\ngroup           cell variable landed\nset             group cell type 1\n";
    f << "include         protocol.in\n";
    f << "group           pick clear\ngroup           pick variable below\n";
    if (periodic_z) {
      // Counted once: a leaver stays below until it wraps to the top (dem::Silo::stage_exits_periodic).
      f << "group           leave clear\ngroup           leave subtract pick wasbelow\n";
      f << "group           wasbelow clear\ngroup           wasbelow union wasbelow pick\n";
    } else {
      f << "group           leave clear\ngroup           leave union leave pick\n";
    }
    f << "if              \"$(count(leave)) > 0\" then "
         "\"write_dump leave custom exits.dump id type x y z radius i_color modify append yes\"\n";
    f << "if              \"$(count(leave)) > 0 || ${owed} > 0\" then \"include feed.in\"\n";
    f << "print           \"$(step),${drop},$(count(all)-count(wall)),${period},$(v_owed)\" append protocol.csv screen no\n";
    f << "if              \"$(v_check%v_frame_checks) == 0\" then "
         "\"write_dump all custom frames/silo.$(step).dump id type x y z radius vx vy vz i_color\"\n";
    if (scene.duration)
      f << fmt::format("if              \"$(step) >= {}\" then \"variable stop equal 1\"\n",
                       std::llround(*scene.duration / plan.dt));
    else if (scene.drop)
      f << fmt::format("if              \"${{drop}} >= {}\" then \"variable stop equal 1\"\n", num(*scene.drop));
    else if (p.kind == ProtocolKind::Controlled && p.T > 0.0)
      // Controller::finished: the last period begun and switches x T of drop.
      f << fmt::format("if              \"${{drop}} >= {} && $(v_period+1) >= {}\" then \"variable stop equal 1\"\n",
                       num(p.switches * p.T), p.switches);
    f << "if              \"$(time) >= ${max_time}\" then \"variable stop equal 1\"\n";
    files.push_back({"check.in", f.str()});
  }
  return files;
}

LammpsDeckPlan export_lammps(const Scene& scene, dem::Silo silo, const std::string& dir, const LammpsExportDef& def) {
  if (scene.silo.geometry.is_2d())
    throw InputError("export-lammps: 2D disk scenes (silo.thickness = 0) are not exported yet; use a quasi-3D scene");
  if (!scene.duration && !scene.drop && scene.protocol.kind != ProtocolKind::Controlled)
    throw InputError("export-lammps: give integration.duration (tau) or integration.drop (d): without either only a "
                     "controlled protocol ends by itself");
  if (scene.protocol.kind == ProtocolKind::Controlled && scene.protocol.switch_orifices.size() != 2)
    throw InputError(fmt::format("export-lammps: protocol.switch_orifices has {} entries: the controlled protocol "
                                 "switches exactly two",
                                 scene.protocol.switch_orifices.size()));
  const LammpsDeckPlan plan = lammps_deck_plan(scene, def);
  fs::create_directories(dir);
  if (def.open_orifices) silo.remove_plugs();
  const dem::World& w = silo.world();
  const auto& s = w.state();
  const auto& g = scene.silo.geometry;
  const int n = g.orifices;
  const bool periodic_z = plan.period_z > 0.0;

  double top = 0.0;
  long long mobile = 0;
  for (std::size_t i = 0; i < s.size(); ++i) {
    top = std::max(top, s.position[i][2] + s.radius[i]);
    mobile += w.info().wall[i] ? 0 : 1;
  }
  const double zlo = -(scene.run.exit_depth + scene.run.fall_zone);
  // Room above the pile for the pours (surface + lift + slab) and for a surface that rises a little.
  const double zhi = periodic_z ? zlo + plan.period_z : top + def.pour_height + 12.0;
  const double xlo = -3.0, xhi = g.width() + 3.0;

  {
    std::ofstream f(fs::path(dir) / "silo.data");
    f << fmt::format("LAMMPS data file written by jamix export-lammps from scene '{}' (seed {})\n\n", scene.name,
                     scene.seed);
    // Types: 1 mobile without colour, 2 wall, 3 + b a grain of colour b (the deck makes it type 1,
    // i_color b); the pour cells' types (lammps_pour_cells) overlap those; the last is `falling`.
    f << fmt::format("{} atoms\n{} atom types\n\n", s.size(), lammps_falling_type(scene, def));
    f << fmt::format("{} {} xlo xhi\n0 {} ylo yhi\n{} {} zlo zhi\n\n", num(xlo), num(xhi), num(g.thickness), num(zlo),
                     num(zhi));
    f << "Atoms # sphere\n\n";
    // Density such that LAMMPS's 4/3 pi r^3 rho reproduces jamix's mass exactly
    // up to rounding: rho = m / (pi/6 d^3).
    for (std::size_t i = 0; i < s.size(); ++i) {
      const double d = 2.0 * s.radius[i];
      const double rho = s.mass[i] / (std::numbers::pi / 6.0 * d * d * d);
      const auto& x = s.position[i];
      const int color = w.info().color[i];
      const int type = w.info().wall[i] ? 2 : (color >= 0 && color < n ? 3 + color : 1);
      f << fmt::format("{} {} {} {} {} {} {}\n", w.info().id[i], type, num(d), num(rho), num(x[0]), num(x[1]),
                       num(x[2]));
    }
    f << "\nVelocities\n\n";
    for (std::size_t i = 0; i < s.size(); ++i) {
      const auto& v = s.velocity[i];
      const auto& o = s.angular_velocity[i];
      f << fmt::format("{} {} {} {} {} {} {}\n", w.info().id[i], num(v[0]), num(v[1]), num(v[2]), num(o[0]),
                       num(o[1]), num(o[2]));
    }
  }
  {
    std::ofstream f(fs::path(dir) / "colors.csv");
    f << "id,color\n";
    for (std::size_t i = 0; i < s.size(); ++i)
      if (!w.info().wall[i]) f << w.info().id[i] << "," << w.info().color[i] << "\n";
  }
  for (const auto& [name, text] : lammps_deck_files(scene, plan, def))
    std::ofstream(fs::path(dir) / name) << text;
  {
    const nlohmann::json j = {{"written_by", "jamix export-lammps"},
                              {"scene", scene.to_json()},
                              {"dt", plan.dt},
                              {"check_steps", plan.check_steps},
                              {"frame_checks", plan.frame_checks},
                              {"period_z", plan.period_z},
                              {"grains", mobile},
                              {"pour_height", def.pour_height},
                              {"surface_reinsert", surface_reinsert_name(def.surface_reinsert)}};
    std::ofstream(fs::path(dir) / "jamix_deck.json") << j.dump(2) << "\n";
  }
  {
    const double chunk_t = plan.check_steps * plan.dt;
    const bool pours = !lammps_pour_cells(scene, def).empty(), at_rest = lammps_reinserts_at_rest(scene, def);
    const bool single_pass = scene.run.feed == dem::FeedMode::SinglePass, multipass_surface = surface_multipass(scene);
    std::ostringstream pour_notes;
    pour_notes
        << "- Replacement grains are poured (fix pour) into a slab " << def.pour_height << " d high whose bottom is "
        << scene.silo.largest_diameter() << " d\n"
        << "  + silo.insert_clearance above the free-surface estimate, and start with the speed of\n"
        << "  a fall from the slab's top; jamix puts each one at rest on the pile. fix pour never\n"
        << "  overlaps a grain; what a pour could not place by the next check is owed and poured\n"
        << "  again with that check's leavers (protocol.csv's owed column; summary.json's\n"
        << "  feed_missing is what was still owed at the end).\n"
        << "- Free-surface estimate: the highest grain with at least one contact (compute\n"
        << "  contact/atom) over the pour cell's x-range: the colour band (single pass) or the\n"
        << "  orifice's throat +- 2 d (multipass), read at the check; jamix finds the resting\n"
        << "  height under the grain's own x (within settle_search).\n"
        << "- Replacement size: drawn uniform in [" << scene.silo.smallest_diameter() << ", "
        << scene.silo.largest_diameter() << "] d (the scene's distribution); jamix's\n"
        << "  replacement has its leaver's size.\n"
        << (single_pass ? "- Single pass: a replacement's x is uniform in its band (as jamix) but its y too, and it\n"
                          "  comes at the next check's first step. Its id is new (LAMMPS numbers it).\n"
                        : "");
    std::ofstream f(fs::path(dir) / "README.txt");
    f << "LAMMPS version of scene '" << scene.name << "' (jamix export-lammps), feed "
      << dem::feed_mode_name(scene.run.feed) << ", protocol " << protocol_name(scene.protocol.kind) << ".\n\n"
      << "Run:     lmp -in in.silo                      (MPI: mpirun -np N lmp -in in.silo)\n"
      << "         (the deck loops with `jump SELF`: give it with -in, not on stdin)\n"
      << "Options: -var skin 0.2   -var newton off   -var seed 1234 (the pours' random numbers)\n"
      << "         -var max_time T (stop after T tau whatever the scene says)\n"
      << "Back:    jamix ingest-lammps . --scene SCENE.toml --out RUN_DIR\n\n"
      << "Files it writes: protocol.csv (step,drop,grains,period,owed at every check), valves.csv\n"
      << "(and valve_below.dump: at each close, the free grains already below the floor there),\n"
      << "exits.dump (each leaver once, at the check that found it), inserts.dump (each poured\n"
      << "grain at the check after its pour, with its colour), frames/silo.<step>.dump (every\n"
      << "grain, every " << plan.frame_checks << " checks = " << plan.frame_checks * chunk_t << " tau), log.lammps.\n\n"
      << "What it does as jamix does: contact law, walls, time step, skin, gravity, valves (the\n"
      << "free grains in the valve region frozen at rest, released on opening), the mean drop\n"
      << "(<-v_z> over grains above the floor, sampled at each check and multiplied by the\n"
      << "interval, as jamix samples every output.sample_every"
      << (pours ? "; a replacement falling from its\n"
                  "pour slab, until it first touches something, is left out of that mean: jamix puts it\n"
                  "at rest on the pile at once), the controlled switch rule\n"
                : "), the controlled switch rule\n")
      << "(floor(drop / T), at most one switch per check), schedule entries, the run's end.\n\n"
      << "What it cannot express, and how it approximates it:\n"
      << "- Check interval: protocol, exits and feed act every " << plan.check_steps << " steps (" << chunk_t
      << " tau), where jamix\n"
      << "  looks for exits every silo.exit_check_every = " << scene.run.exit_check_every
      << " steps. A leaver is found up to one\n"
      << "  interval late (it is then a little deeper; its x_exit is where it was found).\n"
      << (pours ? pour_notes.str() : std::string())
      << (single_pass && !pours
              ? "- Single pass: reinsert.py (LAMMPS's `python` command: LAMMPS built with the PYTHON\n"
                "  package, and the `lammps` Python module importable, e.g. Debian's python3-lammps)\n"
                "  makes each leaver's replacement as jamix does: a new grain with the leaver's size\n"
                "  and mass, in its column's colour (silo.feed_color), at a uniform x in the column,\n"
                "  at rest on the lowest of nine spots within silo.settle_search, at the check that\n"
                "  found the leaver (jamix: within 10 steps); its id is new (LAMMPS numbers it), and\n"
                "  its draws are not jamix's. Without PYTHON, export with --surface-reinsert pour\n"
                "  (grains poured from a slab above the surface: the drop clock then ran 3.5 % slow\n"
                "  against jamix's, docs/validation.md).\n"
              : "")
      << (!multipass_surface ? ""
          : at_rest
              ? "- Multipass, reinsert = \"surface\": reinsert.py (LAMMPS's `python` command: LAMMPS built\n"
                "  with the PYTHON package, and the `lammps` Python module importable, e.g. Debian's\n"
                "  python3-lammps) puts each leaver itself back as jamix does: at rest, with its own\n"
                "  size and id, on the lowest of nine spots within silo.settle_search of its exit x,\n"
                "  at the check that found it (jamix: within 10 steps). Leavers of one check are\n"
                "  placed in id order (jamix: its slot order). Without PYTHON, export with\n"
                "  --surface-reinsert pour (a grain poured above where it left: it mixes measurably\n"
                "  less, docs/validation.md).\n"
              : "- Multipass, reinsert = \"surface\" (--surface-reinsert pour): the leaver is deleted and a\n"
                "  grain of its colour is poured within silo.settle_search (at least half a diameter)\n"
                "  of the x-range of that check's leavers of the same orifice and colour; ingest-lammps\n"
                "  links the two (same colour, nearest x), so passes.csv follows one grain. It mixes\n"
                "  measurably less than jamix's rule (docs/validation.md).\n")
      << (plan.period_z > 0.0 ? "- Multipass, reinsert = \"fall\" is exact: z is periodic as in jamix.\n" : "")
      << "- A valve's grains keep the contact history they had among themselves (jamix drops\n"
      << "  frozen-frozen pairs from its list).\n"
      << "- Frames: ingest-lammps looks for jams and measures M at the frames, so at the scene's\n"
      << "  jamming.check_every and mixing.every rounded to whole frames (jamix: at its samples).\n"
      << (pours ? "- A poured grain keeps a type of its own (the deck's highest) until it first touches\n"
                  "  something; in the frames it is a mobile grain like any other.\n"
                : "")
      << "- No fill here: the deck starts from jamix's fill (silo.data), plugs removed.\n"
      << "- Jams are not looked for in LAMMPS (jamix ends a run once every orifice is jammed);\n"
      << "  ingest-lammps finds them in the frames with jamix's own detector.\n";
  }
  return plan;
}

}  // namespace jamix::study
