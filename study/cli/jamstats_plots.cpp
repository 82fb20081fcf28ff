// Pictures of the jamming statistics that `jamix jamstats` writes as CSV
// (arches/jamstats.hpp): the avalanche-size distribution, the survival of
// jams, and the number of orifices flowing over time.
#include <fmt/format.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include "jamix/study/cli/commands.hpp"
#include "jamix/study/plot/plot.hpp"

namespace jamix::study {

namespace fs = std::filesystem;

namespace {

// Columns by name from a CSV with a header; text columns are returned as NaN
// (their string values in `text`).
struct Table {
  std::map<std::string, std::vector<double>> num;
  std::map<std::string, std::vector<std::string>> text;
  std::size_t rows = 0;
};

Table read_table(const fs::path& p) {
  Table t;
  std::ifstream in(p);
  std::string line;
  if (!std::getline(in, line)) return t;
  std::vector<std::string> names;
  std::stringstream h(line);
  for (std::string n; std::getline(h, n, ',');) names.push_back(n);
  while (std::getline(in, line)) {
    std::stringstream r(line);
    std::size_t c = 0;
    for (std::string v; std::getline(r, v, ',') && c < names.size(); ++c) {
      t.text[names[c]].push_back(v);
      char* end = nullptr;
      const double x = std::strtod(v.c_str(), &end);
      t.num[names[c]].push_back(end && *end == '\0' && !v.empty() ? x : NAN);
    }
    ++t.rows;
  }
  return t;
}

}  // namespace

int jamstats_plots(const std::string& dir, const std::string& first_run, std::ostream& log) {
  const fs::path d(dir);
  int written = 0;
  {
    const Table t = read_table(d / "avalanche_histogram.csv");
    Series s{"avalanches", {}, {}, {31, 119, 180}};
    s.line = false;
    s.marker = Marker::Circle;
    for (std::size_t k = 0; k < t.rows; ++k) {
      const double pdf = t.num.at("pdf")[k];
      if (pdf > 0.0) s.x.push_back(0.5 * (t.num.at("size_lo")[k] + t.num.at("size_hi")[k])), s.y.push_back(pdf);
    }
    if (!s.x.empty()) {
      LinePlot p;
      p.title = "Avalanche sizes (grains between consecutive jams)";
      p.x_axis.label = "avalanche size s";
      p.y_axis.label = "probability density";
      p.y_axis.log = true;
      p.add(s);
      p.write_png((d / "avalanche_histogram.png").string());
      ++written;
    }
  }
  {
    const Table t = read_table(d / "jam_survival.csv");
    Series s{"P(duration > t)", {}, {}, {214, 39, 40}};
    for (std::size_t k = 0; k < t.rows; ++k)
      if (t.num.at("survival")[k] > 0.0) s.x.push_back(t.num.at("duration")[k]), s.y.push_back(t.num.at("survival")[k]);
    if (s.x.size() >= 2) {
      LinePlot p;
      p.title = "Survival of jams (Kaplan-Meier)";
      p.x_axis.label = "jam duration [tau]";
      p.y_axis.label = "survival";
      p.y_axis.log = true;
      p.add(s);
      p.write_png((d / "jam_survival.png").string());
      ++written;
    }
  }
  {
    const Table t = read_table(d / "flowing_count.csv");
    if (t.rows >= 2) {
      const std::string first = t.text.at("run")[0];
      Series s{"orifices flowing (" + first + ")", {}, {}, {44, 160, 44}};
      double prev = NAN;
      for (std::size_t k = 0; k < t.rows; ++k) {
        if (t.text.at("run")[k] != first) continue;
        const double x = t.num.at("t")[k], y = t.num.at("n_flowing")[k];
        if (std::isfinite(prev)) s.x.push_back(x), s.y.push_back(prev);  // a step: hold the previous count
        s.x.push_back(x), s.y.push_back(y);
        prev = y;
      }
      // The last state lasts to the end of the run.
      std::ifstream sj(fs::path(first_run) / "summary.json");
      std::string text((std::istreambuf_iterator<char>(sj)), std::istreambuf_iterator<char>());
      if (const auto at = text.find("\"t_end\""); at != std::string::npos && std::isfinite(prev)) {
        const double t_end = std::strtod(text.c_str() + text.find(':', at) + 1, nullptr);
        if (t_end > s.x.back()) s.x.push_back(t_end), s.y.push_back(prev);
      }
      LinePlot p;
      p.title = "Number of orifices flowing";
      p.x_axis.label = "t [tau]";
      p.y_axis.label = "orifices flowing";
      p.y_axis.min = 0.0;
      p.add(s);
      p.write_png((d / "flowing_count.png").string());
      ++written;
    }
  }
  log << fmt::format("jamix jamstats: {} plots in {}\n", written, dir);
  return 0;
}

}  // namespace jamix::study
